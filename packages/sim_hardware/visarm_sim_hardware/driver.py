"""sim_hardware's ros2_control mode: the simulated arm behind a real driver's interface.

It takes commands as a ros2_control forward_command_controller or joint_trajectory_controller
does (:func:`visarm_ros.codecs.ros2_control_topic`), unsigned — it knows nothing of visarm; the
graph's command authority is the arm_bridge's — and checks them as the simulator always does
(names, lengths, NaN / inf, limits, the step limit, the watchdog). It runs on the wall clock
from start-up: no lockstep, no tick, no ``/clock``; its state is stamped on the wall clock.
"""

from __future__ import annotations

from rclpy.qos import QoSProfile, ReliabilityPolicy

from visarm_core.arm_bridge import driver_order
from visarm_ros.codecs import decode_ros2_control, ros2_control_topic
from visarm_ros.convert import steady_clock
from visarm_ros.node_main import ConfigError

MAX_CATCH_UP = 10  # ticks stepped at once when the timer is late; beyond, wall time is let go


class DriverMode:
    """Wires a :class:`SimHardwareNode` as a ros2_control driver's stand-in."""

    def __init__(self, node, p):
        if p.lockstep:
            raise ConfigError(
                "command_interface ros2_control runs on the wall clock: set lockstep false"
            )
        self.node, self.p = node, p
        try:
            self.order = driver_order(p.joint_order, node.names)
        except ValueError as e:
            raise ConfigError(str(e)) from None
        self.topic, cls = ros2_control_topic(p.controller, p.interface)
        # what a driver's command subscription is: the newest command only
        qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
        node.create_subscription(cls, self.topic, self.on_command, qos)
        node.wall0_ns = node.get_clock().now().nanoseconds
        node.create_timer(node.sim.tick_dt, self.advance, clock=steady_clock())
        node.sim.start()
        node.started = True
        node.get_logger().info(
            f"{node.sim.describe()}, ros2_control stand-in: {p.interface} commands on "
            f"{self.topic}, on the wall clock"
        )

    def on_command(self, msg) -> None:
        """Decode, check and apply a driver command; a refused one never moves the arm."""
        try:
            parsed = self.node.parse_command(
                decode_ros2_control(msg, self.p.interface, self.order)
            )
        except ValueError as e:
            parsed = e
        self.node.apply(parsed)

    def advance(self) -> None:
        """Step until the sim time is the wall time since start-up (a late timer catches up,
        at most :data:`MAX_CATCH_UP` ticks at once: the rest is let go)."""
        node, sim = self.node, self.node.sim
        if node.finished.done():
            return
        behind = (node.get_clock().now().nanoseconds - node.wall0_ns) * 1e-9 - node.arm.t
        steps = min(MAX_CATCH_UP, int(behind / sim.tick_dt + 1e-6))
        if steps == MAX_CATCH_UP:  # far behind: the stamps' epoch moves, they stay ~ wall time
            node.wall0_ns += int((behind - steps * sim.tick_dt) * 1e9)
        for _ in range(steps):
            if not node.tick():
                return
