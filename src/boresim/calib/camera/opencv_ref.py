"""OpenCV ``calibrateCamera`` on the same observations: the peer reference.

OpenCV's model is the same (docs/conventions.md) except that it has no skew; its standard
deviations come from ``calibrateCameraExtended`` (σ̂²(JᵀJ)⁻¹ like ours). Its RMS is
sqrt(mean |r|²) per point, ≈ √2·σ for per-axis noise σ.
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np
from numpy.typing import NDArray

from boresim.calib.camera import tolerances as tol
from boresim.calib.camera.degeneracy import clean_observations, degeneracy, dropped
from boresim.calib.camera.model import CalibrationFlags, pose_vector, reprojection_residuals, rms
from boresim.calib.camera.observations import Observations, pose_from_rvec
from boresim.calib.camera.result import Calibration, CalibrationFailure, CalibrationResult
from boresim.camera import CameraModel

Array = NDArray[np.float64]
log = logging.getLogger(__name__)


def opencv_flags(flags: CalibrationFlags) -> int:
    """cv2 ``CALIB_*`` bits equivalent to ``flags`` (skew cannot be estimated by OpenCV)."""
    import cv2

    f = 0
    if flags.fix_k3 or flags.fix_distortion:
        f |= cv2.CALIB_FIX_K3
    if flags.fix_k2 or flags.fix_distortion:
        f |= cv2.CALIB_FIX_K2
    if flags.fix_distortion:
        f |= cv2.CALIB_FIX_K1
    if flags.fix_tangential or flags.fix_distortion:
        f |= cv2.CALIB_ZERO_TANGENT_DIST
    if flags.fix_principal_point:
        f |= cv2.CALIB_FIX_PRINCIPAL_POINT
    return f


def calibrate_opencv(
    obs: Observations,
    flags: CalibrationFlags | None = None,
    *,
    max_iter: int = 500,
    eps: float = 1e-15,
) -> Calibration:
    """``cv2.calibrateCameraExtended`` with flags mapped from ``flags``.

    OpenCV initialises itself (its own closed form); the termination criteria are
    tightened from OpenCV's default (30 iterations) so that it converges as fully as ours.
    A principal point fixed by ``flags`` is fixed at the image centre.
    """
    import cv2

    flags = flags or CalibrationFlags()
    options: dict[str, Any] = {"max_iter": max_iter, "eps": eps, "opencv": cv2.__version__}
    if not flags.fix_skew:
        return CalibrationFailure("opencv", "OpenCV's model has no skew (fix_skew=False)", obs)
    obs, notes = clean_observations(obs)
    if obs.n_views < tol.MIN_VIEWS_ZHANG:
        return CalibrationFailure(
            "opencv",
            f"too few usable views: {obs.n_views} < {tol.MIN_VIEWS_ZHANG}{dropped(notes)}",
            obs,
        )
    if not obs.is_planar:
        return CalibrationFailure(
            "opencv", "non-planar target needs an initial guess (not supported here)", obs
        )
    if why := degeneracy(obs, "opencv"):
        return CalibrationFailure("opencv", why, obs)
    objs = [X.astype(np.float64).reshape(-1, 1, 3) for X in obs.object_points]
    imgs = [q.astype(np.float64).reshape(-1, 1, 2) for q in obs.image_points]
    crit = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, max_iter, eps)
    try:
        out = cv2.calibrateCameraExtended(
            objs,
            imgs,
            obs.image_size,
            np.eye(3),
            np.zeros(5),
            flags=opencv_flags(flags),
            criteria=crit,
        )
    except cv2.error as err:
        return CalibrationFailure("opencv", f"cv2.calibrateCamera failed: {err}".strip(), obs)
    rms_cv, K, dist, rvecs, tvecs, std_intr, _std_ext, per_view = out
    dist = np.asarray(dist, dtype=np.float64).ravel()
    d5 = np.zeros(5)
    d5[: min(5, dist.size)] = dist[:5]
    camera = CameraModel(obs.image_size, np.asarray(K, dtype=np.float64), d5)
    poses = [pose_from_rvec(np.ravel(r), np.ravel(t)) for r, t in zip(rvecs, tvecs, strict=True)]
    s = np.asarray(std_intr, dtype=np.float64).ravel()
    # OpenCV order: fx fy cx cy k1 k2 p1 p2 k3 ...; ours: fx fy cx cy skew k1 k2 p1 p2 k3.
    std = np.concatenate([s[:4], [0.0], s[4:9]]) if s.size >= 9 else np.zeros(10)
    free = flags.free_mask()
    std[~free] = 0.0
    res = reprojection_residuals(camera, obs, poses)
    n_free = int(free.sum()) + 6 * obs.n_views
    dof = 2 * obs.n_points - n_free
    allr = np.concatenate(res)
    sigma = float(np.sqrt(np.sum(allr**2) / dof)) if dof > 0 else float("nan")
    finite = np.all(np.isfinite(camera.K)) and np.all(np.isfinite(camera.dist))
    if not finite or not np.isfinite(rms_cv) or not np.all(np.isfinite(allr)):
        # seen on random pixels: calibrateCamera returns a finite K and NaN residuals
        return CalibrationFailure("opencv", "cv2.calibrateCamera diverged (non-finite fit)", obs)
    return CalibrationResult(
        method="opencv",
        camera=camera,
        T_cam_target=poses,
        std=std,
        covariance=np.diag(std**2),
        pose_std=np.asarray(_std_ext, dtype=np.float64).reshape(-1, 6),
        rms_px=rms(allr),
        rms_per_view_px=np.array([rms(r) for r in res]),
        sigma_px=sigma,
        dof=dof,
        free=free,
        observations=obs,
        flags=flags,
        options=options,
        notes=[*notes, "covariance: diagonal only (OpenCV returns standard deviations)"],
        info={
            "opencv_rms": float(rms_cv),
            "per_view_errors": np.ravel(per_view).tolist(),
            "poses0": [pose_vector(T).tolist() for T in poses],
        },
    )
