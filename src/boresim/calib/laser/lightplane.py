"""Light-plane calibration by cross-ratio invariance on the 3D step target (Shao 2018 §3.3).

Chain, per view of the step target (geometry in :mod:`boresim.geometry.targets`: rows of
collinear feature points at known spacing, one row per step face):

1. Undistort the feature points and the stripe centres with the calibrated camera (the cross
   ratio is a projective invariant; lens distortion is not projective).
2. For each row: fit the image line of its feature points; fit the stripe's image line on
   that step face (stripe points near the row line); their intersection is the image ``c``
   of the control point.
3. Shao 2018 Eq. 5: the cross ratio of three feature points and ``c`` on the image line equals
   that of the points in space, which gives ``c``'s position ``s`` along the row in the
   target frame. With more than three points the 1D projective map (image line → row) is
   fitted by least squares (:func:`line_homography`; exactly Eq. 5 for three points).
4. Control point in the target frame ``X_0 + s·e_row``, in the camera frame through the
   view's pose ``T_cam_target`` (given, or solved from all feature points of the view with
   the calibrated intrinsics, :func:`boresim.calib.camera.solve_pose`).
5. Least-squares plane through the control points of all views (SVD); collinear points
   (one view only: the rows of a step target are parallel and coplanar, so their crossings
   with any plane lie on one line) are a failure with the reason.


The plane fit and its covariance: :mod:`boresim.calib.laser.plane`; the cross ratio:
:mod:`boresim.calib.laser.crossratio`; Shao 2018 Table 2: :mod:`boresim.calib.laser.table2`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from boresim.calib.laser import tolerances as tol
from boresim.calib.laser.crossratio import apply_line_homography, line_homography
from boresim.calib.laser.plane import LightPlaneFailure, PlaneFit, fit_plane
from boresim.camera import CameraModel, undistort_normalized
from boresim.geom import Plane
from boresim.transforms import apply, invert

Array = NDArray[np.float64]


@dataclass
class StepTargetView:
    """One view of the step target with the laser stripe on it.

    Attributes
    ----------
    rows_object_mm : list of (n_j, 3) float64 — feature points of each row, target frame, mm,
        in order along the row (Shao 2018: 4 points at 4 mm).
    rows_image_px : list of (n_j, 2) float64 — their pixels, (0, 0) = centre of the
        top-left pixel.
    stripe_px : (M, 2) float64 — stripe centre pixels in this view (any order).
    T_cam_target : (4, 4) pose, or None to solve it from the feature points.
    view_id : str.
    """

    rows_object_mm: list[Array]
    rows_image_px: list[Array]
    stripe_px: Array
    T_cam_target: Array | None = None
    view_id: str = ""


@dataclass
class ControlPoints:
    """Control points (stripe ∩ feature rows) of one or more views.

    Attributes
    ----------
    target_mm : (N, 3) float64 — in the target frame of their view.
    cam_mm : (N, 3) float64 — in the camera frame.
    s_mm : (N,) float64 — position along the row from its first point (mm).
    image_xy : (N, 2) float64 — the crossing ``c`` in undistorted normalised coordinates.
    view : (N,) int — view index. row : (N,) int — row index in its view.
    T_cam_target : list of (4, 4) — the pose used for each view.
    notes : rows skipped and why.
    """

    target_mm: Array
    cam_mm: Array
    s_mm: Array
    image_xy: Array
    view: NDArray[np.int64]
    row: NDArray[np.int64]
    T_cam_target: list[Array]
    notes: list[str] = field(default_factory=list)


def fit_line_2d(p: Array) -> tuple[Array, Array]:
    """TLS line through (N, 2) points: (centroid, unit direction)."""
    c = p.mean(axis=0)
    _, _, Vt = np.linalg.svd(p - c, full_matrices=False)
    return c, Vt[0]


def _intersect_lines(c1: Array, d1: Array, c2: Array, d2: Array) -> Array | None:
    A = np.stack([d1, -d2], axis=1)
    if abs(np.linalg.det(A)) < 1e-12:
        return None
    t = np.linalg.solve(A, c2 - c1)
    return np.asarray(c1 + t[0] * d1)


def robust_line(p: Array, inlier: float) -> tuple[Array, Array, int] | None:
    """Consensus line through (N, 2) points with outliers: (centroid, direction, inliers).

    Deterministic RANSAC (pairs of points half the set apart, in their order along the
    principal axis) with inlier distance ``inlier``, then total least squares on the
    inliers and one 3.5·MAD pass. None when fewer than ``MIN_FACE_STRIPE_POINTS`` agree.
    """
    n_min = tol.MIN_FACE_STRIPE_POINTS
    if len(p) < n_min:
        return None
    c0, d0 = fit_line_2d(p)
    p = p[np.argsort((p - c0) @ d0)]
    n = len(p)
    best, best_n = None, 0
    for i in range(0, max(1, n - n // 2), max(1, n // 40)):
        j = min(n - 1, i + max(1, n // 2))
        dd = p[j] - p[i]
        nn = float(np.hypot(*dd))
        if nn == 0:
            continue
        nrm = np.array([-dd[1], dd[0]]) / nn
        k = int((np.abs((p - p[i]) @ nrm) <= inlier).sum())
        if k > best_n:
            best, best_n = (p[i], nrm), k
    if best is None or best_n < n_min:
        return None
    keep = np.abs((p - best[0]) @ best[1]) <= inlier
    c, d = fit_line_2d(p[keep])
    r = (p[keep] - c) @ np.array([-d[1], d[0]])
    mad = 1.4826 * np.median(np.abs(r - np.median(r)))
    if mad > 0:
        k2 = np.abs(r - np.median(r)) <= 3.5 * mad
        if k2.sum() >= n_min:
            c, d = fit_line_2d(p[keep][k2])
            return c, d, int(k2.sum())
    return c, d, int(keep.sum())


def normalized_points(camera: CameraModel, q_px: Array) -> Array:
    """Undistorted normalised image coordinates (N, 2) of pixels ``q_px`` (N, 2)."""
    return undistort_normalized(camera.pixels_to_normalized(q_px), camera.dist)


def target_pose(camera: CameraModel, object_mm: ArrayLike, image_px: ArrayLike) -> Array:
    """``T_cam_target`` (4, 4) from feature points with fixed intrinsics (ML, LM).

    The feature points of a step target are coplanar although not on z = 0 (every row lies
    on the plane through the step edges), which makes the 3D DLT start of
    :func:`boresim.calib.camera.solve_pose` degenerate: coplanar points are first mapped to a frame
    whose z = 0 plane holds them, solved as a planar target, and mapped back.
    """
    from boresim.calib.camera.holdout import solve_pose

    X = np.asarray(object_mm, dtype=np.float64)
    q = np.asarray(image_px, dtype=np.float64)
    c = X.mean(axis=0)
    _, s, Vt = np.linalg.svd(X - c, full_matrices=False)
    if s[2] > 1e-9 * s[0]:
        return solve_pose(camera, X, q)[0]
    R_target_F = np.stack([Vt[0], Vt[1], np.cross(Vt[0], Vt[1])], axis=1)
    T_target_F = np.eye(4)
    T_target_F[:3, :3] = R_target_F
    T_target_F[:3, 3] = c
    X_F = apply(invert(T_target_F), X)
    X_F[:, 2] = 0.0
    T_cam_F, _ = solve_pose(camera, X_F, q)
    return np.asarray(T_cam_F @ invert(T_target_F))


def control_points(
    views: Sequence[StepTargetView],
    camera: CameraModel,
    *,
    face_half_width: float = 0.35,
) -> ControlPoints | LightPlaneFailure:
    """Control points of every row of every view (Shao 2018 §3.3, Eq. 5).

    Parameters
    ----------
    views : the step-target views.
    camera : calibrated intrinsics (undistortion and pose).
    face_half_width : stripe points within this fraction of the image distance between
        neighbouring row lines are taken as lying on the row's face (the stripe jumps at the
        step walls, Shao 2018 Fig. 4b). One-row views need ``StepTargetView`` stripe points
        of that face only.

    Returns
    -------
    :class:`ControlPoints`, or a falsy :class:`LightPlaneFailure` when no row gives one.
    """
    tgt, cam, ss, img, vw, rw = [], [], [], [], [], []
    poses: list[Array] = []
    notes: list[str] = []
    for vi, view in enumerate(views):
        name = view.view_id or f"view {vi}"
        rows_X = [np.asarray(X, dtype=np.float64) for X in view.rows_object_mm]
        rows_q = [np.asarray(q, dtype=np.float64) for q in view.rows_image_px]
        if view.T_cam_target is not None:
            T = np.asarray(view.T_cam_target, dtype=np.float64)
        else:
            X_all, q_all = np.concatenate(rows_X), np.concatenate(rows_q)
            ok = np.all(np.isfinite(q_all), axis=1)
            if ok.sum() < 6:
                notes.append(f"{name}: {int(ok.sum())} feature points, a pose needs 6")
                poses.append(np.full((4, 4), np.nan))
                continue
            T = target_pose(camera, X_all[ok], q_all[ok])
        poses.append(T)
        stripe = np.asarray(view.stripe_px, dtype=np.float64).reshape(-1, 2)
        stripe = stripe[np.all(np.isfinite(stripe), axis=1)]
        if len(stripe) < tol.MIN_FACE_STRIPE_POINTS:
            notes.append(f"{name}: {len(stripe)} stripe points")
            continue
        st_xy = normalized_points(camera, stripe)
        lines: list[tuple[Array, Array, Array, Array] | None] = []
        for X, q in zip(rows_X, rows_q, strict=True):
            ok = np.all(np.isfinite(q), axis=1)
            if ok.sum() < tol.MIN_ROW_POINTS:
                lines.append(None)
                continue
            xy = normalized_points(camera, q[ok])
            c, d = fit_line_2d(xy)
            lines.append((c, d, xy, X[ok]))
        for ri, ln in enumerate(lines):
            if ln is None:
                notes.append(f"{name} row {ri}: fewer than {tol.MIN_ROW_POINTS} feature points")
                continue
            c, d, xy, X = ln
            nrm = np.array([-d[1], d[0]])
            gaps = [
                abs(float((other[0] - c) @ nrm))
                for oi, other in enumerate(lines)
                if other is not None and oi != ri
            ]
            half = face_half_width * min(gaps) if gaps else np.inf
            dist = (st_xy - c) @ nrm
            on_face = np.abs(dist) <= half
            if on_face.sum() < tol.MIN_FACE_STRIPE_POINTS:
                notes.append(f"{name} row {ri}: {int(on_face.sum())} stripe points on its face")
                continue
            pts = st_xy[on_face]
            # the face's extent along the row: its points ± one row length (a face runs
            # past its first and last feature points; Shao 2018 Fig. 4)
            t_pts = (pts - c) @ d
            t_xy = (xy - c) @ d
            span = float(np.ptp(t_xy))
            pts = pts[(t_pts >= t_xy.min() - span) & (t_pts <= t_xy.max() + span)]
            fitted = robust_line(pts, tol.FACE_STRIPE_INLIER_PX / float(camera.K[0, 0]))
            if fitted is None:
                notes.append(f"{name} row {ri}: {len(pts)} stripe points on its face")
                continue
            sc, sd, _ = fitted
            gamma = math.degrees(math.asin(min(1.0, abs(float(d[0] * sd[1] - d[1] * sd[0])))))
            if gamma < tol.MIN_CROSSING_ANGLE_DEG:
                notes.append(
                    f"{name} row {ri}: stripe at {gamma:.1f}° to the row "
                    f"(< {tol.MIN_CROSSING_ANGLE_DEG}°), no crossing"
                )
                continue
            cpt = _intersect_lines(c, d, sc, sd)
            if cpt is None:
                notes.append(f"{name} row {ri}: stripe parallel to the row")
                continue
            e_row = X[-1] - X[0]
            e_row = e_row / np.linalg.norm(e_row)
            s_feat = (X - X[0]) @ e_row
            t_feat = (xy - c) @ d
            t_c = float((cpt - c) @ d)
            h = line_homography(t_feat, s_feat)
            s_c = float(apply_line_homography(h, t_c))
            P = X[0] + s_c * e_row
            tgt.append(P)
            cam.append(apply(T, P[None])[0])
            ss.append(s_c)
            img.append(cpt)
            vw.append(vi)
            rw.append(ri)
    if not tgt:
        return LightPlaneFailure(
            "no control point: " + ("; ".join(notes) if notes else "no views"), {"notes": notes}
        )
    return ControlPoints(
        np.array(tgt),
        np.array(cam),
        np.array(ss),
        np.array(img),
        np.array(vw, dtype=np.int64),
        np.array(rw, dtype=np.int64),
        poses,
        notes,
    )


@dataclass
class LightPlaneResult:
    """A calibrated light plane (camera frame) with what produced it.

    Attributes
    ----------
    plane : ``n·X = d`` in the camera frame (mm), d ≥ 0.
    fit : the :class:`PlaneFit` (covariance σ̂²(JᵀJ)⁻¹, residuals).
    control : the :class:`ControlPoints` used.
    camera : the intrinsics used.
    notes : warnings.
    """

    plane: Plane
    fit: PlaneFit
    control: ControlPoints
    camera: CameraModel
    notes: list[str] = field(default_factory=list)

    def __bool__(self) -> bool:
        return True

    def to_dict(self) -> dict[str, Any]:
        return {
            "ok": True,
            "method": "cross_ratio",
            "plane_cam": self.plane.as_list(),
            "plane_convention": "n·X = d, n unit, d >= 0 mm, camera frame",
            "covariance_alpha_beta_d": self.fit.covariance.tolist(),
            "angle_std_mrad": 1e3 * self.fit.angle_std_rad,
            "offset_std_um": 1e3 * self.fit.offset_std_mm,
            "sigma_mm": self.fit.sigma_mm,
            "n_control_points": len(self.fit.points),
            "control_points_cam_mm": self.control.cam_mm.tolist(),
            "notes": list(self.notes),
        }


LightPlane = LightPlaneResult | LightPlaneFailure


def calibrate_light_plane(
    views: Sequence[StepTargetView], camera: CameraModel, **options: Any
) -> LightPlane:
    """Light plane from step-target views: control points (Eq. 5) + least-squares plane.

    Returns a :class:`LightPlaneResult`, or a falsy :class:`LightPlaneFailure` (no control
    points, fewer than ``MIN_CONTROL_POINTS``, or collinear ones) with the reason.
    """
    cp = control_points(views, camera, **options)
    if not isinstance(cp, ControlPoints):
        return cp
    fit = fit_plane(cp.cam_mm)
    if not isinstance(fit, PlaneFit):
        return fit
    if len(cp.cam_mm) < tol.MIN_CONTROL_POINTS:
        return LightPlaneFailure(
            f"{len(cp.cam_mm)} control points (< {tol.MIN_CONTROL_POINTS}): add target poses",
            {"notes": cp.notes},
        )
    return LightPlaneResult(fit.plane, fit, cp, camera, list(cp.notes))


def triangulate(camera: CameraModel, plane: Plane, q_px: ArrayLike) -> Array:
    """(N, 3) points (camera frame, mm) where the rays through pixels ``q_px`` meet ``plane``."""
    return plane.intersect_rays(camera.rays(np.asarray(q_px, dtype=np.float64)))
