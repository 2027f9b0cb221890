"""Synthetic laser-stripe data, exact and renderer-free: the stripe a probe sees on a wall
of known depth, the step-target views a light plane gives, and the depth bias a misplaced
light sheet causes (from those exact stripes).

Generators return observations (and, separately, their exact truth); the algorithms they
feed live in :mod:`boresim.calib.laser`.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from boresim.calib.laser.lightplane import StepTargetView
from boresim.calib.laser.plateaus import cylindrical
from boresim.camera import CameraModel
from boresim.geom import Plane
from boresim.optics import ProbeView
from boresim.transforms import apply, invert

Array = NDArray[np.float64]
log = logging.getLogger(__name__)


# --------------------------------------------------------------------------- probe stripes


def synthetic_probe_stripe(
    view: ProbeView,
    depth_fn: Callable[[Array, Array], Array],
    levels_mm: Sequence[float] | None,
    *,
    sigma_px: float = 0.0,
    rng: np.random.Generator | None = None,
    n_theta: int = 20000,
    theta_range_rad: float = 0.6,
) -> Array:
    """Stripe v per image column (W,) for a wall ``r = R + depth_fn(z, θ)`` (exact truth).

    Independent of the measurement path: for each depth level the sheet (bore frame) meets
    the cylinder ``r = R + level`` along ``z(θ)``; a sample is on the wall where
    ``depth_fn(z, θ)`` equals that level; its projection through the virtual camera gives
    (u, v), interpolated to integer columns within runs of valid samples. Columns where no
    level is valid (step walls) are NaN. ``levels_mm=None``: a slowly varying wall (wear),
    solved by fixed-point iteration ``r = R + depth_fn(z(r, θ), θ)``. Gaussian noise
    ``sigma_px`` is added to v.
    """
    pl = view.plane_cam.transformed(view.T_bore_cam, "bore")
    W = view.camera.image_size[0]
    out = np.full(W, np.nan)
    theta = np.linspace(-theta_range_rad, theta_range_rad, n_theta)
    T_cam_bore = np.linalg.inv(view.T_bore_cam)
    cols = np.arange(W, dtype=np.float64)
    trig = pl.n[0] * np.cos(theta) + pl.n[1] * np.sin(theta)
    for level in [None] if levels_mm is None else levels_mm:
        if level is None:
            r = np.full_like(theta, view.radius_mm)
            for _ in range(30):
                z = (pl.d - r * trig) / pl.n[2]
                r = view.radius_mm + depth_fn(z, theta)
            ok = np.ones(theta.shape, dtype=bool)
        else:
            r = np.full_like(theta, view.radius_mm + level)
        z = (pl.d - r * trig) / pl.n[2]
        p = np.stack([r * np.cos(theta), r * np.sin(theta), z], axis=1)
        if level is not None:
            ok = np.abs(depth_fn(z, theta) - level) < 1e-9
        q = view.camera.project(apply(T_cam_bore, p))
        ok &= np.all(np.isfinite(q), axis=1)
        # runs of valid samples; u decreases with θ (x_cam = −y_bore)
        idx = np.nonzero(ok)[0]
        if idx.size < 2:
            continue
        runs = np.split(idx, np.nonzero(np.diff(idx) > 1)[0] + 1)
        for run in runs:
            if run.size < 2:
                continue
            uu, vv = q[run, 0], q[run, 1]
            order = np.argsort(uu)
            uu, vv = uu[order], vv[order]
            m = (cols >= uu[0]) & (cols <= uu[-1])
            out[m] = np.interp(cols[m], uu, vv)
    h = view.camera.image_size[1]
    out[(out < 0) | (out > h - 1)] = np.nan
    if sigma_px > 0:
        if rng is None:
            raise ValueError("sigma_px > 0 needs an rng")
        out = out + sigma_px * rng.standard_normal(W)
    return out


@dataclass(frozen=True)
class SheetErrorBias:
    """Predicted depth errors when the sheet is not where the measurement assumes it.

    Per image column of a floor at ``depth_mm`` (columns where the true stripe exists):

    Attributes
    ----------
    depth_mm : the true depth of the floor.
    columns : (N,) image columns u (px).
    relative_mm : (N,) read − true depth of the relative method: the stripe's displacement
        from the true probe's own smooth-bore reference, read through the exact
        depth–displacement relation of the assumed probe (NaN where the read depth falls
        outside ``[0, 2·depth_mm]``).
    triangulated_mm : (N,) read − true depth by triangulation: the true stripe pixel's ray
        meets the assumed plane, ``r − R − depth_mm``.
    """

    depth_mm: float
    columns: Array
    relative_mm: Array
    triangulated_mm: Array

    def at(self, columns: ArrayLike) -> tuple[float, float]:
        """Median (relative, triangulated) bias (mm) over the given columns (px)."""
        m = np.isin(self.columns, np.asarray(columns, dtype=np.float64))
        return float(np.nanmedian(self.relative_mm[m])), float(
            np.nanmedian(self.triangulated_mm[m])
        )


def sheet_error_bias(
    view_assumed: ProbeView, view_true: ProbeView, depth_mm: float, *, n_levels: int = 41
) -> SheetErrorBias:
    """The depth bias a misplaced light sheet causes, from the exact sheet geometry.

    What a mirror tilt (or any other sheet error) does to the two measurements, for an
    operator who calibrated with the probe of ``view_assumed`` and measures with the probe
    of ``view_true`` (the same camera; the planes are in the unfolded camera frame, so the
    station of ``view_assumed`` does not matter; ``view_true`` gives the camera pose):

    - **Relative method** (:func:`~boresim.calib.laser.plateaus.plateau_depths` with a
      relation made on the assumed probe and the reference stripe taken on the smooth bore
      with the true one): for each column,
      the true displacement ``Δ_t = v_t(R + d) − v_t(R)`` read through the exact inverse of
      the assumed probe's ``d ↦ v_a(R + d) − v_a(R)`` (tabulated on ``n_levels`` depths in
      ``[0, 2d]``, linear interpolation; the curvature of the relation makes that error
      ≈ 1e-5 mm at d = 2 mm). To first order this is ``d·(tilt_depth_ratio − 1)``; the exact
      form also holds across the field, where the cylinder is seen obliquely (Shao 2018 probe,
      laser-mirror tilt 0.5°: +13.30 µm per mm on the central floor columns of a ring
      groove, +13.32 µm/mm from :func:`~boresim.calib.laser.depth.tilt_depth_ratio` with
      L = R, Z = 80 mm).
    - **Triangulation with the assumed plane**: the true stripe pixel's ray meets the
      assumed plane (:meth:`Plane.intersect_rays`), then ``r − R − d``. On the smooth wall
      (``depth_mm = 0``) this is an offset: the trace moved along the axis by ``e`` is read
      off the wall by ≈ ``−e·Z/(Z·cot β + e)`` (the slope ``s = e/Z`` of the camera ray
      meets the assumed plane); with the depth, ``s`` changes by ``−(cot β′ + s)/Z`` per mm,
      so a groove's depth (floor minus smooth wall at the same columns) carries ≈
      ``(cot β′ + s)(1 − 2s/cot β) − 1`` per mm (Shao 2018 probe, 0.5°: offset +1.72 mm,
      +60 µm per mm of depth, against +13 µm/mm for the relative method).

    Stripes are :func:`synthetic_probe_stripe` of the constant-depth walls (exact
    truth, independent of the renderer); no noise.

    Parameters
    ----------
    view_assumed : the probe the calibration describes (relation and light plane).
    view_true : the probe the frames were taken with (its plane and pose are the truth).
    depth_mm : the floor's depth d ≥ 0.
    n_levels : depths tabulated for the inverse relation.

    Returns
    -------
    SheetErrorBias
        Per column; :meth:`SheetErrorBias.at` gives the median over a plateau's columns.
    """

    def wall(view: ProbeView, level: float) -> Array:
        return synthetic_probe_stripe(view, lambda z, th: np.full_like(z, level), [level])

    v_ref = wall(view_true, 0.0)
    v_floor = wall(view_true, depth_mm) if depth_mm > 0 else v_ref
    ok = np.isfinite(v_floor)
    cols = np.nonzero(ok)[0].astype(np.float64)
    # triangulation of the true pixels through the assumed plane, bore frame
    q = np.stack([cols, v_floor[ok]], axis=1)
    X = view_assumed.plane_cam.intersect_rays(view_true.camera.rays(q))
    r, _, _ = cylindrical(apply(view_true.T_bore_cam, X))
    tri = r - view_true.radius_mm - depth_mm
    # relative method: the assumed probe's exact relation, inverted per column
    rel = np.full(cols.shape, np.nan)
    if depth_mm > 0:
        a_ref = wall(view_assumed, 0.0)
        grid = np.linspace(0.0, 2.0 * depth_mm, n_levels)
        table = np.stack([wall(view_assumed, g) - a_ref for g in grid[1:]])
        table = np.vstack([np.zeros_like(a_ref), table])
        dt = v_floor - v_ref
        for i, u in enumerate(cols.astype(np.int64)):
            x = table[:, u]
            if not np.isfinite(dt[u]) or not np.isfinite(x).all():
                continue
            order = np.argsort(x)
            if x[order[0]] <= dt[u] <= x[order[-1]]:
                rel[i] = float(np.interp(dt[u], x[order], grid[order])) - depth_mm
    else:
        rel = np.zeros(cols.shape)
    log.debug(
        "sheet error bias at d = %.3f mm: relative %.2f µm, triangulated %.2f µm (median)",
        depth_mm,
        1e3 * float(np.nanmedian(rel)) if np.isfinite(rel).any() else math.nan,
        1e3 * float(np.median(tri)) if tri.size else math.nan,
    )
    return SheetErrorBias(float(depth_mm), cols, rel, tri)


# --------------------------------------------------------------------------- step target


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
