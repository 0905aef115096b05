"""arm_bridge — the graph's commands to a real arm's ros2_control controller.

Takes ``/arm/joint_commands`` (only the graph's own controller's: signed with the run's key),
validates them as sim_hardware does (names, lengths, NaN / inf, joint and torque limits; the
interface fixed by configuration; a position target moves at most the velocity limit per
command period) and sends, every ``1 / rate_hz``, ``std_msgs/Float64MultiArray`` on
``/<controller>/commands`` (forward_command_controller, ``interface`` position or effort) or
``trajectory_msgs/JointTrajectory`` on ``/<controller>/joint_trajectory`` (``interface``
trajectory), in ``joint_order``, keep-last depth 1 with a deadline. No command for
``watchdog_timeout_s``: the last position target is held (or zero effort). ``~/stop`` latches a
stop (hold, every command refused) until ``~/resume`` (``std_srvs/Trigger``). Refusals are
counted, logged and on ``/diagnostics``. Core: :mod:`visarm_core.arm_bridge`.
"""

from __future__ import annotations

from rclpy.duration import Duration
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from visarm_core.arm_bridge import ArmBridge, driver_order
from visarm_ros import topics
from visarm_ros.codecs import command_signed, ros2_control_command, ros2_control_topic
from visarm_ros.convert import steady_clock
from visarm_ros.node_base import VisarmNode
from visarm_ros.node_main import ConfigError, run

from .params import ArmBridgeNodeParams


class ArmBridgeNode(VisarmNode):
    """/arm/joint_commands -> a ros2_control controller's command topic."""

    def __init__(self):
        super().__init__("arm_bridge", ArmBridgeNodeParams)
        p = self.p
        try:
            self.order = driver_order(p.joint_order, self.names)
        except ValueError as e:
            raise ConfigError(str(e)) from None
        self.bridge = ArmBridge(self.spec, p)
        self.status_source = self.bridge.status
        self.authority = self.command_authority(p.command_key_file, required=False)
        period = 1.0 / p.rate_hz
        qos = QoSProfile(
            depth=1,
            reliability=ReliabilityPolicy.RELIABLE,
            deadline=Duration(seconds=2 * period),
        )
        topic, cls = ros2_control_topic(p.controller, p.interface)
        self.pub = self.create_publisher(cls, topic, qos)
        self.create_subscription(
            JointState, topics.JOINT_COMMANDS, self.on_command, topics.RELIABLE
        )
        self.create_service(Trigger, "~/stop", self.on_stop)
        self.create_service(Trigger, "~/resume", self.on_resume)
        self.create_timer(period, self.on_timer, clock=steady_clock())
        self.get_logger().info(
            f"{p.interface} commands to {topic} at {p.rate_hz:g} Hz, "
            f"watchdog {p.watchdog_timeout_s:g} s"
        )

    def on_command(self, msg: JointState) -> None:
        """Authenticate, validate and take a command; a refused one never moves the arm."""
        if self.authority is None or not command_signed(msg, self.authority):
            self.log_events(self.bridge.guard.refuse_foreign())
            return
        self.log_events(self.bridge.command(self.parse_command(msg))[0])

    def on_timer(self) -> None:
        kind, values, events = self.bridge.tick(1.0 / self.p.rate_hz)
        self.log_events(events)
        if values is None:
            return  # nothing commanded yet: the driver keeps its own hold
        period = 1.0 / self.p.rate_hz
        self.pub.publish(
            ros2_control_command(self.p.interface, values, self.order, self.names, period)
        )

    def on_stop(self, request, response):
        response.success, response.message = True, self.bridge.stop()
        self.get_logger().warn(response.message)
        self.publish_diagnostics()
        return response

    def on_resume(self, request, response):
        response.success, response.message = True, self.bridge.resume()
        self.get_logger().info(response.message)
        return response


def main(argv=None) -> int:
    """Entry point: ``python -m visarm_arm_bridge --ros-args -p scenario:=FILE``."""
    return run(ArmBridgeNode, argv)
