"""Algorithms on observations around a calibration: the pose of a view with the intrinsics
held fixed (:func:`solve_pose`), the Shao 2018 §4.1 hold-out protocol
(:func:`calibrate_with_holdout`) and split-half cross-validation (:func:`split_half`).
Scoring against the true camera is in :mod:`boresim.evaluate.camera`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from boresim.calib.camera.homography import homography_dlt
from boresim.calib.camera.model import bundle_adjust, intrinsics_vector, pose_matrix, pose_vector
from boresim.calib.camera.observations import Observations
from boresim.calib.camera.result import Calibration, CalibrationFailure, CalibrationResult
from boresim.camera import CameraModel, undistort_normalized
from boresim.transforms import make_T

Array = NDArray[np.float64]


def _initial_pose(camera: CameraModel, X: Array, q: Array) -> Array:
    """Pose from a homography (planar target) or a 3D DLT, on undistorted coordinates."""
    xy = undistort_normalized(camera.pixels_to_normalized(q), camera.dist)
    if np.allclose(X[:, 2], 0.0):
        H = homography_dlt(X[:, :2], xy)
        lam = 1.0 / np.linalg.norm(H[:, 0])
        if H[2, 2] * lam < 0:
            lam = -lam
        r1, r2, t = lam * H[:, 0], lam * H[:, 1], lam * H[:, 2]
        M = np.stack([r1, r2, np.cross(r1, r2)], axis=1)
    else:
        n = len(X)
        A = np.zeros((2 * n, 12))
        Xh = np.c_[X, np.ones(n)]
        A[0::2, 0:4] = Xh
        A[0::2, 8:12] = -xy[:, :1] * Xh
        A[1::2, 4:8] = Xh
        A[1::2, 8:12] = -xy[:, 1:2] * Xh
        P = np.linalg.svd(A, full_matrices=False)[2][-1].reshape(3, 4)
        s = 1.0 / np.cbrt(np.linalg.det(P[:, :3]))
        P = P * s
        M, t = P[:, :3], P[:, 3]
        if (X @ M[2] + t[2]).mean() < 0:
            M, t = -M, -t
    U, _, Vt = np.linalg.svd(M)
    R = U @ Vt
    if np.linalg.det(R) < 0:
        R = U @ np.diag([1.0, 1.0, -1.0]) @ Vt
    return make_T(R, t)


def solve_pose(
    camera: CameraModel,
    object_points: ArrayLike,
    image_points: ArrayLike,
    T0: ArrayLike | None = None,
) -> tuple[Array, Array]:
    """Pose of one view with the intrinsics held fixed (maximum likelihood, LM).

    Returns
    -------
    T_cam_target : (4, 4). residuals : (N, 2) predicted − observed pixels.
    """
    X = np.asarray(object_points, dtype=np.float64)
    q = np.asarray(image_points, dtype=np.float64)
    T = _initial_pose(camera, X, q) if T0 is None else np.asarray(T0, dtype=np.float64)
    obs = Observations(camera.image_size, [X], [q])
    sol = bundle_adjust(
        obs, intrinsics_vector(camera), pose_vector(T)[None], np.zeros(10, dtype=bool)
    )
    return pose_matrix(sol.poses[0]), sol.residuals


def calibrate_with_holdout(
    obs: Observations,
    calibrate: Callable[[Observations], Calibration],
    holdout_index: int = -1,
) -> tuple[Calibration, Observations]:
    """Shao 2018 §4.1: calibrate on all views but one (default the last: 14 of 15).

    Returns the calibration and the held-out view, for
    :func:`boresim.evaluate.camera.evaluate` (``holdout=``).
    """
    n = obs.n_views
    if n < 2:
        return CalibrationFailure("holdout", "need at least two views to hold one out", obs), obs
    k = holdout_index % n
    rest = [i for i in range(n) if i != k]
    return calibrate(obs.subset(rest)), obs.subset([k])


@dataclass(frozen=True)
class SplitHalf:
    """Split-half cross-validation of a calibration on observations only.

    The views are split into two halves (even and odd indices); each half calibrates, and
    the other half's views are posed with those intrinsics held fixed (:func:`solve_pose`).
    ``rms_px`` is the reprojection RMS of the held-out half, (even → odd, odd → even): what
    the intrinsics predict on views they have not seen, the figure a real camera can be
    judged by when no truth exists.
    """

    method: str
    rms_px: tuple[float, float]
    fit_rms_px: tuple[float, float]
    n_views: tuple[int, int]

    @property
    def mean_rms_px(self) -> float:
        """The mean of the two held-out RMS."""
        return 0.5 * (self.rms_px[0] + self.rms_px[1])

    def to_dict(self) -> dict[str, Any]:
        return {
            "method": self.method,
            "heldout_rms_px": [float(r) for r in self.rms_px],
            "fit_rms_px": [float(r) for r in self.fit_rms_px],
            "n_views": list(self.n_views),
        }


def split_half(
    obs: Observations, calibrate: Callable[[Observations], Calibration]
) -> SplitHalf | CalibrationFailure:
    """Split-half cross-validation (see :class:`SplitHalf`); a failure when a half has too
    few views or does not calibrate."""
    n = obs.n_views
    if n < 6:
        return CalibrationFailure("split-half", f"need at least 6 views, not {n}", obs)
    halves = (list(range(0, n, 2)), list(range(1, n, 2)))
    held: list[float] = []
    fit: list[float] = []
    method = ""
    for a, b in ((0, 1), (1, 0)):
        res = calibrate(obs.subset(halves[a]))
        if not isinstance(res, CalibrationResult):
            return CalibrationFailure("split-half", f"a half did not calibrate: {res.reason}", obs)
        method = res.method
        r = [
            solve_pose(res.camera, obs.object_points[k], obs.image_points[k])[1] for k in halves[b]
        ]
        held.append(float(np.sqrt(np.mean(np.sum(np.concatenate(r) ** 2, axis=1)))))
        fit.append(float(res.rms_px))
    return SplitHalf(method, (held[0], held[1]), (fit[0], fit[1]), (len(halves[0]), len(halves[1])))
