"""What the bridge derives from graph topics for Foxglove's panels (the node forwards the
topics themselves): the estimated and commanded arms as transforms, the scene beside the arm
(marker plates, contacts, estimated constraints) and the joints with their 1-sigma bands.
The drawing is :mod:`visarm_core.live_view`'s; here the messages are decoded and logged."""

from __future__ import annotations

import foxglove
from foxglove.channels import FrameTransformsChannel, SceneUpdateChannel
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from visarm_core import live_view as lv
from visarm_core.model import RobotModel
from visarm_core.tf_tree import ESTIMATE, ArmTransforms
from visarm_ros import topics
from visarm_ros.codecs import decode_event, joint_vector
from visarm_ros.convert import parse_constraint, stamp_ns


class LiveChannels:
    """The derived channels, and the graph topics each one is drawn from."""

    def __init__(self, spec, scenario, tf_rate_hz: float = 30.0):
        self.spec, self.scenario, self.names = spec, scenario, list(spec.joint_names)
        self.tf = ArmTransforms(RobotModel(spec), scenario)
        self.arm = {  # channel -> (its channel, frame prefix)
            lv.ESTIMATE_TF: (FrameTransformsChannel(lv.ESTIMATE_TF), ESTIMATE),
            lv.COMMAND_TF: (FrameTransformsChannel(lv.COMMAND_TF), lv.COMMAND),
        }
        self.scene = SceneUpdateChannel(lv.SCENE)
        self.joints = foxglove.Channel(lv.JOINTS, schema=lv.JOINTS_SCHEMA)
        self.sources = {
            lv.ESTIMATE_TF: {topics.ESTIMATE},
            lv.COMMAND_TF: {topics.JOINT_COMMANDS},
            lv.SCENE: {topics.ESTIMATE, topics.CONTACT_EVENTS, topics.EXPLORER_CONSTRAINT},
            lv.JOINTS: {topics.ESTIMATE, topics.ESTIMATE_STD},
        }
        self.tf_period_ns, self.tf_sent = int(1e9 / tf_rate_hz), {}  # channel -> last stamp
        self.q = None  # the newest estimate [rad]
        self.q_at, self.std = {}, {}  # estimates and their 1-sigma [rad] by stamp [ns]

    def plates(self) -> None:
        """The marker plates on the estimated arm (re-sent now and then: a late viewer)."""
        if self.scene.has_sinks():
            self.scene.log(lv.scene_update(lv.plate_entities(self.scenario.markers, ESTIMATE)))

    def on_graph(self, topic: str, data: bytes) -> None:
        """One message of a source topic (CDR); a malformed one draws nothing."""
        try:
            if topic in (topics.ESTIMATE, topics.JOINT_COMMANDS, topics.ESTIMATE_STD):
                self._joints(topic, deserialize_message(data, JointState))
            elif topic == topics.CONTACT_EVENTS:
                event = decode_event(deserialize_message(data, String))
                stamp = int(float(event.get("t", 0.0)) * 1e9)
                ents = lv.contact_entities(event, list(self.spec.link_names), ESTIMATE, stamp)
                self.scene.log(lv.scene_update(ents))
            elif topic == topics.EXPLORER_CONSTRAINT and self.q is not None:
                space, kind, L, _ = parse_constraint(deserialize_message(data, Float64MultiArray))
                T_ee = self.tf.model.frame_pose(self.q, self.spec.ee_link)
                ents = lv.constraint_entities(space, kind, L, T_ee, ESTIMATE + self.tf.root, 0)
                self.scene.log(lv.scene_update(ents))
        except ValueError:
            return

    def _joints(self, topic: str, m: JointState) -> None:
        stamp, v = stamp_ns(m.header.stamp), joint_vector(m, self.names)
        if topic == topics.ESTIMATE_STD:  # just after its estimate
            self.std[stamp] = v
            self._bands(stamp)
            return
        which = lv.COMMAND_TF if topic == topics.JOINT_COMMANDS else lv.ESTIMATE_TF
        channel, prefix = self.arm[which]
        last = self.tf_sent.get(which)
        due = last is None or not 0 <= stamp - last < self.tf_period_ns  # (or time went back)
        if channel.has_sinks() and due:  # a command's positions, or an estimate's
            self.tf_sent[which] = stamp
            channel.log(lv.frame_transforms(lv.arm_frames(self.tf, prefix, v), stamp))
        if topic == topics.ESTIMATE:
            self.q = v
            self.q_at[stamp] = v
            self._bands(stamp)

    def _bands(self, stamp: int) -> None:
        """The joints with their bands, once the estimate and its 1-sigma of ``stamp`` are
        both in (the older unpaired ones dropped: a 1-sigma never comes without estimate)."""
        if stamp in self.q_at and stamp in self.std:
            if self.joints.has_sinks():
                self.joints.log(lv.joint_bands(self.q_at[stamp], self.std[stamp], stamp * 1e-9))
            for d in (self.q_at, self.std):
                for k in [k for k in d if k <= stamp]:
                    d.pop(k)
        for d in (self.q_at, self.std):
            while len(d) > 30:
                d.pop(next(iter(d)))
