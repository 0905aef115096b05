"""Registry of the robots visarm knows: URDF, joints, limits, defaults.

Limits here are the *actuator* limits used by the simulator and the
controllers; they may be tighter than the URDF's (the pybullet_data iiwa
URDF allows 10 rad/s on every joint, the real arm does not).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .paths import config_dir


@dataclass(frozen=True)
class RobotSpec:
    """Static description of one robot.

    Attributes:
        name: registry key used in scenarios (``robot:``).
        urdf: path of the URDF file.
        joint_names: actuated joints in model order.
        link_names: child link of each joint (same order).
        ee_link: link whose origin is the end-effector point.
        home_deg: default home configuration [deg].
        lower / upper: joint position limits [rad].
        velocity_limit: [rad/s]; torque_limit: [N m].
        markers_file: default marker layout (YAML) for this robot.
    """

    name: str
    urdf: Path
    joint_names: tuple[str, ...]
    link_names: tuple[str, ...]
    ee_link: str
    home_deg: tuple[float, ...]
    lower: np.ndarray = field(repr=False)
    upper: np.ndarray = field(repr=False)
    velocity_limit: np.ndarray = field(repr=False)
    torque_limit: np.ndarray = field(repr=False)
    markers_file: Path
    default_camera: dict = field(default_factory=dict, repr=False)

    @property
    def n(self) -> int:
        """Number of actuated joints."""
        return len(self.joint_names)


def _iiwa() -> RobotSpec:
    import pybullet_data

    urdf = Path(pybullet_data.getDataPath()) / "kuka_iiwa" / "model.urdf"
    lim = np.array([2.96705972839, 2.09439510239, 2.96705972839, 2.09439510239,
                    2.96705972839, 2.09439510239, 3.05432619099])
    return RobotSpec(
        name="iiwa",
        urdf=urdf,
        joint_names=tuple(f"lbr_iiwa_joint_{i}" for i in range(1, 8)),
        link_names=tuple(f"lbr_iiwa_link_{i}" for i in range(1, 8)),
        ee_link="lbr_iiwa_link_7",
        home_deg=(0.0, 20.0, 0.0, -60.0, 0.0, 50.0, 0.0),
        lower=-lim,
        upper=lim,
        velocity_limit=np.array([1.71, 1.71, 1.75, 2.27, 2.44, 3.14, 3.14]),
        torque_limit=np.array([320.0, 320.0, 176.0, 176.0, 110.0, 40.0, 40.0]),
        markers_file=config_dir() / "markers" / "iiwa.yaml",
        default_camera={"name": "cam0", "position": [1.0, 1.5, 1.1],
                        "look_at": [0.25, 0.0, 0.6]},
    )


WIPER_RADIUS = 0.015  # wiping tip sphere [m]
WIPER_OFFSET = 0.061  # sphere centre below the link-7 origin [m]: flange face (0.046 m) + radius


def _iiwa_wiper_urdf() -> Path:
    """The iiwa URDF with a wiping tip: a 1.5 cm sphere on the flange (link ``lbr_iiwa_wiper``).

    Written once per user to ``$XDG_CACHE_HOME/visarm`` (meshes referenced by
    absolute path into pybullet_data). A point contact, so a board constrains
    only the tip's normal translation (the flat flange would also resist tilting).
    """
    import os
    import pybullet_data

    src = Path(pybullet_data.getDataPath()) / "kuka_iiwa" / "model.urdf"
    text = src.read_text().replace('filename="meshes/', f'filename="{src.parent}/meshes/')
    tip = (f'  <joint name="lbr_iiwa_wiper_joint" type="fixed">\n'
           f'    <parent link="lbr_iiwa_link_7"/><child link="lbr_iiwa_wiper"/>\n'
           f'    <origin rpy="0 0 0" xyz="0 0 {WIPER_OFFSET}"/>\n  </joint>\n'
           f'  <link name="lbr_iiwa_wiper">\n'
           f'    <inertial><origin xyz="0 0 0"/><mass value="0.05"/>'
           f'<inertia ixx="5e-6" ixy="0" ixz="0" iyy="5e-6" iyz="0" izz="5e-6"/></inertial>\n'
           f'    <visual><geometry><sphere radius="{WIPER_RADIUS}"/></geometry></visual>\n'
           f'    <collision><geometry><sphere radius="{WIPER_RADIUS}"/></geometry></collision>\n  </link>\n')
    text = text.replace("</robot>", tip + "</robot>")
    out = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "visarm" / "iiwa_wiper.urdf"
    if not out.exists() or out.read_text() != text:
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(text)
        os.replace(tmp, out)  # atomic: processes starting together never read half a file
    return out


def _iiwa_wiper() -> RobotSpec:
    """The iiwa with a spherical wiping tip; its end effector is the sphere's centre."""
    import dataclasses

    return dataclasses.replace(_iiwa(), name="iiwa_wiper", urdf=_iiwa_wiper_urdf(), ee_link="lbr_iiwa_wiper")


def _planar3() -> RobotSpec:
    lim = np.radians([170.0, 170.0, 170.0])
    return RobotSpec(
        name="planar3",
        urdf=config_dir() / "robots" / "planar3.urdf",
        joint_names=("planar_joint_1", "planar_joint_2", "planar_joint_3"),
        link_names=("planar_link_1", "planar_link_2", "planar_link_3"),
        ee_link="planar_ee",
        home_deg=(30.0, 60.0, 30.0),
        lower=-lim,
        upper=lim,
        velocity_limit=np.array([3.0, 3.0, 3.0]),
        torque_limit=np.array([200.0, 200.0, 200.0]),
        markers_file=config_dir() / "markers" / "planar3.yaml",
        default_camera={"name": "cam0", "position": [1.0, 0.8, 4.0], "up": [0.0, 1.0, 0.0],
                        "look_at": [1.0, 0.8, 0.0]},
    )


def _planar3_vertical() -> RobotSpec:
    """The planar arm turned into the vertical x-z plane (gravity acts in its plane)."""
    import dataclasses

    return dataclasses.replace(
        _planar3(), name="planar3_vertical", urdf=config_dir() / "robots" / "planar3_vertical.urdf",
        home_deg=(-30.0, -60.0, -30.0),
        default_camera={"name": "cam0", "position": [1.0, -4.5, -0.5], "up": [0.0, 0.0, 1.0],
                        "look_at": [1.0, 0.0, -0.5]})


_FACTORIES = {"iiwa": _iiwa, "iiwa_wiper": _iiwa_wiper, "planar3": _planar3, "planar3_vertical": _planar3_vertical}
ROBOT_NAMES = tuple(_FACTORIES)


def get_robot(name: str) -> RobotSpec:
    """Return the :class:`RobotSpec` registered under ``name``.

    Raises:
        KeyError: with the list of known robots when ``name`` is unknown.
    """
    try:
        return _FACTORIES[name]()
    except KeyError:
        raise KeyError(f"unknown robot '{name}' (known: {', '.join(ROBOT_NAMES)})") from None
