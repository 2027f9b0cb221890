"""Input checks and result assembly shared by the calibration methods."""

from __future__ import annotations

import itertools
import logging
from typing import Any

import numpy as np
from numpy.typing import NDArray

from boresim.calib.camera import tolerances as tol
from boresim.calib.camera.homography import homography_dlt, normal_spread_deg
from boresim.calib.camera.model import (
    BundleSolution,
    CalibrationFlags,
    camera_from_vector,
    pose_matrix,
    rms,
)
from boresim.calib.camera.observations import Observations
from boresim.calib.camera.result import CalibrationResult

Array = NDArray[np.float64]
log = logging.getLogger(__name__)


def _is_line(P: Array) -> bool:
    """True when the points (N, 2 or 3) are collinear (or all one point)."""
    if len(P) < 3:
        return True
    sv = np.linalg.svd(P - P.mean(axis=0), compute_uv=False)
    return bool(sv[0] == 0 or sv[1] < tol.COLLINEAR_RTOL * sv[0])


def image_coverage(obs: Observations) -> float:
    """Share of the image covered by the convex hull of all views' image points."""
    import cv2

    pts = np.concatenate([q for q in obs.image_points if len(q)] or [np.zeros((0, 2))])
    if len(pts) < 3:
        return 0.0
    hull = cv2.convexHull(pts.astype(np.float32))
    w, h = obs.image_size
    return float(cv2.contourArea(hull)) / float(w * h)


def board_tilts_deg(obs: Observations) -> list[float]:
    """Tilt of each view's board plane to the image plane, from its homography and a
    nominal camera (focal = image diagonal): enough to tell fronto-parallel from tilted."""
    w, h = obs.image_size
    f0 = float(np.hypot(w, h))
    K0 = np.array([[f0, 0.0, (w - 1) / 2], [0.0, f0, (h - 1) / 2], [0.0, 0.0, 1.0]])
    out = []
    for X, q in zip(obs.object_points, obs.image_points, strict=True):
        H = homography_dlt(X[:, :2], q)
        n = np.linalg.inv(K0) @ H
        r3 = np.cross(n[:, 0], n[:, 1])
        out.append(float(np.degrees(np.arccos(min(1.0, abs(r3[2]) / np.linalg.norm(r3))))))
    return out


def degeneracy(
    obs: Observations,
    method: str,
    *,
    homographies: list[Array] | None = None,
    min_spread_deg: float = tol.MIN_NORMAL_SPREAD_DEG,
) -> str | None:
    """Why the (cleaned) views cannot calibrate a camera with ``method`` (``zhang``,
    ``opencv``: board normals spread < ``min_spread_deg``; ``tsai``: fronto-parallel
    boards; all: too small a share of the image covered), or None. A degenerate set gives
    a failure, never a number. ``homographies``: the views' plane-to-image homographies,
    when the caller has them already.
    """
    cov = image_coverage(obs)
    if cov < tol.MIN_IMAGE_COVERAGE:
        return (
            f"degenerate views: the points cover {100 * cov:.2f}% of the image "
            f"(< {100 * tol.MIN_IMAGE_COVERAGE:g}%); principal point and distortion are "
            "not determined"
        )
    if not obs.is_planar:
        return None
    if method in ("zhang", "opencv") and obs.n_views >= 2:
        Hs = homographies or [
            homography_dlt(X[:, :2], q)
            for X, q in zip(obs.object_points, obs.image_points, strict=True)
        ]
        spread = normal_spread_deg(Hs, obs.image_size)
        if spread < min_spread_deg:
            return (
                f"degenerate poses: board planes are (nearly) parallel "
                f"(normal spread {spread:.2f}° < {min_spread_deg}°)"
            )
    if method == "tsai":
        tilt = max(board_tilts_deg(obs), default=0.0)
        if tilt < tol.MIN_BOARD_TILT_DEG:
            return (
                f"degenerate poses: every board is (nearly) fronto-parallel (largest tilt "
                f"{tilt:.2f}° < {tol.MIN_BOARD_TILT_DEG}°); Tsai's focal length and "
                "distance are inseparable"
            )
    return None


def dropped(notes: list[str]) -> str:
    """`` (view X dropped: why; +N more)`` for a failure's reason, or ``""``."""
    drops = [n for n in notes if "dropped" in n]
    if not drops:
        return ""
    more = f"; +{len(drops) - 1} more" if len(drops) > 1 else ""
    return f" ({drops[0]}{more})"


def clean_observations(obs: Observations) -> tuple[Observations, list[str]]:
    """Drop views with non-finite or too few points; return the rest and notes on drops."""
    keep: list[int] = []
    notes: list[str] = []
    for i, (X, q) in enumerate(zip(obs.object_points, obs.image_points, strict=True)):
        ok = np.all(np.isfinite(X), axis=1) & np.all(np.isfinite(q), axis=1)
        if X.shape[0] != q.shape[0]:
            notes.append(f"view {obs.view_ids[i]}: {len(X)} target points but {len(q)} pixels")
            continue
        if ok.sum() < tol.MIN_POINTS_PER_VIEW:
            notes.append(
                f"view {obs.view_ids[i]} dropped: {int(ok.sum())} usable points "
                f"(< {tol.MIN_POINTS_PER_VIEW})"
            )
            continue
        line = "target" if _is_line(X[ok]) else "image" if _is_line(q[ok]) else None
        if line:
            notes.append(
                f"view {obs.view_ids[i]} dropped: its {line} points lie on a line "
                "(no plane to calibrate from)"
            )
            continue
        keep.append(i)
    if len(keep) == obs.n_views and all(
        np.all(np.isfinite(q)) and np.all(np.isfinite(X))
        for X, q in zip(obs.object_points, obs.image_points, strict=True)
    ):
        return obs, notes
    objs, imgs = [], []
    for i in keep:
        ok = np.all(np.isfinite(obs.object_points[i]), axis=1) & np.all(
            np.isfinite(obs.image_points[i]), axis=1
        )
        objs.append(obs.object_points[i][ok])
        imgs.append(obs.image_points[i][ok])
    for n in notes:
        log.warning(n)
    return (
        Observations(obs.image_size, objs, imgs, [obs.view_ids[i] for i in keep], obs.source),
        notes,
    )


def assemble(
    method: str,
    obs: Observations,
    sol: BundleSolution,
    flags: CalibrationFlags,
    options: dict[str, Any],
    notes: list[str],
    info: dict[str, Any] | None = None,
) -> CalibrationResult:
    """A :class:`CalibrationResult` from a bundle solution."""
    camera = camera_from_vector(obs.image_size, sol.intrinsics)
    C = sol.intrinsic_covariance()
    res = sol.residuals
    counts = np.cumsum([0] + [len(q) for q in obs.image_points])
    per_view = np.array([rms(res[a:b]) for a, b in itertools.pairwise(counts)])
    return CalibrationResult(
        method=method,
        camera=camera,
        T_cam_target=[pose_matrix(p) for p in sol.poses],
        std=np.sqrt(np.clip(np.diag(C), 0.0, None)),
        covariance=C,
        pose_std=sol.pose_std(),
        rms_px=rms(res),
        rms_per_view_px=per_view,
        sigma_px=sol.sigma_px,
        dof=sol.dof,
        free=sol.free_intr.copy(),
        observations=obs,
        flags=flags,
        options=options,
        notes=notes,
        info={"n_evaluations": sol.n_iterations, "optimizer": sol.message, **(info or {})},
    )
