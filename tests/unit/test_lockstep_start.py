"""Readiness before the first tick: a node outside lockstep still tells the simulator it is up
(the real-time start waits for every node), even when a timer of its own drives it."""

from __future__ import annotations

import time

import pytest
import rclpy
from builtin_interfaces.msg import Time
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import TimeReference

from visarm_bringup.supervisor import DomainLock
from visarm_ros import topics
from visarm_ros.codecs import decode_ack
from visarm_ros.lockstep import LockstepParticipant


@pytest.fixture
def ctx():
    """An rclpy context on a private domain."""
    ctx, lock = rclpy.Context(), DomainLock()
    rclpy.init(context=ctx, domain_id=lock.domain_id)
    try:
        yield ctx
    finally:
        rclpy.try_shutdown(context=ctx)
        lock.release()


def test_a_node_on_its_own_timer_still_announces_it_is_up(ctx):
    node = rclpy.create_node("explorer_like", context=ctx)
    sim = rclpy.create_node("sim_like", context=ctx)
    heard = []
    sim.create_subscription(
        TimeReference,
        topics.ack_topic("explorer_like"),
        lambda m: heard.append(decode_ack(m).kind),
        topics.RELIABLE,
    )
    part = LockstepParticipant(node, enabled=False)
    # outside lockstep the node's own timer runs its per-tick work from the start
    node.create_timer(0.01, lambda: part.done(Time(sec=0), Time(sec=0)))
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    ex.add_node(sim)
    t_end = time.monotonic() + 10
    while not heard and time.monotonic() < t_end:
        ex.spin_once(timeout_sec=0.05)
    assert heard and set(heard) == {"ready"}, heard  # announced; no tick acknowledged


def test_readiness_waits_past_the_timeout_for_a_running_nodes_publisher(ctx):
    """An observer (the recorder) waits for every recorded topic's publisher; after its timeout
    it stops waiting for topics no running node publishes, not for a running node's."""
    from sensor_msgs.msg import JointState

    node = rclpy.create_node("recorder_like", context=ctx)
    sim = rclpy.create_node("sim_like", context=ctx)
    heard = []
    sim.create_subscription(
        TimeReference, topics.ack_topic("recorder_like"), heard.append, topics.RELIABLE
    )
    sub = node.create_subscription(JointState, topics.ESTIMATE, lambda m: None, 10)
    part = LockstepParticipant(node, enabled=True, wait_for=[sub], wait_timeout_s=0.0)
    ex = SingleThreadedExecutor(context=ctx)
    for n in (node, sim):
        ex.add_node(n)

    def spin(seconds: float) -> None:
        t_end = time.monotonic() + seconds
        while time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.05)

    estimator = rclpy.create_node("state_estimator", context=ctx)  # up, its publisher late
    spin(2.0)
    assert part._coming([sub.topic_name]) and not heard
    pub = estimator.create_publisher(JointState, topics.ESTIMATE, 10)
    spin(2.0)
    assert heard  # ready once the publisher is matched
    estimator.destroy_publisher(pub)
    estimator.destroy_node()
    spin(1.0)
    assert not part._coming([sub.topic_name])  # nobody to wait for: ready after the timeout
