"""Rigid-body model of a robot on Pinocchio: kinematics and dynamics.

All quantities are expressed in the robot base frame (the URDF root),
positions [m], angles [rad], Jacobians ``LOCAL_WORLD_ALIGNED``.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from .robots import RobotSpec


class RobotModel:
    """Pinocchio model of a :class:`RobotSpec` (no geometry, no meshes)."""

    #: :meth:`ik_position` stops where, within this [m], its error no longer shrinks
    STALL_M = 1e-5

    def __init__(self, spec: RobotSpec):
        self.spec = spec
        self.model = pin.buildModelFromUrdf(str(spec.urdf))
        self.data = self.model.createData()
        names = [self.model.names[i] for i in range(1, self.model.njoints)]
        if tuple(names) != spec.joint_names:
            raise ValueError(f"URDF joints {names} differ from the registry's {spec.joint_names}")
        self.n = self.model.nq
        self._nominal = [pin.SE3(m) for m in self.model.jointPlacements]
        self.offsets, self.lengths = np.zeros(self.n), np.zeros(self.n)
        # per actuated joint: its axis in its own frame (revolute; zero for prismatic) and the
        # unit direction of its origin's translation in the parent's frame (zero: none)
        self.axes, self.directions = np.zeros((self.n, 3)), np.zeros((self.n, 3))
        for k in range(self.n):
            jm = self.model.joints[k + 1]
            if spec.joint_types and spec.joint_types[k] == "revolute":
                q = pin.neutral(self.model)
                q[jm.idx_q] = 1e-3
                M = jm.createData()
                jm.calc(M, q)
                self.axes[k] = pin.log3(M.M.rotation) / 1e-3
            t = self._nominal[k + 1].translation
            if np.linalg.norm(t) > 1e-6:
                self.directions[k] = t / np.linalg.norm(t)
        # which joints have a zero offset (revolute) and an origin length (a translation)
        self.has_offset = np.linalg.norm(self.axes, axis=1) > 0
        self.has_length = np.linalg.norm(self.directions, axis=1) > 0

    def set_correction(self, offsets: np.ndarray, lengths: np.ndarray) -> None:
        """Calibrate the model: joint zero offsets [rad] and origin length errors [m] per
        actuated joint (:class:`visarm_core.robots.ModelError`'s meaning: a joint read as ``q``
        sits at ``q + offset`` of the nominal model), from the nominal URDF."""
        self.offsets = np.where(self.has_offset, offsets, 0.0)
        self.lengths = np.where(self.has_length, lengths, 0.0)
        for k in range(self.n):
            M = self._nominal[k + 1]
            R = M.rotation @ pin.exp3(self.axes[k] * self.offsets[k])
            t = M.translation + self.directions[k] * self.lengths[k]
            self.model.jointPlacements[k + 1] = pin.SE3(R, t)

    def frame_id(self, frame: str) -> int:
        """Pinocchio id of a frame (link or joint name); ValueError if unknown."""
        if not self.model.existFrame(frame):
            raise ValueError(f"robot '{self.spec.name}' has no frame '{frame}'")
        return self.model.getFrameId(frame)

    def add_frame(self, name: str, parent: str, xyz) -> int:
        """Add an operational frame ``name`` at ``xyz`` [m] in ``parent``'s frame (e.g. a tool
        tip); its id."""
        if self.model.existFrame(name):
            raise ValueError(f"robot '{self.spec.name}' already has a frame '{name}'")
        pid = self.frame_id(parent)
        pf = self.model.frames[pid]
        placement = pf.placement * pin.SE3(np.eye(3), np.asarray(xyz, float))
        fid = self.model.addFrame(
            pin.Frame(name, pf.parentJoint, pid, placement, pin.FrameType.OP_FRAME)
        )
        self.data = self.model.createData()
        return fid

    def link_tree(self) -> list[tuple[str, str]]:
        """``(parent, child)`` links of every joint of the URDF (its kinematic tree; the root is
        the one parent that is no child)."""
        import xml.etree.ElementTree as ET

        root = ET.parse(self.spec.urdf).getroot()
        return [
            (j.find("parent").get("link"), j.find("child").get("link"))
            for j in root.findall("joint")
        ]

    def link_transforms(self, q: np.ndarray) -> list[tuple[str, str, np.ndarray]]:
        """``(parent, child, T_parent_child)`` of every URDF joint at ``q`` [rad]: the arm as a
        transform tree (what ``/tf`` carries)."""
        if not hasattr(self, "_tree"):
            self._tree = self.link_tree()
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, float))
        oMf, fid = self.data.oMf, self.frame_id
        return [(a, b, oMf[fid(a)].actInv(oMf[fid(b)]).homogeneous) for a, b in self._tree]

    def frame_pose(self, q: np.ndarray, frame: str) -> np.ndarray:
        """4x4 homogeneous pose of ``frame`` in the base frame at ``q`` [rad]."""
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, float))
        return self.data.oMf[self.frame_id(frame)].homogeneous.copy()

    def ee_position(self, q: np.ndarray) -> np.ndarray:
        """End-effector origin [m] in the base frame."""
        return self.frame_pose(q, self.spec.ee_link)[:3, 3]

    def frame_jacobian(self, q: np.ndarray, frame: str) -> np.ndarray:
        """6 x n Jacobian of ``frame`` (linear rows first), world-aligned."""
        q = np.asarray(q, float)
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        return pin.getFrameJacobian(
            self.model, self.data, self.frame_id(frame), pin.LOCAL_WORLD_ALIGNED
        ).copy()

    def ik_position(
        self,
        target: np.ndarray,
        q0: np.ndarray,
        q_rest: np.ndarray | None = None,
        iters: int = 200,
        tol: float = 1e-7,
        damping: float = 1e-6,
        frame: str | None = None,
    ) -> np.ndarray:
        """Joint angles putting the end-effector origin (or ``frame``'s) at ``target`` [m].

        Damped least squares from ``q0`` with a null-space pull toward
        ``q_rest`` (default ``q0``), clipped to the joint limits. It stops at ``tol`` [m], or
        once within ``STALL_M`` the error stops shrinking: against a joint limit the clipped
        null-space pull leaves a floor just above ``tol``, where the remaining iterations
        (most of a circle's points) change nothing.
        """
        q = np.asarray(q0, float).copy()
        q_rest = q.copy() if q_rest is None else np.asarray(q_rest, float)
        fid = self.frame_id(frame or self.spec.ee_link)
        target = np.asarray(target, float)
        i3, damp, eye_n = np.eye(3), damping * np.eye(3), np.eye(self.n)
        lower, upper = self.spec.lower, self.spec.upper
        model, data, solve = self.model, self.data, np.linalg.solve
        last = math.inf
        for _ in range(iters):
            # one forward kinematics per step: the frame's position and its Jacobian at q
            pin.computeJointJacobians(model, data, q)
            pin.updateFramePlacements(model, data)
            err = target - data.oMf[fid].translation
            e = math.sqrt(err @ err)
            if e < tol or (e < self.STALL_M and e > 0.999 * last):
                break
            last = e
            J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
            Jp = J.T @ solve(J @ J.T + damp, i3)
            dq = Jp @ err + 0.1 * (eye_n - Jp @ J) @ (q_rest - q)
            q = np.minimum(np.maximum(q + dq, lower), upper)
        return q
