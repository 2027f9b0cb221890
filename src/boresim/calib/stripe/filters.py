"""Gaussian smoothing and derivative filters of the stripe detector: sampled kernels exact on
polynomials, row smoothing for the coarse pass, and the derivatives ``S, I_x, I_y, I_xx,
I_xy, I_yy`` on a band around the coarse peaks (or over the whole frame, the reference)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from boresim.calib.laser import tolerances as tol
from boresim.calib.stripe.result import Array

BAND_HALF = 2  # Steger: pixels either side of the coarse peak where derivatives are taken


@dataclass(frozen=True)
class Kernels:
    """Sampled Gaussian kernels of scale ``sigma`` on ``-radius..radius``
    (:func:`gaussian_kernels`)."""

    sigma: float
    radius: int
    g0: Array  # smoothing, Σ = 1
    g1: Array  # first derivative (correlation): Σ k·g1 = 1
    g2: Array  # second derivative: Σ g2 = 0, Σ k²·g2 = 2


def gaussian_kernels(sigma: float) -> Kernels:
    """Sampled Gaussian derivative kernels, normalised to be exact on polynomials.

    Used by correlation: ``D f(c) = Σ_k g(k)·f(c + k)``. The moments are fixed exactly so
    that the derivative of a ramp is 1 and the second derivative of ``k²`` is 2: a wrong
    scale between I_x and I_xx would bias the sub-pixel step in proportion to the offset.
    """
    R = max(1, math.ceil(tol.KERNEL_HALF_WIDTH_SIGMA * sigma))
    k = np.arange(-R, R + 1, dtype=np.float64)
    g = np.exp(-(k**2) / (2.0 * sigma * sigma))
    g0 = g / g.sum()
    g1 = k * g0 / np.sum(k * k * g0)
    m2 = np.sum(k * k * g0)
    g2 = (k * k - m2) * g0
    g2 = 2.0 * g2 / np.sum(k * k * g2)
    return Kernels(sigma, R, g0, g1, g2)


def smooth_rows(img: NDArray[np.float32], sigma: float) -> NDArray[np.float32]:
    """Each row smoothed along its length by the Gaussian of std ``sigma`` (reflected ends)."""
    import cv2

    kern = gaussian_kernels(sigma)
    k = kern.g0.astype(np.float32)
    return np.asarray(
        cv2.sepFilter2D(
            img, cv2.CV_32F, k, np.ones(1, np.float32), borderType=cv2.BORDER_REFLECT_101
        )
    )


def _gather(
    padded: NDArray[Any],
    pad: int,
    rows: NDArray[Any],
    cols: NDArray[Any],
    dr: NDArray[Any],
    dc: NDArray[Any],
) -> Array:
    """Patches ``padded[rows + dr, cols + dc]`` of shape (N, len(dr), len(dc)), float64."""
    ri = (rows[:, None] + pad + dr[None, :]).astype(np.intp)
    ci = (cols[:, None] + pad + dc[None, :]).astype(np.intp)
    return padded[ri[:, :, None], ci[:, None, :]].astype(np.float64)


def derivatives_band(
    padded: NDArray[Any], pad: int, rows: NDArray[Any], cols: NDArray[Any], kern: Kernels
) -> dict[str, Array]:
    """Gaussian derivatives at the 2·BAND_HALF + 1 pixels around each (row, col): (N, 5)."""
    from numpy.lib.stride_tricks import sliding_window_view

    R, M = kern.radius, BAND_HALF
    dr = np.arange(-R, R + 1)
    dc = np.arange(-R - M, R + M + 1)
    P = _gather(padded, pad, rows, cols, dr, dc)  # (N, 2R+1, 2R+2M+1)
    V = np.einsum("nij,ki->nkj", P, np.stack([kern.g0, kern.g1, kern.g2]))  # (N, 3, Wp)
    Wn = sliding_window_view(V, 2 * R + 1, axis=2)  # (N, 3, 2M+1, 2R+1)
    h0 = Wn @ kern.g0
    h1 = Wn @ kern.g1
    h2 = Wn @ kern.g2
    return {
        "S": h0[:, 0],
        "Ix": h1[:, 0],
        "Iy": h0[:, 1],
        "Ixx": h2[:, 0],
        "Ixy": h1[:, 1],
        "Iyy": h0[:, 2],
    }


def derivatives_full(img: NDArray[np.float32], kern: Kernels) -> dict[str, NDArray[np.float32]]:
    """Gaussian derivatives of the whole frame (the reference for the band method)."""
    import cv2

    k0, k1, k2 = (k.astype(np.float32) for k in (kern.g0, kern.g1, kern.g2))
    b = cv2.BORDER_REPLICATE

    def f(kx: NDArray[np.float32], ky: NDArray[np.float32]) -> NDArray[np.float32]:
        return np.asarray(cv2.sepFilter2D(img, cv2.CV_32F, kx, ky, borderType=b))

    return {
        "S": f(k0, k0),
        "Ix": f(k1, k0),
        "Iy": f(k0, k1),
        "Ixx": f(k2, k0),
        "Ixy": f(k1, k1),
        "Iyy": f(k0, k2),
    }
