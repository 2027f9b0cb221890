"""Dot candidates: dark elliptic blobs surrounded by lit background (step 1 of
:mod:`boresim.calib.laser.dots`), and the centroid refinement near expected pixels
(:func:`detect_dots`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from boresim.calib.laser import tolerances as ltol
from boresim.calib.laser.tolerances import (
    FILL_RATIO_RANGE,
    MAX_CANDIDATES,
    MIN_AXIS_RATIO,
    MIN_BACKGROUND_DN,
    MIN_DOT_RADIUS_PX,
    MIN_PEAK_DARKNESS,
    RING_FRACTION,
    SMOOTH_SIGMA_PX,
    WORK_SIDE_PX,
)

Array = NDArray[np.float64]


@dataclass
class DotCandidates:
    """Dark blobs that may be dots, in pixels of the full image.

    Attributes
    ----------
    centre_px : (M, 2) float64 — centroids, (0, 0) = centre of the top-left pixel.
    area_px : (M,) float64 — areas (px²).
    cov_px2 : (M, 2, 2) float64 — second moments of the blobs' pixels (px²).
    scale : reduction factor of the image they were found in.
    """

    centre_px: Array
    area_px: Array
    cov_px2: Array
    scale: int

    @property
    def radius_px(self) -> Array:
        """(M,) float64 — equivalent radii ``√(area/π)`` (px)."""
        r: Array = np.sqrt(self.area_px / math.pi)
        return r

    def __len__(self) -> int:
        return len(self.centre_px)


def detect_dots(
    image: ArrayLike, expected_px: ArrayLike, radius_px: float, noise_dn: float = 0.0
) -> Array:
    """Blob centroids (px) of dark feature points near their expected pixels.

    The background ``b`` is a grey closing of the image (removes dark spots smaller than the
    kernel); a pixel's darkness is the *fraction* ``f = 1 − I/b`` of the background it
    lacks, kept where ``f ≥ DOT_DARK_FRACTION`` and ``b > 3·noise_dn``. Normalising by the
    local background makes the disc uniform under shading: the absolute darkness ``b − I``
    pulled centroids 0.3–0.6 px towards the brighter side on treads shaded by the next
    step's riser (measured on rendered frames). The centroid is ``f``-weighted within
    ``2·radius_px`` of each expected point (correspondence by proximity: a real rig would
    use coded marks or a coarse pose).

    Parameters
    ----------
    image : (H, W) — digital numbers.
    expected_px : (N, 2) float64 — approximate pixels of the points.
    radius_px : disc radius in the image (px).
    noise_dn : image noise std (DN); darker backgrounds are ignored.

    Returns
    -------
    (N, 2) float64 — pixels, (0, 0) = centre of the top-left pixel; NaN where none.
    """
    import cv2

    img = np.asarray(image, dtype=np.float32)
    k = int(2 * math.ceil(2.5 * radius_px) + 1)
    bg = cv2.morphologyEx(
        img, cv2.MORPH_CLOSE, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))
    )
    ok_bg = bg > max(3.0 * float(noise_dn), 1e-6)
    frac = np.zeros_like(img)
    np.divide(bg - img, bg, out=frac, where=ok_bg)
    frac = np.clip(frac, 0.0, 1.0)
    frac[frac < ltol.DOT_DARK_FRACTION] = 0.0
    q = np.asarray(expected_px, dtype=np.float64).reshape(-1, 2)
    out = np.full_like(q, np.nan)
    h, w = img.shape
    win = math.ceil(2 * radius_px)
    yy, xx = np.mgrid[-win : win + 1, -win : win + 1]
    for i, (u, v) in enumerate(q):
        if not (np.isfinite(u) and win <= u < w - win and win <= v < h - win):
            continue
        u0, v0 = round(u), round(v)
        patch = frac[v0 - win : v0 + win + 1, u0 - win : u0 + win + 1]
        s = patch.sum()
        if s <= 0:
            continue
        out[i] = (u0 + (xx * patch).sum() / s, v0 + (yy * patch).sum() / s)
    return out


def _digital_numbers(image: NDArray[Any]) -> bool:
    """Whether ``image`` holds digital numbers: an integer dtype, or integral float values
    reaching a few DN (``ds.image(f).astype(float)``), judged on a strided sample."""
    if np.issubdtype(image.dtype, np.integer):
        return True
    a = image[::7, ::7]
    return bool(a.size and np.all(np.isfinite(a)) and np.all(a == np.rint(a)) and a.max() >= 8)


def darkness_fraction(
    image: NDArray[np.float32], kernel_px: int, floor_dn: float
) -> tuple[NDArray[np.float32], NDArray[np.bool_]]:
    """Darkness fraction ``f = 1 − I/b`` and the lit mask ``b > floor_dn``; ``b`` is the grey
    closing of the image with an elliptic kernel (removes dark spots smaller than it).

    Parameters
    ----------
    image : (H, W) float32 — DN. kernel_px : kernel size (px, made odd), above a dot's size.
    floor_dn : background floor (DN).

    Returns
    -------
    f : (H, W) float32 in [0, 1], 0 where not lit. lit : (H, W) bool.
    """
    import cv2

    k = int(kernel_px) | 1
    bg = cv2.morphologyEx(
        image, cv2.MORPH_CLOSE, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))
    )
    lit = bg > floor_dn
    f = np.zeros_like(image)
    np.divide(bg - image, bg, out=f, where=lit)
    np.clip(f, 0.0, 1.0, out=f)
    return f, lit


def _moments(mask: NDArray[np.bool_]) -> tuple[Array, Array]:
    """Centroid (2,) and second moments (2, 2) of a mask's pixels (x, y; px, px²); pixels
    are squares, not points (+1/12 per axis)."""
    yy, xx = np.nonzero(mask)
    xy = np.stack([xx, yy], axis=1).astype(np.float64)
    C: Array = np.cov(xy.T, bias=True) + np.eye(2) / 12.0
    return xy.mean(axis=0), C


def find_dot_candidates(
    image: ArrayLike, noise_dn: float = 0.0, *, max_diameter_fraction: float
) -> DotCandidates:
    """Dark elliptic blobs surrounded by lit background (module docstring, step 1).

    Parameters
    ----------
    image : (H, W) — digital numbers.
    noise_dn : image noise std (DN); the image's own estimate when larger.
    max_diameter_fraction : largest dot diameter as a fraction of the image's short side.

    Returns
    -------
    DotCandidates (possibly empty), largest integrated darkness first.
    """
    import cv2

    from boresim.calib.stripe import estimate_noise

    raw = np.asarray(image)
    img: NDArray[np.float32] = np.asarray(raw, dtype=np.float32)
    h, w = img.shape
    s = max(1, round(min(h, w) / WORK_SIDE_PX))
    if s > 1:
        hs, ws = h // s, w // s
        img = np.asarray(
            cv2.resize(img[: hs * s, : ws * s], (ws, hs), interpolation=cv2.INTER_AREA),
            dtype=np.float32,
        )
    sigma = max(float(noise_dn) / s, estimate_noise(img))
    floor = max(3.0 * sigma, MIN_BACKGROUND_DN if _digital_numbers(raw) else 0.0, 1e-6)
    hs, ws = img.shape
    d_max = max(2.0 * MIN_DOT_RADIUS_PX + 2.0, max_diameter_fraction * min(hs, ws))
    kernel = math.ceil(d_max) + 2
    # components on the smoothed image, shapes and centroids from the unsmoothed one:
    # smoothing rounds dots a few pixels across, and their shapes tell the lattice's
    # symmetric labellings apart
    f_raw = darkness_fraction(img, kernel, floor)[0]
    smooth = np.asarray(cv2.GaussianBlur(img, (0, 0), SMOOTH_SIGMA_PX), dtype=np.float32)
    f, lit = darkness_fraction(smooth, kernel, floor)
    near = cv2.getStructuringElement(cv2.MORPH_RECT, (3, 3))
    dark = ((f >= ltol.DOT_DARK_FRACTION) & lit).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(dark, connectivity=8)
    a_min, a_max = math.pi * MIN_DOT_RADIUS_PX**2, math.pi * (0.5 * d_max) ** 2
    cents, areas, covs, weight = [], [], [], []
    for i in range(1, n):
        x0, y0, bw, bh, area = (int(v) for v in stats[i])
        if not a_min <= area <= a_max:
            continue
        pad = max(2, math.ceil(RING_FRACTION * math.sqrt(area / math.pi)))
        if x0 < pad or y0 < pad or x0 + bw + pad > ws or y0 + bh + pad > hs:
            continue  # at the image edge: maybe a cut disc
        sl = (slice(y0 - pad, y0 + bh + pad), slice(x0 - pad, x0 + bw + pad))
        m = labels[sl] == i
        disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * pad + 1, 2 * pad + 1))
        ring = cv2.dilate(m.astype(np.uint8), disc).astype(bool) & ~m
        if not lit[sl][ring].all() or float(f[sl][m].max()) < MIN_PEAK_DARKNESS:
            continue
        C = _moments(m)[1]
        ev = np.linalg.eigvalsh(C)
        fill = area / (4.0 * math.pi * math.sqrt(max(ev[0] * ev[1], 1e-12)))
        if not FILL_RATIO_RANGE[0] <= fill <= FILL_RATIO_RANGE[1]:
            continue
        if math.sqrt(max(ev[0], 0.0) / ev[1]) < MIN_AXIS_RATIO:
            continue
        m_raw = f_raw[sl] >= ltol.DOT_DARK_FRACTION
        m_raw &= cv2.dilate(m.astype(np.uint8), near).astype(bool)
        c, C = _moments(m_raw if m_raw.sum() >= a_min else m)
        cents.append((c + (x0 - pad, y0 - pad) + 0.5) * s - 0.5)
        areas.append(area * s * s)
        covs.append(C * s * s)
        weight.append(float(f[sl][m].sum()))
    order = np.argsort(-np.asarray(weight), kind="stable")[:MAX_CANDIDATES]
    return DotCandidates(
        np.asarray(cents, dtype=np.float64).reshape(-1, 2)[order],
        np.asarray(areas, dtype=np.float64)[order],
        np.asarray(covs, dtype=np.float64).reshape(-1, 2, 2)[order],
        s,
    )
