"""Geometry of the dot layout (steps 2–4 of :mod:`boresim.calib.laser.dots`): candidate rows of
collinear, equally spaced dots, PnP poses on undistorted normalised points, and the
predicted image shapes of the dots."""

from __future__ import annotations

import itertools
import math

import numpy as np
from numpy.typing import NDArray

from boresim.calib.laser.tolerances import LINE_TOL_FRACTION, MAX_ROWS, ROW_AREA_RATIO
from boresim.camera import CameraModel, undistort_normalized
from boresim.transforms import apply, make_T

Array = NDArray[np.float64]

# --------------------------------------------------------------------------- rows


def normalised(camera: CameraModel, q_px: Array) -> Array:
    """(N, 2) undistorted normalised coordinates of pixels (lines are straight)."""
    return undistort_normalized(camera.pixels_to_normalized(q_px), camera.dist)


def _fits_spacing(t: Array, tol: float) -> bool:
    """Positions ``t`` (sorted, px) along a line are the image of equally spaced points: a 1D
    projective map ``t = (αj + β)/(γj + 1)`` fits them within ``tol`` (exactly for three)."""
    n = len(t)
    if n <= 3:
        return True
    j = np.arange(n, dtype=np.float64)
    A = np.stack([j, np.ones(n), -j * t], axis=1)
    a, b, g = np.linalg.lstsq(A, t, rcond=None)[0]
    den = g * j + 1.0
    if np.any(den <= 0):
        return False
    return bool(np.max(np.abs((a * j + b) / den - t)) <= tol)


def candidate_rows(p: Array, radius: Array, n_points: int) -> list[tuple[int, ...]]:
    """Sets of ``n_points`` candidates along straight lines, ordered along the line.

    Parameters
    ----------
    p : (M, 2) float64 — undistorted candidate positions (px: normalised × focal length).
    radius : (M,) float64 — candidate radii (px).
    n_points : dots per row.

    Returns
    -------
    Index tuples (direction arbitrary), straightest first; more than :data:`MAX_ROWS` means
    the search stopped there.
    """
    rows: dict[frozenset[int], tuple[tuple[int, ...], float]] = {}
    for a, b in itertools.combinations(range(len(p)), 2):
        d = p[b] - p[a]
        L = float(np.hypot(d[0], d[1]))
        if L <= 0:
            continue
        u = d / L
        dist = np.abs((p - p[a]) @ np.array([-u[1], u[0]]))
        tol = max(1.0, LINE_TOL_FRACTION * 0.5 * float(radius[a] + radius[b]))
        on = np.nonzero(dist <= tol)[0]
        if len(on) < n_points:
            continue
        t_on = (p[on] - p[a]) @ u
        srt = np.argsort(t_on)
        on, t_on = on[srt], t_on[srt]
        for sub in itertools.combinations(range(len(on)), n_points):
            idx, t = on[list(sub)], t_on[list(sub)]
            key = frozenset(int(i) for i in idx)
            if key in rows:
                continue
            r = radius[idx]
            if np.max(np.maximum(r[1:] / r[:-1], r[:-1] / r[1:])) ** 2 > ROW_AREA_RATIO:
                continue
            if np.any(np.diff(t) < 1.5 * (r[1:] + r[:-1])):  # a row's dots are apart
                continue
            if not _fits_spacing(t, tol):
                continue
            rows[key] = (tuple(int(i) for i in idx), float(np.max(dist[idx])))
            if len(rows) > MAX_ROWS:
                return [v[0] for v in rows.values()]
    return [v[0] for v in sorted(rows.values(), key=lambda v: v[1])]


# --------------------------------------------------------------------------- pose


def _is_planar(X: Array) -> bool:
    sv = np.linalg.svd(X - X.mean(axis=0), compute_uv=False)
    return bool(sv[-1] <= 1e-9 * max(float(sv[0]), 1e-12))


def pnp(X: Array, xy: Array) -> list[Array]:
    """Poses (4×4) fitting object points ``X`` (N, 3) to undistorted normalised points ``xy``
    (N, 2): IPPE's two solutions for a planar ``X``, SQPnP's one otherwise (within the noise
    of the least-squares pose; :func:`refine_lm` polishes the one kept)."""
    import cv2

    Xc = np.ascontiguousarray(X, dtype=np.float64)
    q = np.ascontiguousarray(xy, dtype=np.float64)
    flag = cv2.SOLVEPNP_IPPE if _is_planar(X) else cv2.SOLVEPNP_SQPNP
    try:
        n, rvecs, tvecs, _ = cv2.solvePnPGeneric(Xc, q, np.eye(3), None, flags=flag)
    except cv2.error:
        return []
    return [
        make_T(cv2.Rodrigues(rv)[0], tv.ravel())
        for rv, tv in zip(rvecs[:n], tvecs[:n], strict=True)
    ]


def refine_lm(T0: Array, X: Array, xy: Array) -> Array:
    """Levenberg–Marquardt refinement of pose ``T0`` on undistorted normalised points."""
    import cv2

    rv = np.asarray(cv2.Rodrigues(np.ascontiguousarray(T0[:3, :3]))[0], dtype=np.float64)
    tv = np.ascontiguousarray(T0[:3, 3], dtype=np.float64).reshape(3, 1).copy()
    Xc = np.ascontiguousarray(X, dtype=np.float64)
    rv2, tv2 = cv2.solvePnPRefineLM(Xc, np.ascontiguousarray(xy), np.eye(3), None, rv, tv)
    return make_T(cv2.Rodrigues(rv2)[0], np.asarray(tv2).ravel())


def reprojection_rms(d: Array) -> float:
    """RMS of (N, 2) pixel differences, ``√mean |Δq|²`` per point (inf for none)."""
    return float(np.sqrt(np.mean(np.sum(d**2, axis=-1)))) if len(d) else math.inf


def faces_camera(T: Array, X: Array, normal: Array) -> bool:
    """Every point in front of the camera on a face (``normal``, target frame) seen from the
    front."""
    p = apply(T, X)
    return bool(np.all(p[:, 2] > 0) and np.all(p @ (T[:3, :3] @ normal) < 0))


def _tangent_basis(n: Array) -> tuple[Array, Array]:
    a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(n, a)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(n, e1)


def predicted_dot_cov(
    camera: CameraModel, T: Array, X: Array, normal: Array, radius_mm: float
) -> Array:
    """Second moments of the images of discs, to first order.

    Parameters
    ----------
    camera : intrinsics. T : (4, 4) T_cam_target.
    X : (N, 3) float64 — disc centres (mm, target frame).
    normal : (3,) unit face normal (target frame). radius_mm : disc radius (mm).

    Returns
    -------
    (N, 2, 2) float64 — ``(ρ²/4)·J·Jᵀ`` (px²), J the image Jacobian along two in-face axes.
    """
    e1, e2 = _tangent_basis(normal)
    h = 0.05 * radius_mm
    J = np.empty((len(X), 2, 2))
    for c, e in enumerate((e1, e2)):
        J[:, :, c] = (camera.project(apply(T, X + h * e)) - camera.project(apply(T, X - h * e))) / (
            2 * h
        )
    out: Array = 0.25 * radius_mm**2 * J @ J.transpose(0, 2, 1)
    return out


def shape_distance(C_a: Array, C_b: Array) -> Array:
    """(N,) distance of the *shapes* of two sets of (N, 2, 2) covariances (sizes ignored):
    ``log(λ_max/λ_min)/√2`` of ``C_a⁻¹·C_b``, the affine-invariant distance of the two
    matrices scaled to unit determinant; inf for degenerate ones."""
    M = np.linalg.solve(C_a, C_b)
    tr = M[:, 0, 0] + M[:, 1, 1]
    det = np.linalg.det(M)
    disc = np.sqrt(np.clip(0.25 * tr**2 - det, 0.0, None))
    lmax, lmin = 0.5 * tr + disc, 0.5 * tr - disc
    with np.errstate(divide="ignore", invalid="ignore"):
        d = np.log(lmax / lmin) / math.sqrt(2.0)
    out: Array = np.where(np.isfinite(d) & (lmin > 0), d, np.inf)
    return out
