"""Groove depth by the relative method (Shao 2018 §4.3): the depth–displacement relation and
the noise floor of a depth.

Probe geometry (Shao 2018 Fig. 1, docs/geometry.md, :mod:`boresim.optics` for the frames):
the camera sees the wall radially through its 45° mirror; the laser sheet leaves its 22.5°
mirror at β = 45° to the axis. A wall that recedes by a depth d moves the sheet's trace along
the axis by ``d·cot β`` (= d at 45°), which the camera sees as a displacement of the stripe
along the image v axis (image rows run along the bore axis; one stripe point per image
column, ``scan="cols"``).

- **Relative method.** A reference stripe ``v_ref(u)`` from the smooth bore; the displacement
  ``Δ(u) = v(u) − v_ref(u)``; a depth–displacement relation ``d = Σ_k a_k Δ^k`` (k ≥ 1, no
  constant: Δ = 0 is the nominal wall) fitted on the stepped grooves of the calibration
  cylinder, whose plateaus have known depths 0, 1, 2, … mm (:func:`calibrate_depth_relation`);
  then depth profiles of any frame (:meth:`DepthRelation.depth`). Triangulation through the
  light plane, side by side: :mod:`boresim.calib.laser.plateaus`.

Noise floor (docs/anchors.md): a depth is the difference of two stripe positions, each with
per-column std σ_v, and ``Δ ≈ f·d·cot β/Z``; so ``σ_h = √2·σ_v·Z/(f·cot β)`` per column and
``σ_h/√L`` over L independent columns (:func:`depth_sigma_mm`). A tilt δ of the laser mirror
in the plane of incidence turns the sheet by 2δ: β' = β ± 2δ, and a relation that assumes β
reads ``d·cot β'/cot β`` (≈ d·(1 ∓ 4δ) at 45°), less the share the moved trace takes back
through perspective (:func:`tilt_depth_ratio`; exact, and for triangulation with the
nominal plane: :func:`boresim.synth.laser.sheet_error_bias`); calibrating the
relation with the same (tilted) probe absorbs it — that is the point of the relative method.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from boresim.calib.failure import Failure
from boresim.calib.laser import tolerances as tol

Array = NDArray[np.float64]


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

    Each plateau loses ``edge`` columns at both ends (blur and shadows at step walls, Shao 2018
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

    The relation of Shao 2018 §4.3 with a slow dependence on the image column u: across the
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
    """The depth–displacement relation from stripes across stepped grooves (Shao 2018 §4.3).

    Parameters
    ----------
    displacement_profiles : per frame, (W,) displacement ``v − v_ref`` per column (px), NaN
        where there is no stripe.
    step_depth_mm, n_steps : the staircase (1 mm steps; 4 or 5 of them in Shao 2018).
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
