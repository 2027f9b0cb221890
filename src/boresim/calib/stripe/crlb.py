"""The Cramér–Rao bound of a stripe centre on one scan line: the continuum formula and the
exact bound of a sampled (pixel-integrated) Gaussian profile (docs/anchors.md)."""

from __future__ import annotations

import math

import numpy as np

from boresim.calib.laser import tolerances as tol
from boresim.calib.stripe.result import Array


def crlb_centre_formula(width_px: float, amplitude: float, noise_sigma: float) -> float:
    """Cramér–Rao bound (px) on the centre of a continuous Gaussian profile, one scan line.

    ``σ ≥ C·√w·σ_n/A`` with ``C = √(2/√π) = 1.0623`` (docs/anchors.md). Derivation: for a
    profile ``f(x) = A·exp(−(x−μ)²/2w²)`` sampled at unit spacing in white noise σ_n, the
    Fisher information of μ is ``Σ (∂f/∂μ)²/σ_n² ≈ (A²/σ_n²w⁴)·∫x² e^{−x²/w²} dx =
    A²√π/(2w σ_n²)``; A, w and a background are even in x − μ while ∂f/∂μ is odd, so they
    do not raise the bound (in the continuum limit).
    """
    return tol.CRLB_CONSTANT * math.sqrt(width_px) * noise_sigma / amplitude


def _profile_and_jacobian(
    x: Array, mu: float, w: float, amplitude: float, pixel_integrated: bool
) -> tuple[Array, Array]:
    """Profile samples (n,) and their derivatives (n, 4) wrt (μ, A, w, background)."""
    from scipy.special import erf

    if pixel_integrated:
        s2 = math.sqrt(2.0) * w
        ap, am = (x + 0.5 - mu) / s2, (x - 0.5 - mu) / s2
        G = erf(ap) - erf(am)
        ep, em = np.exp(-(ap**2)), np.exp(-(am**2))
        c = w * math.sqrt(math.pi / 2.0)
        f = amplitude * c * G
        d_mu = amplitude * (em - ep)
        d_a = c * G
        d_w = amplitude * math.sqrt(math.pi / 2.0) * G + amplitude * math.sqrt(2.0) * (
            am * em - ap * ep
        )
    else:
        e = np.exp(-((x - mu) ** 2) / (2.0 * w * w))
        f = amplitude * e
        d_mu = amplitude * e * (x - mu) / (w * w)
        d_a = e
        d_w = amplitude * e * (x - mu) ** 2 / w**3
    return f, np.stack([d_mu, d_a, d_w, np.ones_like(x)], axis=1)


def crlb_centre_sampled(
    width_px: float,
    amplitude: float,
    noise_sigma: float,
    *,
    pixel_integrated: bool = True,
    nuisance: bool = True,
    n_phase: int = 32,
) -> float:
    """Cramér–Rao bound (px) on the centre of a *sampled* Gaussian profile, one scan line.

    The exact Fisher information ``JᵀJ/σ_n²`` of the pixel samples, averaged (as a variance)
    over ``n_phase`` sub-pixel positions of the centre.

    Parameters
    ----------
    width_px : std w of the Gaussian (px). amplitude : its peak A (DN); for a pixel-integrated
        profile A is the peak of the continuous intensity before integration over the pixel.
    noise_sigma : white-noise std (DN).
    pixel_integrated : samples are integrals over unit pixels (what a sensor records) rather
        than point samples. Integration widens the profile to ``√(w² + 1/12)`` and lowers its
        peak: at w = 2 px, A/σ = 100 the bound is 0.0153 px (docs/anchors.md) against 0.0150
        from :func:`crlb_centre_formula`.
    nuisance : amplitude, width and background unknown too (the bound on μ from the
        inverse of the full 4×4 Fisher matrix) rather than known.
    """
    x = np.arange(-math.ceil(8 * width_px) - 2, math.ceil(8 * width_px) + 3, dtype=np.float64)
    var = 0.0
    for phase in (np.arange(n_phase) + 0.5) / n_phase - 0.5:
        _, J = _profile_and_jacobian(x, float(phase), width_px, amplitude, pixel_integrated)
        if nuisance:
            F = J.T @ J / noise_sigma**2
            var += float(np.linalg.inv(F)[0, 0])
        else:
            var += float(noise_sigma**2 / (J[:, 0] @ J[:, 0]))
    return math.sqrt(var / n_phase)
