"""The stripe-centre driver :func:`extract_stripe`: validates its input, runs the coarse pass
and the chosen fine pass (the package docstring, :mod:`boresim.calib.stripe`) and flags
the centres."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from boresim.calib.laser import tolerances as tol
from boresim.calib.stripe.coarse import coarse_peaks, estimate_width
from boresim.calib.stripe.filters import (
    BAND_HALF,
    derivatives_band,
    derivatives_full,
    gaussian_kernels,
    smooth_rows,
)
from boresim.calib.stripe.fits import centroid_centres, gauss3_centres, gauss_fit_centres
from boresim.calib.stripe.noise import estimate_noise
from boresim.calib.stripe.result import (
    METHODS,
    NEAR_BORDER,
    NO_STRIPE,
    NOT_CONVERGED,
    NOT_RIDGE,
    SATURATED,
    StripeCentres,
    StripeExtraction,
    StripeFailure,
)
from boresim.calib.stripe.steger import steger_solve


def extract_stripe(
    image: ArrayLike,
    method: str = "steger",
    *,
    scan: str = "rows",
    n_lines: int = 1,
    sigma_px: float | None = None,
    width_px: float | None = None,
    min_snr: float = tol.MIN_PEAK_SNR,
    min_separation_px: float | None = None,
    saturation_dn: float | None = None,
    refine: str = "hermite",
    noise_dn: float | None = None,
) -> StripeExtraction:
    """Sub-pixel centres of a laser stripe (or a grating of ``n_lines`` stripes).

    Parameters
    ----------
    image : (H, W) array — digital numbers (any real dtype).
    method : one of :data:`METHODS` (module docstring).
    scan : "rows" — one centre per image row, for a stripe running roughly along the
        columns (it may be slanted or curved); "cols" — one per column.
    n_lines : number of stripes to find per scan line (a grating), ordered by position.
    sigma_px : Gaussian scale σ_f of the smoothing and derivative filters (px). Default: the
        estimated stripe std, clipped to [STEGER_SIGMA_MIN_PX, STEGER_SIGMA_MAX_PX] (the
        derivative-of-Gaussian filter then matches the profile).
    width_px : stripe std used for the windows of centroid / Gaussian fit; default
        estimated (log-parabola curvature, median over lines).
    min_snr : detection threshold, in noise std of the smoothed profile above background.
    min_separation_px : lines of a grating closer than this are merged (default 4·σ_f).
    saturation_dn : peaks at or above this level are flagged :data:`SATURATED`.
    refine : Steger zero-crossing: "hermite" (cubic) or "taylor" (Steger's Taylor step).
    noise_dn : image noise std (DN) if known; default estimated (:func:`estimate_noise`).

    Returns
    -------
    :class:`StripeCentres`, or a falsy :class:`StripeFailure` (bad input, or no stripe on
    any scan line).
    """
    opts: dict[str, Any] = {
        "scan": scan,
        "n_lines": n_lines,
        "sigma_px": sigma_px,
        "width_px": width_px,
        "min_snr": min_snr,
        "refine": refine,
    }
    if method not in METHODS:
        return StripeFailure(
            method=method,
            reason=f"unknown method {method!r} (one of {', '.join(METHODS)})",
            options=opts,
        )
    if scan not in ("rows", "cols"):
        return StripeFailure(
            method=method, reason=f"scan must be 'rows' or 'cols', not {scan!r}", options=opts
        )
    if refine not in ("hermite", "taylor"):
        return StripeFailure(
            method=method,
            reason=f"refine must be 'hermite' or 'taylor', not {refine!r}",
            options=opts,
        )
    arr = np.asarray(image)
    if arr.ndim != 2 or min(arr.shape) < 3:
        return StripeFailure(
            method=method,
            reason=f"need a (H, W) image with H, W >= 3, got shape {arr.shape}",
            options=opts,
        )
    if n_lines < 1:
        return StripeFailure(
            method=method, reason=f"n_lines must be >= 1, got {n_lines}", options=opts
        )
    img = np.ascontiguousarray(arr.T if scan == "cols" else arr, dtype=np.float32)
    L, W = img.shape

    sigma_n = estimate_noise(img) if noise_dn is None else float(noise_dn)
    sig_c = float(sigma_px) if sigma_px is not None else 1.5
    sm = smooth_rows(img, sig_c)
    bg = np.median(sm[:, :: tol.BACKGROUND_STRIDE], axis=1).astype(np.float64)
    thr = min_snr * sigma_n * float(np.sqrt(np.sum(gaussian_kernels(sig_c).g0 ** 2)))
    sep = round(
        min_separation_px
        if min_separation_px is not None
        else tol.MIN_LINE_SEPARATION_SIGMA * sig_c
    )
    cols, peaks = coarse_peaks(sm, bg, thr, n_lines, max(sep, 1))
    found = cols >= 0
    if not np.any(found):
        best = float(np.nanmax(sm.max(axis=1) - bg)) if L else 0.0
        return StripeFailure(
            method=method,
            reason=f"no stripe on any scan line: best peak {best:.3g} DN above background, "
            f"threshold {thr:.3g} DN ({min_snr} × smoothed noise {sigma_n:.3g} DN)",
            options=opts,
        )
    r_idx, k_idx = np.nonzero(found)
    c_idx = cols[r_idx, k_idx]
    w_est = float(width_px) if width_px is not None else estimate_width(img, r_idx, c_idx, bg)
    sig_f = (
        float(sigma_px)
        if sigma_px is not None
        else float(np.clip(w_est, tol.STEGER_SIGMA_MIN_PX, tol.STEGER_SIGMA_MAX_PX))
    )
    kern = gaussian_kernels(sig_f)
    half_win = max(2, math.ceil(tol.WINDOW_HALF_WIDTH_SIGMA * w_est))
    support = max(kern.radius + BAND_HALF, half_win + 2)
    pad = support + 2

    import cv2

    padded = np.asarray(cv2.copyMakeBorder(img, pad, pad, pad, pad, cv2.BORDER_REPLICATE))

    K = n_lines
    pos = np.full((L, K), np.nan)
    flags = np.zeros((L, K), dtype=np.uint8)
    flags[~found] = NO_STRIPE
    normal = np.full((L, K, 2), np.nan)
    width = np.full((L, K), np.nan)
    rows_f = r_idx.astype(np.float64)
    cols_f = c_idx.astype(np.float64)
    sub_flags = np.zeros(r_idx.size, dtype=np.uint8)
    n_out = np.tile(np.array([1.0, 0.0]), (r_idx.size, 1))

    if method in ("steger", "steger_full"):
        if method == "steger":
            d = derivatives_band(padded, pad, r_idx, c_idx, kern)
        else:
            full = derivatives_full(img, kern)
            off_c = np.arange(-BAND_HALF, BAND_HALF + 1)
            cc = np.clip(c_idx[:, None] + off_c[None, :], 0, W - 1)
            d = {k: v[r_idx[:, None], cc].astype(np.float64) for k, v in full.items()}
        off, n_out, lam, sub_flags = steger_solve(d, refine)
        sub = cols_f + off
        # Across the stripe the smoothed profile has variance s² = w² + 1/12 + σ_f², and
        # S/S'' = −s² at its centre.
        with np.errstate(divide="ignore", invalid="ignore"):
            s2 = -(d["S"][:, BAND_HALF] - bg[r_idx]) / lam
        wsub = np.sqrt(np.clip(s2 - sig_f**2 - 1.0 / 12.0, 0.0, None))
        R_b = kern.radius + BAND_HALF
        near = (
            (c_idx < R_b)
            | (c_idx > W - 1 - R_b)
            | (r_idx < kern.radius)
            | (r_idx > L - 1 - kern.radius)
        )
    elif method == "centroid":
        sub, wsub = centroid_centres(padded, pad, rows_f, c_idx, bg[r_idx], half_win)
        near = (c_idx < half_win + 1) | (c_idx > W - 2 - half_win)
    elif method == "gauss3":
        sub, wsub = gauss3_centres(padded, pad, rows_f, c_idx, bg[r_idx])
        near = (c_idx < 2) | (c_idx > W - 3)
    else:
        init, _ = centroid_centres(padded, pad, rows_f, c_idx, bg[r_idx], half_win)
        sub, wsub = gauss_fit_centres(
            padded, pad, rows_f, init, bg[r_idx], peaks[r_idx, k_idx], w_est, half_win
        )
        near = (c_idx < half_win + 1) | (c_idx > W - 2 - half_win)

    sub_flags = sub_flags.copy()
    sub_flags[~np.isfinite(sub) & (sub_flags == 0)] |= NOT_CONVERGED
    sub_flags[near] |= NEAR_BORDER
    if saturation_dn is not None:
        sat = padded[r_idx + pad, c_idx + pad] >= saturation_dn
        sub_flags[sat] |= SATURATED
    sub = np.where(sub_flags & (NOT_RIDGE | NOT_CONVERGED), np.nan, sub)
    pos[r_idx, k_idx] = sub
    flags[r_idx, k_idx] = sub_flags
    normal[r_idx, k_idx] = np.where(np.isfinite(sub)[:, None], n_out, np.nan)
    width[r_idx, k_idx] = np.where(np.isfinite(sub), wsub, np.nan)

    if scan == "cols":
        normal = normal[..., ::-1].copy()
    H_img, W_img = arr.shape
    return StripeCentres(
        method=method,
        scan=scan,
        line_px=np.arange(L, dtype=np.float64),
        position_px=pos,
        flags=flags,
        normal=normal,
        peak_dn=peaks,
        width_px=width,
        background_dn=bg,
        noise_dn=sigma_n,
        sigma_px=sig_f,
        image_size=(W_img, H_img),
        options={**opts, "sigma_px": sig_f, "width_px": w_est, "threshold_dn": thr},
    )
