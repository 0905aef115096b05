"""The simulated encoderless arm: PyBullet physics behind a command interface.

``SimArm`` owns a :class:`~visarm_core.sim_world.World` and advances it in
fixed physics steps. Actuators are stiff position servos with velocity and
torque limits (like a hydraulic arm: the commanded target moves toward the
command at most at the joint's velocity limit; the servo torque saturates
at the torque limit), or direct torque inputs (``effort`` mode). The
scenario's environment is applied for real: surfaces are collision bodies,
brakes are joint limits switched on at a time, pushes are external forces,
base motion moves the robot's base.

Nothing here is visible to the estimation/control pipeline: the node
publishes :meth:`SimArm.state` only on the ground-truth topics.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass

import numpy as np
import pybullet as pb

from .params import param
from .robots import deg_to_q, joint_scale
from .scenario import BaseMotionConfig, Scenario
from .sim_world import World
from .transforms import make_T
from .watchdog import CommandWatchdog


@dataclass
class Event:
    """A ground-truth event: ``kind`` in push_start | brake_engaged | brake_blocking |
    surface_contact."""

    t: float
    kind: str
    detail: dict


def base_motion_pose(base_motion: BaseMotionConfig, t: float) -> np.ndarray:
    """World pose (4x4) of the base at time ``t`` [s] under a scenario's
    ``environment.base_motion`` (a sinusoidal translation, ``amplitude_m`` [m] at
    ``frequency_hz`` [Hz])."""
    return make_T(
        np.asarray(base_motion.amplitude_m) * math.sin(2 * math.pi * base_motion.frequency_hz * t)
    )


class SimArm:
    """Physics of one scenario.

    Args:
        scenario: the validated scenario.
        time_step: physics step [s] (default 1 ms).
        servo_gain: position servo gain Kp [1/s].
        accel_limit: servo acceleration limit a_max [rad/s^2].
    """

    def __init__(
        self,
        scenario: Scenario,
        time_step: float = 1e-3,
        servo_gain: float = 15.0,
        accel_limit: float = 12.0,
    ):
        self.s = scenario
        self.world = World(scenario, markers=False, time_step=time_step)
        self.spec = self.world.spec
        self.dt = float(time_step)
        self.kp, self.amax = float(servo_gain), float(accel_limit)
        self._v_des = np.zeros(self.spec.n)
        self.n = self.spec.n
        self.t = 0.0
        self.steps = 0
        self.q_home = deg_to_q(self.spec, scenario.home_deg)
        self.mode = "position"
        self.q_cmd = self.q_home.copy()  # last accepted position command [rad]
        self.tau_cmd = np.zeros(self.n)  # last accepted torque command [N m]
        self._tau_effort = np.zeros(
            self.n
        )  # torques applied in the last effort-mode physics step [N m]
        self.events: list[Event] = []
        # the brakes' and pushes' run state (a brake's side is resolved when it engages)
        env = scenario.environment
        self._brakes = [dict(asdict(b), active=False, blocking=False) for b in env.brakes]
        self._pushes = [dict(asdict(p), started=False) for p in env.pushes]
        self._surface_contact = [False] * len(self.world.surfaces)
        self.contact_force = np.zeros(
            len(self.world.surfaces)
        )  # mean normal force of the last step() [N]
        self._base = env.base_motion
        self._apply_base(0.0)
        self.world.set_joint_positions(self.q_home)
        for j in self.world.joints:  # default joint damping off, motors set each step
            pb.changeDynamics(
                self.world.robot,
                j,
                linearDamping=0,
                angularDamping=0,
                jointDamping=0.0,
                physicsClientId=self.world.cid,
            )

    # ------------------------------------------------------------ commands
    def command_position(self, q: np.ndarray) -> None:
        """Set the position command [rad] (already validated against the limits)."""
        if self.mode != "position":
            self._v_des = self.state()[1]
        self.mode, self.q_cmd = "position", np.asarray(q, float).copy()

    def command_effort(self, tau: np.ndarray) -> None:
        """Set joint torques [N m] (already validated against the limits)."""
        self.mode, self.tau_cmd = "effort", np.asarray(tau, float).copy()

    def hold(self) -> None:
        """Stop with full servo torque and hold where the arm is (watchdog, safety stop)."""
        self._v_des = np.zeros(self.n)
        self.mode, self.q_cmd = "position", self.state()[0].copy()

    # ------------------------------------------------------------ state
    def state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """TRUE joint positions [rad], velocities [rad/s], applied torques [N m]."""
        return self.world.joint_states()

    @property
    def tau_applied(self) -> np.ndarray:
        """TRUE joint torques of the last physics step [N m]: the servo's (position mode, as
        PyBullet reports its motors) or the clipped command (effort mode)."""
        return self.state()[2] if self.mode == "position" else self._tau_effort.copy()

    def base_pose(self) -> np.ndarray:
        """TRUE base pose (4x4) in the world."""
        return self.world.T_world_base.copy()

    # ------------------------------------------------------------ stepping
    def _apply_base(self, t: float) -> None:
        if self._base is not None:
            self.world.set_base_pose(base_motion_pose(self._base, t))

    def _update_brakes(self) -> None:
        if not self._brakes:  # no joint state to read each physics step (10 a tick)
            return
        q = self.state()[0]
        for b in self._brakes:
            j = b["joint"] - 1
            on = self.t >= b["from_s"] - 1e-12 and (b["to_s"] is None or self.t < b["to_s"])
            a = float(b["angle_deg"] * joint_scale(self.spec)[j])
            if on and not b["active"]:
                lo, hi = self.spec.lower[j], self.spec.upper[j]
                if b["kind"] == "bilateral":
                    lo = hi = q[j]
                    b["side"] = "lock"
                else:
                    side = b["side"]
                    if side == "auto":
                        side = "lower" if q[j] >= a else "upper"
                    b["side"] = side
                    lo, hi = (a, hi) if side == "lower" else (lo, a)
                pb.changeDynamics(
                    self.world.robot,
                    self.world.joints[j],
                    jointLowerLimit=lo,
                    jointUpperLimit=hi,
                    physicsClientId=self.world.cid,
                )
                b["active"] = True
                self.events.append(
                    Event(
                        self.t,
                        "brake_engaged",
                        {"joint": b["joint"], "side": b["side"], "angle_deg": b["angle_deg"]},
                    )
                )
            elif not on and b["active"]:
                pb.changeDynamics(
                    self.world.robot,
                    self.world.joints[j],
                    jointLowerLimit=self.spec.lower[j],
                    jointUpperLimit=self.spec.upper[j],
                    physicsClientId=self.world.cid,
                )
                b["active"] = False
            if b["active"] and not b["blocking"] and self.mode == "position":
                # blocking = the command asks to go past the brake and the joint sits at it
                past = {
                    "lower": self.q_cmd[j] < a - 1e-3,
                    "upper": self.q_cmd[j] > a + 1e-3,
                    "lock": abs(self.q_cmd[j] - q[j]) > 1e-3,
                }[b["side"]]
                if past and abs(q[j] - (a if b["side"] != "lock" else q[j])) < math.radians(0.5):
                    b["blocking"] = True
                    self.events.append(Event(self.t, "brake_blocking", {"joint": b["joint"]}))

    def _apply_pushes(self) -> None:
        for p in self._pushes:
            if p["time_s"] - 1e-12 <= self.t < p["time_s"] + p["duration_s"]:
                if not p["started"]:
                    p["started"] = True
                    self.events.append(
                        Event(self.t, "push_start", {"link": p["link"], "force_n": p["force_n"]})
                    )
                com = self.world.link_com(p["link"])
                pb.applyExternalForce(
                    self.world.robot,
                    self.world.link_index[p["link"]],
                    p["force_n"],
                    com.tolist(),
                    pb.WORLD_FRAME,
                    physicsClientId=self.world.cid,
                )

    def _check_surfaces(self) -> np.ndarray:
        """Total normal force [N] of the robot on each surface this physics step; logs first
        contacts."""
        f = np.zeros(len(self.world.surfaces))
        for i, body in enumerate(self.world.surfaces):
            pts = pb.getContactPoints(self.world.robot, body, physicsClientId=self.world.cid)
            f[i] = sum(p[9] for p in pts)
            if pts and not self._surface_contact[i]:
                self._surface_contact[i] = True
                self.events.append(Event(self.t, "surface_contact", {"surface": i}))
        return f

    def step(self, duration: float) -> None:
        """Advance the physics by ``duration`` [s] (a whole number of physics steps)."""
        n = max(1, int(round(duration / self.dt)))
        vmax, dv = self.spec.velocity_limit, self.amax * self.dt
        force = np.zeros(len(self.world.surfaces))
        for _ in range(n):
            self._apply_base(self.t)
            self._update_brakes()
            self._apply_pushes()
            if self.mode == "position":
                q = self.state()[0]
                v = np.clip(self.kp * (self.q_cmd - q), -vmax, vmax)
                # deceleration-aware: never ask for more speed than can be braked within the error
                v = np.sign(v) * np.minimum(
                    np.abs(v), np.sqrt(2 * self.amax * np.abs(self.q_cmd - q))
                )
                self._v_des = self._v_des + np.clip(v - self._v_des, -dv, dv)
                pb.setJointMotorControlArray(
                    self.world.robot,
                    self.world.joints,
                    pb.VELOCITY_CONTROL,
                    targetVelocities=self._v_des.tolist(),
                    forces=self.spec.torque_limit.tolist(),
                    physicsClientId=self.world.cid,
                )
            else:
                pb.setJointMotorControlArray(
                    self.world.robot,
                    self.world.joints,
                    pb.VELOCITY_CONTROL,
                    forces=[0.0] * self.n,
                    physicsClientId=self.world.cid,
                )
                tau = np.clip(self.tau_cmd, -self.spec.torque_limit, self.spec.torque_limit)
                # torque mode still respects the velocity limit: no torque that accelerates past it
                qd = self.state()[1]
                tau = np.where(
                    (np.abs(qd) > self.spec.velocity_limit) & (np.sign(tau) == np.sign(qd)),
                    0.0,
                    tau,
                )
                pb.setJointMotorControlArray(
                    self.world.robot,
                    self.world.joints,
                    pb.TORQUE_CONTROL,
                    forces=tau.tolist(),
                    physicsClientId=self.world.cid,
                )
                self._tau_effort = tau
            pb.stepSimulation(physicsClientId=self.world.cid)
            self.steps += 1
            self.t = self.steps * self.dt
            force += self._check_surfaces()
        self.contact_force = force / n

    def pop_events(self) -> list[Event]:
        """Events since the last call."""
        ev, self.events = self.events, []
        return ev

    def close(self) -> None:
        """Release the PyBullet client."""
        self.world.close()


@dataclass(frozen=True)
class SimRunParams:
    """The simulated arm's parameters: physics, ticks, servo, watchdog (declared by the
    sim_hardware node, built by tests and benchmarks from the same definition)."""

    physics_rate_hz: float = param(1000.0, "PyBullet fixed step rate", "Hz", low=100.0)
    tick_rate_hz: float = param(
        100.0, "control tick: /clock, ground truth, lockstep", "Hz", low=1.0
    )
    watchdog_timeout_s: float = param(
        0.2, "hold position when commands stop this long", "s", low=0.001
    )
    servo_gain: float = param(15.0, "position servo gain", "1/s", low=0.0)
    accel_limit: float = param(12.0, "servo acceleration limit", "rad/s^2", low=0.0)
    jump_refuse_steps: float = param(
        0.0,
        "a position target more than this many velocity-limit steps from the last is a fault:"
        " refused (0: limited only, as ros2_control's limiters clamp)",
        low=0.0,
    )


class SimRun:
    """The simulated hardware's run, ROS-free: the arm, its command stream (the watchdog, the
    commands refused), its ticks and the progress it reports. The sim_hardware node wires it to
    topics; events come back as ``(level, text)`` lists.

    Args:
        scenario: the validated scenario; p: the :class:`SimRunParams` (or an object with its
            fields: the node's parameters).
    """

    def __init__(self, scenario: Scenario, p: SimRunParams = SimRunParams()):
        from .torque_control import TORQUE_MODES

        self.arm = SimArm(scenario, 1.0 / p.physics_rate_hz, p.servo_gain, p.accel_limit)
        # effort only for a torque-controlled scenario (its holds are position commands)
        torque = scenario.controller.mode in TORQUE_MODES
        tick_dt = 1.0 / p.tick_rate_hz
        self.guard = CommandWatchdog(
            self.arm,
            p.watchdog_timeout_s,
            ("effort", "position") if torque else ("position",),
            # a tolerance of 1e-9 rad: the controller's own steps reach the limit exactly
            step_limit=self.arm.spec.velocity_limit * tick_dt + 1e-9,
            refuse_steps=p.jump_refuse_steps or None,
        )
        self.duration, self.tick_dt = float(scenario.duration_s), float(tick_dt)
        self.name, self.robot = scenario.name, scenario.robot
        self.k = 0
        self.wall0: float | None = None

    def start(self) -> None:
        """The first tick is out: wall time counts from now."""
        self.wall0 = time.monotonic()

    @property
    def over(self) -> bool:
        """The scenario's duration is simulated."""
        return self.arm.t >= self.duration - 1e-9

    def step(self) -> list[tuple[str, str]]:
        """One control tick."""
        event = self.guard.step(self.tick_dt)
        self.k += 1
        return [("warn", event)] if event else []

    def describe(self) -> str:
        """One line: the scenario, its robot and duration."""
        return f"scenario '{self.name}' ({self.robot}, {self.duration} s)"

    def command(self, parsed: tuple[str, np.ndarray] | ValueError) -> tuple[list, bool]:
        """:meth:`CommandWatchdog.command`: (events, accepted)."""
        return self.guard.command(parsed)

    def accept(self, mode: str, values: np.ndarray) -> list[tuple[str, str]]:
        """Apply a validated command; ValueError for a mode this arm does not take."""
        return self.guard.accept(mode, values)

    def reject(self, reason: Exception) -> list[tuple[str, str]]:
        """Count a refused command (the arm unmoved); one line a second at most."""
        return self.guard.reject(reason)

    def refuse_foreign(self) -> list[tuple[str, str]]:
        """:meth:`CommandWatchdog.refuse_foreign`."""
        return self.guard.refuse_foreign()

    @property
    def foreign(self) -> int:
        """Commands refused as not the graph's controller's."""
        return self.guard.foreign

    def real_time_factor(self) -> float:
        """Simulated seconds per wall second since the first tick."""
        if self.wall0 is None:
            return 0.0
        return self.arm.t / max(time.monotonic() - self.wall0, 1e-9)

    def progress(self) -> list[tuple[str, str]]:
        """A progress line every tenth of the scenario."""
        every = max(1, int(round(self.duration / 10 / self.tick_dt)))
        if not self.k or self.k % every:
            return []
        return [
            (
                "info",
                f"progress: sim time {self.arm.t:.1f} / {self.duration:.1f} s, "
                f"real-time factor {self.real_time_factor():.2f}",
            )
        ]

    @property
    def diagnostics_due(self) -> bool:
        """Once a simulated second."""
        return self.k % max(1, int(round(1.0 / self.tick_dt))) == 0

    def status(self) -> tuple[str, str, dict]:
        """(message, level ok|error, values) of the diagnostics."""
        s = self.guard.status()
        values = {
            "foreign_commands": self.foreign,
            "sim_time_s": f"{self.arm.t:.3f}",
            "real_time_factor": f"{self.real_time_factor():.3f}",
            **{k: v for k, v in s.items() if k != "holding"},
            "ticks": self.k,
        }
        message = "watchdog hold" if s["holding"] else "running"
        if self.foreign:
            return f"{self.foreign} foreign command(s) refused; {message}", "error", values
        return message, "ok", values

    def summary(self) -> str:
        """The run's last line."""
        wall = time.monotonic() - (self.wall0 or time.monotonic())
        return (
            f"scenario done: {self.arm.t:.2f} s simulated in {wall:.2f} s wall (real-time "
            f"factor {self.real_time_factor():.2f}), {self.guard.accepted} commands accepted, "
            f"{self.guard.rejected} rejected"
        )
