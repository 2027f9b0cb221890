"""Unwrapping a wrapped phase into a DMD coordinate: Gray code (the truncated code names a
cell of ``2^s ≤ T/2`` columns, the phase picks the period), temporal multi-period
(hierarchical: a period covering the DMD, then finer ones), and the period-jump check
against the 8-neighbourhood. Errors are flagged, not hidden: every rejected pixel carries a
reason bit in ``flags``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from boresim.calib.failure import Failure
from boresim.calib.fringe.flags import (
    FLAG_GRAY_DISAGREES,
    FLAG_ISOLATED,
    FLAG_PERIOD_JUMP,
    FLAG_TEMPORAL_DISAGREES,
)
from boresim.calib.fringe.phase import GrayDecode, WrappedPhase
from boresim.calib.fringe.tolerances import (
    EDGE_WRAP_FRACTION,
    GRAY_GUARD_FRACTION,
    ISOLATED_REGION_FRACTION,
    JUMP_FRACTION,
    TEMPORAL_GUARD_FRACTION,
)

Array = NDArray[np.float64]


@dataclass
class AxisMap:
    """Unwrapped DMD coordinate along one axis per camera pixel.

    Attributes
    ----------
    coord : (H, W) float64 — u_p (axis x) or v_p (axis y), DMD px; NaN where invalid.
    mask : (H, W) bool. flags : (H, W) uint16 reason bits.
    modulation : (H, W) DN of the finest phase set.
    method : how it was unwrapped ("gray", "temporal", "single-period").
    """

    coord: Array
    mask: NDArray[np.bool_]
    flags: NDArray[np.uint16]
    modulation: Array
    axis: str
    method: str
    info: dict[str, Any] = field(default_factory=dict)


class FringeFailure(Failure):
    """A decode that could not be done (falsy; ``reason`` in one line)."""


def unwrap_gray(
    phase: WrappedPhase, gray: GrayDecode, *, guard_fraction: float = GRAY_GUARD_FRACTION
) -> AxisMap | FringeFailure:
    """Unwrap with a Gray code: ``x = T·(frac + k)``, k chosen nearest the cell centre.

    The cell must be at most T/2 wide, so a cell centre is within T/2 of the truth even for
    a pixel at a cell edge whose transition bit was misread. A result farther than
    ``cell/2 + guard`` from its cell centre (guard = ``guard_fraction·(T/2 − cell/2)``) means
    Gray code and phase disagree: flagged ``FLAG_GRAY_DISAGREES``.
    """
    T = phase.period_px
    if gray.cell_px > T / 2:
        return FringeFailure(
            f"Gray cell {gray.cell_px} px wider than half the period ({T / 2:g} px): use more "
            "bit planes"
        )
    c = gray.centre_px
    with np.errstate(invalid="ignore"):
        k = np.round((c - T * phase.frac) / T)
        x = T * (phase.frac + k)
        d = np.abs(x - c)
    flags = phase.flags | gray.flags
    guard = guard_fraction * (T / 2 - gray.cell_px / 2)
    bad = phase.mask & gray.mask & ~(d <= gray.cell_px / 2 + guard)
    flags = flags | np.where(bad, FLAG_GRAY_DISAGREES, 0).astype(np.uint16)
    mask = (flags == 0) & np.isfinite(x)
    return AxisMap(
        np.where(mask, x, np.nan),
        mask,
        flags,
        phase.modulation,
        phase.axis,
        "gray",
        {"period_px": T, "cell_px": gray.cell_px, "guard_px": guard},
    )


def unwrap_temporal(
    phases: Sequence[WrappedPhase], *, guard_fraction: float = TEMPORAL_GUARD_FRACTION
) -> AxisMap | FringeFailure:
    """Hierarchical multi-period unwrapping, coarse to fine.

    The coarsest period must cover the DMD along the axis (its phase is unambiguous,
    coordinates down to −EDGE_WRAP_FRACTION·T are read as negative); each finer period
    takes the order nearest the previous estimate. Ratios of successive periods up to
    ~0.35·T_coarse/σ_x keep the order right; a result farther than ``guard_fraction·T`` from
    the coarser estimate is flagged ``FLAG_TEMPORAL_DISAGREES``.
    """
    if not phases:
        return FringeFailure("no phase sets to unwrap")
    ps = sorted(phases, key=lambda p: -p.period_px)
    T0 = ps[0].period_px
    f0 = ps[0].frac
    x = T0 * np.where(f0 > 1.0 - EDGE_WRAP_FRACTION, f0 - 1.0, f0)
    flags = ps[0].flags.copy()
    for p in ps[1:]:
        T = p.period_px
        with np.errstate(invalid="ignore"):
            k = np.round((x - T * p.frac) / T)
            xn = T * (p.frac + k)
            bad = np.isfinite(x) & p.mask & ~(np.abs(xn - x) <= guard_fraction * T)
        flags |= p.flags
        flags |= np.where(bad, FLAG_TEMPORAL_DISAGREES, 0).astype(np.uint16)
        x = xn
    mask = (flags == 0) & np.isfinite(x)
    return AxisMap(
        np.where(mask, x, np.nan),
        mask,
        flags,
        ps[-1].modulation,
        ps[-1].axis,
        "temporal",
        {"periods_px": [p.period_px for p in ps]},
    )


def period_jump_check(
    amap: AxisMap,
    period_px: float,
    *,
    fraction: float = JUMP_FRACTION,
    region_fraction: float = ISOLATED_REGION_FRACTION,
) -> AxisMap:
    """Flag fringe-order errors by their jumps against the neighbourhood. Returns a new map.

    - Period jump: a pixel that differs by more than ``fraction·T`` from more than half of
      its valid 8-neighbours (an isolated misread; at a true depth edge about half disagree
      and the pixels are kept) gets ``FLAG_PERIOD_JUMP``.
    - Isolated region: the pixels with no jump to any 4-neighbour are grouped into
      4-connected regions; a region smaller than ``region_fraction`` of the largest one (a
      patch of misread order, consistent inside, jumping at its border) gets
      ``FLAG_ISOLATED``, and so do jump-border pixels consistent with no large region.
      A genuinely separate small object in the scene is flagged too: lower
      ``region_fraction`` (0 disables the check) when a scene has such parts.
    """
    from scipy.ndimage import label

    x = amap.coord
    ok = amap.mask.copy()
    H, W = x.shape
    lim = fraction * period_px
    pad = np.pad(np.where(ok, x, np.nan), 1, constant_values=np.nan)
    n_valid = np.zeros((H, W), dtype=np.int32)
    n_bad = np.zeros((H, W), dtype=np.int32)
    bad4 = np.zeros((H, W), dtype=bool)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            if dx == 0 and dy == 0:
                continue
            nb = pad[1 + dy : 1 + dy + H, 1 + dx : 1 + dx + W]
            v = np.isfinite(nb)
            n_valid += v
            with np.errstate(invalid="ignore"):
                jump = v & (np.abs(nb - x) > lim)
            n_bad += jump
            if dx == 0 or dy == 0:
                bad4 |= jump
    jump_px = ok & (2 * n_bad > n_valid)
    isolated = np.zeros((H, W), dtype=bool)
    if region_fraction > 0:
        core = ok & ~bad4
        lab, n = label(core)
        if n > 1:
            sizes = np.bincount(lab.ravel())[1:]
            small = np.concatenate([[False], sizes < region_fraction * sizes.max()])
            isolated = small[lab] & core
            # border pixels: isolated when every consistent 4-neighbour region is small
            border = ok & bad4 & ~jump_px
            labp = np.pad(lab, 1)
            xp = np.pad(np.where(ok, x, np.nan), 1, constant_values=np.nan)
            any_big = np.zeros((H, W), dtype=bool)
            for dy, dx in ((-1, 0), (1, 0), (0, -1), (0, 1)):
                lb = labp[1 + dy : 1 + dy + H, 1 + dx : 1 + dx + W]
                nb = xp[1 + dy : 1 + dy + H, 1 + dx : 1 + dx + W]
                with np.errstate(invalid="ignore"):
                    near = (lb > 0) & (np.abs(nb - x) <= lim)
                any_big |= near & ~small[lb]
            isolated |= border & ~any_big
    flags = amap.flags | np.where(jump_px, FLAG_PERIOD_JUMP, 0).astype(np.uint16)
    flags |= np.where(isolated, FLAG_ISOLATED, 0).astype(np.uint16)
    mask = ok & ~jump_px & ~isolated
    return AxisMap(
        np.where(mask, x, np.nan),
        mask,
        flags,
        amap.modulation,
        amap.axis,
        amap.method,
        {**amap.info, "period_jumps": int(jump_px.sum()), "isolated": int(isolated.sum())},
    )
