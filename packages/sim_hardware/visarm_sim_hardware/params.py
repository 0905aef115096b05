"""sim_hardware's parameters (one definition: declared by the node, see visarm_ros.params)."""

from __future__ import annotations

from dataclasses import dataclass

from visarm_core.arm_bridge import Ros2ControlParams
from visarm_core.params import param
from visarm_core.sim_arm import SimRunParams
from visarm_ros.node_base import NodeParams


@dataclass(frozen=True)
class SimHardwareParams(NodeParams, SimRunParams, Ros2ControlParams):
    """The node's parameters: the common ones, the simulated arm's, the ros2_control
    interface's (``command_interface`` ros2_control) and these."""

    command_interface: str = param(
        "visarm",
        "visarm: the graph's signed commands and ticks; ros2_control: a real driver's stand-in"
        " (commands on the controller's topic, the wall clock, no ticks)",
        choices=("visarm", "ros2_control"),
    )
    participants: list = param(
        ["camera_sim", "controller"], "lockstep participants waited for every tick"
    )
    observers: list = param(
        [],
        "nodes that must be ready before the first tick (recorder; in real time, all of the"
        " run's nodes: the clock starts once they are up)",
    )
    start_timeout_s: float = param(
        30.0,
        "start without the nodes not ready after this long (a warning names them)",
        "s",
        low=0.0,
    )
    command_source: str = param("controller", "the node whose commands move the arm")
    command_key_file: str = param(
        "", "file holding the run's secret: commands not signed with it are refused (none: all)"
    )
    end_action: str = param(
        "exit", "at the scenario's end: exit, or keep ticking", choices=("exit", "continue")
    )
    real_time_factor: float = param(
        1.0, "pace when not in lockstep (0: as fast as possible)", low=0.0
    )
    resend_s: float = param(0.5, "re-publish a tick not acknowledged this long", "s", low=0.01)
