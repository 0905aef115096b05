"""contact_detector — declares contacts from the estimated joint state and the reference.

Inputs: ``/state_estimator/joint_states`` (q~, qd~) and
``/controller/reference`` (q_des, qd_des). The expected motion is the
reference through a first-order actuator lag (``actuator_bandwidth`` [1/s],
the position servos' bandwidth). Per estimate it updates the joint-space
kinematic residual (:class:`visarm_core.contact.KinematicResidual`,
gain ``K``), the sheer difference ``q~ - q_des``, and after a contact-free
calibration window (``calibration_s`` long, starting ``calibration_delay_s``
after ``home_hold_s``; the scenario must keep it contact-free) the thresholds
(``k_contact`` / ``k_stop`` x the observed spread, per joint). Publishes:

* ``/contact/state`` (``std_msgs/Bool``): in contact;
* ``/contact/residual`` (``sensor_msgs/JointState``): position = residual
  [rad/s], velocity = sheer difference to the expected motion [rad],
  stamped with the estimate;
* ``/contact/events`` (``std_msgs/String``, JSON): ``{"t", "joints",
  "first", "stop"}`` once per contact (hysteresis + refractory time).
"""
from __future__ import annotations

import json

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, String

from visarm_core.contact import ContactDetector, KinematicResidual, ThresholdCalibrator
from visarm_core.robots import get_robot
from visarm_core.scenario import load_scenario
from visarm_ros import topics
from visarm_ros.convert import from_time, joint_state
from visarm_ros.lockstep import LockstepParticipant, UpstreamGate
from visarm_ros.node_main import ConfigError, run


class ContactDetectorNode(Node):
    """Estimates + reference -> contact state and events."""

    def __init__(self):
        super().__init__("contact_detector")
        p = {k: self.declare_parameter(k, v).value for k, v in {
            "scenario": "", "K": 10.0, "calibration_s": 1.0, "calibration_delay_s": 1.0, "k_contact": 6.0, "k_stop": 12.0,
            "sheer_k": 6.0, "sheer_floor_deg": 0.5, "residual_floor": 0.01, "combine": "both",
            "refractory_s": 0.5, "actuator_bandwidth": 15.0, "lockstep": True}.items()}
        if not p["scenario"]:
            raise ConfigError("parameter 'scenario' (path of a scenario YAML) is required")
        if p["combine"] not in ("both", "residual", "sheer"):
            raise ConfigError(f"parameter 'combine' must be both, residual or sheer, got '{p['combine']}'")
        self.p = p
        self.scenario = load_scenario(p["scenario"])
        self.names = list(get_robot(self.scenario["robot"]).joint_names)
        self.res = KinematicResidual(len(self.names), p["K"])
        self.cal_r = ThresholdCalibrator(p["k_contact"], p["k_stop"], p["residual_floor"])
        self.cal_s = ThresholdCalibrator(p["sheer_k"], 2 * p["sheer_k"], np.radians(p["sheer_floor_deg"]))
        # contact-free window: after the home hold and the estimator's extrinsic refinement
        self.t_cal_start = self.scenario["home_hold_s"] + p["calibration_delay_s"]
        self.det = None
        self.ref = []  # (t, q_des, qd_des), newest last
        self.q_exp, self.t_exp = None, None  # expected motion of the actuators (first-order lag model)
        self.pub_state = self.create_publisher(Bool, topics.CONTACT_STATE, topics.RELIABLE)
        self.pub_res = self.create_publisher(JointState, topics.CONTACT_RESIDUAL, topics.RELIABLE)
        self.pub_ev = self.create_publisher(String, topics.CONTACT_EVENTS, topics.RELIABLE)
        subs = [self.create_subscription(JointState, topics.REFERENCE, self.on_reference, topics.RELIABLE),
                self.create_subscription(JointState, topics.ESTIMATE, self.on_estimate, topics.RELIABLE)]
        # lockstep: process every estimate of a tick once the estimator and the controller (reference)
        # are done with it, so results do not depend on message arrival order or machine load
        self.pending_est: list[JointState] = []
        self.lockstep = LockstepParticipant(self, enabled=p["lockstep"], wait_for=subs)
        self.gate = UpstreamGate(self, ["state_estimator", "controller"], self.on_tick_done) if p["lockstep"] else None
        self.get_logger().info(f"residual gain {p['K']} 1/s, calibration {p['calibration_s']} s, "
                               f"combine {p['combine']}")

    def _order(self, msg: JointState) -> list[int]:
        return [list(msg.name).index(n) for n in self.names]

    def on_reference(self, msg: JointState) -> None:
        if self.gate:
            self.gate.processed("controller")
        try:
            o = self._order(msg)
            self.ref.append((from_time(msg.header.stamp), np.array(msg.position)[o], np.array(msg.velocity)[o]))
        except (ValueError, IndexError):
            self.get_logger().warn("malformed reference ignored", throttle_duration_sec=2.0)
        del self.ref[:-500]

    def _reference_at(self, t: float):
        best = None
        for tr, q, qd in reversed(self.ref):
            if tr <= t + 1e-9:
                best = (q, qd)
                break
        return best

    def on_estimate(self, msg: JointState) -> None:
        if self.gate is None:
            self.process(msg)
            return
        self.pending_est.append(msg)
        self.gate.processed("state_estimator")

    def on_tick_done(self, stamp) -> None:
        if stamp is not None:
            t = from_time(stamp)
            ready = sorted((m for m in self.pending_est if from_time(m.header.stamp) <= t + 1e-9),
                           key=lambda m: from_time(m.header.stamp))
            self.pending_est = [m for m in self.pending_est if from_time(m.header.stamp) > t + 1e-9]
            for m in ready:
                self.process(m)
        self.lockstep.done(stamp, None, outputs=0)

    def process(self, msg: JointState) -> None:
        try:
            o = self._order(msg)
            q = np.array(msg.position)[o]
        except (ValueError, IndexError):
            self.get_logger().warn("malformed estimate ignored", throttle_duration_sec=2.0)
            return
        t = from_time(msg.header.stamp)
        ref = self._reference_at(t)
        if ref is None:
            return
        q_des, qd_des = ref
        # the position servos follow the reference with a first-order lag (bandwidth a [1/s]):
        # compare the estimate with that expected motion, so accelerating is not a "contact"
        a = self.p["actuator_bandwidth"]
        if self.q_exp is None:
            self.q_exp, self.t_exp = q.copy(), t
        dt = max(t - self.t_exp, 0.0)
        self.q_exp = (self.q_exp + a * dt * q_des) / (1 + a * dt)
        self.t_exp = t
        v_exp = a * (q_des - self.q_exp)
        r = self.res.update(t, q, v_exp)
        sheer = q - self.q_exp
        out = joint_state(self.names, t, r, sheer, frame_id="contact_residual")
        out.header.stamp = msg.header.stamp
        self.pub_res.publish(out)
        if self.det is None:
            if t >= self.t_cal_start:
                self.cal_r.add(r)
                self.cal_s.add(sheer)
            if t >= self.t_cal_start + self.p["calibration_s"] and len(self.cal_r.samples) >= 5:
                th, sh = self.cal_r.thresholds(), self.cal_s.thresholds()
                self.det = ContactDetector(th, sh.contact, self.p["combine"], refractory_s=self.p["refractory_s"])
                self.get_logger().info("thresholds from the contact-free window: residual "
                                       + " ".join(f"{x:.3f}" for x in th.contact) + " rad/s, sheer "
                                       + " ".join(f"{np.degrees(x):.2f}" for x in sh.contact) + " deg")
            return
        ev = self.det.update(t, r, sheer)
        self.pub_state.publish(Bool(data=self.det.in_contact))
        if ev is not None:
            ev["joints"] = [j + 1 for j in ev["joints"]]
            ev["first"] += 1
            self.pub_ev.publish(String(data=json.dumps(ev)))
            self.get_logger().info(f"contact at t={t:.3f} s, joints {ev['joints']}"
                                   + (" (collision-stop level)" if ev["stop"] else ""))


def main(argv=None) -> int:
    """Entry point: ``python -m visarm_contact_detector --ros-args -p scenario:=FILE``."""
    return run(ContactDetectorNode, argv)
