"""Reference cameras and target setups of the papers, for synthetic calibration runs.

Pure data plus pose generators (numpy only). Every setup returns the true camera, the target
points and the true poses; :func:`boresim.calib.observations.synthesize` then adds noise.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from boresim.calib.observations import board_points, pose_from_rvec, random_board_poses
from boresim.camera import CameraModel

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Setup:
    """A true camera, a target and its true poses (one per view)."""

    name: str
    camera: CameraModel
    object_points: Array  # (N, 3) mm, target frame
    T_cam_target: list[Array]
    inner_corners: tuple[int, int]
    square_mm: float


#: Seed 1 Table 1 "reference value" (JAI CM-140, 1392×1040): fx, fy, u0, v0, k1, k2.
SEED1_CAMERA = CameraModel.from_params(
    (1392, 1040), 1970.478, 1973.910, 666.158, 543.303, dist=(-0.091, 0.168, 0.0, 0.0, 0.0)
)
#: Seed 1 Table 1 "calibrated value" and "error" rows, for side-by-side printing.
SEED1_TABLE1: dict[str, dict[str, Any]] = {
    "calibrated": {
        "fx": 1960.568,
        "fy": 1985.256,
        "cx": 649.346,
        "cy": 547.658,
        "alpha_deg": 88.90,
        "k1": -0.0856,
        "k2": 0.193,
        "rms_px": 0.085,
    },
    "reference": {
        "fx": 1970.478,
        "fy": 1973.910,
        "cx": 666.158,
        "cy": 543.303,
        "alpha_deg": 89.99,
        "k1": -0.091,
        "k2": 0.168,
        "rms_px": 0.098,
    },
    "error": {
        "fx": "0.503%",
        "fy": "0.572%",
        "cx": "2.52%",
        "cy": "0.801%",
        "alpha_deg": "1.21%",
        "rms_px": "0.085 (paper RMS)",
    },
}
#: Seed 2 Eq. 4 (Basler acA1300-30gm, 16 mm lens, 1296×966) with kc of seed 2 §2.2.
SEED2_CAMERA = CameraModel.from_params(
    (1296, 966),
    1953.98628,
    1975.60256,
    442.81141,
    143.97243,
    dist=(-0.44429, 0.48021, 0.00267, 0.00165, 0.0),
)
#: Zhang 2000 §5.1 simulated camera (512×512, θ = 89.95°).
ZHANG2000_CAMERA = CameraModel.from_params((512, 512), 1250.0, 900.0, 255.0, 255.0, 1.09083)


def zhang2000_setup(skew: float = 1.09083) -> Setup:
    """Zhang 2000 §5.1: 10×14 corners, three planes.

    The paper gives ``r1 = [20°, 0, 0]``, ``r2 = [0, 20°, 0]``, ``r3 = [-30°, -30°, -15°]/√5``
    and ``t = [-9, -12.5, 500]``, ``[-9, -12.5, 510]``, ``[-10.5, -12.5, 525]``. We read the
    translations in mm with the x, y offsets scaled ×10 (the offsets are cm that centre the
    18 cm × 25 cm pattern; a 500 cm distance would make the pattern 45 px tall), and take a
    20 mm corner pitch (180 × 260 mm), which fills the 512×512 image as the paper's figures do.
    """
    cam = CameraModel.from_params((512, 512), 1250.0, 900.0, 255.0, 255.0, skew)
    X = board_points((10, 14), 20.0)
    d = np.deg2rad
    rv = [
        np.array([d(20.0), 0.0, 0.0]),
        np.array([0.0, d(20.0), 0.0]),
        np.array([d(-30.0), d(-30.0), d(-15.0)]) / np.sqrt(5.0),
    ]
    ts = [
        np.array([-90.0, -125.0, 500.0]),
        np.array([-90.0, -125.0, 510.0]),
        np.array([-105.0, -125.0, 525.0]),
    ]
    poses = [pose_from_rvec(r, t) for r, t in zip(rv, ts, strict=True)]
    return Setup("zhang2000", cam, X, poses, (10, 14), 20.0)


def seed1_setup(rng: np.random.Generator, n_views: int = 15) -> Setup:
    """Seed 1: the JAI CM-140 camera and a small 11×8-square board (10×7 inner corners,
    4 mm squares) at 80–110 mm, 15 poses (14 to calibrate, the 15th to check)."""
    X = board_points((10, 7), 4.0)
    poses = random_board_poses(
        SEED1_CAMERA, X, n_views, rng, distance_mm=(80.0, 110.0), max_tilt_deg=40.0
    )
    return Setup("seed1", SEED1_CAMERA, X, poses, (10, 7), 4.0)


def seed2_setup(rng: np.random.Generator, n_views: int = 20) -> Setup:
    """Seed 2: Basler camera of Eq. 4, 20 views of a 9×7-corner board of 20 mm squares at
    350–500 mm (the paper does not give the board; this one fills a third of the view)."""
    X = board_points((9, 7), 20.0)
    poses = random_board_poses(
        SEED2_CAMERA, X, n_views, rng, distance_mm=(350.0, 500.0), max_tilt_deg=40.0
    )
    return Setup("seed2", SEED2_CAMERA, X, poses, (9, 7), 20.0)
