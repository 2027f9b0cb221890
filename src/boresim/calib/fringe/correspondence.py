"""The camera pixel → projector coordinate correspondence: both axes decoded from whatever
pattern sets were projected and combined (unwrapping by Gray code, temporal periods, or
none when the period already covers the DMD, as trapezoid paper's six patterns)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from boresim.calib.fringe.flags import FLAG_EDGE, FLAG_NO_DATA
from boresim.calib.fringe.phase import (
    WrappedPhase,
    decode_gray,
    decode_sinusoid,
    decode_trapezoid,
    gray_bits_for_period,
)
from boresim.calib.fringe.tolerances import (
    DARK_DN,
    EDGE_ERODE_PX,
    EDGE_WRAP_FRACTION,
    MIN_CONTRAST,
    MIN_MODULATION_DN,
)
from boresim.calib.fringe.unwrap import (
    AxisMap,
    FringeFailure,
    period_jump_check,
    unwrap_gray,
    unwrap_temporal,
)
from boresim.patterns import PatternSpec

Array = NDArray[np.float64]


@dataclass
class Correspondence:
    """Camera pixel → projector coordinate maps (the "projector captures images" link).

    Attributes
    ----------
    u_p, v_p : (H, W) float64 — DMD coordinates seen by each camera pixel centre, DMD px
        ((0, 0) = centre of the first DMD pixel); NaN where invalid.
    mask : (H, W) bool — both coordinates valid.
    flags : (H, W) uint16 — OR of both axes' reason bits.
    modulation : (H, W) float64 — DN (the smaller of both axes).
    projector_size : (width, height) of the DMD.
    info : how each axis was decoded.
    """

    u_p: Array
    v_p: Array
    mask: NDArray[np.bool_]
    flags: NDArray[np.uint16]
    modulation: Array
    projector_size: tuple[int, int]
    info: dict[str, Any] = field(default_factory=dict)

    def __bool__(self) -> bool:
        return True

    @property
    def uv(self) -> Array:
        """(H, W, 2) ``(u_p, v_p)``."""
        return np.stack([self.u_p, self.v_p], axis=-1)

    def error_vs(
        self,
        proj_uv_true: ArrayLike,
        truth_mask: ArrayLike | None = None,
        *,
        edge_px: int = EDGE_ERODE_PX,
    ) -> dict[str, float]:
        """Errors against the true projector coordinates (H, W, 2): RMS/p99/max per axis (px)
        over pixels valid in both; ``coverage`` is the fraction of the true mask, less its
        ``edge_px`` border (dropped by design, :data:`EDGE_ERODE_PX`), that was decoded."""
        from scipy.ndimage import binary_erosion

        t = np.asarray(proj_uv_true, dtype=np.float64)
        tm = np.all(np.isfinite(t), axis=-1) if truth_mask is None else np.asarray(truth_mask, bool)
        interior = binary_erosion(tm, iterations=edge_px, border_value=1) if edge_px else tm
        out: dict[str, float] = {
            "coverage": float((self.mask & interior).sum() / max(1, interior.sum()))
        }
        both = self.mask & tm
        for name, est, k in (("u", self.u_p, 0), ("v", self.v_p, 1)):
            e = (est - t[..., k])[both]
            if e.size:
                out[f"{name}_rms_px"] = float(np.sqrt(np.mean(e * e)))
                out[f"{name}_p99_px"] = float(np.percentile(np.abs(e), 99))
                out[f"{name}_max_px"] = float(np.max(np.abs(e)))
        return out


def combine_axes(
    u: AxisMap, v: AxisMap, projector_size: tuple[int, int], *, edge_px: int = EDGE_ERODE_PX
) -> Correspondence:
    """Assemble the correspondence from the u_p (axis x) and v_p (axis y) maps.

    Pixels within ``edge_px`` of the border of the valid region get ``FLAG_EDGE`` (mixed
    pixels, see :data:`EDGE_ERODE_PX`); 0 keeps them.
    """
    mask = u.mask & v.mask
    flags = u.flags | v.flags
    flags = flags | np.where((u.mask ^ v.mask) & (flags == 0), FLAG_NO_DATA, 0).astype(np.uint16)
    if edge_px > 0:
        from scipy.ndimage import binary_erosion

        inner = binary_erosion(mask, iterations=int(edge_px), border_value=1)
        flags = flags | np.where(mask & ~inner, FLAG_EDGE, 0).astype(np.uint16)
        mask = inner
    return Correspondence(
        np.where(mask, u.coord, np.nan),
        np.where(mask, v.coord, np.nan),
        mask,
        flags,
        np.fmin(u.modulation, v.modulation),
        (int(projector_size[0]), int(projector_size[1])),
        {"u": {"method": u.method, **u.info}, "v": {"method": v.method, **v.info}},
    )


@dataclass
class FrameStack:
    """The images of one pattern set along one axis (what a decoder consumes).

    Attributes
    ----------
    spec : the pattern set. images : (count, H, W) float64, DN, in shift/bit order.
    """

    spec: PatternSpec
    images: Array


def decode_axis(
    stacks: Sequence[FrameStack],
    axis: str,
    extent_px: float,
    *,
    phase_kind: str = "trapezoidal",
    white: ArrayLike | None = None,
    black: ArrayLike | None = None,
    saturation_dn: float | None = None,
    dark_dn: float = DARK_DN,
    min_contrast: float = MIN_CONTRAST,
    min_modulation_dn: float = MIN_MODULATION_DN,
    jump_check: bool = True,
) -> AxisMap | FringeFailure:
    """Decode and unwrap one axis from whatever pattern sets were projected.

    Parameters
    ----------
    stacks : pattern sets (any kinds); those along ``axis`` are used.
    axis : "x" (u_p) or "y" (v_p). extent_px : DMD width (x) or height (y).
    phase_kind : which phase family gives the fine coordinate ("trapezoidal" or
        "sinusoidal"); all periods of that family take part in temporal unwrapping.
    white, black : (H, W) full-on / full-off frames: the Gray threshold (their mean) and
        contrast. Without them the threshold is the fine phase set's
        :attr:`WrappedPhase.mid_level`.

    Unwrapping, in order of preference: Gray code (if projected), temporal (if a period of
    the family covers the extent), none (the single period covers the extent). Otherwise a
    :class:`FringeFailure` names what is missing.
    """
    kw: dict[str, Any] = {
        "saturation_dn": saturation_dn,
        "dark_dn": dark_dn,
        "min_contrast": min_contrast,
        "min_modulation_dn": min_modulation_dn,
        "axis": axis,
    }
    mine = [s for s in stacks if s.spec.axis == axis]
    fam = [s for s in mine if s.spec.kind == phase_kind]
    if not fam:
        return FringeFailure(f"no {phase_kind} patterns along axis {axis}")
    phases: list[WrappedPhase] = []
    for s in fam:
        if s.spec.kind == "trapezoidal":
            phases.append(decode_trapezoid(s.images, s.spec.period_px, **kw))
        elif s.spec.kind == "sinusoidal":
            phases.append(decode_sinusoid(s.images, s.spec.period_px, **kw))
        else:
            return FringeFailure(f"{phase_kind!r} is not a phase pattern")
    fine = min(phases, key=lambda p: p.period_px)
    grays = [s for s in mine if s.spec.kind == "gray"]
    result: AxisMap | FringeFailure
    if grays:
        g = grays[0]
        if white is not None and black is not None:
            w_ = np.asarray(white, dtype=np.float64)
            b_ = np.asarray(black, dtype=np.float64)
            thr, con = 0.5 * (w_ + b_), w_ - b_
        else:
            thr, con = fine.mid_level, None
        m = gray_bits_for_period(fine.period_px, g.spec.n_bits)
        gd = decode_gray(
            g.images,
            g.spec.n_bits,
            thr,
            use_bits=m,
            contrast=con,
            min_contrast_dn=min_modulation_dn,
        )
        result = unwrap_gray(fine, gd)
    elif max(p.period_px for p in phases) >= extent_px:
        if len(phases) == 1:
            p = phases[0]
            f = np.where(p.frac > 1.0 - EDGE_WRAP_FRACTION, p.frac - 1.0, p.frac)
            result = AxisMap(
                p.period_px * f,
                p.mask,
                p.flags,
                p.modulation,
                axis,
                "single-period",
                {"period_px": p.period_px},
            )
        else:
            result = unwrap_temporal(phases)
    else:
        return FringeFailure(
            f"axis {axis}: period {fine.period_px:g} px < DMD extent {extent_px:g} px and no "
            "Gray code or covering period was projected: the phase cannot be unwrapped"
        )
    if isinstance(result, AxisMap) and jump_check:
        result = period_jump_check(result, fine.period_px)
    return result


def decode_correspondence(
    stacks: Sequence[FrameStack],
    projector_size: tuple[int, int],
    *,
    edge_px: int = EDGE_ERODE_PX,
    **kwargs: Any,
) -> Correspondence | FringeFailure:
    """Both axes (:func:`decode_axis`, ``kwargs``) combined into a :class:`Correspondence`
    (:func:`combine_axes`, ``edge_px``)."""
    w, h = projector_size
    u = decode_axis(stacks, "x", float(w), **kwargs)
    if isinstance(u, FringeFailure):
        return u
    v = decode_axis(stacks, "y", float(h), **kwargs)
    if isinstance(v, FringeFailure):
        return v
    return combine_axes(u, v, projector_size, edge_px=edge_px)
