"""Steger's sub-pixel step (Steger 1998): the stripe normal from the Hessian and the zero
crossing of the directional derivative along the scan line (cubic Hermite or Taylor)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from boresim.calib.stripe.filters import BAND_HALF
from boresim.calib.stripe.result import NOT_CONVERGED, NOT_RIDGE, Array


def steger_solve(d: dict[str, Array], refine: str) -> tuple[Array, Array, Array, NDArray[np.uint8]]:
    """Sub-pixel offset along the scan line (from the centre pixel), normal, the Hessian's
    eigenvalue across the stripe and flags.

    ``d`` holds (N, 2M+1) derivative samples at offsets −M..M along the scan line.
    """
    M = BAND_HALF
    N = d["Ix"].shape[0]
    a, b, c = d["Ixx"][:, M], d["Ixy"][:, M], d["Iyy"][:, M]
    half_tr = 0.5 * (a + c)
    disc = np.sqrt(0.25 * (a - c) ** 2 + b * b)
    lam = half_tr - disc  # most negative eigenvalue: across a bright ridge
    # Eigenvector of lam: (b, lam − a) or (lam − c, b), whichever is better conditioned.
    v1 = np.stack([b, lam - a], axis=1)
    v2 = np.stack([lam - c, b], axis=1)
    n = np.where((np.abs(a - lam) < np.abs(c - lam))[:, None], v2, v1)
    nn = np.linalg.norm(n, axis=1)
    degenerate = nn < 1e-30
    n = np.where(
        degenerate[:, None], np.array([1.0, 0.0]), n / np.where(degenerate, 1.0, nn)[:, None]
    )
    n = n * np.where(n[:, 0] < 0, -1.0, 1.0)[:, None]
    flags = np.zeros(N, dtype=np.uint8)
    flags[lam >= 0] |= NOT_RIDGE
    q = n[:, :1] * d["Ix"] + n[:, 1:] * d["Iy"]  # n·∇I along the line, (N, 2M+1)
    dq = n[:, :1] * d["Ixx"] + n[:, 1:] * d["Ixy"]  # its derivative along the line
    # Brackets j → j+1 where n·∇I falls through zero; take the one nearest the coarse pixel.
    br = (q[:, :-1] >= 0) & (q[:, 1:] < 0)
    j_off = np.arange(-M, M, dtype=np.float64) + 0.5
    dist = np.where(br, np.abs(j_off)[None, :], np.inf)
    jb = np.argmin(dist, axis=1)
    has = np.isfinite(dist[np.arange(N), jb])
    flags[~has] |= NOT_CONVERGED
    idx = np.arange(N)
    q0, q1 = q[idx, jb], q[idx, jb + 1]
    if refine == "taylor":
        # Steger's step at the pixel nearer the linear root (|offset| ≤ 0.5 there).
        t_lin = q0 / np.where(q0 - q1 != 0, q0 - q1, 1.0)
        near = np.where(t_lin <= 0.5, jb, jb + 1)
        qn, dqn = q[idx, near], dq[idx, near]
        with np.errstate(divide="ignore", invalid="ignore"):
            off = (near - M) - qn / dqn
        bad = ~np.isfinite(off) | (dqn >= 0)
    else:
        d0, d1 = dq[idx, jb], dq[idx, jb + 1]
        t = np.clip(q0 / np.where(q0 - q1 != 0, q0 - q1, 1.0), 0.0, 1.0)
        for _ in range(5):
            t2, t3 = t * t, t * t * t
            p = (
                (2 * t3 - 3 * t2 + 1) * q0
                + (t3 - 2 * t2 + t) * d0
                + (-2 * t3 + 3 * t2) * q1
                + (t3 - t2) * d1
            )
            dp = (
                (6 * t2 - 6 * t) * q0
                + (3 * t2 - 4 * t + 1) * d0
                + (-6 * t2 + 6 * t) * q1
                + (3 * t2 - 2 * t) * d1
            )
            with np.errstate(divide="ignore", invalid="ignore"):
                t = np.clip(t - p / np.where(dp != 0, dp, np.nan), 0.0, 1.0)
        off = (jb - M) + t
        bad = ~np.isfinite(off)
    flags[bad & has] |= NOT_CONVERGED
    return off, n, lam, flags
