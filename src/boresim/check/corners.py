"""Checkerboard frames: a saddle-point fit at each visible truth corner.

Independent of the calibration's detector (no board finder, no ``cornerSubPix``): the image
is smoothed with a Gaussian of std ``σ = max(0.7, half/3)``, where ``half`` is the window
half-size (:data:`WINDOW_FRACTION` of the truth corner spacing, within
[:data:`MIN_HALF_PX`, :data:`MAX_HALF_PX`]); a quadratic ``a x² + b xy + c y² + d x + e y +
f`` is fitted, with Gaussian weights, in a window resampled around the current estimate
(bilinear, so the window stays centred), and the estimate moves to the fitted saddle (at
most 1 px a step) until it moves less than 1e-3 px or :data:`ITERATIONS` steps are done.
Centring the window on the estimate makes the fit symmetric about a symmetric corner, so it
converges on the corner itself.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from boresim.check.thresholds import (
    CORNER_NOISE_K,
    MIN_CHECK_SNR,
    NOISE_BIAS_Z,
    NOISE_RMS_Z,
    spread,
)

if TYPE_CHECKING:
    from boresim.check.files import Loaded
    from boresim.check.report import FrameCheck

#: Window half-size as a fraction of the corner spacing.
WINDOW_FRACTION = 0.3
#: Largest and smallest window half-size (px).
MAX_HALF_PX = 8
MIN_HALF_PX = 2
#: Iterations of the saddle fit.
ITERATIONS = 8
#: A fitted saddle further than this (px) from the truth is "not found".
FOUND_PX = 2.0


def _spacing_px(q: NDArray[np.float64], inner: tuple[int, int]) -> float:
    nx, ny = inner
    g = q.reshape(ny, nx, 2)
    d = [np.linalg.norm(np.diff(g, axis=1), axis=-1), np.linalg.norm(np.diff(g, axis=0), axis=-1)]
    vals = np.concatenate([x.ravel() for x in d])
    vals = vals[np.isfinite(vals)]
    return float(np.median(vals)) if len(vals) else math.nan


def saddle_points(
    img: NDArray[np.float64], q0: NDArray[np.float64], half: int
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Refine (N, 2) starting points to the saddles of ``img``; (points, ok). ``ok`` is
    False where the fit left the image or found no saddle (a non-negative Hessian)."""
    import cv2

    sigma = max(0.7, half / 3.0)
    sm = cv2.GaussianBlur(img.astype(np.float32), (0, 0), sigma)
    k = np.arange(-half, half + 1, dtype=np.float64)
    X, Y = np.meshgrid(k, k)
    wgt = np.exp(-0.5 * (X**2 + Y**2) / (half / 1.5) ** 2).ravel()
    A = np.stack(
        [
            X.ravel() ** 2,
            X.ravel() * Y.ravel(),
            Y.ravel() ** 2,
            X.ravel(),
            Y.ravel(),
            np.ones(X.size),
        ],
        axis=1,
    )
    Aw = A * wgt[:, None]
    pinv = np.linalg.pinv(Aw)
    out = np.array(q0, dtype=np.float64)
    ok = np.ones(len(out), dtype=bool)
    size = (2 * half + 1, 2 * half + 1)
    h, w = img.shape
    for i, p in enumerate(out):
        for _ in range(ITERATIONS):
            if not (half <= p[0] < w - 1 - half and half <= p[1] < h - 1 - half):
                ok[i] = False
                break
            patch = cv2.getRectSubPix(sm, size, (float(p[0]), float(p[1]))).astype(np.float64)
            a, b, c, d, e, _ = pinv @ (patch.ravel() * wgt)
            H = np.array([[2 * a, b], [b, 2 * c]])
            if np.linalg.det(H) >= 0:  # not a saddle
                ok[i] = False
                break
            step = np.linalg.solve(H, [-d, -e])
            step = np.clip(step, -1.0, 1.0)
            p += step
            if float(np.hypot(*step)) < 1e-3:
                break
        out[i] = p
    return out, ok


def _contrast_to_noise(img: NDArray[np.float64], q: NDArray[np.float64]) -> float:
    """Median board contrast at the corners (90th − 10th percentile in a 9×9 window) over
    the image noise (MAD of neighbour differences / √2, at least 0.5 DN)."""
    d = np.diff(img, axis=1).ravel()
    sigma = max(0.5, 1.4826 * float(np.median(np.abs(d - np.median(d)))) / math.sqrt(2.0))
    h, w = img.shape
    c = []
    for u, v in np.rint(q).astype(np.int64):
        if 4 <= u < w - 4 and 4 <= v < h - 4:
            p = img[v - 4 : v + 5, u - 4 : u + 5]
            c.append(float(np.percentile(p, 90) - np.percentile(p, 10)))
    return float(np.median(c)) / sigma if c else 0.0


def check_checkerboard(ld: Loaded, fc: FrameCheck) -> None:
    t = ld.truth
    q = np.asarray(t["corners_px"], dtype=np.float64)
    vis = np.asarray(t["visible"], dtype=bool) & np.isfinite(q).all(1)
    inner: tuple[int, ...] = tuple(int(v) for v in np.ravel(t.get("inner_corners", ())))
    if len(inner) != 2 or inner[0] * inner[1] != len(q):
        pat = (ld.frame.get("pattern") or {}).get("inner_corners") or ()
        inner = tuple(int(v) for v in pat)
        if len(inner) != 2 or inner[0] * inner[1] != len(q):
            inner = (len(q), 1)
    spacing = _spacing_px(q, (inner[0], inner[1]))
    if not vis.any() or not math.isfinite(spacing):
        fc.note = "no visible corner"
        return
    half = int(np.clip(round(WINDOW_FRACTION * spacing), MIN_HALF_PX, MAX_HALF_PX))
    h, w = ld.image.shape
    # the fit needs its whole window in the image: corners nearer the edge are left out
    room = vis & (q[:, 0] >= half + 1) & (q[:, 0] < w - 2 - half)
    room &= (q[:, 1] >= half + 1) & (q[:, 1] < h - 2 - half)
    if not room.any():
        fc.note = f"{int(vis.sum())} corners, all within {half + 1} px of the edge"
        return
    snr = _contrast_to_noise(ld.image, q[room])
    if snr < MIN_CHECK_SNR:
        fc.note = f"board contrast only {snr:.1f} × the noise: too weak to check"
        return
    found, ok = saddle_points(ld.image, q[room], half)
    err = found - q[room]
    near = ok & (np.hypot(err[:, 0], err[:, 1]) <= FOUND_PX)
    fc.add("corners_unfound", float(np.mean(~near)))
    e = err[near]
    if len(e):
        scatter = CORNER_NOISE_K / snr  # predicted per-corner scatter (px)
        rms = float(np.sqrt(np.mean(np.sum(e**2, 1))))
        fc.add(
            "corner_bias_px",
            float(np.hypot(*e.mean(0))),
            " px",
            threshold=NOISE_BIAS_Z * max(scatter, spread(e)) / math.sqrt(len(e)),
        )
        fc.add("corner_rms_px", rms, " px", threshold=NOISE_RMS_Z * scatter)
    edge = int(vis.sum() - room.sum())
    fc.note = f"{int(room.sum())} corners, window ±{half} px" + (
        f", {edge} at the edge left out" if edge else ""
    )
