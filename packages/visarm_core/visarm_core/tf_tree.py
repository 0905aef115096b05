"""The transforms a bag carries of a run, so that a stock 3D viewer shows it (``/tf``).

Two copies of the arm's URDF tree: the true arm under ``true/`` (the simulator's joints, its
base where the ground truth puts it in ``world``) and the estimated arm under ``estimate/``
(the estimator's joints, its base the calibrated home base at the ``world`` origin); the
cameras' optical frames (``<cam>_optical``, the frames the images are stamped in) in
``world`` as the scenario places them. ROS-free: (parent, child, T_parent_child) triples that
:func:`visarm_core.bag.tf_message` serialises.
"""

from __future__ import annotations

import numpy as np

from .camera import PinholeCamera
from .model import RobotModel
from .scenario import Scenario

TRUE, ESTIMATE, WORLD = "true/", "estimate/", "world"
#: (topic, type, QoS name) of what a bag carries for a 3D viewer
TF_TOPICS = (
    ("/tf", "tf2_msgs/msg/TFMessage", "reliable"),
    ("/tf_static", "tf2_msgs/msg/TFMessage", "latched"),
    ("/robot_description", "std_msgs/msg/String", "latched"),
)


class ArmTransforms:
    """The run's transform tree (see the module docstring)."""

    def __init__(self, model: RobotModel, scenario: Scenario, rate_hz: float = 0.0):
        """``rate_hz``: the most transforms a second of a source that asks :meth:`due`."""
        self.model, self.rate_hz, self._bin = model, float(rate_hz), {}
        tree = model.link_tree()
        children = {c for _, c in tree}
        roots = [p for p, _ in tree if p not in children]
        self.root = roots[0] if roots else model.spec.link_names[0]
        self.cameras = [
            (c.name + "_optical", PinholeCamera.from_scenario(c).T_world_cam)
            for c in scenario.cameras
        ]

    def due(self, source: str, stamp_ns: int | None) -> bool:
        """Whether the transforms of ``source`` stamped ``stamp_ns`` [ns] are wanted: the first
        of each ``1 / rate_hz`` of its stamps (ground truth comes at the tick rate, 100 Hz, and
        writing its /tf was most of the recorder's work; the estimates at the camera rate); all
        with ``rate_hz`` 0 or no stamp."""
        if self.rate_hz <= 0 or stamp_ns is None:
            return True
        k = int(stamp_ns * 1e-9 * self.rate_hz + 1e-6)
        if k <= self._bin.get(source, -1):
            return False
        self._bin[source] = k
        return True

    def static(self) -> list[tuple[str, str, np.ndarray]]:
        """``/tf_static``: the estimate's base and the cameras in ``world``."""
        return [(WORLD, ESTIMATE + self.root, np.eye(4))] + [
            (WORLD, name, T) for name, T in self.cameras
        ]

    def arm(self, prefix: str, q: np.ndarray) -> list[tuple[str, str, np.ndarray]]:
        """The arm's links at ``q`` [rad] under ``prefix`` (``true/`` or ``estimate/``)."""
        return [(prefix + a, prefix + b, T) for a, b, T in self.model.link_transforms(q)]

    def true_base(self, T_world_base: np.ndarray) -> list[tuple[str, str, np.ndarray]]:
        """The true base in ``world`` (it moves on a shaking platform)."""
        return [(WORLD, TRUE + self.root, np.asarray(T_world_base, float))]

    def start(self, writer, qos: dict, now_ns: int) -> None:
        """Register :data:`TF_TOPICS` on a :class:`visarm_core.bag.BagWriter` (``qos``: the
        metadata of each QoS name) and write the static transforms and the URDF."""
        from .bag import string_message, tf_message

        for name, tname, q in TF_TOPICS:
            writer.add_topic(name, tname, qos[q])
        writer.write("/tf_static", tf_message(self.static(), 0), now_ns, 0)
        urdf = string_message(open(self.model.spec.urdf).read())
        writer.write("/robot_description", urdf, now_ns, 0)
