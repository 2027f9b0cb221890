"""Projector fringe patterns: the one definition, pure numpy (docs/calibration.md).

The renderer (:mod:`boresim.render.fringe`) draws these patterns into the projector's
texture; the decoders (:mod:`boresim.calib.fringe`) and the synthetic fringe images
(:mod:`boresim.synth.fringe`) evaluate them at DMD coordinates.

Coordinates. ``x`` is a DMD coordinate in projector pixels, (0, 0) = centre of the first DMD
pixel: ``u_p`` for patterns along axis ``x`` (varying across columns), ``v_p`` for axis ``y``.
Patterns are functions of the continuous ``x`` with values in [0, 1]:

- trapezoidal (trapezoid paper; Huang, Zhang & Chiang 2005, Opt. Eng. 44(12) 123601): three patterns
  per axis shifted by T/3, ``I_k(x) = trap(frac((x − kT/3)/T))`` with ``trap`` = 1 on
  [0, 1/6) ∪ [5/6, 1), falling on [1/6, 1/3), 0 on [1/3, 2/3), rising on [2/3, 5/6);
- sinusoidal N-step: ``I_k = ½ + ½·cos(2πx/T − 2πk/N)``, k = 0..N−1, so
  ``atan2(Σ I_k sin δ_k, Σ I_k cos δ_k) = 2πx/T``;
- Gray code: ``n_bits`` planes (MSB first) of the reflected Gray code of ``floor(x + ½)``;
- white / black: one frame each (axis ignored).

The blurred variants are the patterns convolved with a Gaussian (projector defocus): exact
for the trapezoid and the sinusoid, numerical on a fine grid for the Gray planes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

#: Fine-grid step of the numerical blur of piecewise-constant (Gray) patterns, DMD px.
BLUR_GRID_PX = 0.05


def trapezoid(x: ArrayLike, period_px: float, shift: int) -> Array:
    """Trapezoid paper trapezoidal pattern number ``shift`` ∈ {0, 1, 2} at DMD coordinate ``x``."""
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


def pattern_value(frame: dict[str, Any], u_p: Any, v_p: Any, n_bits: int = 10) -> Any:
    """Pattern of one frame at DMD coordinates (u_p, v_p), values in [0, 1].

    ``frame`` is one entry of the renderer's frame list: kind, axis, index (shift or bit
    plane), count (steps of the set) and period_px.
    """
    kind = frame["kind"]
    u = np.asarray(u_p, dtype=np.float64)
    if kind == "white":
        return np.ones_like(u)
    if kind == "black":
        return np.zeros_like(u)
    x = u if frame["axis"] == "x" else np.asarray(v_p, dtype=np.float64)
    if kind == "trapezoidal":
        return trapezoid(x, frame["period_px"], frame["index"])
    if kind == "sinusoidal":
        return sinusoid(x, frame["period_px"], frame["index"], frame["count"])
    if kind == "gray":
        return gray_bit(x, frame["index"], n_bits)
    raise ValueError(f"unknown pattern kind {kind!r}")
