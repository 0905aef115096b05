"""Lockstep: the simulator advances only when every participant is done.

Protocol (topics in :mod:`visarm_ros.topics`):

1. Each participant announces itself on its own ``/sim/lockstep/ack/<node>`` with
   ``header.frame_id = "ready"`` and ``source = <node name>`` until it sees
   the first tick.
2. sim_hardware publishes tick ``k`` (``/sim/lockstep/tick``, plus ``/clock``
   and ground truth stamped ``t_k``) once every participant is ready.
3. A participant does its work for ``t_k`` and answers with
   ``frame_id = "done"``, ``header.stamp = t_k`` and ``time_ref`` = stamp of
   the last message it published, ``sec = -1`` if none yet (so the simulator
   can also wait for that message itself, e.g. the controller's command for
   ``t_k``). A later stamp is a promise: done with every tick up to it, nothing
   more to publish stamped before it (camera_sim acknowledges up to its next
   frame, so the tracker and the estimator downstream of it are done with the
   ticks between frames at once, not one hop each).
4. When all ``done`` for ``t_k`` are in, the simulator steps to ``t_{k+1}``.

Lost messages cannot stall the run: the simulator re-publishes a tick still
not done after ``resend_s`` of wall time (then every ``resend_s``) and
participants answer repeated ticks again. Results depend only on the
scenario and seed, not on how fast each process runs.
"""

from __future__ import annotations

import re
import time

from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import TimeReference

from . import topics
from .codecs import ACK_DONE, ack_done, ack_ready, decode_ack
from .convert import steady_clock

COMING_TIMEOUT_S = 60.0  # [s] the longest wait for a running node's publisher, after the timeout


class LockstepParticipant:
    """The participant's side: announce readiness, acknowledge ticks.

    Readiness is announced in real time too (``enabled`` False: no acknowledgements), until
    the first tick: the simulator starts its clock once the nodes of the run are up. Only while
    someone listens: on a real arm's clock nothing waits for it.
    """

    def __init__(
        self,
        node: Node,
        enabled: bool = True,
        name: str | None = None,
        wait_for=(),
        wait_timeout_s: float | None = None,
    ):
        """``wait_for``: subscriptions that must see a publisher before announcing readiness;
        after ``wait_timeout_s`` (if given) readiness is announced anyway, with a warning, unless
        a missing topic's publishing node (the topic table's) is up: it advertises every topic
        it publishes at start-up, so its publisher is coming (on a loaded machine, discovery
        takes longer; waited for up to :data:`COMING_TIMEOUT_S` more)."""
        self.node, self.enabled, self.wait_for = node, enabled, list(wait_for)
        self.wait_timeout_s, self._t0 = wait_timeout_s, time.monotonic()
        self.name = name or node.get_name()
        self.pub = node.create_publisher(
            TimeReference, topics.ack_topic(self.name), topics.RELIABLE
        )
        self.started = False
        self._timer = node.create_timer(0.2, self._announce, clock=steady_clock())
        self._tick_sub = node.create_subscription(
            Clock, topics.TICK, self._on_tick, topics.LATCHED
        )

    def _on_tick(self, msg: Clock) -> None:
        """The first tick: the run has started (then the subscription goes: 100 Hz)."""
        self.started = True
        if self._tick_sub is not None:
            self.node.destroy_subscription(self._tick_sub)
            self._tick_sub = None

    def _announce(self) -> None:
        if self.started:
            self._timer.cancel()
            return
        if self.pub.get_subscription_count() == 0:
            return  # no simulator waits for it (yet, or at all: a real arm's run)
        missing = [s.topic_name for s in self.wait_for if s.get_publisher_count() == 0]
        if missing:
            waited = time.monotonic() - self._t0
            if self.wait_timeout_s is None or waited < self.wait_timeout_s:
                return
            if waited < self.wait_timeout_s + COMING_TIMEOUT_S and self._coming(missing):
                return
            if not getattr(self, "_warned", False):
                self._warned = True
                self.node.get_logger().warn(f"no publisher yet on {missing}; ready anyway")
        self.pub.publish(ack_ready(self.name))

    def _coming(self, missing: list[str]) -> bool:
        """Whether a node that publishes one of the ``missing`` topics is up."""
        ns = self.node.get_namespace()
        up = {n for n, n_ns in self.node.get_node_names_and_namespaces() if n_ns == ns}
        for name in missing:
            spec = topics.spec_of(name[len(ns) :] if ns != "/" and name.startswith(ns) else name)
            if spec is not None and up & set(re.findall(r"[a-z_]+", spec.publisher)):
                return True
        return False

    def done(self, tick_stamp, last_output_stamp=None, outputs: int | None = None) -> None:
        """Acknowledge the tick stamped ``tick_stamp`` (a builtin Time).

        ``outputs``: cumulative number of data messages published so far, for
        downstream participants that must have received them (see :class:`UpstreamGate`).
        Outside lockstep (not ``enabled``) nothing is acknowledged, and readiness is still
        announced until the simulator's first tick: a node on a timer of its own (the
        explorer's command stream) would otherwise never say it is up, and a real-time start
        waited ``start_timeout_s`` for it.
        """
        if not self.enabled:
            return
        self.started = True
        self.pub.publish(ack_done(self.name, tick_stamp, last_output_stamp, outputs))


class LockstepCoordinator:
    """The simulator's side: who is ready, who is done with which tick."""

    def __init__(
        self, node: Node | None, participants: list[str], observers: list[str] = (), on_ack=None
    ):
        """``observers`` must be ready before the first tick but are not waited for afterwards;
        ``node`` None: not subscribed (acks are fed to :meth:`on_ack`, as in the unit tests)."""
        self.participants = list(participants)
        self.observers = [o for o in observers if o]
        self.ready: set[str] = set()
        self.done_ns: dict[str, int] = {p: -1 for p in self.participants}
        self.output_ns: dict[str, int] = {p: -1 for p in self.participants}
        self._on_ack = on_ack
        self.rejected = 0
        self._created, self._warned = time.monotonic(), False
        self._tick = (-1, 0.0, 0.0)  # the tick waited on [ns], since, last warned [monotonic s]
        if node is not None:
            for name in self.participants + self.observers:
                node.create_subscription(
                    TimeReference, topics.ack_topic(name), self.on_ack, topics.RELIABLE
                )

    def on_ack(self, msg: TimeReference) -> None:
        """One acknowledgement (a malformed one is counted in ``rejected`` and ignored)."""
        try:
            ack = decode_ack(msg)
        except ValueError:
            self.rejected += 1
            return
        if ack.source in self.observers:
            self.ready.add(ack.source)
        if ack.source not in self.done_ns:
            return
        self.ready.add(ack.source)
        if ack.kind == ACK_DONE:
            self.done_ns[ack.source] = max(self.done_ns[ack.source], ack.tick_ns)
            if ack.output_ns is not None:
                self.output_ns[ack.source] = max(self.output_ns[ack.source], ack.output_ns)
        if self._on_ack:
            self._on_ack()

    def all_ready(self) -> bool:
        """Every participant has announced itself."""
        return self.ready.issuperset(self.participants + self.observers)

    def missing(self) -> list[str]:
        """Participants not yet heard from."""
        return [p for p in self.participants + self.observers if p not in self.ready]

    def may_start(self, timeout_s: float | None = None) -> tuple[bool, list[tuple[str, str]]]:
        """Whether the first tick may go, and what to log: every node ready, or (``timeout_s``
        [s] given: real time) waited that long — then with a warning naming the missing."""
        if self.all_ready():
            return True, []
        if timeout_s is None or time.monotonic() - self._created < timeout_s:
            return False, []
        return True, [
            (
                "warn",
                f"starting without {', '.join(self.missing())}: not up after "
                f"start_timeout_s = {timeout_s:g} s",
            )
        ]

    def overdue(self, after_s: float = 5.0) -> list[tuple[str, str]]:
        """Once, ``after_s`` [s] of wall time after start: a warning naming the participants
        not heard from yet (a node that failed to start, or another domain)."""
        waiting = self.missing()
        if not waiting or self._warned or time.monotonic() - self._created <= after_s:
            return []
        self._warned = True
        return [("warn", f"waiting for lockstep participants: {', '.join(waiting)}")]

    def all_done(self, tick_ns: int) -> bool:
        """Every participant acknowledged the tick ``tick_ns``."""
        return all(v >= tick_ns for v in self.done_ns.values())

    def ready_to_step(self, tick_ns: int, command_source: str, last_command_ns: int) -> bool:
        """Whether the simulator may leave tick ``tick_ns``: every participant is done with it
        and the command ``command_source`` announced (its last output's stamp) has arrived
        (``last_command_ns``: the stamp of the newest command received, valid or not)."""
        if not self.all_done(tick_ns):
            return False
        want = self.output_ns.get(command_source, -1)
        return command_source not in self.done_ns or want < 0 or last_command_ns >= want

    def stalled(
        self,
        tick_ns: int,
        command_source: str,
        last_command_ns: int,
        after_s: float = 10.0,
        now: float | None = None,
    ) -> list[tuple[str, str]]:
        """A warning when the simulator has waited ``after_s`` [s] of wall time on one tick
        (then every ``after_s`` more), naming who it waits for: a run that hangs says why."""
        now = time.monotonic() if now is None else now
        if tick_ns != self._tick[0]:
            self._tick = (tick_ns, now, now)
            return []
        _, since, warned = self._tick
        if now - warned < after_s:
            return []
        self._tick = (tick_ns, since, now)
        late = [
            f"{p} (done up to {v * 1e-9:.3f} s)" if v >= 0 else f"{p} (no tick done yet)"
            for p, v in self.done_ns.items()
            if v < tick_ns
        ]
        want = self.output_ns.get(command_source, -1)
        if not late and want >= 0 and last_command_ns < want:
            late = [f"the command of {command_source} stamped {want * 1e-9:.3f} s"]
        if not late:
            return []
        return [
            (
                "warn",
                f"lockstep: tick {tick_ns * 1e-9:.3f} s waited {now - since:.0f} s for "
                + ", ".join(late),
            )
        ]


class UpstreamGate:
    """A participant downstream of other participants (tracker after camera, ...).

    It is done with tick ``k`` when every upstream node has acknowledged ``k``
    and every data message those acks announce (the ``done:<count>``
    cumulative count) has been received and processed here. ``on_ready(stamp)``
    is called once per such tick, in order. A message lost in transport must
    not stall the run: after ``timeout_s`` of wall time the gate proceeds and
    logs a warning.
    """

    def __init__(self, node: Node | None, upstream: list[str], on_ready, timeout_s: float = 3.0):
        """``node`` None: not subscribed and no watchdog (acks fed to :meth:`on_ack`, data
        counted with :meth:`processed`, the watchdog run by :meth:`watchdog`)."""
        self.node, self.upstream, self.on_ready, self.timeout_s = (
            node,
            list(upstream),
            on_ready,
            timeout_s,
        )
        self.acked: dict[str, tuple[int, int]] = {
            u: (-1, 0) for u in self.upstream
        }  # tick ns, count
        self.stamps: dict[int, object] = {}
        self.received: dict[str, int] = {u: 0 for u in self.upstream}
        self.last_ready = -1
        self._last_stamp = None
        self._waiting_since = None
        if node is not None:
            for name in self.upstream:
                node.create_subscription(
                    TimeReference, topics.ack_topic(name), self.on_ack, topics.RELIABLE
                )
            node.create_timer(0.5, self.watchdog, clock=steady_clock())

    def on_ack(self, msg: TimeReference) -> None:
        """One acknowledgement: an upstream ``done`` (others, and malformed ones, ignored)."""
        try:
            ack = decode_ack(msg)
        except ValueError:
            return
        if ack.source not in self.acked or ack.kind != ACK_DONE:
            return
        ns, count = ack.tick_ns, ack.outputs or 0
        old = self.acked[ack.source]
        if ns <= self.last_ready:
            # a re-sent ack (the simulator re-sends its tick when stuck): answer again, so an
            # ack of ours that a late-matching downstream missed is repeated too
            if self._last_stamp is not None:
                self.on_ready(self._last_stamp)
            return
        self.acked[ack.source] = (max(old[0], ns), max(old[1], count))
        self.stamps[ns] = msg.header.stamp
        self.check()

    def processed(self, upstream: str) -> None:
        """Count one data message from ``upstream`` as received and processed."""
        self.received[upstream] += 1
        self.check()

    def check(self, force: bool = False) -> None:
        tick = min(a[0] for a in self.acked.values())
        if tick <= self.last_ready:
            return
        if not force and any(self.received[u] < self.acked[u][1] for u in self.upstream):
            if self._waiting_since is None:
                self._waiting_since = time.monotonic()
            return
        self._waiting_since = None
        self.last_ready = tick
        stamp = self.stamps.get(tick)
        self._last_stamp = stamp
        self.stamps = {k: v for k, v in self.stamps.items() if k > tick}
        self.on_ready(stamp)

    def watchdog(self) -> None:
        """Proceed (with a warning) when announced messages are ``timeout_s`` overdue."""
        if (
            self._waiting_since is not None
            and time.monotonic() - self._waiting_since > self.timeout_s
        ):
            missing = {u: self.acked[u][1] - self.received[u] for u in self.upstream}
            if self.node is not None:
                self.node.get_logger().warn(
                    f"lockstep: messages never arrived from {missing}; going on without them"
                )
            for u in self.upstream:
                self.received[u] = max(self.received[u], self.acked[u][1])
            self.check(force=True)
