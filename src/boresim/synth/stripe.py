"""Exact synthetic laser-stripe images: pixel-integrated Gaussian profiles along known
(slanted, curved, gapped) centrelines, with the truth returned separately."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def synthetic_stripe_image(
    shape_hw: tuple[int, int],
    centres: Callable[[Array], Array] | Sequence[Callable[[Array], Array]],
    *,
    width_px: float,
    amplitude: float,
    background: float = 0.0,
    noise_sigma: float = 0.0,
    rng: np.random.Generator | None = None,
    gaps: Sequence[tuple[float, float]] = (),
    n_sub: int = 8,
) -> tuple[Array, Array]:
    """A stripe image with exact pixel-integrated Gaussian profiles and known centrelines.

    Each stripe ``k`` runs along the columns with centreline ``u = centres[k](v)`` (may be
    slanted or curved). Its intensity is ``A·exp(−(u − c(v))²/2w_u²)`` with ``w_u = w/cosφ``
    (φ the angle of the centreline to the v axis, so the std across the stripe is w),
    integrated exactly over each pixel along u (erf) and by ``n_sub``-point Gauss–Legendre
    along v. Rows inside a gap ``(v0, v1)`` (inclusive) carry no stripe. Transpose the image
    for a stripe along the rows.

    Parameters
    ----------
    shape_hw : (H, W). centres : one callable (v → u, vectorised) or a sequence of them.
    width_px : stripe std w across the stripe (px). amplitude : peak A (DN).
    background : constant level (DN). noise_sigma : std of added white Gaussian noise (DN).
    rng : the generator for the noise (required when ``noise_sigma > 0``).

    Returns
    -------
    image : (H, W) float64 — DN.
    truth_u : (H, K) float64 — the centre u of each stripe at each row centre v (px); NaN in
        gaps.
    """
    from scipy.special import erf

    H, W = shape_hw
    funcs = [centres] if callable(centres) else list(centres)
    v_rows = np.arange(H, dtype=np.float64)
    u = np.arange(W, dtype=np.float64)
    nodes, weights = np.polynomial.legendre.leggauss(n_sub)
    img = np.full((H, W), float(background))
    truth = np.full((H, len(funcs)), np.nan)
    in_gap = np.zeros(H, dtype=bool)
    for v0, v1 in gaps:
        in_gap |= (v_rows >= v0) & (v_rows <= v1)
    for k, fn in enumerate(funcs):
        truth[:, k] = np.where(in_gap, np.nan, np.asarray(fn(v_rows), dtype=np.float64))
        for t, wt in zip(nodes, weights, strict=True):
            vs = v_rows + 0.5 * t
            c = np.asarray(fn(vs), dtype=np.float64)
            h = 1e-4
            slope = (np.asarray(fn(vs + h)) - np.asarray(fn(vs - h))) / (2 * h)
            wu = width_px * np.sqrt(1.0 + slope**2)
            s2 = math.sqrt(2.0) * wu[:, None]
            prof = (
                amplitude
                * wu[:, None]
                * math.sqrt(math.pi / 2.0)
                * (
                    erf((u[None, :] + 0.5 - c[:, None]) / s2)
                    - erf((u[None, :] - 0.5 - c[:, None]) / s2)
                )
            )
            prof[in_gap] = 0.0
            img += 0.5 * wt * prof
    if noise_sigma > 0:
        if rng is None:
            raise ValueError("noise_sigma > 0 needs an rng (numpy.random.Generator)")
        img = img + noise_sigma * rng.standard_normal(img.shape)
    return img, truth
