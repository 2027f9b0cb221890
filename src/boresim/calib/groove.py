"""Groove depth and bore wear from stripe displacement (seed 1 §4.3, the relative method),
and full triangulation through the light plane, side by side.

Probe geometry (seed 1 Fig. 1, docs/geometry.md, :mod:`boresim.render.probe` for the frames):
the camera sees the wall radially through its 45° mirror; the laser sheet leaves its 22.5°
mirror at β = 45° to the axis. A wall that recedes by a depth d moves the sheet's trace along
the axis by ``d·cot β`` (= d at 45°), which the camera sees as a displacement of the stripe
along the image v axis (image rows run along the bore axis; one stripe point per image
column, ``scan="cols"``).

- **Relative method.** A reference stripe ``v_ref(u)`` from the smooth bore; the displacement
  ``Δ(u) = v(u) − v_ref(u)``; a depth–displacement relation ``d = Σ_k a_k Δ^k`` (k ≥ 1, no
  constant: Δ = 0 is the nominal wall) fitted on the stepped grooves of the calibration
  cylinder, whose plateaus have known depths 0, 1, 2, … mm (:func:`calibrate_depth_relation`);
  then depth profiles of any frame (:meth:`DepthRelation.depth`).
- **Triangulation.** The pixel's ray in the (mirror-unfolded) camera frame meets the light
  plane; the point goes to the bore frame through ``T_bore_cam`` (improper: it contains the
  camera-mirror reflection); depth = r − R (:func:`triangulate_bore`).

Noise floor (docs/anchors.md): a depth is the difference of two stripe positions, each with
per-column std σ_v, and ``Δ ≈ f·d·cot β/Z``; so ``σ_h = √2·σ_v·Z/(f·cot β)`` per column and
``σ_h/√L`` over L independent columns (:func:`depth_sigma_mm`). A tilt δ of the laser mirror
in the plane of incidence turns the sheet by 2δ: β' = β ± 2δ, and a relation that assumes β
reads ``d·cot β'/cot β`` (≈ d·(1 ∓ 4δ) at 45°), less the share the moved trace takes back
through perspective (:func:`tilt_depth_ratio`; exact, and for triangulation with the
nominal plane: :func:`sheet_error_bias`); calibrating the
relation with the same (tilted) probe absorbs it — that is the point of the relative method.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from boresim.calib import laser_tolerances as tol
from boresim.calib.failure import Failure
from boresim.camera import CameraModel
from boresim.geom import Plane
from boresim.transforms import apply

Array = NDArray[np.float64]
log = logging.getLogger(__name__)


class GrooveFailure(Failure):
    """A groove / wear step that could not be done. Falsy; ``reason`` says why."""


# --------------------------------------------------------------------------- noise floor


def depth_sigma_mm(
    sigma_px: float, Z_mm: float, f_px: float, beta_rad: float = math.pi / 4, n_columns: int = 1
) -> float:
    """docs/anchors.md: ``σ_h = √2·σ_x·Z/(f·tanθ)/√L`` with tanθ = cot β (θ from the view ray).

    Parameters
    ----------
    sigma_px : per-column std of a stripe centre (px). Z_mm : camera–wall distance (unfolded).
    f_px : focal length along the displacement (px). beta_rad : sheet angle to the axis.
    n_columns : L, independent columns averaged.
    """
    return math.sqrt(2.0) * sigma_px * Z_mm / (f_px / math.tan(beta_rad)) / math.sqrt(n_columns)


def tilt_depth_ratio(
    beta_nominal_rad: float,
    beta_actual_rad: float,
    laser_to_wall_mm: float = 0.0,
    camera_to_wall_mm: float = math.inf,
) -> float:
    """Read depth / true depth when the sheet is at β' but the relation was made at β.

    First order in d/Z. A floor at depth d moves the trace by ``d·cot β'`` instead of
    ``d·cot β``; and the trace on the nominal wall itself moves along the axis by
    ``e = −L·(cot β' − cot β)`` (L = radial distance from the laser mirror to the wall), off
    the point the camera looks at, which changes the perspective factor of a displacement
    by ``e/Z`` (Z = camera–wall distance, unfolded). Together:
    ``[cot β' − (L/Z)(cot β' − cot β)] / cot β``; L = 0 gives ``cot β'/cot β`` (≈ 1 ∓ 4δ at
    45° for a mirror tilt δ, the sheet turning by 2δ).
    """
    c0 = 1.0 / math.tan(beta_nominal_rad)
    c1 = 1.0 / math.tan(beta_actual_rad)
    return (c1 - (laser_to_wall_mm / camera_to_wall_mm) * (c1 - c0)) / c0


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

    - **Relative method** (:func:`plateau_depths` with a relation made on the assumed probe
      and the reference stripe taken on the smooth bore with the true one): for each column,
      the true displacement ``Δ_t = v_t(R + d) − v_t(R)`` read through the exact inverse of
      the assumed probe's ``d ↦ v_a(R + d) − v_a(R)`` (tabulated on ``n_levels`` depths in
      ``[0, 2d]``, linear interpolation; the curvature of the relation makes that error
      ≈ 1e-5 mm at d = 2 mm). To first order this is ``d·(tilt_depth_ratio − 1)``; the exact
      form also holds across the field, where the cylinder is seen obliquely (seed 1 probe,
      laser-mirror tilt 0.5°: +13.30 µm per mm on the central floor columns of a ring
      groove, +13.32 µm/mm from :func:`tilt_depth_ratio` with L = R, Z = 80 mm).
    - **Triangulation with the assumed plane**: the true stripe pixel's ray meets the
      assumed plane (:meth:`Plane.intersect_rays`), then ``r − R − d``. On the smooth wall
      (``depth_mm = 0``) this is an offset: the trace moved along the axis by ``e`` is read
      off the wall by ≈ ``−e·Z/(Z·cot β + e)`` (the slope ``s = e/Z`` of the camera ray
      meets the assumed plane); with the depth, ``s`` changes by ``−(cot β′ + s)/Z`` per mm,
      so a groove's depth (floor minus smooth wall at the same columns) carries ≈
      ``(cot β′ + s)(1 − 2s/cot β) − 1`` per mm (seed 1 probe, 0.5°: offset +1.72 mm,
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


# --------------------------------------------------------------------------- triangulation


@dataclass(frozen=True)
class ProbeView:
    """What one stripe frame needs for triangulation.

    Attributes
    ----------
    camera : intrinsics. plane_cam : light plane in the (mirror-unfolded) camera frame.
    T_bore_cam : (4, 4) — unfolded camera frame → bore frame (det −1 through one mirror;
        the probe as drawn at the commanded station, :func:`rig_view`).
    radius_mm : nominal bore radius R (depth = r − R).
    """

    camera: CameraModel
    plane_cam: Plane
    T_bore_cam: Array
    radius_mm: float


def triangulate_bore(view: ProbeView, q_px: ArrayLike) -> Array:
    """(N, 3) bore-frame points (mm) of stripe pixels ``q_px`` (N, 2): ray ∩ plane, unfolded."""
    q = np.asarray(q_px, dtype=np.float64).reshape(-1, 2)
    X = view.plane_cam.intersect_rays(view.camera.rays(q))
    return apply(view.T_bore_cam, X)


def cylindrical(p_bore: ArrayLike) -> tuple[Array, Array, Array]:
    """(r, θ, z) of bore-frame points: radius (mm), azimuth from +x towards +y (rad), z."""
    p = np.asarray(p_bore, dtype=np.float64)
    return np.hypot(p[:, 0], p[:, 1]), np.arctan2(p[:, 1], p[:, 0]), p[:, 2].copy()


# --------------------------------------------------------------------------- segments


@dataclass(frozen=True)
class Segment:
    """A plateau of a profile along the stripe: columns ``[start, stop)`` (edges trimmed).

    ``value`` is the median of the profile there (px or mm), ``n`` the columns used,
    ``spread`` the robust std of the values.
    """

    start: int
    stop: int
    value: float
    n: int
    spread: float


def segment_profile(
    profile: ArrayLike,
    *,
    jump: float = tol.SEGMENT_JUMP_PX,
    min_len: int = tol.MIN_SEGMENT_ROWS,
    edge: int = tol.SEGMENT_EDGE_ROWS,
) -> list[Segment]:
    """Split a profile (N,) at NaN gaps and at jumps larger than ``jump`` into plateaus.

    Each plateau loses ``edge`` columns at both ends (blur and shadows at step walls, seed 1
    Fig. 4b); plateaus shorter than ``min_len`` after that are dropped.
    """
    x = np.asarray(profile, dtype=np.float64)
    ok = np.isfinite(x)
    brk = np.ones(len(x) + 1, dtype=bool)
    brk[1:-1] = ~(ok[1:] & ok[:-1]) | (np.abs(np.diff(np.where(ok, x, 0.0))) > jump)
    starts = np.nonzero(brk[:-1])[0]
    out = []
    for a in starts:
        b = a + 1
        while b < len(x) and not brk[b]:
            b += 1
        if not ok[a]:
            continue
        a2, b2 = a + edge, b - edge
        if b2 - a2 < min_len:
            continue
        v = x[a2:b2]
        med = float(np.median(v))
        out.append(
            Segment(int(a2), int(b2), med, int(b2 - a2), float(1.4826 * np.median(np.abs(v - med))))
        )
    return out


# --------------------------------------------------------------------------- depth relation


@dataclass
class DepthRelation:
    """``d = Σ_{k=1..K} Σ_{j=0..J} a_kj·Δ^k·ũ^j`` (mm from px), ũ = (u − u_c)/u_s.

    The relation of seed 1 §4.3 with a slow dependence on the image column u: across the
    field the wall is seen at a varying distance and obliquity (a cylinder), which changes
    the displacement per mm by several % at the image edges (measured); ``u_degree = 0``
    gives one relation for the whole field, as in the paper.

    Attributes
    ----------
    coeffs : (K, J+1) a_kj (mm/px^k). u_centre, u_scale : column normalisation (px).
    displacements_px, columns_px, depths_mm : (M,) the samples fitted.
    residual_mm : RMS residual. sigma_coeffs : (K, J+1) std σ̂²(JᵀJ)⁻¹ (NaN with no dof).
    notes : warnings.
    """

    coeffs: Array
    u_centre: float
    u_scale: float
    displacements_px: Array
    columns_px: Array
    depths_mm: Array
    residual_mm: float
    sigma_coeffs: Array
    notes: list[str] = field(default_factory=list)

    def __bool__(self) -> bool:
        return True

    @property
    def degree(self) -> int:
        return int(self.coeffs.shape[0])

    @property
    def u_degree(self) -> int:
        return int(self.coeffs.shape[1] - 1)

    def depth(self, displacement_px: ArrayLike, column_px: ArrayLike | None = None) -> Array:
        """Depth (mm) of displacements (px) seen at columns u (px; default the centre)."""
        x = np.asarray(displacement_px, dtype=np.float64)
        u = (
            np.full(x.shape, self.u_centre)
            if column_px is None
            else np.broadcast_to(np.asarray(column_px, dtype=np.float64), x.shape)
        )
        un = (u - self.u_centre) / self.u_scale
        out = np.zeros_like(x)
        for k in range(self.degree):
            for j in range(self.u_degree + 1):
                out = out + self.coeffs[k, j] * x ** (k + 1) * un**j
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "ok": True,
            "form": "d_mm = sum_kj a_kj * dv_px**k * ((u - u_centre)/u_scale)**j, k >= 1",
            "coeffs": self.coeffs.tolist(),
            "sigma_coeffs": self.sigma_coeffs.tolist(),
            "u_centre": self.u_centre,
            "u_scale": self.u_scale,
            "residual_mm": self.residual_mm,
            "n_samples": int(self.depths_mm.size),
            "levels_mm": sorted({round(float(d), 6) for d in self.depths_mm}),
            "notes": list(self.notes),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> DepthRelation:
        e = np.zeros(0)
        return cls(
            np.asarray(d["coeffs"], float),
            float(d["u_centre"]),
            float(d["u_scale"]),
            e,
            e,
            e,
            float(d["residual_mm"]),
            np.asarray(d["sigma_coeffs"], float),
            list(d.get("notes", [])),
        )


def fit_depth_relation(
    displacements_px: ArrayLike,
    depths_mm: ArrayLike,
    columns_px: ArrayLike | None = None,
    *,
    degree: int = tol.DEPTH_FIT_DEGREE,
    u_degree: int = 0,
    image_width: int | None = None,
) -> DepthRelation | GrooveFailure:
    """Least squares of :class:`DepthRelation` through samples (Δ, u, d)."""
    x = np.asarray(displacements_px, dtype=np.float64).ravel()
    y = np.asarray(depths_mm, dtype=np.float64).ravel()
    u = np.zeros_like(x) if columns_px is None else np.asarray(columns_px, float).ravel()
    ok = np.isfinite(x) & np.isfinite(y) & np.isfinite(u)
    x, y, u = x[ok], y[ok], u[ok]
    n_levels = len(np.unique(np.round(y, 6)[np.abs(y) > 1e-9]))
    if n_levels < degree:
        return GrooveFailure(
            f"{n_levels} non-zero depth levels cannot fix a degree-{degree} relation",
            {"depths_mm": sorted(set(y.tolist()))},
        )
    W = float(image_width) if image_width else max(float(np.ptp(u)), 1.0)
    uc, us = (0.5 * (W - 1.0), 0.5 * W) if image_width else (float(np.mean(u)), W)
    un = (u - uc) / us
    A = np.stack([x ** (k + 1) * un**j for k in range(degree) for j in range(u_degree + 1)], axis=1)
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    r = y - A @ coef
    dof = len(x) - A.shape[1]
    if dof > 0:
        cov = float(r @ r / dof) * np.linalg.pinv(A.T @ A)
        sig = np.sqrt(np.clip(np.diag(cov), 0, None))
    else:
        sig = np.full(A.shape[1], np.nan)
    shape = (degree, u_degree + 1)
    return DepthRelation(
        coef.reshape(shape), uc, us, x, u, y, float(np.sqrt(np.mean(r * r))), sig.reshape(shape)
    )


def _cluster(values: Array, weights: Array, gap: float) -> list[tuple[float, float, int]]:
    """Clusters of sorted values separated by more than ``gap``: (weighted mean, weight, n)."""
    order = np.argsort(values)
    v, w = values[order], weights[order]
    out: list[tuple[float, float, int]] = []
    start = 0
    for i in range(1, len(v) + 1):
        if i == len(v) or v[i] - v[i - 1] > gap:
            vv, ww = v[start:i], w[start:i]
            out.append((float(np.sum(vv * ww) / np.sum(ww)), float(np.sum(ww)), i - start))
            start = i
    return out


def calibrate_depth_relation(
    displacement_profiles: Sequence[ArrayLike],
    step_depth_mm: float,
    n_steps: int,
    *,
    degree: int = tol.DEPTH_FIT_DEGREE,
    u_degree: int = 0,
    jump_px: float = tol.SEGMENT_JUMP_PX,
) -> DepthRelation | GrooveFailure:
    """The depth–displacement relation from stripes across stepped grooves (seed 1 §4.3).

    Parameters
    ----------
    displacement_profiles : per frame, (W,) displacement ``v − v_ref`` per column (px), NaN
        where there is no stripe.
    step_depth_mm, n_steps : the staircase (1 mm steps; 4 or 5 of them in seed 1).
    u_degree : degree of the dependence on the column (needs frames that show the steps
        at several columns, e.g. several probe rolls).

    Plateaus (:func:`segment_profile`) of all frames are clustered by their median
    displacement; the cluster nearest Δ = 0 is the surface (depth 0) and the next ones away
    from it, in order, are depths ``step_depth_mm``, 2·``step_depth_mm``, ... The relation
    is fitted to every column of every labelled plateau.
    """
    plats = []
    for fi, prof in enumerate(displacement_profiles):
        for s in segment_profile(prof, jump=jump_px):
            plats.append((fi, s))
    if not plats:
        return GrooveFailure("no stripe plateau in the calibration frames")
    # Levels are found per frame, where the plateaus of one staircase are well apart; pooled
    # over frames the same step seen at other columns (probe rolls) differs by the relation's
    # column dependence and a pooled clustering splits it (measured: levels misnumbered, a
    # 93 µm fit residual). The step spacing in px (median over frames) then numbers every
    # plateau as round(Δ / spacing): the column dependence is ~1.5 % of a level.
    spacings, signs, ref_ok = [], [], False
    for fi in range(len(displacement_profiles)):
        mine = [s for f, s in plats if f == fi]
        if not mine:
            continue
        cl = _cluster(
            np.array([s.value for s in mine]), np.array([float(s.n) for s in mine]), jump_px
        )
        centres_f = np.sort(np.array([c[0] for c in cl]))
        i0 = int(np.argmin(np.abs(centres_f)))
        if abs(centres_f[i0]) <= 2 * jump_px:
            ref_ok = True
        if len(centres_f) >= 2:
            d = np.diff(centres_f)
            spacings.extend(d.tolist())
            signs.append(np.sign(centres_f[-1] + centres_f[0] - 2 * centres_f[i0]))
    if not ref_ok:
        return GrooveFailure(
            "no plateau at the reference in any calibration frame: is the reference stripe "
            "from the same probe and the smooth bore?"
        )
    if not spacings:
        return GrooveFailure("no frame shows two step levels")
    spacing = float(np.median(spacings))
    if not spacing > 2 * jump_px:
        return GrooveFailure(f"step levels {spacing:.2f} px apart: too close to separate")
    sign = 1.0 if np.sum(signs) >= 0 else -1.0
    notes: list[str] = []
    xs, us, ds = [], [], []
    levels_seen: set[int] = set()
    for fi, s in plats:
        level = round(sign * s.value / spacing)
        if level < 0:
            return GrooveFailure(
                f"plateaus on both sides of the reference (one at {s.value:.2f} px): cannot "
                "order the steps by depth"
            )
        if level > n_steps:
            note = f"plateau levels deeper than {n_steps} steps ignored"
            if note not in notes:
                notes.append(note)
            continue
        levels_seen.add(level)
        prof = np.asarray(displacement_profiles[fi], dtype=np.float64)
        xs.append(prof[s.start : s.stop])
        us.append(np.arange(s.start, s.stop, dtype=np.float64))
        ds.append(np.full(s.n, level * step_depth_mm))
    if len(levels_seen) < 2:
        return GrooveFailure(f"only levels {sorted(levels_seen)} seen: need two or more")
    n_left, n_right = 0, max(levels_seen)
    n_levels = min(max(n_left, n_right), n_steps)
    W = len(np.asarray(displacement_profiles[0]))
    rel = fit_depth_relation(
        np.concatenate(xs),
        np.concatenate(ds),
        np.concatenate(us),
        degree=min(degree, max(n_levels, 1)),
        u_degree=u_degree,
        image_width=W,
    )
    if isinstance(rel, DepthRelation):
        rel.notes.extend(notes)
    return rel


# --------------------------------------------------------------------------- measurements


@dataclass
class PlateauDepth:
    """Depth of one plateau along a stripe, by both methods.

    ``columns`` [start, stop); ``relative_mm`` from the depth relation, ``triangulated_mm``
    from ray ∩ plane (NaN when no plane is given); ``z_mm``/``theta_rad`` where it lies
    (bore frame, from triangulation); ``n`` columns; ``sigma_mm`` robust spread per column.
    """

    start: int
    stop: int
    relative_mm: float
    triangulated_mm: float
    z_mm: float
    theta_rad: float
    arc_mm: float
    n: int
    sigma_mm: float


def plateau_depths(
    v_px: ArrayLike,
    v_ref_px: ArrayLike | None,
    relation: DepthRelation | None,
    view: ProbeView | None = None,
    *,
    jump_px: float = tol.SEGMENT_JUMP_PX,
) -> list[PlateauDepth]:
    """Plateaus of one stripe (v per column u) and their depths by both methods.

    Without a reference stripe (``v_ref_px`` None: no laser calibration) the plateaus are
    found on the triangulated depth profile instead (``view`` required), with a jump of
    ``SEGMENT_JUMP_MM``: a displacement against the stripe itself would be zero everywhere
    and merge every step into one plateau.
    """
    v = np.asarray(v_px, dtype=np.float64)
    u = np.arange(len(v), dtype=np.float64)
    if v_ref_px is None:
        if view is None:
            raise ValueError("plateau_depths needs v_ref_px or a view")
        dv = np.full(len(v), np.nan)
        ok = np.isfinite(v)
        r_all, _, _ = cylindrical(triangulate_bore(view, np.stack([u[ok], v[ok]], axis=1)))
        dv[ok] = r_all - view.radius_mm
        segments = segment_profile(dv, jump=tol.SEGMENT_JUMP_MM)
        relation = None
    else:
        dv = v - np.asarray(v_ref_px, dtype=np.float64)
        segments = segment_profile(dv, jump=jump_px)
    out = []
    for s in segments:
        sl = slice(s.start, s.stop)
        if relation is not None:
            d_col = relation.depth(dv[sl], u[sl])
            rel, sig = float(np.median(d_col)), float(np.std(d_col))
        else:
            rel = sig = math.nan
        tri = z = th = arc = math.nan
        if view is not None:
            q = np.stack([u[sl], v[sl]], axis=1)
            r, theta, zz = cylindrical(triangulate_bore(view, q))
            tri = float(np.median(r - view.radius_mm))
            z, th = float(np.median(zz)), float(np.median(theta))
            arc = float(abs(theta[-1] - theta[0]) * view.radius_mm)
        out.append(PlateauDepth(s.start, s.stop, rel, tri, z, th, arc, s.n, sig))
    return out


# --------------------------------------------------------------------------- synthesis


def probe_view_nominal(
    camera: CameraModel,
    radius_mm: float,
    station_z_mm: float = 0.0,
    *,
    camera_mirror_z_mm: float = 30.0,
    laser_mirror_z_mm: float = 80.0,
    sheet_rotation_rad: float = 0.0,
) -> ProbeView:
    """The seed 1 probe unfolded (render's conventions, :mod:`boresim.render.probe`).

    Virtual camera at ``(−z_cm, 0, z_cm)`` (the camera at the probe origin reflected in the
    45° mirror at ``z_cm``) looking along +x: x_cam = −y_bore, y_cam = +z_bore (image rows
    run along the axis), z_cam = +x_bore; improper (det −1). The sheet leaves the laser
    mirror at ``z_lm`` on the axis along ``(sin β, 0, −cos β)`` with β = 45° +
    ``sheet_rotation_rad``, its fan along y.
    """
    R_cv = np.column_stack([[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    T = np.eye(4)
    T[:3, :3] = R_cv
    T[:3, 3] = (-camera_mirror_z_mm, 0.0, camera_mirror_z_mm + station_z_mm)
    beta = math.pi / 4 + sheet_rotation_rad
    d_out = np.array([math.sin(beta), 0.0, -math.cos(beta)])
    n = np.cross(np.array([0.0, 1.0, 0.0]), d_out)
    n /= np.linalg.norm(n)
    p0 = np.array([0.0, 0.0, laser_mirror_z_mm + station_z_mm])
    plane_bore = Plane(n, float(n @ p0), "bore")
    plane_cam = plane_bore.transformed(np.linalg.inv(T), "cam")
    return ProbeView(camera, plane_cam, T, float(radius_mm))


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


# --------------------------------------------------------------------------- datasets


def rig_plane_cam(ds: Any) -> Plane:
    """The nominal light plane (virtual-camera frame) of the rig's probe and laser as drawn:
    what :func:`stripe_frames_profiles` uses when no calibrated plane is given."""
    from boresim.render import probe as P
    from boresim.scene import Laser, Probe

    probe = Probe.model_validate(ds.rig_section("probe"))
    laser = Laser.model_validate(ds.rig_section("laser"))
    D = P.working_distance_mm(probe, part_info(ds)["R"])
    pl = P.sheet_planes_probe(probe, laser, D)[0]
    pc = pl.transformed(P.invert_any(P.T_probe_cam_virtual(probe)))
    return Plane.from_list(pc.as_list())


def rig_probe(ds: Any) -> tuple[Array, float]:
    """The rig's probe as drawn (rig.json): ``T_probe_cam`` of its unfolded camera (4x4)
    and the part's nominal bore radius (mm)."""
    from boresim.render import probe as P
    from boresim.scene import Probe

    probe = Probe.model_validate(ds.rig_section("probe"))
    return P.T_probe_cam_virtual(probe), part_info(ds)["R"]


def rig_view(
    frame: dict[str, Any],
    camera: CameraModel,
    plane_cam: Plane,
    T_probe_cam: Array,
    radius_mm: float,
) -> ProbeView:
    """The probe view of one stripe frame as the rig knows it: ``camera`` and ``plane_cam``
    (calibrated), the probe as drawn (:func:`rig_probe`) at the frame's commanded stage
    position (frames.json ``stage``)."""
    from boresim.render import probe as P
    from boresim.scene import ProbePose

    stage = frame.get("stage") or {}
    if "z_mm" not in stage:
        raise ValueError(f"frame {frame['id']!r}: frames.json gives no stage position (stage.z_mm)")
    pose = ProbePose(z_mm=float(stage["z_mm"]), roll_deg=float(stage.get("roll_deg", 0.0)))
    return ProbeView(camera, plane_cam, P.T_bore_probe(pose) @ T_probe_cam, radius_mm)


def part_info(ds: Any) -> dict[str, Any]:
    """The rig's part as drawn: ``{"kind", "R" (nominal bore radius, mm), "part" (rig.json
    dict)}``."""
    part = ds.rig_section("part")
    if part.get("kind") == "rifled_bore":
        return {"kind": "rifled_bore", "R": part.get("caliber_mm", 30.0) / 2.0, "part": part}
    return {
        "kind": "calibration_cylinder",
        "R": part.get("bore_diameter_mm", 100.0) / 2.0,
        "part": part,
    }


def stripe_frames_profiles(
    ds: Any, camera: CameraModel, plane_cam: Plane | None = None, method: str = "steger"
) -> list[dict[str, Any]]:
    """Extract the stripe of every stripe frame: v per column and its bore z, triangulated
    through ``camera``, ``plane_cam`` (default: the rig's nominal plane) and the probe at
    the commanded station (:func:`rig_view`).

    Returns one dict per frame: ``frame``, ``v`` (W,) px, ``z_mm`` (median bore z of the
    stripe, NaN if none), ``result`` (the :class:`~boresim.calib.stripe.StripeCentres` or
    failure), ``view``.
    """
    from boresim.calib.stripe import StripeCentres, extract_stripe, noise_floor_dn

    plane = plane_cam if plane_cam is not None else rig_plane_cam(ds)
    T_probe_cam, radius = rig_probe(ds)
    noise = ds.noise_model
    out = []
    for f in ds.of_kind("stripe"):
        img = ds.image(f)
        nf = noise_floor_dn(img, noise, float(f.get("exposure_s", 0.01)))
        res = extract_stripe(img, method, scan="cols", noise_dn=nf)
        W = img.shape[1]
        v = res.position_px[:, 0] if isinstance(res, StripeCentres) else np.full(W, np.nan)
        view = rig_view(f, camera, plane, T_probe_cam, radius)
        ok = np.isfinite(v)
        z = math.nan
        if ok.any():
            _, _, zz = cylindrical(triangulate_bore(view, np.stack([np.nonzero(ok)[0], v[ok]], 1)))
            z = float(np.median(zz))
        out.append({"frame": f, "v": v, "z_mm": z, "result": res, "view": view})
    return out


# --------------------------------------------------------------------------- rendered / real
# datasets: calibrate the relation, measure, score against the CAD feature table


def part_features(ds: Any) -> dict[str, Any] | None:
    """The feature table of the part as drawn (rig.json ``part``, by
    :mod:`boresim.geometry.analytic`: the function that writes features.json at build
    time), or None when the rig names no part."""
    return features_of(ds.rig_section("part"))


def features_of(part: dict[str, Any] | None) -> dict[str, Any] | None:
    """The feature table of a part block (a scene's or rig.json's ``part``)."""
    if not part:
        return None
    from boresim.geometry import analytic
    from boresim.scene import CalibrationCylinder, RifledBore

    if part.get("kind") == "rifled_bore":
        return analytic.rifled_features(RifledBore.model_validate(part))
    return analytic.cylinder_features(CalibrationCylinder.model_validate(part))


def feature_at(features: dict[str, Any] | None, z_mm: float, theta_rad: float) -> dict[str, Any]:
    """The deepest calibration-cylinder feature (step / groove) containing bore point (z, θ);
    a synthetic ``{"id": "bore", "depth_mm": 0}`` on the smooth bore (features.json
    semantics: half-open ``[z0, z1) × [θ0, θ1)``)."""
    best: dict[str, Any] = {"id": "bore", "kind": "bore", "depth_mm": 0.0, "section": None}
    for f in (features or {}).get("features", []):
        z0, z1 = f["z_mm"]
        t0, t1 = f["theta_rad"]
        if not z0 <= z_mm < z1:
            continue
        if t1 - t0 < 2 * math.pi - 1e-12 and not (
            math.fmod(theta_rad - t0 + 4 * math.pi, 2 * math.pi) < t1 - t0
        ):
            continue
        if f["depth_mm"] > best["depth_mm"] or best["id"] == "bore":
            best = f
    return best


def stripe_sigma_px(result: Any, noise_model: dict[str, Any], columns: ArrayLike) -> float:
    """Per-column std (px) of a stripe centre from its own image: the CRLB (docs/anchors.md)
    ``σ_v = C·√w·σ_n/A`` with the shot + read noise at the stripe peak,
    ``σ_n² = K·(A + b) + (K·σ_read)²`` (K gain DN/e⁻, A peak above background b, DN).

    ``peak_dn`` of Steger's result is the peak of the smoothed profile; it is scaled back to
    the raw peak by ``√(w² + σ_f²)/w``. Median over ``columns`` (scan lines of the result).
    """
    from boresim.calib.stripe import crlb_centre_formula

    cols = np.asarray(columns, dtype=np.int64)
    w = np.asarray(result.width_px[cols, 0], dtype=np.float64)
    peak = np.asarray(result.peak_dn[cols, 0], dtype=np.float64)
    bg = np.asarray(result.background_dn[cols], dtype=np.float64)
    ok = np.isfinite(w) & np.isfinite(peak) & (w > 0) & (peak > 0)
    if not ok.any():
        return math.nan
    w, peak, bg = w[ok], peak[ok], bg[ok]
    A = peak * np.sqrt(w**2 + result.sigma_px**2) / w
    K = float(noise_model.get("gain_dn_per_e", 1.0))
    read = float(noise_model.get("read_noise_e", 0.0))
    sig_n = np.sqrt(K * (A + np.maximum(bg, 0.0)) + (K * read) ** 2)
    s = [
        crlb_centre_formula(float(a), float(b), float(c))
        for a, b, c in zip(w, A, sig_n, strict=True)
    ]
    return float(np.median(s))


@dataclass
class LaserCalibration:
    """The relative method's calibration from stripe frames of the calibration cylinder.

    Attributes
    ----------
    relation : the fitted :class:`DepthRelation`.
    v_ref_px : (W,) reference stripe v per column (px) from the smooth-bore frames.
    reference_frames, calibration_frames : frame ids used.
    n_steps, step_depth_mm : the staircase assumed.
    """

    relation: DepthRelation
    v_ref_px: Array
    reference_frames: list[str]
    calibration_frames: list[str]
    n_steps: int
    step_depth_mm: float

    def __bool__(self) -> bool:
        return True

    def to_dict(self) -> dict[str, Any]:
        return {
            "relation": self.relation.to_dict(),
            "v_ref_px": [None if not np.isfinite(x) else float(x) for x in self.v_ref_px],
            "reference_frames": self.reference_frames,
            "calibration_frames": self.calibration_frames,
            "n_steps": self.n_steps,
            "step_depth_mm": self.step_depth_mm,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> LaserCalibration:
        v = np.array([np.nan if x is None else x for x in d["v_ref_px"]], float)
        return cls(
            DepthRelation.from_dict(d["relation"]),
            v,
            list(d.get("reference_frames", [])),
            list(d.get("calibration_frames", [])),
            int(d.get("n_steps", 0)),
            float(d.get("step_depth_mm", 1.0)),
        )


def _section_at(sections: Sequence[dict[str, Any]], z: float, margin: float = 2.0) -> Any:
    for s in sections:
        if s["start_mm"] - margin <= z <= s["start_mm"] + s["length_mm"] + margin:
            return s
    return None


def calibrate_laser_dataset(
    frames: Sequence[dict[str, Any]],
    part: dict[str, Any],
    *,
    u_degree: int | None = None,
) -> tuple[LaserCalibration | GrooveFailure, list[dict[str, Any]], list[dict[str, Any]]]:
    """The depth–displacement relation from the stripe frames of a calibration cylinder.

    Parameters
    ----------
    frames : :func:`stripe_frames_profiles` output.
    part : the scene's ``part`` (sections with their ``start_mm``, ``length_mm``, kind).
    u_degree : column dependence of the relation (default 2 with ≥ 3 step frames, else 0).

    Frames whose stripe (median triangulated z) lies outside every groove section are the
    smooth-bore reference; frames on stepped sections calibrate, with the largest
    ``n_steps`` of those sections (levels are numbered by displacement cluster, so frames of
    a 4-step and a 5-step section share levels 1–4).

    Returns
    -------
    (calibration or falsy failure, reference frames, step frames)
    """
    sections = part.get("sections", [])
    smooth = [
        f for f in frames if np.isfinite(f["z_mm"]) and _section_at(sections, f["z_mm"]) is None
    ]
    stepped = [
        f
        for f in frames
        if np.isfinite(f["z_mm"])
        and (s := _section_at(sections, f["z_mm"])) is not None
        and s.get("kind") == "stepped"
    ]
    if not smooth:
        return (
            GrooveFailure("no frame on the smooth bore for the reference stripe"),
            smooth,
            stepped,
        )
    if not stepped:
        return GrooveFailure("no frame on a stepped groove section"), smooth, stepped
    vs = np.array([f["v"] for f in smooth])
    v_ref = np.full(vs.shape[1], np.nan)
    some = np.isfinite(vs).any(axis=0)
    v_ref[some] = np.nanmedian(vs[:, some], axis=0)
    secs = [_section_at(sections, f["z_mm"]) for f in stepped]
    n_steps = max(int(s.get("n_steps", 4)) for s in secs)
    step = float(secs[0].get("step_depth_mm", 1.0))
    ud = u_degree if u_degree is not None else (2 if len(stepped) >= 3 else 0)
    rel = calibrate_depth_relation([f["v"] - v_ref for f in stepped], step, n_steps, u_degree=ud)
    if not isinstance(rel, DepthRelation):
        return rel, smooth, stepped
    cal = LaserCalibration(
        rel,
        v_ref,
        [f["frame"]["id"] for f in smooth],
        [f["frame"]["id"] for f in stepped],
        n_steps,
        step,
    )
    return cal, smooth, stepped


@dataclass
class DepthScore:
    """One plateau measured by both methods, next to the depth of its feature as drawn.

    ``feature`` is the features.json id (``bore`` on the smooth wall); ``nominal_mm`` its
    depth; ``sigma_h_mm`` the noise floor of this plateau (:func:`depth_sigma_mm` with the
    plateau's own σ_v, Z and L); ``tol_mm = DEPTH_TOL_SIGMAS·σ_h + DEPTH_MODEL_FLOOR_MM``.
    """

    frame: str
    feature: str
    section: int | None
    plateau: PlateauDepth
    nominal_mm: float
    sigma_v_px: float
    sigma_h_mm: float
    tol_mm: float

    @property
    def dev_relative_mm(self) -> float:
        return self.plateau.relative_mm - self.nominal_mm

    @property
    def dev_triangulated_mm(self) -> float:
        return self.plateau.triangulated_mm - self.nominal_mm

    def to_dict(self) -> dict[str, Any]:
        p = self.plateau
        return {
            "frame": self.frame,
            "feature": self.feature,
            "section": self.section,
            "z_mm": p.z_mm,
            "theta_rad": p.theta_rad,
            "columns": [p.start, p.stop],
            "n": p.n,
            "arc_mm": p.arc_mm,
            "relative_mm": p.relative_mm,
            "triangulated_mm": p.triangulated_mm,
            "nominal_mm": self.nominal_mm,
            "dev_relative_mm": self.dev_relative_mm,
            "dev_triangulated_mm": self.dev_triangulated_mm,
            "sigma_v_px": self.sigma_v_px,
            "sigma_h_mm": self.sigma_h_mm,
            "tol_mm": self.tol_mm,
        }


def score_plateaus(
    frames: Sequence[dict[str, Any]],
    calibration: LaserCalibration | None,
    features: dict[str, Any] | None,
    noise_model: dict[str, Any],
) -> list[DepthScore]:
    """Plateau depths of every frame by both methods, matched to features.json, with the
    noise-derived tolerance of each (docs/anchors.md)."""
    out = []
    for f in frames:
        v = f["v"]
        view: ProbeView = f["view"]
        rel = calibration.relation if calibration is not None else None
        ref = calibration.v_ref_px if calibration is not None else None
        for p in plateau_depths(v, ref, rel, view):
            if not np.isfinite(p.triangulated_mm):
                continue
            feat = feature_at(features, p.z_mm, p.theta_rad)
            cols = np.arange(p.start, p.stop)
            sv = stripe_sigma_px(f["result"], noise_model, cols) if f["result"] else math.nan
            X = view.plane_cam.intersect_rays(
                view.camera.rays(np.stack([cols.astype(float), v[cols]], 1))
            )
            Z = (
                float(np.median(X[np.isfinite(X[:, 2]), 2]))
                if np.isfinite(X[:, 2]).any()
                else math.nan
            )
            pl_b = view.plane_cam.transformed(view.T_bore_cam, "bore")
            beta = math.asin(min(1.0, abs(float(pl_b.n[2]))))
            f_px = float(view.camera.K[1, 1])
            sh = depth_sigma_mm(sv, Z, f_px, beta, p.n) if np.isfinite(sv) else math.nan
            out.append(
                DepthScore(
                    f["frame"]["id"],
                    str(feat["id"]),
                    feat.get("section"),
                    p,
                    float(feat["depth_mm"]) if features is not None else math.nan,
                    sv,
                    sh,
                    tol.DEPTH_TOL_SIGMAS * sh + tol.DEPTH_MODEL_FLOOR_MM,
                )
            )
    return out


@dataclass
class CylinderMeasurement:
    """`boresim measure` on a calibration cylinder: every plateau of every stripe frame
    scored against features.json, and the triangulated surface.

    Attributes
    ----------
    frames : :func:`stripe_frames_profiles` output (for plots).
    scores : per plateau, both methods against the CAD depth (:class:`DepthScore`).
    points_bore_mm : (N, 3) float64 — every stripe column triangulated, bore frame, mm.
    calibration_frames : ids of the frames the laser calibration was made on.
    """

    frames: list[dict[str, Any]]
    scores: list[DepthScore]
    points_bore_mm: Array
    calibration_frames: set[str]

    def __bool__(self) -> bool:
        return True


def measure_cylinder(
    ds: Any,
    camera: CameraModel,
    calibration: LaserCalibration | None,
    plane_cam: Plane | None = None,
    method: str = "steger",
) -> CylinderMeasurement | GrooveFailure:
    """Measure a calibration-cylinder dataset: plateau depths by the relative method (with
    ``calibration``; NaN without) and by triangulation through ``camera`` and ``plane_cam``
    (:func:`stripe_frames_profiles`), each next to the depth the drawing gives."""
    frames = stripe_frames_profiles(ds, camera, plane_cam, method)
    if not frames:
        return GrooveFailure("no stripe frames")
    scores = score_plateaus(frames, calibration, part_features(ds), ds.noise_model)
    cloud = []
    for f in frames:
        v = f["v"]
        ok = np.isfinite(v)
        if ok.any():
            cloud.append(triangulate_bore(f["view"], np.stack([np.nonzero(ok)[0], v[ok]], 1)))
    pts = np.concatenate(cloud) if cloud else np.zeros((0, 3))
    cal_frames = set(calibration.calibration_frames) if calibration is not None else set()
    return CylinderMeasurement(frames, scores, pts, cal_frames)


def write_ply(path: Any, points_mm: ArrayLike, comment: str = "bore frame, mm") -> None:
    """Write (N, 3) points (mm) as an ASCII PLY point cloud, atomically (a temporary file
    renamed into place: an existing file or symlink at ``path`` is replaced, never written
    through)."""
    import io
    from pathlib import Path

    from boresim.dataset import atomic_write_bytes

    pts = np.asarray(points_mm, dtype=np.float64).reshape(-1, 3)
    buf = io.StringIO()
    buf.write(
        f"ply\nformat ascii 1.0\ncomment {comment}\nelement vertex {len(pts)}\n"
        "property float x\nproperty float y\nproperty float z\nend_header\n"
    )
    np.savetxt(buf, pts, fmt="%.5f")
    atomic_write_bytes(Path(path), buf.getvalue().encode())
