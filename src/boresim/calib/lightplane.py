"""Light-plane calibration by cross-ratio invariance on the 3D step target (seed 1 §3.3).

Chain, per view of the step target (geometry in :mod:`boresim.geometry.targets`: rows of
collinear feature points at known spacing, one row per step face):

1. Undistort the feature points and the stripe centres with the calibrated camera (the cross
   ratio is a projective invariant; lens distortion is not projective).
2. For each row: fit the image line of its feature points; fit the stripe's image line on
   that step face (stripe points near the row line); their intersection is the image ``c``
   of the control point.
3. Seed 1 Eq. 5: the cross ratio of three feature points and ``c`` on the image line equals
   that of the points in space, which gives ``c``'s position ``s`` along the row in the
   target frame. With more than three points the 1D projective map (image line → row) is
   fitted by least squares (:func:`line_homography`; exactly Eq. 5 for three points).
4. Control point in the target frame ``X_0 + s·e_row``, in the camera frame through the
   view's pose ``T_cam_target`` (given, or solved from all feature points of the view with
   the calibrated intrinsics, :func:`boresim.calib.solve_pose`).
5. Least-squares plane through the control points of all views (SVD); collinear points
   (one view only: the rows of a step target are parallel and coplanar, so their crossings
   with any plane lie on one line) are a failure with the reason.

Plane convention: ``n·X = d`` in the camera frame, n unit, d ≥ 0 (mm). Its covariance is
``σ̂²(JᵀJ)⁻¹`` of (α, β, d), α and β the small rotations of n about two axes orthogonal
to it (rad), σ̂² the residual variance of the control points along n.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from boresim.calib import laser_tolerances as tol
from boresim.calib.failure import Failure
from boresim.camera import CameraModel, undistort_normalized
from boresim.geom import Plane
from boresim.transforms import apply, invert

Array = NDArray[np.float64]
log = logging.getLogger(__name__)


# --------------------------------------------------------------------------- planes


def plane_angle_rad(a: Plane, b: Plane) -> float:
    """Angle between two planes' normals (rad), sign-insensitive; compare as angles."""
    c = abs(float(a.n @ b.n))
    s = float(np.linalg.norm(np.cross(a.n, b.n)))
    return math.atan2(s, c)


def plane_offset_error_mm(est: Plane, true: Plane) -> float:
    """``d_est − d_true`` (mm) with the estimated normal turned to agree with the true one."""
    sgn = 1.0 if float(est.n @ true.n) >= 0 else -1.0
    return sgn * est.d - true.d


def _tangent_basis(n: Array) -> tuple[Array, Array]:
    a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(n, a)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(n, e1)


def plane_jacobian(points: ArrayLike, plane: Plane) -> Array:
    """(N, 3) Jacobian of the residuals ``n·X_i − d`` wrt (α, β, d) at ``plane``.

    α, β rotate n towards the tangent axes e1, e2 (:func:`plane_covariance` order).
    """
    X = np.asarray(points, dtype=np.float64)
    e1, e2 = _tangent_basis(plane.n)
    return np.stack([X @ e1, X @ e2, -np.ones(len(X))], axis=1)


def plane_covariance(points: ArrayLike, plane: Plane, sigma_mm: float) -> Array:
    """(3, 3) ``σ²(JᵀJ)⁻¹`` of (α [rad], β [rad], d [mm]) for iid point noise σ along n."""
    J = plane_jacobian(points, plane)
    return np.asarray(float(sigma_mm) ** 2 * np.linalg.inv(J.T @ J), dtype=np.float64)


@dataclass
class PlaneFit:
    """A least-squares plane with its uncertainty.

    Attributes
    ----------
    plane : the plane (camera frame, d ≥ 0).
    covariance : (3, 3) σ̂²(JᵀJ)⁻¹ of (α, β [rad], d [mm]) (:func:`plane_jacobian`).
    sigma_mm : σ̂, residual std of the points along n (dof N − 3).
    residuals_mm : (N,) signed distances of the points.
    points : (N, 3) the points fitted (mm).
    singular_values : (3,) of the centred points (planarity and degeneracy diagnostics).
    """

    plane: Plane
    covariance: Array
    sigma_mm: float
    residuals_mm: Array
    points: Array
    singular_values: Array

    def __bool__(self) -> bool:
        return True

    @property
    def angle_std_rad(self) -> float:
        """RMS angle error of the normal predicted by the covariance: √(σ_α² + σ_β²)."""
        return float(math.sqrt(self.covariance[0, 0] + self.covariance[1, 1]))

    @property
    def offset_std_mm(self) -> float:
        return float(math.sqrt(self.covariance[2, 2]))


class LightPlaneFailure(Failure):
    """A light-plane step that could not be done. Falsy; ``reason`` says why in one line."""


def fit_plane(points: ArrayLike) -> PlaneFit | LightPlaneFailure:
    """Total-least-squares plane through (N, 3) points (mm), with σ̂²(JᵀJ)⁻¹.

    Fails (falsy, with the reason) for fewer than 3 finite points or collinear points
    (second singular value of the centred cloud below ``PLANE_COLLINEAR_RTOL`` of the first).
    """
    X = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    X = X[np.all(np.isfinite(X), axis=1)]
    if len(X) < 3:
        return LightPlaneFailure(f"{len(X)} control points: a plane needs at least 3")
    c = X.mean(axis=0)
    _, s, Vt = np.linalg.svd(X - c, full_matrices=False)
    if s[0] == 0 or s[1] < tol.PLANE_COLLINEAR_RTOL * s[0]:
        return LightPlaneFailure(
            f"the {len(X)} control points are collinear (singular values "
            f"{s[0]:.3g}, {s[1]:.3g} mm; ratio {s[1] / max(s[0], 1e-300):.2g} < "
            f"{tol.PLANE_COLLINEAR_RTOL}): use several target poses",
            {"singular_values": s.tolist()},
        )
    n = Vt[2]
    plane = Plane(n, float(n @ c)).canonical()
    r = plane.distance(X)
    dof = len(X) - 3
    sigma = float(math.sqrt(r @ r / dof)) if dof > 0 else float("nan")
    cov = plane_covariance(X, plane, sigma) if dof > 0 else np.full((3, 3), np.nan)
    return PlaneFit(plane, cov, sigma, r, X, s)


# --------------------------------------------------------------------------- cross ratio


def cross_ratio(a: float, b: float, c: float, d: float) -> float:
    """Seed 1 Eq. 5 on a line: ``(|ac|/|bc|) / (|ad|/|bd|)`` with signed coordinates.

    Written for four collinear points by their coordinates along the line; ``c`` is the
    stripe crossing, ``a, b, d`` feature points (``d_{i,j1}, d_{i,j2}, d_{i,j3}``).
    """
    return ((c - a) / (c - b)) / ((d - a) / (d - b))


def position_from_cross_ratio(t_abd: ArrayLike, s_abd: ArrayLike, t_c: float) -> float:
    """Seed 1 Eq. 5 solved for the crossing: its position along the row in space.

    Parameters
    ----------
    t_abd : (3,) coordinates of the feature points a, b, d along the image line.
    s_abd : (3,) their positions along the row in space (mm).
    t_c : the crossing's image coordinate.

    Returns
    -------
    s_c : position (mm) with ``CR(s_a, s_b, s_c, s_d) = CR(t_a, t_b, t_c, t_d)``.
    """
    ta, tb, td = (float(x) for x in np.asarray(t_abd, dtype=np.float64))
    sa, sb, sd = (float(x) for x in np.asarray(s_abd, dtype=np.float64))
    k = cross_ratio(ta, tb, t_c, td) * (sd - sa) / (sd - sb)
    # (s_c − s_a)/(s_c − s_b) = k  →  s_c = (s_a − k s_b)/(1 − k)
    return (sa - k * sb) / (1.0 - k)


def line_homography(t: ArrayLike, s: ArrayLike) -> Array:
    """1D projective map ``s = (h0·t + h1)/(h2·t + 1)`` fitted to ≥ 3 pairs (t_j, s_j).

    Linear least squares on ``h0 t + h1 − h2 t s = s`` (coordinates centred and scaled for
    conditioning). With three pairs it is exact, so it reproduces Eq. 5.

    Returns
    -------
    (3,) float64 — (h0, h1, h2) in the original units.
    """
    t = np.asarray(t, dtype=np.float64)
    s = np.asarray(s, dtype=np.float64)
    tm, ts = t.mean(), max(float(np.std(t)), 1e-300)
    sm, ss = s.mean(), max(float(np.std(s)), 1e-300)
    tn, sn = (t - tm) / ts, (s - sm) / ss
    A = np.stack([tn, np.ones_like(tn), -tn * sn], axis=1)
    h = np.linalg.lstsq(A, sn, rcond=None)[0]
    # s = sm + ss·(h0 tn + h1)/(h2 tn + 1) with tn = (t − tm)/ts: back to original units.
    a0, a1, a2 = h
    # numerator and denominator in t: N(t) = a0 (t − tm)/ts + a1, D(t) = a2 (t − tm)/ts + 1
    Dn = np.array([a2 / ts, 1.0 - a2 * tm / ts])
    Nn = np.array([a0 / ts, a1 - a0 * tm / ts])
    num = ss * Nn + sm * Dn
    return np.array([num[0], num[1], Dn[0]]) / Dn[1]


def apply_line_homography(h: ArrayLike, t: ArrayLike) -> Array:
    hh = np.asarray(h, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    return np.asarray((hh[0] * t + hh[1]) / (hh[2] * t + 1.0))


# --------------------------------------------------------------------------- control points


@dataclass
class StepTargetView:
    """One view of the step target with the laser stripe on it.

    Attributes
    ----------
    rows_object_mm : list of (n_j, 3) float64 — feature points of each row, target frame, mm,
        in order along the row (seed 1: 4 points at 4 mm).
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


def _fit_line_2d(p: Array) -> tuple[Array, Array]:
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


def _robust_line(p: Array, inlier: float) -> tuple[Array, Array, int] | None:
    """Consensus line through (N, 2) points with outliers: (centroid, direction, inliers).

    Deterministic RANSAC (pairs of points half the set apart, in their order along the
    principal axis) with inlier distance ``inlier``, then total least squares on the
    inliers and one 3.5·MAD pass. None when fewer than ``MIN_FACE_STRIPE_POINTS`` agree.
    """
    n_min = tol.MIN_FACE_STRIPE_POINTS
    if len(p) < n_min:
        return None
    c0, d0 = _fit_line_2d(p)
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
    c, d = _fit_line_2d(p[keep])
    r = (p[keep] - c) @ np.array([-d[1], d[0]])
    mad = 1.4826 * np.median(np.abs(r - np.median(r)))
    if mad > 0:
        k2 = np.abs(r - np.median(r)) <= 3.5 * mad
        if k2.sum() >= n_min:
            c, d = _fit_line_2d(p[keep][k2])
            return c, d, int(k2.sum())
    return c, d, int(keep.sum())


def _normalized(camera: CameraModel, q_px: Array) -> Array:
    return undistort_normalized(camera.pixels_to_normalized(q_px), camera.dist)


def target_pose(camera: CameraModel, object_mm: ArrayLike, image_px: ArrayLike) -> Array:
    """``T_cam_target`` (4, 4) from feature points with fixed intrinsics (ML, LM).

    The feature points of a step target are coplanar although not on z = 0 (every row lies
    on the plane through the step edges), which makes the 3D DLT start of
    :func:`boresim.calib.solve_pose` degenerate: coplanar points are first mapped to a frame
    whose z = 0 plane holds them, solved as a planar target, and mapped back.
    """
    from boresim.calib.holdout import solve_pose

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
    """Control points of every row of every view (seed 1 §3.3, Eq. 5).

    Parameters
    ----------
    views : the step-target views.
    camera : calibrated intrinsics (undistortion and pose).
    face_half_width : stripe points within this fraction of the image distance between
        neighbouring row lines are taken as lying on the row's face (the stripe jumps at the
        step walls, seed 1 Fig. 4b). One-row views need ``StepTargetView`` stripe points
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
        st_xy = _normalized(camera, stripe)
        lines: list[tuple[Array, Array, Array, Array] | None] = []
        for X, q in zip(rows_X, rows_q, strict=True):
            ok = np.all(np.isfinite(q), axis=1)
            if ok.sum() < tol.MIN_ROW_POINTS:
                lines.append(None)
                continue
            xy = _normalized(camera, q[ok])
            c, d = _fit_line_2d(xy)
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
            # past its first and last feature points; seed 1 Fig. 4)
            t_pts = (pts - c) @ d
            t_xy = (xy - c) @ d
            span = float(np.ptp(t_xy))
            pts = pts[(t_pts >= t_xy.min() - span) & (t_pts <= t_xy.max() + span)]
            fitted = _robust_line(pts, tol.FACE_STRIPE_INLIER_PX / float(camera.K[0, 0]))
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


# --------------------------------------------------------------------------- synthesis


def step_target_rows(
    n_steps: int, n_points: int, spacing_mm: float, step_depth_mm: float, step_height_mm: float
) -> list[Array]:
    """Feature rows of the step target (target frame, mm), as
    :func:`boresim.geometry.targets.step_target_points` lays them out: row k at
    ``y = k·step_depth``, ``z = −k·step_height``, points at ``x = j·spacing``."""
    rows = []
    for k in range(n_steps):
        j = np.arange(n_points, dtype=np.float64)
        rows.append(
            np.stack(
                [
                    j * spacing_mm,
                    np.full(n_points, k * step_depth_mm),
                    np.full(n_points, -k * step_height_mm),
                ],
                axis=1,
            )
        )
    return rows


def synthesize_step_views(
    camera: CameraModel,
    plane: Plane,
    rows_object_mm: Sequence[Array],
    T_cam_target: Sequence[ArrayLike],
    *,
    face_y_mm: Sequence[tuple[float, float]],
    sigma_feature_px: float,
    sigma_stripe_px: float,
    rng: np.random.Generator,
    stripe_step_px: float = 1.0,
    give_pose: bool = False,
) -> tuple[list[StepTargetView], list[Array]]:
    """Views of the step target lit by ``plane``, with Gaussian pixel noise.

    The stripe on face k is the line ``plane ∩ {z = row_z_k}`` (target frame) clipped to
    ``face_y_mm[k]``, sampled every ``stripe_step_px`` pixels along its image and given
    iid noise ``sigma_stripe_px`` on each axis; feature pixels get ``sigma_feature_px``.

    Returns
    -------
    views : list of :class:`StepTargetView` (pose left None unless ``give_pose``).
    true_control_mm : list of (n_rows, 3) — exact control points (target frame; NaN where
        the plane misses a row).
    """
    views, truths = [], []
    for vi, T in enumerate(T_cam_target):
        T = np.asarray(T, dtype=np.float64)
        T_t_c = invert(T)
        pl_t = plane.transformed(T_t_c, "target")  # plane in the target frame
        rows_q, stripe, true_cp = [], [], []
        for k, X in enumerate(rows_object_mm):
            q = camera.project(apply(T, X))
            rows_q.append(q + sigma_feature_px * rng.standard_normal(q.shape))
            z_k = float(X[0, 2])
            # exact crossing with the row line X0 + s e
            e = (X[-1] - X[0]) / np.linalg.norm(X[-1] - X[0])
            den = float(pl_t.n @ e)
            s = (pl_t.d - float(pl_t.n @ X[0])) / den if abs(den) > 1e-12 else np.nan
            true_cp.append(X[0] + s * e)
            # stripe line on the face z = z_k: n_x x + n_y y = d − n_z z_k
            y0, y1 = face_y_mm[k]
            if abs(pl_t.n[0]) < 1e-9:
                continue
            ys = np.linspace(y0, y1, 2)
            xs = (pl_t.d - pl_t.n[2] * z_k - pl_t.n[1] * ys) / pl_t.n[0]
            ends = camera.project(apply(T, np.stack([xs, ys, np.full(2, z_k)], axis=1)))
            n_s = max(2, int(np.linalg.norm(ends[1] - ends[0]) / stripe_step_px))
            ys = np.linspace(y0, y1, n_s)
            xs = (pl_t.d - pl_t.n[2] * z_k - pl_t.n[1] * ys) / pl_t.n[0]
            p = camera.project(apply(T, np.stack([xs, ys, np.full(n_s, z_k)], axis=1)))
            stripe.append(p + sigma_stripe_px * rng.standard_normal(p.shape))
        views.append(
            StepTargetView(
                [np.asarray(X, dtype=np.float64) for X in rows_object_mm],
                rows_q,
                np.concatenate(stripe) if stripe else np.zeros((0, 2)),
                T if give_pose else None,
                f"view{vi:02d}",
            )
        )
        truths.append(np.array(true_cp))
    return views, truths


# --------------------------------------------------------------------------- seed 1 Table 2

#: Seed 1 Table 2: distances between the feature points A..D measured through the calibrated
#: model (standard 4/8/12 mm), mm.
SEED1_TABLE2_MM = {
    "AB": (4.0, 4.037),
    "AC": (8.0, 8.069),
    "AD": (12.0, 12.125),
    "BC": (4.0, 4.103),
    "BD": (8.0, 8.057),
    "CD": (4.0, 4.092),
}


def pairwise_distances(points_mm: ArrayLike, names: str = "ABCD") -> dict[str, float]:
    """Distances (mm) between named points: ``{"AB": |A−B|, "AC": ..., "CD": ...}``."""
    P = np.asarray(points_mm, dtype=np.float64)
    out = {}
    for i in range(len(P)):
        for j in range(i + 1, len(P)):
            out[names[i] + names[j]] = float(np.linalg.norm(P[i] - P[j]))
    return out


def table2_distances(
    camera: CameraModel, plane: Plane, image_px: ArrayLike, names: str = "ABCD"
) -> dict[str, float]:
    """Seed 1 Table 2: feature points lying in the light plane, measured through the
    calibrated model (pixel ray ∩ calibrated plane), then their pairwise distances (mm)."""
    return pairwise_distances(triangulate(camera, plane, image_px), names)


def in_plane_rows(
    views: Sequence[StepTargetView], camera: CameraModel, *, face_half_width: float = 0.35
) -> list[tuple[int, int, Array]]:
    """Rows that lie in the light plane: seed 1 Table 2's check views.

    A row lies in the plane when the stripe on its face runs along it (at less than
    ``MIN_CROSSING_ANGLE_DEG``) and through its feature points (RMS distance ≤
    ``ROW_IN_PLANE_PX``). Such a row gives no control point (no crossing); its feature
    points, measured through the calibrated plane, give Table 2's distances.

    Returns
    -------
    list of (view index, row index, (n, 2) float64 feature pixels of the row).
    """
    out = []
    f = float(camera.K[0, 0])
    for vi, view in enumerate(views):
        stripe = np.asarray(view.stripe_px, dtype=np.float64).reshape(-1, 2)
        stripe = stripe[np.all(np.isfinite(stripe), axis=1)]
        if len(stripe) < tol.MIN_FACE_STRIPE_POINTS:
            continue
        st_xy = _normalized(camera, stripe)
        lines = []
        for q in view.rows_image_px:
            q = np.asarray(q, dtype=np.float64)
            ok = np.all(np.isfinite(q), axis=1)
            lines.append(None if ok.sum() < tol.MIN_ROW_POINTS else (_normalized(camera, q[ok]), q))
        for ri, ln in enumerate(lines):
            if ln is None:
                continue
            xy, q = ln
            c, d = _fit_line_2d(xy)
            nrm = np.array([-d[1], d[0]])
            gaps = [
                abs(float((o[0].mean(axis=0) - c) @ nrm))
                for oi, o in enumerate(lines)
                if o is not None and oi != ri
            ]
            half = face_half_width * min(gaps) if gaps else np.inf
            t = (st_xy - c) @ d
            t_xy = (xy - c) @ d
            span = float(np.ptp(t_xy))
            sel = (np.abs((st_xy - c) @ nrm) <= half) & (t >= t_xy.min() - span)
            sel &= t <= t_xy.max() + span
            fitted = _robust_line(st_xy[sel], tol.FACE_STRIPE_INLIER_PX / f)
            if fitted is None:
                continue
            sc, sd, _ = fitted
            gamma = math.degrees(math.asin(min(1.0, abs(float(d[0] * sd[1] - d[1] * sd[0])))))
            rms_px = f * float(np.sqrt(np.mean(((xy - sc) @ np.array([-sd[1], sd[0]])) ** 2)))
            if gamma < tol.MIN_CROSSING_ANGLE_DEG and rms_px <= tol.ROW_IN_PLANE_PX:
                out.append((vi, ri, q))
    return out


def table2(
    camera: CameraModel,
    plane: Plane,
    rows_px: Sequence[ArrayLike],
    rows_object_mm: Sequence[ArrayLike] | None = None,
    names: str = "ABCD",
) -> dict[str, Any]:
    """Seed 1 Table 2 from in-plane rows (:func:`in_plane_rows`): the distances between
    their feature points measured through the calibrated model, averaged over the rows,
    next to the standard and the paper's measurements.

    ``rows_object_mm`` (each (n, 3), target frame) gives the standard distances; without
    it they are seed 1's 4/8/12 mm.

    Returns
    -------
    dict: ``rows`` (number used), ``distances`` {pair: {standard_mm, measured_mm,
    error_mm, paper_mm, paper_error_mm, per_row_mm}}; empty ``distances`` when no row.
    """
    per: dict[str, list[float]] = {}
    standard: dict[str, float] = {}
    for i, q in enumerate(rows_px):
        for k, v in table2_distances(camera, plane, q, names).items():
            per.setdefault(k, []).append(v)
        if rows_object_mm is not None:
            standard.update(pairwise_distances(rows_object_mm[i], names))
    dist = {}
    for k, vals in per.items():
        std_mm, paper = SEED1_TABLE2_MM.get(k, (math.nan, math.nan))
        std_mm = standard.get(k, std_mm)
        m = float(np.mean(vals))
        dist[k] = {
            "standard_mm": std_mm,
            "measured_mm": m,
            "error_mm": m - std_mm,
            "paper_mm": paper,
            "paper_error_mm": paper - std_mm,
            "per_row_mm": [float(v) for v in vals],
        }
    return {"rows": len(rows_px), "distances": dist}


def table2_std_mm(
    camera: CameraModel, fit: PlaneFit, image_px: ArrayLike, sigma_px: float, names: str = "ABCD"
) -> dict[str, float]:
    """Predicted std (mm) of each Table-2 distance: the plane's covariance (α, β, d)
    and iid pixel noise ``sigma_px`` per axis on the feature points, propagated linearly
    (central differences) through ray ∩ plane and the distance."""
    q = np.asarray(image_px, dtype=np.float64).reshape(-1, 2)
    keys = list(pairwise_distances(np.zeros((len(q), 3)), names))

    def dists(pl: Plane, qq: Array) -> Array:
        D = table2_distances(camera, pl, qq, names)
        return np.array([D[k] for k in keys])

    pl0 = fit.plane
    e1, e2 = _tangent_basis(pl0.n)
    Jp = []
    for k, h in enumerate((1e-6, 1e-6, 1e-4)):
        cols = []
        for sgn in (1.0, -1.0):
            n = pl0.n + sgn * h * (e1 if k == 0 else e2 if k == 1 else 0.0)
            dd = pl0.d + (sgn * h if k == 2 else 0.0)
            s = float(np.linalg.norm(n))
            cols.append(dists(Plane(n / s, dd / s), q))
        Jp.append((cols[0] - cols[1]) / (2 * h))
    J = np.stack(Jp, axis=1)
    var = np.einsum("ij,jk,ik->i", J, fit.covariance, J)
    h = 1e-3
    for i in range(len(q)):
        for ax in (0, 1):
            qp, qm = q.copy(), q.copy()
            qp[i, ax] += h
            qm[i, ax] -= h
            var += (float(sigma_px) * (dists(pl0, qp) - dists(pl0, qm)) / (2 * h)) ** 2
    return {k: float(math.sqrt(v)) for k, v in zip(keys, var, strict=True)}


# --------------------------------------------------------------------------- datasets


def step_target_design(ds: Any) -> Any:
    """The step target of the dataset's nominal rig (rig.json ``target``)."""
    from boresim.scene import StepTarget

    t = ds.rig_section("target")
    if t.get("kind") != "step_target":
        raise ValueError(f"{ds.root}: rig.json describes no step target")
    return StepTarget.model_validate(t)


def views_from_dataset(
    ds: Any, camera: CameraModel, method: str = "steger"
) -> list[tuple[StepTargetView, dict[str, Any]]]:
    """Step-target views of every ``light_plane`` frame, from the images alone: dots found
    and ordered by :func:`boresim.calib.dots.find_step_target_dots` on the nominal target
    layout (rig.json) with ``camera``; stripe centres by
    :func:`boresim.calib.stripe.extract_stripe` (one per column); pose left to PnP.

    Returns (view, info) pairs; ``info`` has ``frame`` and ``dots`` (the detector's result,
    falsy with a reason when the dots were not found; such a view has no rows).
    """
    from boresim.calib.dots import DotResult, find_step_target_dots
    from boresim.calib.stripe import StripeCentres, extract_stripe, noise_floor_dn
    from boresim.geometry.targets import step_target_points

    design = step_target_design(ds)
    obj = step_target_points(design)
    out = []
    for f in ds.of_kind("light_plane"):
        img = ds.image(f).astype(np.float64)
        # the noise floor matters: a dim frame's dark background clips at 0 DN, the image
        # estimate collapses to 0 and every noise speck becomes a stripe centre
        noise = noise_floor_dn(img, ds.noise_model, float(f.get("exposure_s", 0.01)))
        dots = find_step_target_dots(
            img, obj, camera, noise, dot_diameter_mm=design.point_diameter_mm
        )
        found = dots if isinstance(dots, DotResult) else None
        rows_obj = list(obj) if found is not None else []
        rows_img = list(found.points_px) if found is not None else []
        res = extract_stripe(img, method, scan="cols", noise_dn=noise)
        stripe = (
            res.points_px(good_only=True) if isinstance(res, StripeCentres) else np.zeros((0, 2))
        )
        view = StepTargetView(rows_obj, rows_img, stripe, None, f["id"])
        out.append((view, {"frame": f, "dots": dots}))
    return out


def light_plane_dataset(ds: Any, camera: CameraModel, method: str = "steger") -> dict[str, Any]:
    """Light plane of a dataset's ``light_plane`` frames and seed 1 Table 2, from the images,
    the nominal target and the calibrated ``camera``.

    Frames whose stripe runs along a row (:func:`in_plane_rows`) are the Table-2 check
    views; the others give control points (Eq. 5) and the plane. Poses are solved from
    the detected feature points (PnP with ``camera``).

    Returns
    -------
    dict: ``result`` (:class:`LightPlaneResult` or falsy failure), ``table2`` (see
    :func:`table2`, plus ``std_mm`` per pair), ``views`` (ids of the views with dots),
    ``dots`` (per frame id: the dot pixels, or the reason none were found),
    ``dot_reprojection_px`` (RMS of the dots against their PnP pose: the pixel noise the
    Table-2 standard deviations assume).
    """
    pairs = views_from_dataset(ds, camera, method)
    dots = {
        info["frame"]["id"]: (
            np.asarray(info["dots"].points_px).tolist() if info["dots"] else info["dots"].reason
        )
        for _, info in pairs
    }
    views = [v for v, info in pairs if info["dots"]]
    out: dict[str, Any] = {"views": [v.view_id for v in views], "dots": dots}
    res = calibrate_light_plane(views, camera)
    out["result"] = res
    reproj = [info["dots"].rms_px for _, info in pairs if info["dots"]]
    sig_q = float(np.sqrt(np.mean(np.square(reproj)))) if reproj else math.nan
    out["dot_reprojection_px"] = sig_q
    if not isinstance(res, LightPlaneResult):
        return out
    rows = in_plane_rows(views, camera)
    t2 = table2(
        camera,
        res.plane,
        [q for _, _, q in rows],
        [views[a].rows_object_mm[b] for a, b, _ in rows],
    )
    if rows:
        # pixel noise of the dots: their PnP reprojection RMS (per axis), else seed 1's 0.1 px
        s_px = sig_q / math.sqrt(2.0) if math.isfinite(sig_q) and sig_q > 0 else 0.1
        stds = [table2_std_mm(camera, res.fit, q, s_px) for _, _, q in rows]
        for k, v in t2["distances"].items():
            v["std_mm"] = float(
                math.sqrt(np.mean([sd[k] ** 2 for sd in stds])) / math.sqrt(len(stds))
            )
    t2["check_views"] = [views[a].view_id for a, _, _ in rows]
    out["table2"] = t2
    return out
