"""The nodes' executor: rclpy's single-threaded executor with a wait that costs less.

rclpy's ``Executor._wait_for_ready_callbacks`` (rclpy 7.1, Jazzy) rebuilds the whole wait set
for every wait: it gathers every entity of every node through generators and callback-group
checks, enters each handle's context on an ``ExitStack``, allocates a new ``rcl`` wait set,
and after every callback its handler triggers the executor's guard condition, so each callback
costs a second, empty wait. Profiled on this machine, that Python work was about 0.8 ms per
callback of an idle node (the ``rmw_wait`` itself about 0.1 ms), and a lockstep tick is some
25 callbacks across the graph.

:class:`LeanExecutor` keeps rclpy's semantics for a single thread (tasks and futures,
waitables such as QoS event handlers, guard conditions, timers, services and clients, the
timeout, shutdown) and changes how the wait is prepared: the entities are gathered again only
when a node's set of entities changed (compared by identity), the ``rcl`` wait set is kept
and refilled while the counts are the same, handles are used without entering their contexts
(nothing else runs while this thread waits: the contexts guard against another thread
destroying an entity mid-wait), and a handler does not wake the executor after its callback
(there is no other thread to wake). Two checks are made cheaper where a single thread allows:
an entity's callback group is asked only while a task is in progress (else none can be busy),
and QoS event handlers (rclpy gives every publisher and subscription some: a node of the graph
has 20-40) join the wait at most every :data:`EVENT_POLL_S` (an event stays ready until taken:
an incompatible QoS is reported as before, up to that much later, at the node's next wake).
A timer's or a subscription's plain (not ``async``) callback runs from a :class:`_Direct`
handler, not a :class:`rclpy.task.Task`: rclpy wraps each such call in a task, a coroutine and
``await_or_execute``'s check of the callback, about a third of the Python work of a message
received, for a call that can never suspend. Taken, called and its exception raised from
``spin_once`` as before; an ``async`` callback still goes through a task.
The structure follows rclpy's function (Apache-2.0).
"""

from __future__ import annotations

import time
from collections import Counter
from inspect import iscoroutinefunction

from rclpy.event_handler import EventHandler
from rclpy.exceptions import InvalidHandle
from rclpy.executors import (
    ConditionReachedException,
    ExternalShutdownException,
    ShutdownException,
    SingleThreadedExecutor,
    TimeoutException,
)
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.subscription import Subscription
from rclpy.task import Task
from rclpy.timer import Timer
from rclpy.utilities import timeout_sec_to_nsec
from rclpy.waitable import NumberOfEntities

EVENT_POLL_S = 0.5  # [s] the QoS event handlers' polling period


class _Entities:
    """One gathering of the nodes' entities, with the wait set sized for them, and where each
    sits in the order rclpy hands out ready work (per node: timers, subscriptions, guard
    conditions, clients, services)."""

    def __init__(self, executor: LeanExecutor, nodes: list):
        self.guards, self.events, self.waitables = [], [], []
        self.order = []  # (kind, entity, node) in rclpy's order
        self.position = {}  # handle pointer -> index in order (guards: their own list)
        self.guard_positions = []  # (index in order, guard condition)
        for node in nodes:
            for kind, entities in (
                ("timer", node._timers),
                ("subscription", node._subscriptions),
                ("guard", node._guards),
                ("client", node._clients),
                ("service", node._services),
            ):
                for x in entities:
                    if kind == "guard":
                        self.guard_positions.append((len(self.order), x))
                    else:
                        self.position[x.handle.pointer] = len(self.order)
                    self.order.append((kind, x, node))
            for w in node.waitables:
                (self.events if isinstance(w, EventHandler) else self.waitables).append((w, node))
            self.guards += node._guards
        # (kind, entity, handle) of every subscription, client, service and timer
        self.handles = [(k, x, x.handle) for k, x, _ in self.order if k != "guard"]
        # the timers and subscriptions whose callback is plain (not async): asked once per
        # gathering, not at every callback (inspect's check was 5 % of a message's Python work)
        self.plain = {
            id(x)
            for k, x, _ in self.order
            if k in _DIRECT_TAKE and not iscoroutinefunction(x.callback)
        }
        n = Counter(k for k, _, _ in self.handles)
        count = NumberOfEntities(
            n["subscription"],
            len(self.guards) + 2,  # the executor's own guard and its SIGINT guard
            n["timer"] + 1,  # room for a spin_once timeout's timer
            n["client"],
            n["service"],
        )
        for w, _ in self.events + self.waitables:
            count += w.get_num_entities()
        self.wait_set = _rclpy.WaitSet(
            count.num_subscriptions,
            count.num_guard_conditions,
            count.num_timers,
            count.num_clients,
            count.num_services,
            count.num_events,
            executor._context.handle,
        )
        ws = self.wait_set
        self.add = {
            "subscription": ws.add_subscription,
            "client": ws.add_client,
            "service": ws.add_service,
            "timer": ws.add_timer,
        }


class _Direct:
    """The handler of one timer's or subscription's plain callback (see the module docstring):
    what the executor calls to take the entity's ready work and run its callback, with the
    parts of :class:`rclpy.task.Task` that ``spin_once`` reads."""

    __slots__ = ("entity", "take", "is_shutdown", "_exception", "_done")

    def __init__(self, entity, take, is_shutdown: bool):
        self.entity, self.take, self.is_shutdown = entity, take, is_shutdown
        self._exception: BaseException | None = None
        self._done = False

    def __call__(self) -> None:
        entity = self.entity
        group = entity.callback_group
        if self.is_shutdown or not group.beginning_execution(entity):
            entity._executor_event, self._done = False, True
            return
        try:
            args = self.take(entity)
            entity._executor_event = False
            if args is not None:
                entity.callback(*args)
        except Exception as e:  # raised from spin_once, as a task's
            self._exception = e
        finally:
            entity._executor_event = False
            group.ending_execution(entity)
            self._done = True

    def exception(self) -> BaseException | None:
        return self._exception

    def result(self) -> None:
        if self._exception is not None:
            raise self._exception

    def done(self) -> bool:
        return self._done

    def executing(self) -> bool:
        return False


def _timer_args(timer) -> tuple | None:
    """Call the timer (rcl's bookkeeping): its callback takes no arguments."""
    try:
        with timer.handle:
            timer.handle.call_timer()
    except InvalidHandle:  # destroyed meanwhile
        return None
    return ()


def _subscription_args(sub) -> tuple | None:
    """Take one message: the callback's arguments, None if there is none (or it is gone)."""
    try:
        with sub.handle:
            msg_info = sub.handle.take_message(sub.msg_type, sub.raw)
    except InvalidHandle:
        return None
    if msg_info is None:
        return None
    if sub._callback_type is Subscription.CallbackType.MessageOnly:
        return (msg_info[0],)
    return msg_info


_DIRECT_TAKE = {"timer": _timer_args, "subscription": _subscription_args}


def _not_in_hand(entity) -> bool:
    """The entity's ready work is not already taken in hand by a handler."""
    return not entity._executor_event


def _key(nodes: list) -> tuple:
    """Every entity of ``nodes`` (compared by identity): a change means gathering them again."""
    return tuple(
        (
            node,
            tuple(node._subscriptions),
            tuple(node._timers),
            tuple(node._clients),
            tuple(node._services),
            tuple(node._guards),
            tuple(node._Node__waitables),
        )
        for node in nodes
    )


class LeanExecutor(SingleThreadedExecutor):
    """rclpy's :class:`SingleThreadedExecutor` with a cheaper wait (module docstring)."""

    def __init__(self, *, context=None, coalesce_s: float = 0.0):
        """``coalesce_s`` [s] > 0: wake at most this often, and take everything a subscription
        holds in one turn (what arrives meanwhile waits in the middleware's queue): for a node
        that only stores what it receives, where each wake per message costs more than the
        message itself (the recorder); 0: wake for every message, as rclpy does."""
        super().__init__(context=context)
        self.coalesce_s = float(coalesce_s)
        self._woke = 0.0  # [s] monotonic: the last wake, for coalesce_s
        self._lean_key: tuple | None = None
        self._lean: _Entities | None = None
        self._events_due = 0.0  # [s] monotonic: the QoS event handlers' next turn
        self._take = {
            "timer": self._take_timer,
            "subscription": self._take_subscription,
            "guard": self._take_guard_condition,
            "client": self._take_client,
            "service": self._take_service,
        }

    def _handler(self, kind: str, entity, node, plain: bool):
        """The handler of a ready entity: :class:`_Direct` for a ``plain`` (not async) timer or
        subscription callback (not coalescing), a task otherwise."""
        if plain and not self.coalesce_s:
            entity._executor_event = True
            return _Direct(entity, _DIRECT_TAKE[kind], self._is_shutdown)
        return self._make_handler(entity, node, self._take[kind])

    def _make_handler(self, entity, node, take_from_wait_list) -> Task:
        entity._executor_event = True

        async def handler(entity, is_shutdown):
            if is_shutdown or not entity.callback_group.beginning_execution(entity):
                entity._executor_event = False
                return
            call_coroutine = take_from_wait_list(entity)
            entity._executor_event = False
            again = self.coalesce_s > 0 and take_from_wait_list == self._take_subscription
            try:
                while call_coroutine is not None:
                    await call_coroutine()
                    # coalescing: the rest of the subscription's queue in the same turn
                    call_coroutine = take_from_wait_list(entity) if again else None
            finally:
                entity.callback_group.ending_execution(entity)

        task = Task(handler, (entity, self._is_shutdown), executor=self)
        with self._tasks_lock:
            self._tasks.append((task, entity, node))
        return task

    def _gathered(self, nodes: list) -> _Entities:
        key = _key(nodes)
        if key != self._lean_key:
            self._lean_key, self._lean = key, _Entities(self, nodes)
        return self._lean

    def _wait_for_ready_callbacks(self, timeout_sec=None, nodes=None, condition=lambda: False):
        timeout_timer = None
        timeout_nsec = timeout_sec_to_nsec(getattr(timeout_sec, "timeout", timeout_sec))
        if timeout_nsec > 0:
            timeout_timer = Timer(None, None, timeout_nsec, self._clock, context=self._context)

        yielded_work = False
        while not yielded_work and not self._is_shutdown and not condition():
            nodes_to_use = self.get_nodes() if nodes is None else nodes
            with self._tasks_lock:
                tasks = list(self._tasks)
            if tasks:
                for task, entity, node in reversed(tasks):
                    if (
                        not task.executing()
                        and not task.done()
                        and (node is None or node in nodes_to_use)
                    ):
                        yielded_work = True
                        yield task, entity, node
                with self._tasks_lock:
                    self._tasks = [
                        t for t in self._tasks if not t[0].done() and not t[0].cancelled()
                    ]

            e = self._gathered(nodes_to_use)
            # a callback group can be busy only with a task in progress (an async callback)
            ok = self.can_execute if self._tasks else _not_in_hand
            ws = e.wait_set
            ws.clear_entities()
            for kind, x, h in e.handles:
                if ok(x):
                    e.add[kind](h)
            if timeout_timer is not None:
                ws.add_timer(timeout_timer.handle)
            guards = [self._guard, self._sigint_gc]
            for gc in e.guards:
                if ok(gc):
                    if gc._executor_triggered:  # triggered but not handled: again
                        gc.trigger()
                    guards.append(gc)
            for gc in guards:
                ws.add_guard_condition(gc.handle)
            now = time.monotonic()
            waitables = [(w, n) for w, n in e.waitables if ok(w)]
            if now >= self._events_due:
                self._events_due = now + EVENT_POLL_S
                waitables += [(w, n) for w, n in e.events if ok(w)]
            for w, _ in waitables:
                try:
                    w.add_to_wait_set(ws)
                except InvalidHandle:
                    pass

            if self.coalesce_s > 0:
                pause = self._woke + self.coalesce_s - time.monotonic()
                if timeout_nsec >= 0:
                    pause = min(pause, timeout_nsec * 1e-9)
                if pause > 0:
                    time.sleep(pause)
            ws.wait(timeout_nsec)
            self._woke = time.monotonic()
            if self._is_shutdown:
                raise ShutdownException()
            if not self._context.ok():
                raise ExternalShutdownException()

            ready_timers = ws.get_ready_entities("timer")
            guards_ready = ws.get_ready_entities("guard_condition")
            for gc in guards:
                if gc.handle.pointer in guards_ready:
                    gc._executor_triggered = True
            for w, node in waitables:
                if w.is_ready(ws) and w.callback_group.can_execute(w):
                    yielded_work = True
                    yield self._make_handler(w, node, self._take_waitable), w, node

            # the ready entities in rclpy's order, found from their handles (not by a scan)
            position = e.position
            ready = [
                position[ptr]
                for kind in ("timer", "subscription", "client", "service")
                for ptr in (ready_timers if kind == "timer" else ws.get_ready_entities(kind))
                if ptr in position
            ]
            ready += [i for i, gc in e.guard_positions if gc._executor_triggered]
            for i in sorted(ready):
                kind, x, node = e.order[i]
                if kind == "timer" and not x.handle.is_timer_ready():
                    continue  # rcl reports cancelled timers too
                if x.callback_group.can_execute(x):
                    yielded_work = True
                    yield self._handler(kind, x, node, id(x) in e.plain), x, node

            if timeout_nsec == 0 or (
                timeout_timer is not None and timeout_timer.handle.pointer in ready_timers
            ):
                raise TimeoutException()
        if self._is_shutdown:
            raise ShutdownException()
        if condition():
            raise ConditionReachedException()
