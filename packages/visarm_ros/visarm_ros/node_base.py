"""The base class of every visarm node: common parameters, scenario and robot, lockstep.

A node's constructor calls ``super().__init__(name, ParamsClass)`` and then only wires its
publishers, subscriptions and timers (as ros2/examples' minimal publisher does); its callbacks
call the core. ``self.p`` is the typed parameter object (``visarm_core.params``).
"""

from __future__ import annotations

from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node

from visarm_core.authority import load_authority
from visarm_core.frame_cpu import FrameCpu
from visarm_core.params import param
from visarm_core.robots import get_robot
from visarm_core.scenario import load_scenario

from . import topics
from .codecs import diagnostics
from .convert import steady_clock
from .lockstep import LockstepParticipant, UpstreamGate
from .node_main import ConfigError, limit_native_threads, log_at
from .params import declare_params


@dataclass(frozen=True)
class NodeParams:
    """Parameters every visarm node has (the bringup sets them per run)."""

    scenario: str = param("", "path of the run's scenario YAML (required)")
    lockstep: bool = param(True, "advance with the simulator's ticks (deterministic runs)")
    native_threads: int = param(
        1, "worker threads for native libraries (OpenCV, Mesa's llvmpipe); 0: theirs", low=0
    )


class VisarmNode(Node):
    """A node with typed parameters ``self.p``, the run's ``self.scenario``, its robot
    ``self.spec`` and joint ``self.names``."""

    def __init__(self, name: str, params_cls: type = NodeParams, needs_scenario: bool = True):
        super().__init__(name)
        self.p = declare_params(self, params_cls, self.on_params_changed)
        limit_native_threads(self.p.native_threads)
        self.scenario = self.spec = None
        self.names: list[str] = []
        self.status_source = None  # the core's status() for the diagnostics
        self.frame_cpu = FrameCpu()  # a node with frames times them (in its diagnostics)
        if needs_scenario:
            if not self.p.scenario:
                raise ConfigError("parameter 'scenario' (path of a scenario YAML) is required")
            self.scenario = load_scenario(self.p.scenario)
            self.spec = get_robot(self.scenario.robot)
            self.names = list(self.spec.joint_names)
        self.start_diagnostics()

    # every name of the graph resolves in the node's namespace (topics.in_namespace): two
    # graphs under two namespaces share a domain without crosstalk; rclpy's own /clock
    # subscription (use_sim_time) goes through here too
    def create_publisher(self, msg_type, topic, *args, **kw):
        return super().create_publisher(msg_type, topics.in_namespace(topic), *args, **kw)

    def create_subscription(self, msg_type, topic, *args, **kw):
        return super().create_subscription(msg_type, topics.in_namespace(topic), *args, **kw)

    def create_service(self, srv_type, name, *args, **kw):
        return super().create_service(srv_type, topics.in_namespace(name), *args, **kw)

    def create_client(self, srv_type, name, *args, **kw):
        return super().create_client(srv_type, topics.in_namespace(name), *args, **kw)

    def start_diagnostics(self, period_s: float = 1.0) -> None:
        """Publish :meth:`diagnostic_status` on ``/diagnostics`` every ``period_s`` [s] of wall
        time (the steady clock: a lockstep run's slow sim time does not thin them out)."""
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, topics.RELIABLE)
        self.create_timer(period_s, self.publish_diagnostics, clock=steady_clock())

    def diagnostic_status(self) -> tuple[str, str, dict]:
        """``(level ok|warn|error, message, values)`` of this node now: its core's
        ``status_source()`` (set by the node), else just running; with its frames' CPU
        (:class:`~visarm_core.frame_cpu.FrameCpu`) once it has timed one."""
        level, message, values = (
            self.status_source() if self.status_source else ("ok", "running", {})
        )
        if self.frame_cpu.callback_ms:
            values = {**values, **self.frame_cpu.stats()}
        return level, message, values

    def publish_diagnostics(self) -> None:
        level, message, values = self.diagnostic_status()
        hardware = self.scenario.robot if self.scenario is not None else ""
        self.pub_diag.publish(
            diagnostics(self.get_name(), message, values, hardware_id=hardware, level=level)
        )

    def on_params_changed(self, params, names: list[str]) -> None:
        """Dynamic parameters were set (already checked): they take effect from now on."""
        self.p = params
        self.get_logger().info(f"parameter(s) {', '.join(names)} set")

    def command_authority(self, key_file: str, required: bool):
        """The run's :class:`CommandAuthority` from ``key_file`` (None without one, with an
        error logged: every command is refused; ConfigError when ``required``, or on an
        unreadable key file)."""
        try:
            authority = load_authority(key_file)
        except ValueError as e:
            raise ConfigError(str(e)) from None
        if authority is None and required:
            raise ConfigError(
                "parameter 'command_key_file' is required: the arm refuses unsigned commands"
            )
        if authority is None:
            self.get_logger().error(
                "no command_key_file: every command is refused (visarm run/up set one per run)"
            )
        return authority

    def parse_command(self, msg):
        """A command JointState checked against the robot (names, lengths, NaN / inf, joint
        and torque limits): ``(mode, values)``, or the ValueError that refuses it."""
        from .convert import parse_joint_command

        sp = self.spec
        try:
            return parse_joint_command(msg, self.names, sp.lower, sp.upper, sp.torque_limit)
        except ValueError as e:
            return e

    def log_events(self, events) -> None:
        """Log the core's ``(level, text)`` events (level error|warn|info)."""
        for level, text in events:
            log_at(self.get_logger(), level, text)

    def decoded(self, decode, msg, what: str):
        """``decode(msg)``, or None with one (throttled) warning when the message is malformed:
        one bad message never stops a node."""
        try:
            return decode(msg)
        except ValueError as e:
            self.get_logger().warn(f"malformed {what} ignored: {e}", throttle_duration_sec=2.0)
            return None

    @property
    def latency_s(self) -> float:
        """Lockstep's modelled pipeline latency [s] (the scenario's
        ``environment.pipeline_latency_s``): an estimate stamped t is used from t + this; 0
        outside lockstep, where the latency is the real one."""
        if not self.p.lockstep or self.scenario is None:
            return 0.0
        return self.scenario.environment.pipeline_latency_s

    @property
    def latency_ns(self) -> int:
        """:attr:`latency_s` in whole nanoseconds (stamps and lockstep promises)."""
        return round(self.latency_s * 1e9)

    def stream_qos(self, qos):
        """An input stream's QoS: every message in lockstep (``qos``); in real time only the
        newest few (:func:`topics.shallow`), so a node short of CPU drops frames, never lags."""
        return qos if self.p.lockstep else topics.shallow(qos)

    def participant(self, wait_for=(), **kw) -> LockstepParticipant:
        """This node's lockstep participant (disabled when not in lockstep)."""
        return LockstepParticipant(self, enabled=self.p.lockstep, wait_for=wait_for, **kw)

    def upstream_gate(self, upstream: list[str], on_ready) -> UpstreamGate | None:
        """The gate waiting for ``upstream``'s ticks and messages (None when not in lockstep)."""
        return UpstreamGate(self, list(upstream), on_ready) if self.p.lockstep else None
