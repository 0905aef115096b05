"""controller — sends joint commands to the arm, one per control tick.

Modes (``controller.mode`` in the scenario):

* ``open_loop`` — the reference is sent straight as position commands
  (no estimates: the arm's own servo does the tracking).
* ``kinematic`` — closed loop on the camera estimates (METHOD.md section 1),
  position-commanded: joint space ``qd_ref = Kp (q_des - q~) + qd_des`` or
  Cartesian ``qd_ref = J^+(q~) (Kp e + yd_des) - Kd qd~`` with
  ``e = y_des - f(q~)``, integrated into the position command
  (``q_cmd += dt qd_ref``, within ``max_lead_deg`` of the estimate; see
  :mod:`visarm_core.kinematic_control` for why not ``q~ + dt qd_ref``),
  within velocity and joint limits.
  **Safety**: before the first estimate, or when the newest estimate is older
  than ``stale_timeout_s``, the command holds the last good estimate (never
  extrapolates); it resumes by itself when fresh estimates return.

Every tick the node publishes the reference (``/controller/reference``; the
explorer's command while it explores; with a constraint in force, the task's
reference less what the projection took away — a known surface is not a new
contact) and a command (``/arm/joint_commands``)
stamped with the tick time.

With ``explorer: true`` (the bringup sets it when the node set has the
constraint_explorer) it also waits each tick for ``/constraint_explorer/command``
of that tick: while the explorer explores, its command is sent instead (within
joint and velocity limits); after each exploration the published constraint
(``/constraint_explorer/constraint``) is applied to every later command step
``dq``: ``P dq`` with ``P = I - Lq^+ Lq`` (``Lq = L`` in joint space, ``L J(q)``
in Cartesian space) whenever ``dq`` would violate it — unilateral: only when
it pushes into the constraint, so moving away from a surface is free. The
surface is where the exploration ended (its hold pose): a unilateral
constraint acts only on it — a step approaching it stops on it and slides
(a circle cut by a table gets a flat side); once the arm has moved off the
surface its commands are free again until they would cross it. Back from an
exploration, the commands approach the task at ``RESUME_SPEED`` of the
velocity limits for ``RESUME_S``.
Core: :mod:`visarm_core.kinematic_control`, :func:`visarm_core.constraints.project_step`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from visarm_core.constraints import project_step
from visarm_core.kinematic_control import KinematicController
from visarm_core.model import RobotModel
from visarm_core.params import param
from visarm_core.robots import deg_to_q
from visarm_core.torque_control import TORQUE_MODES, TorqueController
from visarm_core.trajectory import make_trajectory
from visarm_ros import topics
from visarm_ros.codecs import decode_estimate, decode_explorer_command, reference
from visarm_ros.convert import from_time, joint_state, parse_constraint, stamp_ns
from visarm_ros.node_base import NodeParams, VisarmNode
from visarm_ros.node_main import run

GAP_RECOVERY = {"joint": np.radians(0.1), "cartesian": 0.001}  # [rad], [m] per tick
RESUME_S, RESUME_SPEED = (
    2.0,
    0.2,
)  # after an exploration: [s] at this fraction of the velocity limits


@dataclass(frozen=True)
class ControllerParams(NodeParams):
    """The node's parameters (the control law's settings are the scenario's ``controller``)."""

    upstream: str = param("state_estimator", "the lockstep participant the estimates come from")
    explorer: bool = param(False, "follow the constraint explorer (its node set has one)")


class ControllerNode(VisarmNode):
    """Reference (+ estimates) -> commands, at the simulator's tick."""

    def __init__(self):
        super().__init__("controller", ControllerParams)
        p = self.p
        cfg = self.scenario["controller"]
        self.mode = cfg["mode"]
        self.model = model = RobotModel(self.spec)
        self.traj = make_trajectory(self.scenario, model)
        self.dt = 1.0 / cfg["rate_hz"]
        self.q_last_cmd = deg_to_q(
            self.spec, self.scenario["home_deg"]
        )  # last position command (or estimate) [rad]
        self.kin = KinematicController(model, self.traj, cfg, self.q_last_cmd)
        self.torque = (
            TorqueController(model, self.traj, cfg, self.q_last_cmd)
            if self.mode in TORQUE_MODES
            else None
        )
        self.closed_loop = self.mode != "open_loop"
        self.last_tick = -1
        self.n_refs = 0  # references published (announced in lockstep acks)
        self.pending = None  # tick waiting for the estimator / the explorer (lockstep)
        self.explorer = p.explorer
        self.explorer_cmds: dict[int, JointState] = {}  # tick ns -> the explorer's command for it
        self.constraints: list[tuple] = []  # (space, kind, L, a point on the surface) in force
        self.exploring = False
        self.resume_until = -1.0  # [s] the gentle approach back to the task ends then
        self.pub_cmd = self.create_publisher(JointState, topics.JOINT_COMMANDS, topics.RELIABLE)
        self.pub_ref = self.create_publisher(JointState, topics.REFERENCE, topics.RELIABLE)
        subs = [self.create_subscription(Clock, topics.TICK, self.on_tick, topics.LATCHED)]
        self.gate = None
        if self.closed_loop:
            subs.append(
                self.create_subscription(
                    JointState, topics.ESTIMATE, self.on_estimate, topics.RELIABLE
                )
            )
        if self.explorer:
            subs.append(
                self.create_subscription(
                    JointState, topics.EXPLORER_COMMAND, self.on_explorer_command, topics.RELIABLE
                )
            )
            self.create_subscription(
                Float64MultiArray, topics.EXPLORER_CONSTRAINT, self.on_constraint, topics.LATCHED
            )
        self.lockstep = self.participant(wait_for=subs)
        if self.closed_loop:
            self.gate = self.upstream_gate([p.upstream], lambda stamp: self.try_step())
        self.get_logger().info(
            f"mode {self.mode}"
            + (f" ({cfg['space']} space)" if self.mode == "kinematic" else "")
            + (
                f", constraint normal {cfg['constraint_normal']}"
                if cfg["constraint_normal"]
                else ""
            )
            + f", trajectory {self.scenario['trajectory']['type']}"
        )

    def on_estimate(self, msg: JointState) -> None:
        try:
            e = decode_estimate(msg, self.names)
            if e.qd is None:
                raise ValueError("no velocities")
        except ValueError as err:
            self.get_logger().warn(f"malformed estimate ignored: {err}", throttle_duration_sec=2.0)
        else:
            (self.torque or self.kin).set_estimate(e.t, e.q, e.qd, e.observable)
        if self.gate:
            self.gate.processed(self.gate.upstream[0])

    def on_explorer_command(self, msg: JointState) -> None:
        ns = stamp_ns(msg.header.stamp)
        if ns > self.last_tick:
            self.explorer_cmds[ns] = msg
        self.try_step()

    def on_constraint(self, msg: Float64MultiArray) -> None:
        try:
            space, kind, L, conf = parse_constraint(msg)
        except ValueError as e:
            self.get_logger().warn(f"constraint ignored: {e}")
            space, kind, L = "joint", "none", np.zeros((0, self.spec.n))
        x = self.q_last_cmd if space == "joint" else self.model.ee_position(self.q_last_cmd)
        self.constraints.append(
            (space, kind, L, x)
        )  # x: on the surface (the explorer ends at its hold pose)
        if self.torque is not None:
            self.torque.add_constraint(space, kind, L)
        self.get_logger().info(f"{space} constraint in force: {kind}, {L.shape[0]} row(s)")
        self.try_step()

    def _explorer_command(self, ns: int):
        """(ready, joint command or None) of the explorer for tick ``ns``."""
        msg = self.explorer_cmds.get(ns)
        if msg is None:
            return False, None
        try:
            c = decode_explorer_command(msg, self.names)
        except ValueError as e:
            self.get_logger().warn(
                f"malformed explorer command ignored: {e}", throttle_duration_sec=2.0
            )
            return True, None
        if c.constraints_published > len(self.constraints):
            return False, None  # a constraint it published is not in yet
        return True, c.q

    def _project(self, q_cmd: np.ndarray) -> np.ndarray:
        """The command step respecting the constraints in force."""
        if not self.constraints:
            return q_cmd
        dq = q_cmd - self.q_last_cmd
        for space, kind, L, x0 in self.constraints:
            if kind == "none" or not L.size:
                continue
            if space == "joint":
                Lq, x = L, self.q_last_cmd
            else:
                Lq = L @ self.model.frame_jacobian(self.q_last_cmd, self.spec.ee_link)[:3]
                x = self.model.ee_position(self.q_last_cmd)
            # how far the command is from the surface: a step reaches it, then slides (off it:
            # free); a command found inside is brought back by at most GAP_RECOVERY per tick
            gap = np.maximum(L @ (x - x0), -GAP_RECOVERY[space])
            dq = project_step(dq, Lq, kind == "unilateral", gap=gap)
        return self.q_last_cmd + dq

    def on_tick(self, msg: Clock) -> None:
        ns = stamp_ns(msg.clock)
        if ns <= self.last_tick:  # a re-sent tick: answer again, compute nothing new
            self.lockstep.done(msg.clock, msg.clock, outputs=self.n_refs)
            return
        self.pending = msg.clock
        self.try_step()

    def try_step(self) -> None:
        if self.pending is None:
            return
        ns = stamp_ns(self.pending)
        if self.gate is not None and self.gate.last_ready < ns:
            return  # the estimate for this tick is not in yet
        q_explore = None
        if self.explorer:
            ready, q_explore = self._explorer_command(ns)
            if not ready:
                return  # the explorer's command for this tick is not in yet
            self.explorer_cmds = {k: v for k, v in self.explorer_cmds.items() if k > ns}
        stamp, self.pending, self.last_tick = self.pending, None, ns
        t = from_time(stamp)
        q_des, qd_des = self.traj.sample(t)
        if q_explore is not None:  # the explorer holds the command stream
            if not self.exploring:
                self.get_logger().info(f"t={t:.3f} s: constraint explorer takes over the commands")
            self.exploring = True
            step = self.spec.velocity_limit * self.dt
            q_cmd = np.clip(
                np.clip(q_explore, self.q_last_cmd - step, self.q_last_cmd + step),
                self.spec.lower,
                self.spec.upper,
            )
            # the desired motion is the explorer's (the contact detector compares the estimates to
            # it)
            q_des, qd_des = q_explore, (q_explore - self.q_last_cmd) / self.dt
            self.kin.q_cmd = q_cmd.copy()
            self.q_last_cmd = q_cmd
            cmd = joint_state(self.names, t, position=q_cmd)
        else:
            if self.exploring:
                self.exploring = False
                self.resume_until = t + RESUME_S
                self.get_logger().info(
                    f"t={t:.3f} s: task resumed"
                    + (
                        " with the estimated constraint(s) projected out"
                        if self.constraints
                        else ""
                    )
                )
            cmd, adjust = self.command(t)
            # what the controller gave up for the constraints (and the gentle resume) is not
            # desired motion: a known surface must not look like a new contact
            q_des = q_des + adjust
        self.pub_ref.publish(reference(self.names, t, q_des, qd_des, q_explore is not None))
        self.n_refs += 1
        cmd.header.stamp = stamp
        self.pub_cmd.publish(cmd)
        self.lockstep.done(stamp, stamp, outputs=self.n_refs)

    def command(self, t: float) -> tuple[JointState, np.ndarray]:
        """This tick's command of the task (not exploring), and how far the constraints and the
        resume limit moved a position command from the task's own [rad]."""
        zero = np.zeros(self.spec.n)
        if self.torque is not None:
            kind, vals, event = self.torque.command(t)
            self._log_event(event)
            if kind == "effort":
                self.q_last_cmd = (
                    self.torque.q_est.copy()
                )  # where the arm was seen: the explorer starts there
                return joint_state(self.names, t, effort=vals), zero
            self.q_last_cmd = vals
            return joint_state(self.names, t, position=vals), zero
        if self.mode == "open_loop":
            q_raw = self.open_loop(t)
        else:
            q_raw, event = self.kin.command(t)
            self._log_event(event)
        q_cmd = q_raw
        if t < self.resume_until:  # back from an exploration: approach the task gently
            step = RESUME_SPEED * self.spec.velocity_limit * self.dt
            q_cmd = np.clip(q_cmd, self.q_last_cmd - step, self.q_last_cmd + step)
        q_cmd = self._project(q_cmd)
        if self.mode == "kinematic":
            self.kin.q_cmd = q_cmd.copy()
        self.q_last_cmd = q_cmd
        return joint_state(self.names, t, position=q_cmd), q_cmd - q_raw

    def _log_event(self, event: str | None) -> None:
        """A controller state change: a hold is a warning, the rest information."""
        if event and "hold" in event:
            self.get_logger().warn(event)
        elif event:
            self.get_logger().info(event)

    def open_loop(self, t: float) -> np.ndarray:
        """Reference one tick ahead, within joint and velocity limits [rad]."""
        q = self.traj.sample(t + self.dt)[0]
        step = self.spec.velocity_limit * self.dt
        q = np.clip(q, self.q_last_cmd - step, self.q_last_cmd + step)
        return np.clip(q, self.spec.lower, self.spec.upper)


def main(argv=None) -> int:
    """Entry point: ``python -m visarm_controller --ros-args -p scenario:=FILE``."""
    return run(ControllerNode, argv)
