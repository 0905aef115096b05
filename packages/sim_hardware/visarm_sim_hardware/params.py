"""sim_hardware's parameters (one definition: declared by the node, see visarm_ros.params)."""

from __future__ import annotations

from dataclasses import dataclass

from visarm_core.params import param
from visarm_ros.node_base import NodeParams


@dataclass(frozen=True)
class SimHardwareParams(NodeParams):
    """The simulated arm: physics, ticks, lockstep, servo."""

    physics_rate_hz: float = param(1000.0, "PyBullet fixed step rate", "Hz", low=100.0)
    tick_rate_hz: float = param(
        100.0, "control tick: /clock, ground truth, lockstep", "Hz", low=1.0
    )
    participants: list = param(
        ["camera_sim", "controller"], "lockstep participants waited for every tick"
    )
    observers: list = param([], "nodes that must be ready before the first tick (recorder)")
    command_source: str = param("controller", "the node whose commands move the arm")
    command_key_file: str = param(
        "", "file holding the run's secret: commands not signed with it are refused (none: all)"
    )
    watchdog_timeout_s: float = param(
        0.2, "hold position when commands stop this long", "s", low=0.001
    )
    end_action: str = param(
        "exit", "at the scenario's end: exit, or keep ticking", choices=("exit", "continue")
    )
    real_time_factor: float = param(
        1.0, "pace when not in lockstep (0: as fast as possible)", low=0.0
    )
    resend_s: float = param(0.5, "re-publish a tick not acknowledged this long", "s", low=0.01)
    servo_gain: float = param(15.0, "position servo gain", "1/s", low=0.0)
    accel_limit: float = param(12.0, "servo acceleration limit", "rad/s^2", low=0.0)
