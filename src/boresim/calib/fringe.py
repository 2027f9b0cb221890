"""Fringe projection (seed 2; docs/calibration.md): patterns, phase decoding, unwrapping, and the
camera pixel → projector coordinate correspondence. Pure numpy (scipy only for image
filters); never imports ``render``.

Coordinates. ``x`` is a DMD coordinate in projector pixels, (0, 0) = centre of the first DMD
pixel: ``u_p`` for patterns along axis ``x`` (varying across columns), ``v_p`` for axis ``y``.
Patterns are functions of the continuous ``x`` with values in [0, 1]; they mirror
``boresim.render.fringe`` exactly (a test checks both agree):

- trapezoidal (seed 2; Huang, Zhang & Chiang 2005, Opt. Eng. 44(12) 123601): three patterns
  per axis shifted by T/3, ``I_k(x) = trap(frac((x − kT/3)/T))`` with ``trap`` = 1 on
  [0, 1/6) ∪ [5/6, 1), falling on [1/6, 1/3), 0 on [1/3, 2/3), rising on [2/3, 5/6);
- sinusoidal N-step: ``I_k = ½ + ½·cos(2πx/T − 2πk/N)``;
- Gray code: ``n_bits`` planes (MSB first) of the reflected Gray code of ``floor(x + ½)``.

Decoding returns the *period fraction* ``frac = x/T mod 1`` (the sinusoid's phase is
``2π·frac``). Trapezoid: intensity ratio ``r = (I_med − I_min)/(I_max − I_min)`` in the
region (one of six) named by which image is largest and which smallest; the ramp value
``2·round((N−1)/2) + (−1)^(N+1)·r`` of Huang et al. (region N = 1..6, round half up) is
``6·frac`` here, read
from a table derived from the pattern definition itself, so decoder and patterns cannot
drift apart. Sinusoid: least squares on ``I_k = a + b·cos(φ − δ_k)``, which attains the
Cramér–Rao bound ``σ_φ = (σ/b)·√(2/N)`` (docs/anchors.md).

Unwrapping: Gray code (the truncated code names a cell of ``2^s ≤ T/2`` columns, the phase
picks the period), temporal multi-period (hierarchical: a period covering the DMD, then
finer ones), or none when the period already covers the DMD (seed 2's six patterns).
Errors are flagged, not hidden: Gray/phase disagreement beyond the cell half-width plus a
guard, a coarse/fine disagreement of the temporal hierarchy, and a period-jump check against
the 8-neighbourhood. Every rejected pixel carries a reason bit in ``flags``.

Synthesis (:func:`synthesize_fringe`): the fringe tests' set-up — a camera and a projector
(``CameraModel`` each), a surface (:class:`Plane`, :class:`Sphere`, :class:`Cylinder`) in the
camera frame; each camera pixel's ray meets the surface, the point is projected into the
projector, the pattern is evaluated there (optionally blurred: projector defocus, exact for
these 1-D patterns; camera defocus, a Gaussian filter of the image) and seeded sensor noise
is added.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from boresim.calib.failure import Failure
from boresim.camera import CameraModel
from boresim.geom import Surface
from boresim.transforms import apply, apply_dir, invert

Array = NDArray[np.float64]
log = logging.getLogger(__name__)

# --------------------------------------------------------------------------- tolerances
# Every default of the fringe and projector code lives here (projector.py imports them).

#: A pixel is saturated when any frame reaches this fraction of the full-scale DN.
SATURATION_FRACTION = 0.995
#: A pixel is dark when its brightest frame is below this many DN above the black level
#: (given explicitly per decode; 0 disables the check).
DARK_DN = 0.0
#: Low modulation: b (sinusoid amplitude, or I_max − I_min of the trapezoid) below this
#: fraction of the offset a + b (0..1 contrast). Dark board squares still pass at 0.05.
MIN_CONTRAST = 0.05
#: Low modulation in absolute DN (used when the noise level is known: ~5 σ).
MIN_MODULATION_DN = 0.0
#: Low modulation relative to the frame: below this fraction of the 99th percentile of the
#: modulation over the image. Rejects unlit background even when the black level is 0 (where
#: the contrast test passes noise); a dark board square (albedo 0.15 of 0.9) keeps ~17 %.
MIN_MODULATION_OF_PEAK = 0.05
#: Gray/phase disagreement allowed beyond the half-width of a Gray cell, as a fraction of
#: the margin left to the period's half-width (T/2 − cell/2): half the margin.
GRAY_GUARD_FRACTION = 0.5
#: Temporal unwrapping: a fine period is trusted when the coarse estimate lies within this
#: fraction of the fine period of the unwrapped value (ideal ≤ 0.5 − noise).
TEMPORAL_GUARD_FRACTION = 0.35
#: Period-jump check: a pixel whose unwrapped coordinate differs from more than half of
#: its valid 8-neighbours by more than this fraction of the period is flagged.
JUMP_FRACTION = 0.5
#: Isolated-region check: regions of mutually consistent pixels (neighbours within
#: JUMP_FRACTION·T) smaller than this fraction of the largest region are flagged (a patch
#: of misread fringe order is consistent inside and jumps at its border).
ISOLATED_REGION_FRACTION = 0.02
#: Pixels within this many pixels of the border of the valid region are dropped: a camera
#: pixel straddling the edge of the board (or a depth edge) mixes two surfaces, and its
#: decoded coordinate lies between theirs (errors of 2–5 DMD px on rendered boards, measured).
EDGE_ERODE_PX = 2
#: Widest coarse period that may wrap at the DMD edge: coordinates within this fraction of
#: the period below 0 are read as negative (the DMD edge pixel's centre is at −0.5 + ε).
EDGE_WRAP_FRACTION = 0.02
#: Fine-grid step of the numerical blur of piecewise-constant (Gray) patterns, DMD px.
BLUR_GRID_PX = 0.05

# --- corner transfer / projector calibration (projector.py) ---------------------------
#: Moreno–Taubin homography window half-width, camera px (their paper: 47 at 1280×960...
#: scaled to the board squares here; also clipped to the square size by the caller).
HOMOGRAPHY_HALF_WINDOW_PX = 8
#: Fewest valid correspondence pixels in a homography window, and in each of its quadrants
#: about the corner (a corner at the edge of the lit area would be extrapolated).
HOMOGRAPHY_MIN_PIXELS = 20
HOMOGRAPHY_MIN_QUADRANT_PIXELS = 4
#: Pixels of a window farther than max(this, 4 × median) DMD px from the first fit are
#: dropped and the homography refitted (a stray decode must not move the corner).
HOMOGRAPHY_OUTLIER_PX = 1.0
#: Triangulation: fixed-point iterations of the constant-u_p surface with distortion.
TRIANGULATE_ITERATIONS = 4

# --------------------------------------------------------------------------- flags

FLAG_SATURATED = 1
FLAG_DARK = 2
FLAG_LOW_MODULATION = 4
FLAG_GRAY_DISAGREES = 8
FLAG_TEMPORAL_DISAGREES = 16
FLAG_PERIOD_JUMP = 32
FLAG_NO_DATA = 64
FLAG_ISOLATED = 128
FLAG_EDGE = 256
FLAG_NAMES = {
    FLAG_SATURATED: "saturated",
    FLAG_DARK: "dark",
    FLAG_LOW_MODULATION: "low modulation",
    FLAG_GRAY_DISAGREES: "Gray/phase disagreement",
    FLAG_TEMPORAL_DISAGREES: "coarse/fine period disagreement",
    FLAG_PERIOD_JUMP: "period jump vs neighbours",
    FLAG_NO_DATA: "no data (outside the other axis's mask)",
    FLAG_ISOLATED: "isolated region (order differs from its surroundings)",
    FLAG_EDGE: "edge of the valid region (mixed pixel)",
}


def flag_counts(flags: NDArray[Any]) -> dict[str, int]:
    """Number of pixels carrying each flag, by name."""
    f = np.asarray(flags)
    return {name: int(np.count_nonzero(f & bit)) for bit, name in FLAG_NAMES.items()}


# --------------------------------------------------------------------------- patterns


def trapezoid(x: ArrayLike, period_px: float, shift: int) -> Array:
    """Seed 2 trapezoidal pattern number ``shift`` ∈ {0, 1, 2} at DMD coordinate ``x``."""
    f = np.mod((np.asarray(x, dtype=np.float64) - shift * period_px / 3.0) / period_px, 1.0)
    return np.asarray(np.clip(np.maximum(2.0 - 6.0 * f, 6.0 * f - 4.0), 0.0, 1.0))


def sinusoid(x: ArrayLike, period_px: float, step: int, n_steps: int) -> Array:
    """N-step phase-shifted sinusoid ``½ + ½·cos(2πx/T − 2πk/N)``."""
    x = np.asarray(x, dtype=np.float64)
    return np.asarray(
        0.5 + 0.5 * np.cos(2 * math.pi * x / period_px - 2 * math.pi * step / n_steps)
    )


def gray_bit(x: ArrayLike, bit: int, n_bits: int) -> Array:
    """Bit plane ``bit`` (0 = MSB) of the Gray code of DMD index ``floor(x + ½)``."""
    c = np.floor(np.asarray(x, dtype=np.float64) + 0.5).astype(np.int64)
    c = np.clip(c, 0, None)
    g = c ^ (c >> 1)
    return ((g >> (n_bits - 1 - bit)) & 1).astype(np.float64)


def _ramp_blur(x: Array, sigma: float) -> Array:
    """Gaussian (std σ) blur of ``max(x, 0)``: ``x·Φ(x/σ) + σ·φ(x/σ)``."""
    from scipy.special import ndtr

    z = x / sigma
    return np.asarray(x * ndtr(z) + sigma * np.exp(-0.5 * z * z) / math.sqrt(2.0 * math.pi))


def trapezoid_blurred(x: ArrayLike, period_px: float, shift: int, sigma_px: float) -> Array:
    """The trapezoidal pattern convolved with a Gaussian of std ``sigma_px`` (DMD px), exactly.

    One period of ``trap`` is 1 minus a trapezoidal dip on (T/6, 5T/6), i.e. four ramps
    ``∓(6/T)·max(x − b, 0)`` at the breakpoints b ∈ {T/6, T/3, 2T/3, 5T/6}; each ramp blurs
    in closed form (:func:`_ramp_blur`) and dips further than 8σ away contribute nothing.
    """
    if sigma_px <= 0:
        return trapezoid(x, period_px, shift)
    T = float(period_px)
    xs = np.asarray(x, dtype=np.float64) - shift * T / 3.0
    n0 = np.floor(xs / T)
    m = math.ceil(8.0 * sigma_px / T) + 1
    out = np.ones_like(xs)
    slope = 6.0 / T
    for n in range(-m, m + 1):
        base = xs - (n0 + n) * T
        for b, c in ((T / 6, -slope), (T / 3, slope), (2 * T / 3, slope), (5 * T / 6, -slope)):
            out += c * _ramp_blur(base - b, sigma_px)
    return np.asarray(np.clip(out, 0.0, 1.0))


def sinusoid_blurred(
    x: ArrayLike, period_px: float, step: int, n_steps: int, sigma_px: float
) -> Array:
    """The sinusoid convolved with a Gaussian: amplitude × exp(−2π²σ²/T²), exactly."""
    x = np.asarray(x, dtype=np.float64)
    g = math.exp(-2.0 * (math.pi * sigma_px / period_px) ** 2)
    ph = 2 * math.pi * x / period_px - 2 * math.pi * step / n_steps
    return np.asarray(0.5 + 0.5 * g * np.cos(ph))


def gray_bit_blurred(x: ArrayLike, bit: int, n_bits: int, sigma_px: float) -> Array:
    """A Gray bit plane blurred by a Gaussian (numerically, on a grid of BLUR_GRID_PX)."""
    x = np.asarray(x, dtype=np.float64)
    if sigma_px <= 0:
        return gray_bit(x, bit, n_bits)
    finite = x[np.isfinite(x)]
    if finite.size == 0:
        return np.full_like(x, np.nan)
    lo, hi = float(finite.min()) - 6 * sigma_px, float(finite.max()) + 6 * sigma_px
    grid = np.arange(lo, hi + BLUR_GRID_PX, BLUR_GRID_PX)
    k = np.arange(
        -math.ceil(5 * sigma_px / BLUR_GRID_PX), math.ceil(5 * sigma_px / BLUR_GRID_PX) + 1
    )
    kern = np.exp(-0.5 * (k * BLUR_GRID_PX / sigma_px) ** 2)
    kern /= kern.sum()
    prof = np.convolve(gray_bit(grid, bit, n_bits), kern, mode="same")
    return np.asarray(np.interp(x, grid, prof))


def trapezoid_patterns(x: ArrayLike, period_px: float, blur_px: float = 0.0) -> Array:
    """The three trapezoidal patterns at ``x``: (3, ...) in [0, 1] (optionally blurred)."""
    return np.stack([trapezoid_blurred(x, period_px, k, blur_px) for k in range(3)])


def sinusoid_patterns(x: ArrayLike, period_px: float, n_steps: int, blur_px: float = 0.0) -> Array:
    """The N phase-shifted sinusoids at ``x``: (N, ...) in [0, 1] (optionally blurred)."""
    return np.stack([sinusoid_blurred(x, period_px, k, n_steps, blur_px) for k in range(n_steps)])


def gray_code_patterns(x: ArrayLike, n_bits: int, blur_px: float = 0.0) -> Array:
    """The ``n_bits`` Gray-code planes (MSB first) at ``x``: (n_bits, ...) in [0, 1]."""
    return np.stack([gray_bit_blurred(x, b, n_bits, blur_px) for b in range(n_bits)])


PatternKind = Literal["trapezoidal", "sinusoidal", "gray", "white", "black"]


@dataclass(frozen=True)
class PatternSpec:
    """One projected pattern set along one axis.

    Attributes
    ----------
    kind : "trapezoidal" | "sinusoidal" | "gray" | "white" | "black".
    axis : "x" (pattern varies with u_p) or "y" (with v_p); ignored for white/black.
    period_px : fringe period T in DMD px (trapezoidal, sinusoidal).
    n_steps : number of phase shifts (sinusoidal; trapezoidal is always 3).
    n_bits : Gray-code bit planes.
    """

    kind: PatternKind
    axis: Literal["x", "y"] = "x"
    period_px: float = 32.0
    n_steps: int = 3
    n_bits: int = 10

    @property
    def count(self) -> int:
        """Number of frames of the set."""
        return {"trapezoidal": 3, "sinusoidal": self.n_steps, "gray": self.n_bits}.get(self.kind, 1)

    def values(self, u_p: ArrayLike, v_p: ArrayLike, blur_px: float = 0.0) -> Array:
        """(count, ...) pattern values at DMD coordinates (u_p, v_p)."""
        u = np.asarray(u_p, dtype=np.float64)
        if self.kind == "white":
            return np.ones((1, *u.shape))
        if self.kind == "black":
            return np.zeros((1, *u.shape))
        x = u if self.axis == "x" else np.asarray(v_p, dtype=np.float64)
        if self.kind == "trapezoidal":
            return trapezoid_patterns(x, self.period_px, blur_px)
        if self.kind == "sinusoidal":
            return sinusoid_patterns(x, self.period_px, self.n_steps, blur_px)
        return gray_code_patterns(x, self.n_bits, blur_px)


# --------------------------------------------------------------------------- decoding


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


# --------------------------------------------------------------------------- unwrapping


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


# --------------------------------------------------------------------------- correspondence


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


# --------------------------------------------------------------------------- synthesis


@dataclass
class SyntheticFringe:
    """Images and exact truth of :func:`synthesize_fringe`.

    Attributes
    ----------
    stacks : one :class:`FrameStack` per (pattern set, axis), images in DN (float64).
    white, black : (H, W) full-on and full-off frames, DN.
    proj_uv : (H, W, 2) true (u_p, v_p) per camera pixel centre, NaN where the pixel sees
        no lit surface. position_cam_mm : (H, W, 3) the surface point, camera frame.
    mask : (H, W) bool — pixel sees the surface lit by the projector.
    signal_dn : (H, W) — DN of a full-white pattern above the offset (b = signal/2 for the
        sinusoid). noise_dn : the Gaussian σ added (DN).
    """

    stacks: list[FrameStack]
    white: Array
    black: Array
    proj_uv: Array
    position_cam_mm: Array
    mask: NDArray[np.bool_]
    signal_dn: Array
    noise_dn: float
    info: dict[str, Any] = field(default_factory=dict)


def surface_truth(
    camera: CameraModel,
    projector: CameraModel,
    T_cam_proj: ArrayLike,
    surface: Surface,
) -> tuple[Array, Array, NDArray[np.bool_], Array]:
    """Per camera pixel centre: true (u_p, v_p), the 3D point, the mask and cos(incidence).

    Returns
    -------
    proj_uv : (H, W, 2). points : (H, W, 3) camera frame, mm. mask : (H, W).
    cos_in : (H, W) |n·l| of the projector ray at the point (Lambertian shading).
    """
    w, h = camera.image_size
    q = camera.pixel_grid().reshape(-1, 2)
    d = camera.rays(q)
    t = surface.intersect(np.zeros_like(d), d)
    ok = np.isfinite(t)
    p = np.where(ok[:, None], t[:, None] * d, np.nan)
    T = np.asarray(T_cam_proj, dtype=np.float64)
    p_proj = apply(invert(T), np.nan_to_num(p))
    with np.errstate(invalid="ignore"):
        uv = projector.project(p_proj)
        pw, ph = projector.image_size
        ok &= (p_proj[:, 2] > 0) & np.all(np.isfinite(uv), axis=1)
        ok &= (uv[:, 0] >= -0.5) & (uv[:, 0] <= pw - 0.5) & (uv[:, 1] >= -0.5)
        ok &= uv[:, 1] <= ph - 0.5
    # the projector must see the same side of the surface as the camera (no shadowing test
    # beyond that: these convex surfaces do not shadow themselves)
    nrm = surface.normal(np.nan_to_num(p))
    to_cam = -np.nan_to_num(p)
    to_proj = T[:3, 3] - np.nan_to_num(p)
    with np.errstate(invalid="ignore"):
        cos_c = np.sum(nrm * to_cam, axis=1)
        cos_p = np.sum(nrm * to_proj, axis=1) / np.linalg.norm(to_proj, axis=1)
    ok &= np.sign(cos_c) == np.sign(cos_p)
    uv[~ok] = np.nan
    p[~ok] = np.nan
    return (
        uv.reshape(h, w, 2),
        p.reshape(h, w, 3),
        ok.reshape(h, w),
        np.abs(np.where(ok, cos_p, 0.0)).reshape(h, w),
    )


def synthesize_fringe(
    camera: CameraModel,
    projector: CameraModel,
    T_cam_proj: ArrayLike,
    surface: Surface,
    patterns: Sequence[PatternSpec],
    rng: np.random.Generator,
    *,
    signal_dn: float = 3000.0,
    offset_dn: float = 100.0,
    noise_dn: float = 5.0,
    proj_blur_px: float = 0.0,
    cam_blur_px: float = 0.0,
    shading: bool = False,
    albedo: Callable[[Array], Array] | None = None,
    gain_dn_per_e: float = 0.0,
    full_scale_dn: float | None = None,
    quantize: bool = False,
) -> SyntheticFringe:
    """Fringe images of an analytic surface with exact truth (the issue-6 test set-up).

    Parameters
    ----------
    camera, projector : the true models (projector pixels = DMD pixels).
    T_cam_proj : (4, 4) projector pose in the camera frame.
    surface : a :class:`Surface` in the camera frame.
    patterns : sets to project (a "white" and "black" frame are always made as well).
    rng : the only source of randomness. Noise per frame and pixel: Gaussian read noise
        ``noise_dn`` plus, with ``gain_dn_per_e`` > 0, shot noise of variance
        ``gain·I`` (DN², the Gaussian limit of Poisson electrons; EMVA 1288).
    signal_dn : DN of a full-white pattern (times albedo and shading) above ``offset_dn``.
    proj_blur_px : projector defocus, Gaussian σ in DMD px (applied exactly to the patterns).
    cam_blur_px : camera defocus, Gaussian σ in camera px (filter of the noise-free image).
    shading : scale the signal by cos(incidence) of the projector ray.
    albedo : optional function of the (N, 3) camera-frame points → (N,) reflectance.
    full_scale_dn : clip to [0, full_scale] (saturation); quantize : round to integers.
    """
    from scipy.ndimage import gaussian_filter

    uv, P, mask, cos_in = surface_truth(camera, projector, T_cam_proj, surface)
    sig = np.where(mask, signal_dn, 0.0)
    if shading:
        sig = sig * cos_in
    if albedo is not None:
        flat = P.reshape(-1, 3)
        a = np.zeros(len(flat))
        a[mask.ravel()] = albedo(flat[mask.ravel()])
        sig = sig * a.reshape(mask.shape)
    u = np.where(mask, uv[..., 0], 0.0)
    v = np.where(mask, uv[..., 1], 0.0)

    def image(pattern: Array) -> Array:
        clean = offset_dn + sig * pattern
        if cam_blur_px > 0:
            clean = gaussian_filter(clean, cam_blur_px, mode="nearest")
        sd = np.sqrt(noise_dn**2 + gain_dn_per_e * np.clip(clean, 0.0, None))
        img = clean + sd * rng.standard_normal(clean.shape)
        if full_scale_dn is not None:
            img = np.clip(img, 0.0, full_scale_dn)
        if quantize:
            img = np.round(img)
        return np.asarray(img)

    stacks = []
    for spec in patterns:
        if spec.kind in ("white", "black"):
            continue
        vals = spec.values(u, v, proj_blur_px)
        stacks.append(FrameStack(spec, np.stack([image(vals[k]) for k in range(len(vals))])))
    white = image(np.ones(mask.shape))
    black = image(np.zeros(mask.shape))
    return SyntheticFringe(
        stacks,
        white,
        black,
        uv,
        P,
        mask,
        sig,
        float(noise_dn),
        {"proj_blur_px": proj_blur_px, "cam_blur_px": cam_blur_px, "offset_dn": offset_dn},
    )


def checker_albedo(
    T_cam_target: ArrayLike, square_mm: float, dark: float = 0.15, light: float = 0.9
) -> Callable[[Array], Array]:
    """Albedo of a printed checkerboard (squares with i + j even dark) for
    :func:`synthesize_fringe`; square (0, 0) ends at inner corner 0, as in ``render``."""
    T_t_c = invert(np.asarray(T_cam_target, dtype=np.float64))

    def f(points: Array) -> Array:
        xy = apply(T_t_c, points)[:, :2]
        a = np.floor(xy[:, 0] / square_mm) + 1
        b = np.floor(xy[:, 1] / square_mm) + 1
        return np.asarray(np.where((a + b) % 2 == 0, dark, light))

    return f


def projector_ray_dirs(projector: CameraModel, T_cam_proj: ArrayLike, uv_p: ArrayLike) -> Array:
    """Unit directions (N, 3) in the camera frame of the projector rays through DMD pixels."""
    return apply_dir(np.asarray(T_cam_proj, dtype=np.float64), projector.rays(uv_p))
