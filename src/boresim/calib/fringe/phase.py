"""Phase decoding of one pattern set: the trapezoid intensity ratio (Huang, Zhang & Chiang
2005), the least-squares N-step sinusoid and the truncated Gray code.

Decoding returns the *period fraction* ``frac = x/T mod 1`` (the sinusoid's phase is
``2π·frac``). Trapezoid: intensity ratio ``r = (I_med − I_min)/(I_max − I_min)`` in the
region (one of six) named by which image is largest and which smallest; the ramp value
``2·round((N−1)/2) + (−1)^(N+1)·r`` of Huang et al. (region N = 1..6, round half up) is
``6·frac`` here, read from a table derived from the pattern definition itself
(:mod:`boresim.patterns`), so decoder and patterns cannot drift apart. Sinusoid: least
squares on ``I_k = a + b·cos(φ − δ_k)``, which attains the Cramér–Rao bound
``σ_φ = (σ/b)·√(2/N)`` (docs/anchors.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from boresim.calib.fringe.flags import FLAG_DARK, FLAG_LOW_MODULATION, FLAG_SATURATED
from boresim.calib.fringe.tolerances import (
    DARK_DN,
    MIN_CONTRAST,
    MIN_MODULATION_DN,
    MIN_MODULATION_OF_PEAK,
    SATURATION_FRACTION,
)
from boresim.patterns import trapezoid

Array = NDArray[np.float64]


@dataclass
class WrappedPhase:
    """A decoded (wrapped) phase map of one pattern set along one axis.

    Attributes
    ----------
    frac : (H, W) float64 — ``x/T mod 1`` in [0, 1), NaN where not valid.
    modulation : (H, W) float64 — DN; sinusoid amplitude b, or I_max − I_min (trapezoid).
    offset : (H, W) float64 — DN; sinusoid mean a, or I_min (trapezoid).
    mask : (H, W) bool — valid pixels.
    flags : (H, W) uint16 — reason bits (FLAG_*) of invalid pixels.
    period_px : T, DMD px. kind : "trapezoidal" | "sinusoidal". axis : "x" | "y".
    """

    frac: Array
    modulation: Array
    offset: Array
    mask: NDArray[np.bool_]
    flags: NDArray[np.uint16]
    period_px: float
    kind: str
    axis: str = "x"

    @property
    def phase_rad(self) -> Array:
        """The phase ``2π·frac`` (rad)."""
        return 2.0 * math.pi * self.frac

    @property
    def mid_level(self) -> Array:
        """(H, W) DN halfway between the darkest and brightest pattern value (a binary
        pattern's decision level): ``a`` for the sinusoid, ``(I_max + I_min)/2`` else."""
        if self.kind == "sinusoidal":
            return self.offset
        return self.offset + 0.5 * self.modulation


def _quality_flags(
    images: Array,
    modulation: Array,
    offset: Array,
    saturation_dn: float | None,
    dark_dn: float,
    min_contrast: float,
    min_modulation_dn: float,
) -> NDArray[np.uint16]:
    flags = np.zeros(images.shape[1:], dtype=np.uint16)
    if saturation_dn is not None:
        flags[np.any(images >= SATURATION_FRACTION * saturation_dn, axis=0)] |= FLAG_SATURATED
    if dark_dn > 0:
        flags[np.max(images, axis=0) < dark_dn] |= FLAG_DARK
    peak = offset + modulation
    finite = modulation[np.isfinite(modulation)]
    ref = float(np.percentile(finite, 99)) if finite.size else 0.0
    floor = max(min_modulation_dn, MIN_MODULATION_OF_PEAK * ref)
    with np.errstate(invalid="ignore", divide="ignore"):
        low = ~(modulation >= floor) | ~(modulation > min_contrast * peak)
    flags[low] |= FLAG_LOW_MODULATION
    return flags


def _trapezoid_table() -> dict[tuple[int, int], tuple[int, bool]]:
    """(argmax, argmin) of the three patterns → (sixth s of the period, median rising?)."""
    table: dict[tuple[int, int], tuple[int, bool]] = {}
    for s in range(6):
        f = (s + 0.5) / 6.0
        v = (
            trapezoid(np.array([f, f + 1e-3]), 1.0, 0),
            trapezoid(np.array([f, f + 1e-3]), 1.0, 1),
            trapezoid(np.array([f, f + 1e-3]), 1.0, 2),
        )
        vals = np.array([a[0] for a in v])
        imax, imin = int(np.argmax(vals)), int(np.argmin(vals))
        imed = 3 - imax - imin
        table[(imax, imin)] = (s, bool(v[imed][1] > v[imed][0]))
    if len(table) != 6:
        raise AssertionError("trapezoid regions are not distinguishable")  # pattern changed
    return table


_TRAP_TABLE = _trapezoid_table()
# lookup over key = 4·[I0 > I1] + 2·[I1 > I2] + [I0 > I2]; −1 marks the two impossible
# (cyclic) orderings, reachable only through ties
_TRAP_SIXTH = np.full(8, -1.0)
_TRAP_RISING = np.zeros(8, dtype=bool)
for (_a, _b), (_s, _up) in _TRAP_TABLE.items():
    _rank = np.zeros(3)
    _rank[_a], _rank[_b], _rank[3 - _a - _b] = 2.0, 0.0, 1.0
    _k = 4 * int(_rank[0] > _rank[1]) + 2 * int(_rank[1] > _rank[2]) + int(_rank[0] > _rank[2])
    _TRAP_SIXTH[_k] = _s
    _TRAP_RISING[_k] = _up


def decode_trapezoid(
    images: ArrayLike,
    period_px: float,
    *,
    saturation_dn: float | None = None,
    dark_dn: float = DARK_DN,
    min_contrast: float = MIN_CONTRAST,
    min_modulation_dn: float = MIN_MODULATION_DN,
    axis: str = "x",
) -> WrappedPhase:
    """Decode three trapezoidal images by the intensity ratio (Huang, Zhang & Chiang 2005).

    Parameters
    ----------
    images : (3, H, W) — DN (black level subtracted or not: the ratio cancels an offset),
        patterns shifted by 0, T/3, 2T/3.
    period_px : T, DMD px.
    saturation_dn : full-scale DN (pixels reaching SATURATION_FRACTION of it are flagged).
    dark_dn, min_contrast, min_modulation_dn : quality thresholds (see the module defaults).

    Returns
    -------
    :class:`WrappedPhase` — ``frac = (s + p)/6`` in the sixth s of the period named by
    (argmax, argmin), ``p = r`` where the median image rises and ``1 − r`` where it falls.
    """
    stack = np.asarray(images, dtype=np.float64)
    if stack.shape[0] != 3:
        raise ValueError(f"the trapezoidal method needs 3 images, got {stack.shape[0]}")
    I0, I1, I2 = stack[0], stack[1], stack[2]
    # the ordering of the three images names the region: 3 comparisons, one 8-entry table
    key = (I0 > I1).astype(np.intp) * 4 + (I1 > I2) * 2 + (I0 > I2)
    Imax = np.maximum(np.maximum(I0, I1), I2)
    Imin = np.minimum(np.minimum(I0, I1), I2)
    Imed = I0 + I1 + I2 - Imax - Imin
    mod = Imax - Imin
    with np.errstate(invalid="ignore", divide="ignore"):
        r = np.clip((Imed - Imin) / mod, 0.0, 1.0)
    sixth = _TRAP_SIXTH[key]
    rising = _TRAP_RISING[key]
    frac = np.mod((sixth + np.where(rising, r, 1.0 - r)) / 6.0, 1.0)
    flags = _quality_flags(
        stack, mod, Imin, saturation_dn, dark_dn, min_contrast, min_modulation_dn
    )
    flags[(sixth < 0) | ~(mod > 0) | ~np.isfinite(frac)] |= FLAG_LOW_MODULATION
    mask = flags == 0
    return WrappedPhase(
        np.where(mask, frac, np.nan),
        mod,
        Imin,
        mask,
        flags,
        float(period_px),
        "trapezoidal",
        axis,
    )


def decode_sinusoid(
    images: ArrayLike,
    period_px: float,
    *,
    shifts_rad: ArrayLike | None = None,
    saturation_dn: float | None = None,
    dark_dn: float = DARK_DN,
    min_contrast: float = MIN_CONTRAST,
    min_modulation_dn: float = MIN_MODULATION_DN,
    axis: str = "x",
) -> WrappedPhase:
    """Least-squares phase of N phase-shifted sinusoids ``I_k = a + b·cos(φ − δ_k)``.

    Parameters
    ----------
    images : (N, H, W) DN, N ≥ 3. period_px : T, DMD px.
    shifts_rad : (N,) δ_k (default 2πk/N, the patterns of :func:`sinusoid`).

    Returns
    -------
    :class:`WrappedPhase` with ``frac = φ/2π mod 1``, ``modulation = b``, ``offset = a``.
    For equal shifts this is ``φ = atan2(Σ I_k sin δ_k, Σ I_k cos δ_k)``; with iid noise σ
    its std is the CRLB ``(σ/b)·√(2/N)``.
    """
    stack = np.asarray(images, dtype=np.float64)
    n = stack.shape[0]
    if n < 3:
        raise ValueError(f"N-step phase shifting needs N >= 3 images, got {n}")
    d = 2 * np.pi * np.arange(n) / n if shifts_rad is None else np.asarray(shifts_rad, float)
    A = np.stack([np.ones(n), np.cos(d), np.sin(d)], axis=1)  # a, b cos φ, b sin φ
    coef = np.tensordot(np.linalg.pinv(A), stack, axes=(1, 0))
    a, c, s = coef
    b = np.hypot(c, s)
    frac = np.mod(np.arctan2(s, c) / (2 * np.pi), 1.0)
    # quality on the peak-to-peak swing 2b over the peak a + b (as I_max − I_min over I_max)
    flags = _quality_flags(
        stack, 2.0 * b, a - b, saturation_dn, dark_dn, min_contrast, min_modulation_dn
    )
    mask = flags == 0
    return WrappedPhase(
        np.where(mask, frac, np.nan), b, a, mask, flags, float(period_px), "sinusoidal", axis
    )


def sinusoid_crlb_rad(sigma_dn: float, modulation_dn: float, n_steps: int) -> float:
    """Cramér–Rao bound of the N-step phase, ``(σ/b)·√(2/N)`` (rad)."""
    return float(sigma_dn / modulation_dn * math.sqrt(2.0 / n_steps))


@dataclass
class GrayDecode:
    """Truncated Gray code per camera pixel.

    Attributes
    ----------
    cell : (H, W) int64 — index of the cell of ``cell_px`` DMD columns/rows, −1 if invalid.
    cell_px : int, the cell width 2^s (s = n_bits − bits used).
    mask : (H, W) bool. flags : (H, W) uint16.
    """

    cell: NDArray[np.int64]
    cell_px: int
    mask: NDArray[np.bool_]
    flags: NDArray[np.uint16]

    @property
    def centre_px(self) -> Array:
        """(H, W) DMD coordinate of the cell centres (NaN where invalid)."""
        c = (self.cell + 0.5) * self.cell_px - 0.5
        return np.where(self.mask, c, np.nan)


def decode_gray(
    images: ArrayLike,
    n_bits: int,
    threshold: ArrayLike,
    *,
    use_bits: int | None = None,
    contrast: ArrayLike | None = None,
    min_contrast_dn: float = 0.0,
) -> GrayDecode:
    """Decode the top ``use_bits`` planes of a Gray code (MSB first).

    Parameters
    ----------
    images : (n_bits, H, W) DN. n_bits : planes projected.
    threshold : (H, W) — per-pixel decision level, e.g. (white + black)/2.
    use_bits : planes to use (default all); the top m planes of a Gray code are the Gray
        code of ``floor(c / 2^(n_bits − m))``, so fewer planes give wider cells.
    contrast, min_contrast_dn : white − black per pixel and its floor (pixels below are
        flagged dark).
    """
    stack = np.asarray(images, dtype=np.float64)
    m = n_bits if use_bits is None else int(use_bits)
    if not 1 <= m <= n_bits or stack.shape[0] < m:
        raise ValueError(f"use_bits must be 1..{n_bits} with that many images")
    thr = np.asarray(threshold, dtype=np.float64)
    bits = stack[:m] > thr[None]
    b = bits[0].astype(np.int64)
    code = b.copy()
    for k in range(1, m):
        b = b ^ bits[k].astype(np.int64)
        code = (code << 1) | b
    flags = np.zeros(thr.shape, dtype=np.uint16)
    if contrast is not None:
        flags[~(np.asarray(contrast, dtype=np.float64) > min_contrast_dn)] |= FLAG_DARK
    mask = flags == 0
    return GrayDecode(np.where(mask, code, -1), 1 << (n_bits - m), mask, flags)


def gray_bits_for_period(period_px: float, n_bits: int) -> int:
    """Planes of an ``n_bits`` Gray code to use with period T: cells of 2^s ≤ T/2 px."""
    s = math.floor(math.log2(max(period_px / 2.0, 1.0)))
    return max(1, n_bits - max(0, s))
