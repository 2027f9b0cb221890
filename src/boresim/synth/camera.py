"""Synthetic camera-calibration data: the papers' reference cameras and target setups, random
board poses, and observations synthesised from a known camera.

Pure data plus generators (numpy only). Every setup returns the true camera, the target
points and the true poses; :func:`synthesize` then projects them and adds noise.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from boresim.calib.camera.observations import Observations, board_points, pose_from_rvec
from boresim.camera import CameraModel
from boresim.transforms import apply, make_T, rodrigues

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


def project_views(
    camera: CameraModel, object_points: Sequence[Array], T_cam_target: Sequence[ArrayLike]
) -> list[Array]:
    """Noise-free pixels of every view: ``camera.project(T_cam_target @ X)``."""
    return [camera.project(apply(T, X)) for X, T in zip(object_points, T_cam_target, strict=True)]


def synthesize(
    camera: CameraModel,
    object_points: Sequence[Array] | Array,
    T_cam_target: Sequence[ArrayLike],
    sigma_px: float,
    rng: np.random.Generator,
    *,
    source: dict[str, Any] | None = None,
) -> Observations:
    """Observations of a target seen by ``camera`` with iid Gaussian pixel noise.

    Parameters
    ----------
    camera : the true camera.
    object_points : (N, 3) mm, one target for all views, or a list of (N_i, 3).
    T_cam_target : list of (4, 4) — true pose of the target in each view.
    sigma_px : standard deviation of the noise on each pixel axis (u and v), px.
    rng : random generator (the only source of randomness).
    """
    if isinstance(object_points, np.ndarray):
        objs = [np.asarray(object_points, dtype=np.float64)] * len(T_cam_target)
    else:
        objs = [np.asarray(p, dtype=np.float64) for p in object_points]
    clean = project_views(camera, objs, T_cam_target)
    noisy = [q + sigma_px * rng.standard_normal(q.shape) for q in clean]
    src = {"synthetic": True, "sigma_px": float(sigma_px)}
    src.update(source or {})
    return Observations(camera.image_size, objs, noisy, source=src)


def random_board_poses(
    camera: CameraModel,
    object_points: Array,
    n_views: int,
    rng: np.random.Generator,
    *,
    distance_mm: tuple[float, float],
    max_tilt_deg: float = 35.0,
    min_tilt_deg: float = 10.0,
    margin_px: float = 10.0,
    max_tries: int = 10000,
) -> list[Array]:
    """Random poses of a target that keep all its points inside the image.

    The target centre is put on the ray through a random pixel at a random distance, then
    tilted about a random axis in the target plane by ``min_tilt_deg..max_tilt_deg`` and
    spun about its normal; a pose is kept when every point projects ``margin_px`` inside the
    image. Tilts give Zhang's method the non-parallel planes it needs.

    Returns
    -------
    list of (4, 4) ``T_cam_target``.
    """
    X = np.asarray(object_points, dtype=np.float64)
    centre = 0.5 * (X.min(axis=0) + X.max(axis=0))
    w, h = camera.image_size
    poses: list[Array] = []
    for _ in range(max_tries):
        if len(poses) == n_views:
            break
        q = rng.uniform([0.2 * w, 0.2 * h], [0.8 * w, 0.8 * h])
        ray = camera.rays(q[None])[0]
        d = rng.uniform(*distance_mm)
        axis_angle = rng.uniform(0.0, 2.0 * np.pi)
        tilt = np.deg2rad(rng.uniform(min_tilt_deg, max_tilt_deg))
        spin = rng.uniform(-np.pi, np.pi)
        R_tilt = rodrigues(tilt * np.array([np.cos(axis_angle), np.sin(axis_angle), 0.0]))
        R = R_tilt @ rodrigues([0.0, 0.0, spin])
        t = ray * d / ray[2] - R @ centre
        T = make_T(R, t)
        p = apply(T, X)
        if np.any(p[:, 2] <= 0):
            continue
        uv = camera.project(p)
        if np.all(np.isfinite(uv)) and np.all(
            (uv >= margin_px) & (uv <= np.array([w - 1, h - 1]) - margin_px)
        ):
            poses.append(T)
    if len(poses) < n_views:
        raise ValueError(f"could only place {len(poses)} of {n_views} views inside the image")
    return poses


#: Shao 2018 Table 1 "reference value" (JAI CM-140, 1392×1040): fx, fy, u0, v0, k1, k2.
SHAO2018_CAMERA = CameraModel.from_params(
    (1392, 1040), 1970.478, 1973.910, 666.158, 543.303, dist=(-0.091, 0.168, 0.0, 0.0, 0.0)
)
#: Shao 2018 Table 1 "calibrated value" and "error" rows, for side-by-side printing.
SHAO2018_TABLE1: dict[str, dict[str, Any]] = {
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
#: The trapezoid paper's Eq. 4 (Basler acA1300-30gm, 16 mm lens, 1296×966) with its kc
#: (§2.2).
TRAPEZOID_CAMERA = CameraModel.from_params(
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


def shao2018_setup(rng: np.random.Generator, n_views: int = 15) -> Setup:
    """Shao 2018: the JAI CM-140 camera and a small 11×8-square board (10×7 inner corners,
    4 mm squares) at 80–110 mm, 15 poses (14 to calibrate, the 15th to check)."""
    X = board_points((10, 7), 4.0)
    poses = random_board_poses(
        SHAO2018_CAMERA, X, n_views, rng, distance_mm=(80.0, 110.0), max_tilt_deg=40.0
    )
    return Setup("shao2018", SHAO2018_CAMERA, X, poses, (10, 7), 4.0)


def trapezoid_setup(rng: np.random.Generator, n_views: int = 20) -> Setup:
    """Trapezoid paper: Basler camera of Eq. 4, 20 views of a 9×7-corner board of 20 mm squares at
    350–500 mm (the paper does not give the board; this one fills a third of the view)."""
    X = board_points((9, 7), 20.0)
    poses = random_board_poses(
        TRAPEZOID_CAMERA, X, n_views, rng, distance_mm=(350.0, 500.0), max_tilt_deg=40.0
    )
    return Setup("trapezoid", TRAPEZOID_CAMERA, X, poses, (9, 7), 20.0)
