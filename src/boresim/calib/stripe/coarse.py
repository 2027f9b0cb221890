"""The coarse pass of stripe extraction: the integer peak(s) of each smoothed scan line (a
grating's lines linked across shadows) and the stripe width estimate."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from boresim.calib.laser import tolerances as tol
from boresim.calib.stripe.result import Array


def coarse_peaks(
    sm: NDArray[np.float32], bg: Array, thr: float, n_lines: int, min_sep: int
) -> tuple[NDArray[np.int64], Array]:
    """Integer peak columns (L, K) (−1 where none) and their heights above background."""
    L, _W = sm.shape
    if n_lines == 1:
        col = np.argmax(sm, axis=1)
        peak = sm[np.arange(L), col].astype(np.float64) - bg
        cols = np.where(peak > thr, col, -1)[:, None]
        return cols.astype(np.int64), np.where(peak > thr, peak, np.nan)[:, None]
    import cv2

    size = 2 * min_sep + 1
    dil = cv2.dilate(sm, np.ones((1, size), np.uint8), borderType=cv2.BORDER_REFLECT_101)
    above = sm.astype(np.float64) - bg[:, None]
    mask = (sm >= dil) & (above > thr)
    r, c = np.nonzero(mask)
    h = above[r, c]
    # Plateaus give several equal maxima within min_sep: keep the first of each run.
    keep = np.ones(r.size, dtype=bool)
    same = (r[1:] == r[:-1]) & (c[1:] - c[:-1] <= min_sep)
    keep[1:] = ~same
    r, c, h = r[keep], c[keep], h[keep]
    # The n_lines strongest peaks of each row.
    order = np.lexsort((-h, r))
    r, c, h = r[order], c[order], h[order]
    start = np.searchsorted(r, r, side="left")
    rank = np.arange(r.size) - start
    sel = rank < n_lines
    r, c, h = r[sel], c[sel], h[sel]
    order = np.lexsort((c, r))
    r, c, h = r[order], c[order], h[order]
    start = np.searchsorted(r, r, side="left")
    slot = np.arange(r.size) - start
    cols = np.full((L, n_lines), -1, dtype=np.int64)
    peaks = np.full((L, n_lines), np.nan)
    cols[r, slot] = c
    peaks[r, slot] = h
    return _link_lines(cols, peaks)


def _link_lines(cols: NDArray[np.int64], peaks: Array) -> tuple[NDArray[np.int64], Array]:
    """Give each peak of an incomplete row (a line hidden by a shadow) its line's slot.

    Slots are unambiguous on rows that show all K lines (ordered by position); each line's
    position there is interpolated over the rows, and the peaks of an incomplete row go to
    the nearest lines, keeping their order.
    """
    _L, K = cols.shape
    n_found = np.count_nonzero(cols >= 0, axis=1)
    complete = np.nonzero(n_found == K)[0]
    partial = np.nonzero((n_found > 0) & (n_found < K))[0]
    if complete.size == 0 or partial.size == 0:
        return cols, peaks
    ref = np.stack(
        [np.interp(partial, complete, cols[complete, k].astype(np.float64)) for k in range(K)],
        axis=1,
    )
    for i, row in enumerate(partial):
        n = n_found[row]
        c, h = cols[row, :n].copy(), peaks[row, :n].copy()
        # Choose the increasing assignment of n peaks to K slots with the least distance.
        best: tuple[float, tuple[int, ...]] | None = None
        from itertools import combinations

        for slots in combinations(range(K), n):
            cost = float(np.sum(np.abs(ref[i, list(slots)] - c)))
            if best is None or cost < best[0]:
                best = (cost, slots)
        assert best is not None
        cols[row] = -1
        peaks[row] = np.nan
        cols[row, list(best[1])] = c
        peaks[row, list(best[1])] = h
    return cols, peaks


def estimate_width(
    img: NDArray[np.float32], rows: NDArray[np.int64], cols: NDArray[np.int64], bg: Array
) -> float:
    """Median stripe std (px) by 3-point log-parabola curvature on up to 256 lines."""
    if rows.size == 0:
        return tol.DEFAULT_WIDTH_PX
    step = max(1, rows.size // 256)
    r, c = rows[::step], cols[::step]
    W = img.shape[1]
    ok = (c >= 1) & (c <= W - 2)
    r, c = r[ok], c[ok]
    b = bg[r]
    a0 = img[r, c - 1] - b
    a1 = img[r, c] - b
    a2 = img[r, c + 1] - b
    pos = (a0 > 0) & (a1 > 0) & (a2 > 0)
    if np.count_nonzero(pos) < 3:
        return tol.DEFAULT_WIDTH_PX
    la, lb, lc = np.log(a0[pos]), np.log(a1[pos]), np.log(a2[pos])
    curv = la - 2 * lb + lc
    good = curv < 0
    if np.count_nonzero(good) < 3:
        return tol.DEFAULT_WIDTH_PX
    w2 = -1.0 / curv[good]
    # The pixel integral adds 1/12 px² to the profile's variance.
    return float(math.sqrt(max(np.median(w2) - 1.0 / 12.0, 0.25)))
