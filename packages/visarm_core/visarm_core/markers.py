"""ArUco markers: textures, the UV-mapped quad mesh, corner geometry.

Marker frame (OpenCV convention): origin at the marker centre, x right,
y up, z out of the printed face. ``size_m`` is the side of the black
square [m]; the rendered plate adds a white quiet zone of one cell.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import cv2
import numpy as np

from .scenario import MarkerConfig

#: cells per side of the black square, by dictionary (data bits + black border)
_CELLS = {
    "DICT_4X4_50": 6,
    "DICT_4X4_100": 6,
    "DICT_5X5_50": 7,
    "DICT_6X6_50": 8,
    "DICT_ARUCO_ORIGINAL": 7,
}


def dictionary(name: str):
    """The OpenCV predefined ArUco dictionary called ``name`` (e.g. ``DICT_4X4_50``)."""
    return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name))


def plate_scale(dict_name: str) -> float:
    """Side of the rendered plate (with quiet zone) over the side of the black square."""
    c = _CELLS[dict_name]
    return (c + 2) / c


def marker_texture(dict_name: str, marker_id: int, px_per_cell: int = 32) -> np.ndarray:
    """RGB texture (uint8, H x W x 3) of a marker with a one-cell white quiet zone."""
    c = _CELLS[dict_name]
    img = cv2.aruco.generateImageMarker(dictionary(dict_name), marker_id, c * px_per_cell)
    img = cv2.copyMakeBorder(
        img, px_per_cell, px_per_cell, px_per_cell, px_per_cell, cv2.BORDER_CONSTANT, value=255
    )
    return cv2.cvtColor(img, cv2.COLOR_GRAY2RGB)


def corners_local(size_m: float) -> np.ndarray:
    """4 x 3 corners of the black square in the marker frame [m], OpenCV order.

    Order: top-left, top-right, bottom-right, bottom-left (as
    ``cv2.aruco`` reports them and ``SOLVEPNP_IPPE_SQUARE`` expects).
    """
    h = size_m / 2
    return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])


# A unit quad in the x-y plane facing +z, UV-mapped for a marker texture, and its back 1 mm
# behind facing -z, all white (a texel of the quiet zone): the renderers cull back faces, and a
# real plate seen from behind hides what is behind it.
QUAD_OBJ = """# marker plate: textured front (+z), white back (-z)
v -0.5 -0.5 0
v 0.5 -0.5 0
v 0.5 0.5 0
v -0.5 0.5 0
v -0.5 -0.5 -0.001
v 0.5 -0.5 -0.001
v 0.5 0.5 -0.001
v -0.5 0.5 -0.001
vt 0 0
vt 1 0
vt 1 1
vt 0 1
vt 0.02 0.02
vn 0 0 1
vn 0 0 -1
f 1/1/1 2/2/1 3/3/1
f 1/1/1 3/3/1 4/4/1
f 5/5/2 7/5/2 6/5/2
f 5/5/2 8/5/2 7/5/2
"""


def write_assets(
    markers: list[MarkerConfig], dict_name: str, folder: str | Path | None = None
) -> dict[int, tuple[Path, Path]]:
    """Write one quad mesh and one PNG texture per marker; return ``{id: (obj, png)}``.

    Each marker gets its own mesh file: PyBullet's OpenGL (EGL) renderer
    shares one texture between bodies made from the same mesh file.
    """
    d = Path(folder) if folder else Path(tempfile.mkdtemp(prefix="visarm_markers_"))
    d.mkdir(parents=True, exist_ok=True)
    out = {}
    for m in markers:
        obj = d / f"marker_quad_{m.id}.obj"
        png = d / f"marker_{dict_name}_{m.id}.png"
        mtl = d / f"marker_quad_{m.id}.mtl"
        # the texture travels with the mesh (its material): PyBullet's EGL renderer mixed up
        # loadTexture() ids once the robot's own meshes had loaded textures (the Panda's plates
        # rendered with their neighbours' ids)
        mtl.write_text(f"newmtl plate\nKa 1 1 1\nKd 1 1 1\nKs 0 0 0\nmap_Kd {png.name}\n")
        obj.write_text(f"mtllib {mtl.name}\nusemtl plate\n" + QUAD_OBJ)
        cv2.imwrite(str(png), cv2.cvtColor(marker_texture(dict_name, m.id), cv2.COLOR_RGB2BGR))
        out[m.id] = (obj, png)
    return out
