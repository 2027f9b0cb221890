"""The synthetic camera–projector rig of trapezoid paper and its board poses (the fringe and
projector tests' set-up; pure numpy)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from boresim.camera import CameraModel
from boresim.synth.camera import TRAPEZOID_CAMERA
from boresim.transforms import euler_xyz_deg, make_T

Array = NDArray[np.float64]


def trapezoid_rig(scale: int = 4) -> tuple[CameraModel, CameraModel, Array]:
    """The synthetic camera–projector rig of the tests.

    The trapezoid paper camera scaled down by ``scale`` (pixel centres kept consistent: a pixel of
    the small image covers ``scale × scale`` pixels of the full one), a 1024×768 DMD with
    f = 2000 px and an upward-throw principal point (cy = 700), 120 mm to the camera's right,
    turned 14° towards it and tilted 20° down so that its field covers the camera's view
    of a board at 400 mm (with cy = 700 and no tilt it would light only a thin strip).

    Returns
    -------
    camera, projector : CameraModel. T_cam_proj : (4, 4).
    """
    c = TRAPEZOID_CAMERA
    s = float(scale)
    w, h = c.image_size
    cam = CameraModel.from_params(
        (int(w // scale), int(h // scale)),
        c.fx / s,
        c.fy / s,
        (c.cx + 0.5) / s - 0.5,
        (c.cy + 0.5) / s - 0.5,
        dist=c.dist,
    )
    proj = CameraModel.from_params((1024, 768), 2000.0, 2000.0, 512.0, 700.0)
    T = make_T(euler_xyz_deg((-20.0, -14.0, 0.0)), (120.0, 0.0, 10.0))
    return cam, proj, T


#: Board poses (rotation_deg xyz, translation_mm): the first 12 of the trapezoid paper preset
#: as first written (copied here so that the tests do not move when the preset is edited).
TRAPEZOID_BOARD_POSES: tuple[tuple[tuple[float, float, float], tuple[float, float, float]], ...] = (
    ((10.234, 19.87, 3.439), (-32.433, 31.785, 439.598)),
    ((-14.616, 7.0, 6.88), (-31.269, 57.882, 411.287)),
    ((10.453, -11.458, 12.159), (55.85, 62.209, 393.201)),
    ((-14.864, -3.802, -2.922), (23.221, 16.736, 419.631)),
    ((-10.114, 5.199, -7.817), (-14.175, 61.204, 407.108)),
    ((12.14, -3.69, 5.893), (-49.585, 30.651, 369.369)),
    ((-7.345, -12.264, -3.869), (-0.399, 34.718, 395.479)),
    ((-4.479, 10.166, -8.561), (39.942, 54.788, 459.395)),
    ((17.681, 14.527, 4.186), (20.015, 68.822, 421.737)),
    ((11.089, -14.861, -9.87), (45.459, 57.732, 417.318)),
    ((16.194, -19.282, 0.701), (-56.99, 61.528, 408.679)),
    ((10.292, 17.978, 3.697), (19.925, 65.468, 421.88)),
)


def trapezoid_board_pose(i: int) -> Array:
    """``T_cam_target`` of :data:`TRAPEZOID_BOARD_POSES` ``i`` (9×7-square board, 15 mm)."""
    rot, t = TRAPEZOID_BOARD_POSES[i]
    return make_T(euler_xyz_deg(rot), t)
