"""Profile-based fine passes along the scan line: grey centroid, 3-point Gaussian
(log-parabola) and the least-squares fit of a pixel-integrated Gaussian."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from boresim.calib.laser import tolerances as tol
from boresim.calib.stripe.result import Array


def _window_profiles(
    padded: NDArray[Any], pad: int, rows: NDArray[Any], centre: NDArray[Any], half: int
) -> tuple[Array, Array]:
    """Profiles along the scan line in ``centre ± half`` (N, 2h+1) and their pixel offsets."""
    dc = np.arange(-half, half + 1)
    ri = (rows + pad).astype(np.intp)
    ci = (centre[:, None] + pad + dc[None, :]).astype(np.intp)
    return padded[ri[:, None], ci].astype(np.float64), dc.astype(np.float64)


def centroid_centres(
    padded: NDArray[Any], pad: int, rows: NDArray[Any], c0: NDArray[Any], bg: Array, half: int
) -> tuple[Array, Array]:
    """Background-subtracted grey centroid in ``±half`` of the coarse peaks ``c0`` (re-centred
    once): positions along the scan line and the profile std (pixel integral removed)."""
    pos = c0.astype(np.float64)
    wvar = np.full(rows.shape, np.nan)
    for _ in range(2):  # re-centre the window once on the first estimate
        ctr = np.rint(pos).astype(np.int64)
        P, dc = _window_profiles(padded, pad, rows, ctr, half)
        P = P - bg[:, None]
        s = P.sum(axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            off = (P @ dc) / s
            wvar = (P @ (dc * dc)) / s - off * off
        pos = np.where((s > 0) & (np.abs(off) <= half), ctr + off, np.nan)
        if not np.all(np.isfinite(pos)):
            pos = np.where(np.isfinite(pos), pos, c0)
    return pos, np.sqrt(np.clip(wvar - 1.0 / 12.0, 0.0, None))


def gauss3_centres(
    padded: NDArray[Any], pad: int, rows: NDArray[Any], c0: NDArray[Any], bg: Array
) -> tuple[Array, Array]:
    """3-point Gaussian (log-parabola) interpolation at the brightest pixel next to ``c0``:
    positions and the profile std (NaN where the three samples are no Gaussian peak)."""
    P, _ = _window_profiles(padded, pad, rows, c0, 2)
    P = P - bg[:, None]
    k = 1 + np.argmax(P[:, 1:4], axis=1)  # brightest of c0−1..c0+1
    idx = np.arange(P.shape[0])
    a, b, c = P[idx, k - 1], P[idx, k], P[idx, k + 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        la, lb, lc = np.log(a), np.log(b), np.log(c)
        curv = la - 2.0 * lb + lc
        off = 0.5 * (la - lc) / curv
        w = np.sqrt(-1.0 / curv - 1.0 / 12.0)
    ok = (a > 0) & (b > 0) & (c > 0) & (curv < 0) & (np.abs(off) <= 1.0)
    return np.where(ok, c0 + (k - 2) + off, np.nan), np.where(ok, w, np.nan)


def gauss_fit_centres(
    padded: NDArray[Any],
    pad: int,
    rows: NDArray[Any],
    init: Array,
    bg: Array,
    amp0: Array,
    w0: float,
    half: int,
) -> tuple[Array, Array]:
    """Vectorised Gauss–Newton fit of (μ, A, w, b) of a pixel-integrated Gaussian."""
    from scipy.special import erf

    ctr = np.rint(np.where(np.isfinite(init), init, 0.0)).astype(np.int64)
    P, dc = _window_profiles(padded, pad, rows, ctr, half)
    x = dc[None, :]
    mu = np.where(np.isfinite(init), init - ctr, 0.0)
    A = np.maximum(amp0, 1e-12)
    w = np.full(rows.shape, float(w0))
    b = bg.astype(np.float64).copy()
    c = math.sqrt(math.pi / 2.0)
    ok = np.isfinite(init)
    for _ in range(tol.GAUSS_FIT_ITERATIONS):
        s2 = math.sqrt(2.0) * w[:, None]
        ap, am = (x + 0.5 - mu[:, None]) / s2, (x - 0.5 - mu[:, None]) / s2
        G = erf(ap) - erf(am)
        ep, em = np.exp(-(ap**2)), np.exp(-(am**2))
        f = A[:, None] * c * w[:, None] * G + b[:, None]
        J = np.stack(
            [
                A[:, None] * (em - ep),
                c * w[:, None] * G,
                A[:, None] * (c * G + math.sqrt(2.0) * (am * em - ap * ep)),
                np.ones_like(G),
            ],
            axis=2,
        )  # (N, n, 4)
        r = P - f
        JtJ = np.einsum("nki,nkj->nij", J, J)
        JtJ += 1e-9 * np.einsum("nii->ni", JtJ)[:, :, None] * np.eye(4)[None]
        Jtr = np.einsum("nki,nk->ni", J, r)
        try:
            step = np.linalg.solve(JtJ, Jtr[..., None])[..., 0]
        except np.linalg.LinAlgError:
            ok &= False
            break
        step = np.where(np.isfinite(step), step, 0.0)
        step[:, 0] = np.clip(step[:, 0], -1.0, 1.0)
        mu = mu + step[:, 0]
        A = A + step[:, 1]
        w = np.clip(w + step[:, 2], 0.2, float(half))
        b = b + step[:, 3]
        if np.max(np.abs(step[:, 0]), initial=0.0) < tol.GAUSS_FIT_STEP_TOL_PX:
            break
    ok &= (np.abs(mu) <= half) & (A > 0)
    return np.where(ok, ctr + mu, np.nan), np.where(ok, w, np.nan)
