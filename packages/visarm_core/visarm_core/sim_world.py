"""The PyBullet world of a scenario: robot, surfaces, marker plates, camera renders.

Used twice, in separate processes: by the simulated hardware (physics) and
by the camera simulator (a kinematic copy posed from ground truth, rendered).
PyBullet reports a link's *inertial* frame by default; everything here uses
the URDF link frames, so poses agree with Pinocchio.
"""

from __future__ import annotations

import contextlib
import os
import pkgutil
import sys
import tempfile
from pathlib import Path

import numpy as np
import pybullet as pb

from . import egl_plugin
from . import markers as mk
from .camera import PinholeCamera
from .robots import deg_to_q, get_robot, model_error_urdf
from .scenario import Scenario, SurfaceConfig
from .transforms import T_from_pos_quat, make_T, pos_quat_from_T


@contextlib.contextmanager
def _quiet_stdout(fds=(1,)):
    """Silence C-level writes to these file descriptors (default: stdout) for the block."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(fd) for fd in fds]
    try:
        with open(os.devnull, "wb") as null:
            for fd in fds:
                os.dup2(null.fileno(), fd)
        yield
    finally:
        for fd, sv in zip(fds, saved):
            os.dup2(sv, fd)
            os.close(sv)


def surface_pose(point, normal, thickness: float) -> np.ndarray:
    """Pose of a slab whose top face (local +z) lies on the plane (point, normal)."""
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    ref = np.array([1.0, 0, 0]) if abs(n[0]) < 0.9 else np.array([0, 1.0, 0])
    x = np.cross(ref, n)
    x /= np.linalg.norm(x)
    y = np.cross(n, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2] = x, y, n
    T[:3, 3] = np.asarray(point, float) - n * thickness / 2
    return T


#: PyBullet's EGL renderer draws into a window of this size [px] and resamples a larger request
#: (nearest pixel): no detail gained, and corners shifted by up to half a pixel (measured)
EGL_MAX_SIZE = (1024, 768)


class World:
    """A PyBullet client holding one scenario's robot and environment.

    Args:
        scenario: validated scenario dict.
        markers: also create the textured marker plates (for rendering).
        renderer: ``auto`` (EGL if the plugin loads, else TinyRenderer),
            ``egl`` or ``tiny``; only used by :meth:`render`.
        time_step: physics step [s].
    """

    SLAB = 0.02  # surface slab thickness [m]

    def __init__(
        self,
        scenario: Scenario,
        markers: bool = False,
        renderer: str = "none",
        time_step: float = 1e-3,
        asset_dir: str | Path | None = None,
    ):
        self.scenario = scenario
        self.spec = get_robot(scenario.robot)
        self.cid = pb.connect(pb.DIRECT)
        self.renderer_name = "none"
        self.egl_shadows_off = False
        self._renders = 0
        self._asset_tmp: tempfile.TemporaryDirectory | None = None
        self._pb_renderer = pb.ER_TINY_RENDERER
        if renderer in ("auto", "egl"):
            self._load_egl(required=renderer == "egl")
        elif renderer == "tiny":
            self.renderer_name = "tiny"
        pb.setGravity(0, 0, -9.81, physicsClientId=self.cid)
        pb.setTimeStep(time_step, physicsClientId=self.cid)
        me = scenario.environment.model_error
        # the simulated arm's own URDF: the nominal one, or with the scenario's model error
        self.model_error = (
            model_error_urdf(
                self.spec, 1e-3 * me.link_length_mm, np.radians(me.joint_offset_deg), scenario.seed
            )
            if me is not None
            else None
        )
        self.robot = pb.loadURDF(
            str(self.model_error.urdf if self.model_error else self.spec.urdf),
            useFixedBase=True,
            physicsClientId=self.cid,
            flags=pb.URDF_USE_INERTIA_FROM_FILE,
        )
        self.joint_index: dict[str, int] = {}
        self.link_index: dict[str, int] = {"base": -1}
        for j in range(pb.getNumJoints(self.robot, physicsClientId=self.cid)):
            info = pb.getJointInfo(self.robot, j, physicsClientId=self.cid)
            self.joint_index[info[1].decode()] = j
            self.link_index[info[12].decode()] = j
        self.link_index[pb.getBodyInfo(self.robot, physicsClientId=self.cid)[0].decode()] = -1
        self.joints = [self.joint_index[n] for n in self.spec.joint_names]
        di = pb.getDynamicsInfo(self.robot, -1, physicsClientId=self.cid)
        self._T_base_inertial = T_from_pos_quat(di[3], di[4])  # URDF base frame <- inertial frame
        self.T_world_base = np.eye(4)
        self.surfaces = [self._add_surface(s) for s in scenario.environment.surfaces]
        self.marker_bodies: dict[int, int] = {}
        self._plate_links: list[int] = []  # the moving links that carry plates
        if markers:
            self._add_markers(asset_dir)
        self.set_joint_positions(deg_to_q(self.spec, scenario.home_deg))

    # ------------------------------------------------------------ building
    def _load_egl(self, required: bool) -> None:
        loader = pkgutil.get_loader("eglRenderer")
        plugin = -1
        if loader is not None:
            with _quiet_stdout((1, 2)):  # the plugin prints its GL context details from C
                plugin = pb.loadPlugin(
                    loader.get_filename(), "_eglRendererPlugin", physicsClientId=self.cid
                )
        if plugin >= 0:
            self.renderer_name, self._pb_renderer = "egl", pb.ER_BULLET_HARDWARE_OPENGL
            # render() asks for no shadows, which the plugin ignores: its shadow-map pass is
            # most of a frame's cost (egl_plugin); False here if that switch was not found
            self.egl_shadows_off = egl_plugin.set_shadow_pass(loader.get_filename(), False)
        elif required:
            raise RuntimeError("the PyBullet EGL renderer plugin did not load")
        else:
            self.renderer_name = "tiny"

    def _add_surface(self, s: SurfaceConfig) -> int:
        half = [s.size_m / 2, s.size_m / 2, self.SLAB / 2]
        col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=self.cid)
        vis = pb.createVisualShape(
            pb.GEOM_BOX, halfExtents=half, rgbaColor=[0.55, 0.6, 0.7, 1], physicsClientId=self.cid
        )
        pos, quat = pos_quat_from_T(surface_pose(s.point, s.normal, self.SLAB))
        body = pb.createMultiBody(
            0, col, vis, pos.tolist(), quat.tolist(), physicsClientId=self.cid
        )
        pb.changeDynamics(body, -1, lateralFriction=s.friction, physicsClientId=self.cid)
        return body

    def _add_markers(self, asset_dir) -> None:
        dict_name = self.scenario.marker_dictionary
        if asset_dir is None:  # a private folder, removed by close()
            self._asset_tmp = tempfile.TemporaryDirectory(prefix="visarm_markers_")
            asset_dir = self._asset_tmp.name
        assets = mk.write_assets(self.scenario.markers, dict_name, asset_dir)
        scale = mk.plate_scale(dict_name)
        self.T_link_marker = {}
        for m in self.scenario.markers:
            side = m.size_m * scale
            obj, png = assets[m.id]
            vis = pb.createVisualShape(
                pb.GEOM_MESH,
                fileName=str(obj),
                meshScale=[side, side, 1.0],
                physicsClientId=self.cid,
            )
            body = pb.createMultiBody(0, -1, vis, physicsClientId=self.cid)
            pb.changeVisualShape(body, -1, rgbaColor=[1, 1, 1, 1], physicsClientId=self.cid)
            self.marker_bodies[m.id] = body
            self.T_link_marker[m.id] = (m.link, make_T(m.xyz, m.rpy))
        # update_markers reads these links' poses at every render
        self._plate_links = sorted(
            {self.link_index[link] for link, _ in self.T_link_marker.values()} - {-1}
        )

    # ------------------------------------------------------------ state
    def set_joint_positions(self, q: np.ndarray, qd: np.ndarray | None = None) -> None:
        """Teleport the joints to ``q`` [rad] (and ``qd`` [rad/s])."""
        qd = np.zeros(len(self.joints)) if qd is None else qd
        for j, a, v in zip(self.joints, q, qd):
            pb.resetJointState(self.robot, j, float(a), float(v), physicsClientId=self.cid)

    def set_base_pose(self, T_world_base: np.ndarray) -> None:
        """Place the robot's URDF base frame at ``T_world_base`` (4x4)."""
        self.T_world_base = np.asarray(T_world_base, float)
        pos, quat = pos_quat_from_T(self.T_world_base @ self._T_base_inertial)
        pb.resetBasePositionAndOrientation(
            self.robot, pos.tolist(), quat.tolist(), physicsClientId=self.cid
        )

    def joint_states(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Joint positions [rad], velocities [rad/s] and applied motor torques [N m]."""
        st = pb.getJointStates(self.robot, self.joints, physicsClientId=self.cid)
        return (
            np.array([s[0] for s in st]),
            np.array([s[1] for s in st]),
            np.array([s[3] for s in st]),
        )

    def link_pose(self, link: str) -> np.ndarray:
        """World pose (4x4) of a link's URDF frame; ``base`` is the robot base."""
        idx = self.link_index[link]
        if idx < 0:
            return self.T_world_base.copy()
        ls = pb.getLinkState(
            self.robot, idx, computeForwardKinematics=True, physicsClientId=self.cid
        )
        return T_from_pos_quat(ls[4], ls[5])

    def link_com(self, link: str) -> np.ndarray:
        """World position [m] of a link's centre of mass."""
        idx = self.link_index[link]
        if idx < 0:
            return np.array(
                pb.getBasePositionAndOrientation(self.robot, physicsClientId=self.cid)[0]
            )
        return np.array(
            pb.getLinkState(
                self.robot, idx, computeForwardKinematics=True, physicsClientId=self.cid
            )[0]
        )

    def marker_pose(self, marker_id: int) -> np.ndarray:
        """World pose (4x4) of a marker frame (true geometry, for rendering and tests)."""
        link, T = self.T_link_marker[marker_id]
        return self.link_pose(link) @ T

    def update_markers(self) -> None:
        """Move the marker plates onto their links (call after changing the state): each
        link's pose read once (one forward-kinematics pass for all of them), not once per plate
        (30 plates' reads were a sixth of camera_sim's CPU)."""
        moving = self._plate_links
        states = (
            pb.getLinkStates(
                self.robot, moving, computeForwardKinematics=True, physicsClientId=self.cid
            )
            if moving
            else []
        )
        T_link = {-1: self.T_world_base}
        T_link.update((i, T_from_pos_quat(st[4], st[5])) for i, st in zip(moving, states))
        for mid, body in self.marker_bodies.items():
            link, T = self.T_link_marker[mid]
            pos, quat = pos_quat_from_T(T_link[self.link_index[link]] @ T)
            pb.resetBasePositionAndOrientation(
                body, pos.tolist(), quat.tolist(), physicsClientId=self.cid
            )

    # ------------------------------------------------------------ rendering
    def render(self, cam: PinholeCamera) -> np.ndarray:
        """Render an RGB image (uint8, H x W x 3) from ``cam``."""
        self.update_markers()
        quiet = (
            self.renderer_name == "egl" and self._renders < 2
        )  # EGL's first frames print GL details
        self._renders += 1
        with _quiet_stdout() if quiet else contextlib.nullcontext():
            _, _, rgba, _, _ = pb.getCameraImage(
                cam.width,
                cam.height,
                cam.gl_view_matrix(),
                cam.gl_projection_matrix(),
                renderer=self._pb_renderer,
                shadow=0,
                lightDirection=[0.5, 0.3, 1.0],
                flags=pb.ER_NO_SEGMENTATION_MASK,
                physicsClientId=self.cid,
            )
        import cv2  # here: the simulator uses World without ever rendering

        # OpenCV drops the alpha in 0.04 ms; numpy's strided copy took 3.6 ms a byte at a time
        rgba = np.asarray(rgba, np.uint8).reshape(cam.height, cam.width, 4)
        return cv2.cvtColor(rgba, cv2.COLOR_RGBA2RGB)

    def close(self) -> None:
        """Disconnect the PyBullet client."""
        if self.cid is not None and pb.isConnected(self.cid):
            with _quiet_stdout():
                pb.disconnect(self.cid)
        self.cid = None
        if self._asset_tmp is not None:
            self._asset_tmp.cleanup()
            self._asset_tmp = None
