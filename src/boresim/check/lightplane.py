"""Light-plane frames (the step target): dark dots at their truth positions, and light where
the truth says the sheet crosses each row.

- Dots: in a window of radius :data:`DOT_WINDOW` × the dot spacing around each truth point
  (re-centred on the estimate twice), the centroid of the darkness ``face − I`` over the
  pixels darker than half-way (:data:`DOT_CORE`) from the face level (the window's median)
  to the darkest pixel. Dots whose window meets the sheet (near the row's crossing) are
  skipped; a dot with no dark core in its window, or whose centroid leaves the window, is
  unfound (``dots_unfound``).
- Crossings: in the truth crossing's column, the peak above the face level within
  :data:`CROSSING_ROWS` rows of the truth must exceed 6 noise std (the face's MAD).
  Crossings on a dot (within its radius, measured from the image, + :data:`DOT_CLEAR_PX`)
  are dim by design, and skipped. The face level and its noise come from the column's
  pixels :data:`FACE_ROWS` rows either side of the crossing that are on the lit face: not on
  a dot (the row's dots lie along the same image line as its crossing, so a crossing
  between two dots has them in its face rows) and inside the camera mask; where fewer than
  :data:`MIN_FACE_PIXELS` are left, the band widens to :data:`FACE_ROWS_WIDE`, and a
  crossing with still fewer counts as dark.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from boresim.check.thresholds import NOISE_BIAS_Z, spread

if TYPE_CHECKING:
    from boresim.check.files import Loaded
    from boresim.check.report import FrameCheck

#: Window radius as a fraction of the spacing of the points along a row.
DOT_WINDOW = 0.35
#: Pixels darker than this fraction of the dot's depth below the face weigh in its centroid
#: (the dot's core: the face's render and sensor noise stays out).
DOT_CORE = 0.5
#: Rows around a truth crossing searched for the sheet's light.
CROSSING_ROWS = 3
#: Clearance (px) beyond a dot's measured radius: a crossing closer to a dot centre is on
#: the dot; a face pixel closer is not face.
DOT_CLEAR_PX = 1.5
#: Rows (first, last) either side of a crossing whose pixels give the face level and noise.
FACE_ROWS = (7, 12)
#: The band when fewer than :data:`MIN_FACE_PIXELS` are left in :data:`FACE_ROWS`.
FACE_ROWS_WIDE = (7, 24)
#: Face pixels needed for a median and MAD to stand for the face's level and noise.
MIN_FACE_PIXELS = 6


def _dot_centroid(
    img: NDArray[np.float64], p: NDArray[np.float64], rad: float
) -> tuple[NDArray[np.float64], int]:
    """The dot's darkness centroid near ``p`` and its core's pixel count."""
    h, w = img.shape
    c = p.copy()
    area = 0
    for _ in range(3):
        u0, v0 = round(c[0]), round(c[1])
        k = math.ceil(rad) + 1
        if not (k <= u0 < w - k and k <= v0 < h - k):
            return np.full(2, np.nan), 0
        ys, xs = np.mgrid[v0 - k : v0 + k + 1, u0 - k : u0 + k + 1]
        inside = (xs - c[0]) ** 2 + (ys - c[1]) ** 2 <= rad**2
        patch = img[v0 - k : v0 + k + 1, u0 - k : u0 + k + 1]
        face = float(np.median(patch[inside]))
        dark = face - patch
        depth = float(dark[inside].max())
        if depth <= 0:
            return np.full(2, np.nan), 0
        core = inside & (dark > DOT_CORE * depth)
        wt = np.where(core, dark, 0.0)
        c = np.array([(wt * xs).sum(), (wt * ys).sum()]) / wt.sum()
        area = int(core.sum())
    return c, area


def check_light_plane(ld: Loaded, fc: FrameCheck) -> None:
    t = ld.truth
    img = ld.image
    h, w = img.shape
    pts = np.asarray(t["points_px"], dtype=np.float64)  # (rows, points, 2)
    cross = np.asarray(t["crossing_px"], dtype=np.float64)  # (rows, 2)
    if pts.shape[1] > 1:
        spacing = float(np.nanmedian(np.linalg.norm(np.diff(pts, axis=1), axis=-1)))
    else:
        spacing = 20.0
    rad = DOT_WINDOW * spacing
    errs, areas = [], []
    n_dots = 0
    for k in range(pts.shape[0]):
        for p in pts[k]:
            if np.isfinite(cross[k]).all() and np.hypot(*(p - cross[k])) < rad + CROSSING_ROWS:
                continue
            n_dots += 1
            c, area = _dot_centroid(img, p, rad)
            if np.isfinite(c).all() and np.hypot(*(c - p)) <= rad:
                errs.append(c - p)
                areas.append(area)
    fc.add("dots_unfound", 1.0 - len(errs) / n_dots if n_dots else math.nan)
    if errs:
        e = np.array(errs)
        rms = float(np.sqrt(np.mean(np.sum(e**2, 1))))
        fc.add(
            "dot_bias_px",
            float(np.hypot(*e.mean(0))),
            " px",
            threshold=NOISE_BIAS_Z * spread(e) / math.sqrt(len(e)),
        )
        fc.add("dot_rms_px", rms, " px")
    fin = np.asarray(np.isfinite(cross).all(1))
    dot_r = math.sqrt(float(np.median(areas)) / math.pi) if areas else rad
    for k in np.nonzero(fin)[0].tolist():
        if np.nanmin(np.linalg.norm(pts[k] - cross[k], axis=-1)) < dot_r + DOT_CLEAR_PX:
            fin[k] = False
    dots = pts.reshape(-1, 2)
    dots = dots[np.isfinite(dots).all(1)]
    mask = t.get("mask")
    seen = np.asarray(mask, bool) if mask is not None and mask.shape == img.shape else None

    def face_pixels(ui: int, vi: int, band: tuple[int, int]) -> NDArray[np.float64]:
        """Column ``ui``'s face pixels ``band`` rows either side of row ``vi``."""
        a, b = band
        rows = vi + np.r_[-b : -a + 1, a : b + 1]
        rows = rows[(rows >= 0) & (rows < h)]
        if len(dots):
            near = np.hypot(dots[:, 0] - ui, dots[:, 1] - rows[:, None]).min(1)
            rows = rows[near >= dot_r + DOT_CLEAR_PX]
        if seen is not None:
            rows = rows[seen[rows, ui]]
        return np.asarray(img[rows, ui], dtype=np.float64)

    dark = 0
    for u, v in cross[fin]:
        ui, vi = round(u), round(v)
        if not (0 <= ui < w and 0 <= vi < h):
            dark += 1
            continue
        col = img[:, ui]
        lo, hi = max(0, vi - CROSSING_ROWS), min(h, vi + CROSSING_ROWS + 1)
        face_rows = face_pixels(ui, vi, FACE_ROWS)
        if len(face_rows) < MIN_FACE_PIXELS:
            face_rows = face_pixels(ui, vi, FACE_ROWS_WIDE)
        if len(face_rows) < MIN_FACE_PIXELS:
            dark += 1
            continue
        face = float(np.median(face_rows))
        sigma = max(0.5, 1.4826 * float(np.median(np.abs(face_rows - face))))
        if col[lo:hi].max() - face < 6.0 * sigma:
            dark += 1
    fc.add("crossing_dark", dark / fin.sum() if fin.any() else math.nan)
    fc.note = f"{len(errs)} dots, {int(fin.sum())} crossings"
