"""Shao 2018 Table 2: feature points of rows lying in the light plane, measured through the
calibrated model, against the standard and the paper's measurements, with predicted
standard deviations."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from boresim.calib.laser import tolerances as tol
from boresim.calib.laser.lightplane import (
    StepTargetView,
    fit_line_2d,
    normalized_points,
    robust_line,
    triangulate,
)
from boresim.calib.laser.plane import PlaneFit, tangent_basis
from boresim.camera import CameraModel
from boresim.geom import Plane

Array = NDArray[np.float64]


#: Shao 2018 Table 2: distances between the feature points A..D measured through the calibrated
#: model (standard 4/8/12 mm), mm.
SHAO2018_TABLE2_MM = {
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
    """Shao 2018 Table 2: feature points lying in the light plane, measured through the
    calibrated model (pixel ray ∩ calibrated plane), then their pairwise distances (mm)."""
    return pairwise_distances(triangulate(camera, plane, image_px), names)


def in_plane_rows(
    views: Sequence[StepTargetView], camera: CameraModel, *, face_half_width: float = 0.35
) -> list[tuple[int, int, Array]]:
    """Rows that lie in the light plane: Shao 2018 Table 2's check views.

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
        st_xy = normalized_points(camera, stripe)
        lines = []
        for q in view.rows_image_px:
            q = np.asarray(q, dtype=np.float64)
            ok = np.all(np.isfinite(q), axis=1)
            lines.append(
                None if ok.sum() < tol.MIN_ROW_POINTS else (normalized_points(camera, q[ok]), q)
            )
        for ri, ln in enumerate(lines):
            if ln is None:
                continue
            xy, q = ln
            c, d = fit_line_2d(xy)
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
            fitted = robust_line(st_xy[sel], tol.FACE_STRIPE_INLIER_PX / f)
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
    """Shao 2018 Table 2 from in-plane rows (:func:`in_plane_rows`): the distances between
    their feature points measured through the calibrated model, averaged over the rows,
    next to the standard and the paper's measurements.

    ``rows_object_mm`` (each (n, 3), target frame) gives the standard distances; without
    it they are Shao 2018's 4/8/12 mm.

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
        std_mm, paper = SHAO2018_TABLE2_MM.get(k, (math.nan, math.nan))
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
    e1, e2 = tangent_basis(pl0.n)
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
