"""The nodes' executor (:class:`visarm_ros.executor.LeanExecutor`) does what rclpy's
single-threaded executor does, over real DDS: the same callbacks of the same entities, in the
same runs, for timers (cancelled, reset), subscriptions (destroyed from a callback, created
later), services and clients, async callbacks, guard conditions, futures and timeouts."""

from __future__ import annotations

import time

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from std_msgs.msg import Int32
from std_srvs.srv import Trigger

from visarm_bringup.supervisor import DomainLock
from visarm_ros.executor import EVENT_POLL_S, LeanExecutor


def _scenario(executor_cls) -> list:
    """What happens in one scripted run: every callback, in order of its kind."""
    ctx, lock = rclpy.Context(), DomainLock()
    rclpy.init(context=ctx, domain_id=lock.domain_id)
    log: list = []
    try:
        node = rclpy.create_node("lean_a", context=ctx)
        peer = rclpy.create_node("lean_b", context=ctx)
        ex = executor_cls(context=ctx)
        ex.add_node(node)
        ex.add_node(peer)
        pub = peer.create_publisher(Int32, "/lean/x", 10)
        got: list[int] = []

        def on_x(m: Int32) -> None:
            got.append(m.data)
            if m.data == 4:  # destroyed from its own callback, as the lockstep's tick one is
                node.destroy_subscription(sub)

        sub = node.create_subscription(Int32, "/lean/x", on_x, 10)
        ticks = []
        timer = node.create_timer(0.01, lambda: ticks.append(1))
        node.create_service(Trigger, "/lean/srv", lambda req, res: _answer(res))
        cli = peer.create_client(Trigger, "/lean/srv")
        async_done: list[int] = []

        async def on_async(m: Int32) -> None:
            async_done.append(m.data)

        peer.create_subscription(Int32, "/lean/x", on_async, 10)
        gc_hits: list[int] = []
        gc = node.create_guard_condition(lambda: gc_hits.append(1))

        def spin(seconds: float) -> None:
            t_end = time.monotonic() + seconds
            while time.monotonic() < t_end:
                ex.spin_once(timeout_sec=0.02)

        spin(1.0)  # discovery
        for i in range(8):
            pub.publish(Int32(data=i))
            spin(0.05)
        spin(0.3)
        log.append(("received", got, sorted(async_done)))
        timer.cancel()
        spin(0.1)
        n = len(ticks)
        spin(0.2)
        log.append(("cancelled timer silent", len(ticks) == n))
        timer.reset()
        spin(0.2)
        log.append(("reset timer ticks", len(ticks) > n + 5))
        gc.trigger()
        spin(0.1)
        log.append(("guard condition", gc_hits))
        assert cli.wait_for_service(timeout_sec=5.0)
        future = cli.call_async(Trigger.Request())
        ex.spin_until_future_complete(future, timeout_sec=5.0)
        log.append(("service", future.done() and future.result().message))
        # a subscription created after the first waits is waited on too
        late: list[int] = []
        node.create_subscription(Int32, "/lean/x", lambda m: late.append(m.data), 10)
        spin(0.5)
        pub.publish(Int32(data=99))
        spin(0.3)
        log.append(("late subscription", late))
        never = rclpy.task.Future()
        t0 = time.monotonic()
        ex.spin_until_future_complete(never, timeout_sec=0.2)
        log.append(("timeout honoured", 0.15 < time.monotonic() - t0 < 2.0))
    finally:
        rclpy.try_shutdown(context=ctx)
        lock.release()
    return log


def _answer(res: Trigger.Response) -> Trigger.Response:
    res.success, res.message = True, "answered"
    return res


@pytest.fixture(scope="module")
def reference() -> list:
    return _scenario(SingleThreadedExecutor)


def test_the_lean_executor_does_what_rclpys_does(reference):
    assert reference[0] == ("received", [0, 1, 2, 3, 4], list(range(8))), reference
    assert all(v for _, v in reference[1:3] + reference[4:5] + reference[6:]), reference
    assert _scenario(LeanExecutor) == reference


def test_a_coalescing_executor_does_the_same(reference):
    """Waking at most every 20 ms changes no callback of the scripted run."""
    assert _scenario(lambda context: LeanExecutor(context=context, coalesce_s=0.02)) == reference


def test_a_coalescing_executor_takes_a_burst_in_one_turn_in_order():
    """What queued up for a subscription is taken in one turn, in order, none lost; without
    coalescing a turn takes one message (rclpy's way)."""
    ctx, lock = rclpy.Context(), DomainLock()
    rclpy.init(context=ctx, domain_id=lock.domain_id)
    try:
        node = rclpy.create_node("coalesce_a", context=ctx)
        for coalesce_s, per_turn in ((0.02, 30), (0.0, 1)):
            got: list[int] = []
            topic = f"/coalesce/x{per_turn}"
            node.create_subscription(Int32, topic, lambda m, got=got: got.append(m.data), 50)
            pub = node.create_publisher(Int32, topic, 50)
            ex = LeanExecutor(context=ctx, coalesce_s=coalesce_s)
            ex.add_node(node)
            t_end = time.monotonic() + 5.0
            while pub.get_subscription_count() < 1 and time.monotonic() < t_end:
                ex.spin_once(timeout_sec=0.05)
            t_idle = time.monotonic() + 2 * EVENT_POLL_S  # the match's QoS events handled
            while time.monotonic() < t_idle:
                ex.spin_once(timeout_sec=0.05)
            for i in range(30):
                pub.publish(Int32(data=i))
            time.sleep(0.2)  # all 30 in the subscription's queue
            ex.spin_once(timeout_sec=1.0)
            assert got == list(range(per_turn)), (coalesce_s, got)
            while len(got) < 30 and time.monotonic() < t_end + 5.0:
                ex.spin_once(timeout_sec=0.05)
            assert got == list(range(30))
            ex.remove_node(node)
            ex.shutdown()
    finally:
        rclpy.try_shutdown(context=ctx)
        lock.release()
