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
  "first", "stop", "extends"}`` once per contact (hysteresis + refractory
  time), and with ``"extends": true`` when a further joint joins an ongoing
  contact. Thresholds add ``motion_margin`` x the expected joint speed.

The estimate's ``effort`` (1 observable / 0 not) keeps blind joints out of the tests; a change
of it mutes the joints ``reacquire_joints`` names for ``reacquire_s``, estimates resuming after
a gap every joint. The first estimate after the estimator refined its calibration (its
``frame_id``, see :func:`visarm_ros.codecs.estimate`) counts as one after a gap, and inside the
rest window restarts it ``calibration_delay_s`` later (the controller moves the arm meanwhile).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, String

from visarm_core.contact import ContactMonitor, ContactParams
from visarm_core.sync import DueBuffer
from visarm_ros import topics
from visarm_ros.codecs import decode_estimate, event, is_probing, joint_vector
from visarm_ros.convert import from_time, joint_state
from visarm_ros.node_base import NodeParams, VisarmNode
from visarm_ros.node_main import run


@dataclass(frozen=True)
class ContactDetectorParams(NodeParams, ContactParams):
    """The node's parameters: the common ones and the contact monitor's."""


class ContactDetectorNode(VisarmNode):
    """Estimates + reference -> contact state and events (core: :class:`ContactMonitor`)."""

    def __init__(self):
        super().__init__("contact_detector", ContactDetectorParams)
        p = self.p
        self.monitor = ContactMonitor(
            len(self.names),
            self.scenario.home_hold_s,
            p,
            tuple(self.names),
            self.spec.velocity_limit,
        )
        self.pub_state = self.create_publisher(Bool, topics.CONTACT_STATE, topics.RELIABLE)
        self.pub_res = self.create_publisher(JointState, topics.CONTACT_RESIDUAL, topics.RELIABLE)
        self.pub_ev = self.create_publisher(String, topics.CONTACT_EVENTS, topics.RELIABLE)
        subs = [
            self.create_subscription(
                JointState, topics.REFERENCE, self.on_reference, topics.RELIABLE
            ),
            self.create_subscription(
                JointState, topics.ESTIMATE, self.on_estimate, topics.RELIABLE
            ),
        ]
        # lockstep: process every estimate of a tick once the estimator and the controller
        # (reference) are done with it, so results do not depend on message arrival order or
        # machine load
        self.pending_est = DueBuffer(self.latency_s)  # each estimate due at its stamp + latency
        self.n_events = 0
        self.status_source = lambda: ("ok", "watching", {"contacts_detected": self.n_events})
        self.lockstep = self.participant(wait_for=subs)
        self.gate = self.upstream_gate(["state_estimator", "controller"], self.on_tick_done)
        self.get_logger().info(
            f"residual gain {p.K} 1/s, calibration {p.calibration_s} s, combine {p.combine}"
        )

    def on_reference(self, msg: JointState) -> None:
        if self.gate:
            self.gate.processed("controller")
        q = self.decoded(lambda m: joint_vector(m, self.names), msg, "reference")
        if q is None:
            return
        self.monitor.add_reference(from_time(msg.header.stamp), q, probing=is_probing(msg))

    def on_estimate(self, msg: JointState) -> None:
        if self.gate is None:
            self.process(msg)
            return
        self.pending_est.add(from_time(msg.header.stamp), msg)
        self.gate.processed("state_estimator")

    def on_tick_done(self, stamp) -> None:
        if stamp is not None:
            t = from_time(stamp)
            ready = self.pending_est.due(t)
            for m in ready:
                self.process(m)
        self.lockstep.done(
            stamp, None, outputs=self.n_events
        )  # events, for the constraint explorer's gate

    def process(self, msg: JointState) -> None:
        e = self.decoded(lambda m: decode_estimate(m, self.names), msg, "estimate")
        if e is None:
            return
        t = e.t
        out = self.monitor.update(t, e.q, e.observable, e.recalibrated)
        if out is None:
            return
        res = joint_state(self.names, t, out.r, out.sheer, frame_id="contact_residual")
        res.header.stamp = msg.header.stamp
        self.pub_res.publish(res)
        if out.thresholds is not None:
            th, sh = out.thresholds
            self.get_logger().info(
                "thresholds from the contact-free window: residual "
                + " ".join(f"{x:.3f}" for x in th.contact)
                + " rad/s, sheer "
                + " ".join(f"{np.degrees(x):.2f}" for x in sh.contact)
                + " deg"
            )
        if out.in_contact is None:
            return
        self.pub_state.publish(Bool(data=out.in_contact))
        if out.event is not None:
            self.pub_ev.publish(event(out.event))
            self.n_events += 1
            self.get_logger().info(
                f"contact at t={t:.3f} s, joints {out.event['joints']}"
                + (" (collision-stop level)" if out.event["stop"] else "")
            )


def main(argv=None) -> int:
    """Entry point: ``python -m visarm_contact_detector --ros-args -p scenario:=FILE``."""
    return run(ContactDetectorNode, argv)
