"""Stripe frames: is the image lit where the truth centreline is, and only there?

Per frame (all sheets together):

- the background of each column is its median over the mirror aperture (``mask``), the
  noise a robust (MAD) spread of the rest, floored at 0.5 DN (quantisation);
- a truth point (column u, row v) is *lit* when the image's peak above background within
  ``r`` rows of v reaches :data:`LIT_FRACTION` of the frame's typical stripe peak (and
  6 noise std); ``truth_dark`` is the fraction that is not;
- a pixel is *stripe light* when it reaches :data:`STRIPE_FRACTION` of that peak; it is
  explained when a truth point lies within one column and ``r`` rows; ``light_untrue`` is
  the fraction of stripe light that is not explained. Light on the walls between two truth
  levels (where the centreline jumps at a step or groove wall, see :func:`_mark_walls`) is
  explained: the truth has no centreline on walls. Light below that level (glow from
  inter-reflections in the concave bore, a few per cent of the stripe's peak at
  ``max_depth`` 3) is not counted;
- the centroid across the line (background subtracted, window ±r rows) against the truth v,
  in columns whose neighbours within :data:`EDGE_COLUMNS` are lit truth points on a smooth
  line (no shadow edge, no step) and unsaturated: ``stripe_bias_px`` (mean) and
  ``stripe_rms_px``.

``r`` is 2 px plus 3 times the stripe's own width (std across the line, measured from the
image), so the test follows the image scale.
"""

from __future__ import annotations

import itertools
import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from boresim.check.thresholds import NOISE_BIAS_Z, NOISE_RMS_Z, STRIPE_MIN_SNR, STRIPE_NOISE_K

if TYPE_CHECKING:
    from boresim.check.files import Loaded
    from boresim.check.report import FrameCheck

#: Fraction of the typical stripe peak that counts as light on a truth point.
LIT_FRACTION = 0.05
#: Fraction of the typical stripe peak that makes a pixel stripe light.
STRIPE_FRACTION = 0.25
#: A frame without truth fails ``light_untrue`` when this many aperture pixels stand this
#: many noise std above the background.
EMPTY_LIGHT_Z = 10.0
EMPTY_LIGHT_PIXELS = 20
#: Columns on each side of a centroid column that must be smooth, lit truth.
EDGE_COLUMNS = 3
#: Widest break (columns) in the centreline still taken for a wall's shadow.
WALL_GAP_COLUMNS = 12
#: Largest row step (px) between neighbouring truth columns on a smooth line.
SMOOTH_STEP_PX = 0.5


def _background(img: NDArray[np.float64], mask: NDArray[np.bool_]) -> NDArray[np.float64]:
    """Per-column median over the aperture (0 where a column has none)."""
    cols = mask.any(axis=0)
    b = np.zeros(img.shape[1])
    if cols.any():
        m = np.where(mask[:, cols], img[:, cols], np.nan)
        b[cols] = np.nanmedian(m, axis=0)
    return b


def _window(
    img: NDArray[np.float64], u: NDArray[np.int64], v: NDArray[np.float64], r: int
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """(N, 2r+1) values and their rows around row round(v) of column u (clipped rows → NaN)."""
    h = img.shape[0]
    rows = np.rint(v).astype(np.int64)[:, None] + np.arange(-r, r + 1)[None, :]
    ok = (rows >= 0) & (rows < h)
    vals = np.where(ok, img[np.clip(rows, 0, h - 1), u[:, None]], np.nan)
    return vals, rows


def _any_near(flag: NDArray[np.bool_], before: int, after: int) -> NDArray[np.bool_]:
    """out[c] = any(flag[c − before : c + after + 1]) (indices clipped)."""
    n = len(flag)
    cs = np.r_[0, np.cumsum(flag.astype(np.int64))]
    idx = np.arange(n)
    lo = np.clip(idx - before, 0, n)
    hi = np.clip(idx + after + 1, 0, n)
    return np.asarray(cs[hi] - cs[lo] > 0)


def _mark_walls(near: NDArray[np.bool_], sp: NDArray[np.float64], r: int) -> None:
    """Mark the light of walls between two truth levels as explained.

    Where the centreline jumps (a step or groove wall) or breaks for at most
    :data:`WALL_GAP_COLUMNS` columns (the wall's shadow), the sheet also lights the wall
    between the two levels; the truth has no centreline on walls. Rows between the two
    levels (± r) in the columns of the jump (± 2) are marked.
    """
    h, w = near.shape
    for s_idx in range(sp.shape[0]):
        v = sp[s_idx, :, 1]
        fin = np.nonzero(np.isfinite(v))[0]
        for a, b in itertools.pairwise(fin):
            if b - a - 1 > WALL_GAP_COLUMNS or (b == a + 1 and abs(v[b] - v[a]) <= SMOOTH_STEP_PX):
                continue
            lo = max(0, math.floor(min(v[a], v[b])) - r)
            hi = min(h, math.ceil(max(v[a], v[b])) + r + 1)
            near[lo:hi, max(0, a - 2) : min(w, b + 3)] = True


def check_stripe(ld: Loaded, fc: FrameCheck) -> None:
    img = ld.image
    h, w = img.shape
    t = ld.truth
    mask = t["mask"].astype(bool)
    sp = np.asarray(t["stripe_px"], dtype=np.float64)
    u_all = np.broadcast_to(np.arange(w), sp.shape[:2])
    ok = np.isfinite(sp[..., 1]) & (sp[..., 1] > -0.5) & (sp[..., 1] < h - 0.5)
    b = _background(img, mask)
    hi = img - b[None, :]
    if not ok.any():
        # no truth: any stripe in the image is light without truth
        resid = hi[mask]
        sigma = max(0.5, 1.4826 * float(np.median(np.abs(resid)))) if resid.size else 0.5
        bright = int(((hi >= EMPTY_LIGHT_Z * sigma) & mask).sum())
        fc.add("light_untrue", 1.0 if bright >= EMPTY_LIGHT_PIXELS else 0.0)
        fc.note = f"no truth centreline in view; {bright} bright pixels"
        return
    u = u_all[ok].astype(np.int64)
    v = sp[..., 1][ok]
    near_any = np.zeros((h, w), dtype=bool)

    # stripe width from the image: second moment about the truth in a ±4 px window
    vals, rows = _window(hi, u, v, 4)
    wgt = np.clip(np.nan_to_num(vals), 0.0, None)
    s = wgt.sum(1)
    good_w = s > 0
    mom = (wgt * (rows - v[:, None]) ** 2).sum(1)[good_w] / s[good_w]
    width = float(np.sqrt(np.median(mom))) if good_w.any() else 1.0
    r = math.ceil(2.0 + 3.0 * width)

    vals, rows = _window(hi, u, v, r)
    peak = np.nanmax(vals, axis=1)
    # noise: the aperture's pixels away from every truth point
    for du in (-1, 0, 1):
        uu = np.clip(u + du, 0, w - 1)
        rr = np.clip(rows, 0, h - 1)
        near_any[rr, uu[:, None]] = True
    _mark_walls(near_any, sp, r)
    quiet = mask & ~near_any
    resid = hi[quiet]
    sigma = 0.5
    if resid.size > 100:
        sigma = max(sigma, 1.4826 * float(np.median(np.abs(resid - np.median(resid)))))
    ref = float(np.percentile(peak, 90))
    if ref < STRIPE_MIN_SNR * sigma:
        fc.note = (
            f"{int(ok.sum())} truth points; the stripe peaks at {ref / sigma:.1f} × the noise: "
            "too weak to check"
        )
        return
    lit_level = max(6.0 * sigma, LIT_FRACTION * ref)
    stripe_level = max(6.0 * sigma, STRIPE_FRACTION * ref)
    lit = peak >= lit_level
    fc.add("truth_dark", float(np.mean(~lit)))

    light = (hi >= stripe_level) & mask
    n_light = int(light.sum())
    fc.add("light_untrue", float((light & ~near_any).sum()) / n_light if n_light else math.nan)

    # centroid across the line on smooth, fully lit, unsaturated columns
    top = 2**ld.bit_depth - 1
    biases: list[NDArray[np.float64]] = []
    for s_idx in range(sp.shape[0]):
        vs = sp[s_idx, :, 1]
        fin = np.isfinite(vs) & (vs > r) & (vs < h - 1 - r)
        uc = np.nonzero(fin)[0]
        if len(uc) == 0:
            continue
        vw, rw = _window(hi, uc, vs[uc], r)
        raw, _ = _window(img, uc, vs[uc], r)
        pk = np.nanmax(vw, axis=1)
        good_c = np.zeros(w, dtype=bool)
        good_c[uc] = (pk >= stripe_level) & ~(np.nanmax(raw, axis=1) >= top)
        with np.errstate(invalid="ignore"):
            bad_step = ~(np.abs(np.diff(vs)) <= SMOOTH_STEP_PX)  # step c → c+1
        smooth = ~_any_near(~good_c, EDGE_COLUMNS, EDGE_COLUMNS)
        smooth &= ~_any_near(np.r_[bad_step, False], EDGE_COLUMNS, EDGE_COLUMNS - 1)
        sel = np.nonzero(smooth[uc])[0]
        if len(sel) == 0:
            continue
        wt = np.clip(vw[sel], 0.0, None)
        cen = (wt * rw[sel]).sum(1) / wt.sum(1)
        biases.append(cen - vs[uc[sel]])
    if biases:
        d = np.concatenate(biases)
        rms = float(np.sqrt(np.mean(d**2)))
        fc.add(
            "stripe_bias_px",
            float(d.mean()),
            " px",
            threshold=NOISE_BIAS_Z * float(d.std()) / math.sqrt(len(d)),
        )
        fc.add("stripe_rms_px", rms, " px", threshold=NOISE_RMS_Z * STRIPE_NOISE_K * sigma / ref)
        fc.note = (
            f"{int(ok.sum())} truth points, {len(d)} centroid columns, r = {r} px, "
            f"peak {ref / sigma:.0f} × the noise"
        )
    else:
        fc.add("stripe_bias_px", math.nan, " px")
        fc.note = f"{int(ok.sum())} truth points, no smooth column for the centroid"
