"""Shao 2018 Eq. 5: the cross ratio on a line, and the 1D projective map (image line → row in
space) that generalises it to more than three feature points."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


def cross_ratio(a: float, b: float, c: float, d: float) -> float:
    """Shao 2018 Eq. 5 on a line: ``(|ac|/|bc|) / (|ad|/|bd|)`` with signed coordinates.

    Written for four collinear points by their coordinates along the line; ``c`` is the
    stripe crossing, ``a, b, d`` feature points (``d_{i,j1}, d_{i,j2}, d_{i,j3}``).
    """
    return ((c - a) / (c - b)) / ((d - a) / (d - b))


def position_from_cross_ratio(t_abd: ArrayLike, s_abd: ArrayLike, t_c: float) -> float:
    """Shao 2018 Eq. 5 solved for the crossing: its position along the row in space.

    Parameters
    ----------
    t_abd : (3,) coordinates of the feature points a, b, d along the image line.
    s_abd : (3,) their positions along the row in space (mm).
    t_c : the crossing's image coordinate.

    Returns
    -------
    s_c : position (mm) with ``CR(s_a, s_b, s_c, s_d) = CR(t_a, t_b, t_c, t_d)``.
    """
    ta, tb, td = (float(x) for x in np.asarray(t_abd, dtype=np.float64))
    sa, sb, sd = (float(x) for x in np.asarray(s_abd, dtype=np.float64))
    k = cross_ratio(ta, tb, t_c, td) * (sd - sa) / (sd - sb)
    # (s_c − s_a)/(s_c − s_b) = k  →  s_c = (s_a − k s_b)/(1 − k)
    return (sa - k * sb) / (1.0 - k)


def line_homography(t: ArrayLike, s: ArrayLike) -> Array:
    """1D projective map ``s = (h0·t + h1)/(h2·t + 1)`` fitted to ≥ 3 pairs (t_j, s_j).

    Linear least squares on ``h0 t + h1 − h2 t s = s`` (coordinates centred and scaled for
    conditioning). With three pairs it is exact, so it reproduces Eq. 5.

    Returns
    -------
    (3,) float64 — (h0, h1, h2) in the original units.
    """
    t = np.asarray(t, dtype=np.float64)
    s = np.asarray(s, dtype=np.float64)
    tm, ts = t.mean(), max(float(np.std(t)), 1e-300)
    sm, ss = s.mean(), max(float(np.std(s)), 1e-300)
    tn, sn = (t - tm) / ts, (s - sm) / ss
    A = np.stack([tn, np.ones_like(tn), -tn * sn], axis=1)
    h = np.linalg.lstsq(A, sn, rcond=None)[0]
    # s = sm + ss·(h0 tn + h1)/(h2 tn + 1) with tn = (t − tm)/ts: back to original units.
    a0, a1, a2 = h
    # numerator and denominator in t: N(t) = a0 (t − tm)/ts + a1, D(t) = a2 (t − tm)/ts + 1
    Dn = np.array([a2 / ts, 1.0 - a2 * tm / ts])
    Nn = np.array([a0 / ts, a1 - a0 * tm / ts])
    num = ss * Nn + sm * Dn
    return np.array([num[0], num[1], Dn[0]]) / Dn[1]


def apply_line_homography(h: ArrayLike, t: ArrayLike) -> Array:
    """``s = (h0·t + h1)/(h2·t + 1)`` of :func:`line_homography` at coordinates ``t``."""
    hh = np.asarray(h, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    return np.asarray((hh[0] * t + hh[1]) / (hh[2] * t + 1.0))
