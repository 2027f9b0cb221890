"""Scoring a calibration against the true camera, and the seed 1 hold-out protocol.

:func:`evaluate` gives the error of every intrinsic (absolute, relative, and in units of the
reported standard deviation), the reprojection RMS (overall and per view) and, when a
held-out view is given, the seed 1 §4.1 check: solve that view's pose with the calibrated
intrinsics held fixed and report its reprojection RMS. :func:`table1_rows` lays it out as
seed 1 Table 1 (calibrated value, true value, error; α is the angle between the pixel axes
in degrees, Bouguet's ``90° − atan(skew/fx)``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from boresim.calib.homography import homography_dlt
from boresim.calib.model import (
    INTRINSIC_NAMES,
    bundle_adjust,
    intrinsics_vector,
    pose_matrix,
    pose_vector,
    rms,
)
from boresim.calib.observations import Observations
from boresim.calib.result import Calibration, CalibrationFailure, CalibrationResult
from boresim.camera import CameraModel, undistort_normalized
from boresim.transforms import make_T

Array = NDArray[np.float64]


def skew_angle_deg(camera: CameraModel) -> float:
    """Angle between the pixel axes, degrees (90 for zero skew; Bouguet's convention)."""
    return float(90.0 - np.degrees(np.arctan(camera.skew / camera.fx)))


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


@dataclass
class ParamError:
    """Error of one parameter: ``calibrated − true`` and in units of the reported std."""

    name: str
    calibrated: float
    true: float
    abs_error: float
    rel_error: float  # |abs_error| / |true| (nan when true = 0)
    std: float
    z: float  # abs_error / std (nan for fixed parameters)


@dataclass
class Evaluation:
    """Errors of a calibration against the truth. See :func:`evaluate`."""

    method: str
    params: dict[str, ParamError]
    alpha_deg: ParamError
    rms_px: float
    rms_per_view_px: Array
    truth_rms_px: float
    holdout_rms_px: float | None = None
    holdout_view: str | None = None
    sigma_px: float = float("nan")
    noise_sigma_px: float | None = None
    model_bias: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "method": self.method,
            "params": {k: v.__dict__ for k, v in self.params.items()},
            "alpha_deg": self.alpha_deg.__dict__,
            "rms_px": self.rms_px,
            "rms_per_view_px": self.rms_per_view_px.tolist(),
            "truth_rms_px": self.truth_rms_px,
            "holdout_rms_px": self.holdout_rms_px,
            "holdout_view": self.holdout_view,
            "sigma_px": self.sigma_px,
            "noise_sigma_px": self.noise_sigma_px,
            "model_bias": self.model_bias,
        }


def evaluate(
    truth: CameraModel,
    result: CalibrationResult,
    *,
    holdout: Observations | None = None,
    truth_poses: list[Array] | None = None,
) -> Evaluation:
    """Score ``result`` against the true camera.

    Parameters
    ----------
    truth : the true camera.
    result : a successful calibration.
    holdout : a view (or views) not used by the calibration: its pose is solved with the
        calibrated intrinsics and its reprojection RMS reported (seed 1 §4.1).
    truth_poses : true ``T_cam_target`` of the calibration views; when absent they are
        solved with the true intrinsics. They give ``truth_rms_px``, the RMS the true camera
        itself reaches on these observations (the "reference" RMS of seed 1 Table 1).

    Notes
    -----
    ``model_bias`` compares the residual σ̂ with the synthesis noise σ (when the
    observations record it): a ratio well above 1, or parameter errors many standard
    deviations large, means the camera is outside the method's model (Tsai on a lens with
    tangential distortion).
    """
    p = intrinsics_vector(result.camera)
    t = intrinsics_vector(truth)
    errs: dict[str, ParamError] = {}
    for i, n in enumerate(INTRINSIC_NAMES):
        e = float(p[i] - t[i])
        s = float(result.std[i])
        errs[n] = ParamError(
            n,
            float(p[i]),
            float(t[i]),
            e,
            abs(e) / abs(t[i]) if t[i] != 0 else float("nan"),
            s,
            e / s if result.free[i] and s > 0 else float("nan"),
        )
    a_c, a_t = skew_angle_deg(result.camera), skew_angle_deg(truth)
    s_a = float(np.degrees(result.std[4] / result.camera.fx))
    alpha = ParamError(
        "alpha_deg",
        a_c,
        a_t,
        a_c - a_t,
        abs(a_c - a_t) / a_t,
        s_a,
        (a_c - a_t) / s_a if s_a > 0 else float("nan"),
    )
    obs = result.observations
    tres = []
    for i, (X, q) in enumerate(zip(obs.object_points, obs.image_points, strict=True)):
        T0 = truth_poses[i] if truth_poses is not None else None
        if T0 is not None:
            from boresim.transforms import apply

            tres.append(truth.project(apply(T0, X)) - q)
        else:
            tres.append(solve_pose(truth, X, q)[1])
    ho_rms: float | None = None
    ho_view: str | None = None
    if holdout is not None and holdout.n_views:
        r = [
            solve_pose(result.camera, X, q)[1]
            for X, q in zip(holdout.object_points, holdout.image_points, strict=True)
        ]
        ho_rms = rms(np.concatenate(r))
        ho_view = ",".join(holdout.view_ids)
    noise = obs.source.get("sigma_px")
    zs = np.array([v.z for v in errs.values() if np.isfinite(v.z)])
    bias: dict[str, Any] = {
        "max_abs_z": float(np.max(np.abs(zs))) if zs.size else float("nan"),
        "sigma_ratio": (result.sigma_px / float(noise)) if noise else float("nan"),
    }
    return Evaluation(
        method=result.method,
        params=errs,
        alpha_deg=alpha,
        rms_px=result.rms_px,
        rms_per_view_px=result.rms_per_view_px,
        truth_rms_px=rms(np.concatenate(tres)),
        holdout_rms_px=ho_rms,
        holdout_view=ho_view,
        sigma_px=result.sigma_px,
        noise_sigma_px=float(noise) if noise is not None else None,
        model_bias=bias,
    )


def calibrate_with_holdout(
    obs: Observations,
    calibrate: Callable[[Observations], Calibration],
    holdout_index: int = -1,
) -> tuple[Calibration, Observations]:
    """Seed 1 §4.1: calibrate on all views but one (default the last: 14 of 15).

    Returns the calibration and the held-out view, for :func:`evaluate` (``holdout=``).
    """
    n = obs.n_views
    if n < 2:
        return CalibrationFailure("holdout", "need at least two views to hold one out", obs), obs
    k = holdout_index % n
    rest = [i for i in range(n) if i != k]
    return calibrate(obs.subset(rest)), obs.subset([k])


def table1_rows(ev: Evaluation) -> list[tuple[str, ...]]:
    """Rows (name, calibrated, true, error, ±std) in the shape of seed 1 Table 1."""
    rows: list[tuple[str, ...]] = []
    label = {"fx": "fx / px", "fy": "fy / px", "cx": "u0 / px", "cy": "v0 / px"}
    for n in ("fx", "fy", "cx", "cy"):
        e = ev.params[n]
        rows.append(
            (
                label[n],
                f"{e.calibrated:.3f}",
                f"{e.true:.3f}",
                f"{100 * e.rel_error:.3f}%",
                f"{e.std:.3f}",
            )
        )
    a = ev.alpha_deg
    rows.append(
        (
            "α / deg",
            f"{a.calibrated:.3f}",
            f"{a.true:.3f}",
            f"{100 * a.rel_error:.4f}%",
            f"{a.std:.4f}",
        )
    )
    for n in ("k1", "k2", "p1", "p2"):
        e = ev.params[n]
        rel = f" ({100 * e.rel_error:.2f}%)" if np.isfinite(e.rel_error) else ""
        rows.append(
            (n, f"{e.calibrated:.5f}", f"{e.true:.5f}", f"{e.abs_error:+.5f}{rel}", f"{e.std:.5f}")
        )
    rows.append(
        (
            "RMS / px",
            f"{ev.rms_px:.4f}",
            f"{ev.truth_rms_px:.4f}",
            f"{ev.rms_px - ev.truth_rms_px:+.4f}",
            "",
        )
    )
    if ev.holdout_rms_px is not None:
        rows.append(
            (f"hold-out RMS / px ({ev.holdout_view})", f"{ev.holdout_rms_px:.4f}", "", "", "")
        )
    return rows


def format_table1(ev: Evaluation, paper: dict[str, dict[str, Any]] | None = None) -> str:
    """Plain-text Table 1 (for benchmarks and logs); ``paper`` adds the seed's own errors."""
    head = ("", "calibrated", "true", "error", "std")
    rows = [head, *table1_rows(ev)]
    if paper is not None:
        key = ["fx", "fy", "cx", "cy", "alpha_deg", "k1", "k2", None, None, "rms_px"]
        rows = [(*head, "paper error")] + [
            (*r, str(paper.get("error", {}).get(k, "")) if k else "")
            for r, k in zip(rows[1:], key + [None] * len(rows), strict=False)
        ]
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = [f"{ev.method}"]
    lines += ["  ".join(c.rjust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    return "\n".join(lines)
