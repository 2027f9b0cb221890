"""Laser-stripe centre extraction: Steger's Hessian method on a band, grey centroid, Gaussian
fit (3-point log-parabola and least squares); the Cramér–Rao bound of a stripe centre; exact
synthetic stripe images for testing.

Conventions (docs/conventions.md): pixel (0, 0) is the centre of the top-left pixel; a
point is ``(u, v)`` = (column, row); images are ``(H, W)`` arrays.

A *scan line* is one image row (``scan="rows"``: the stripe runs roughly along the columns
and each row crosses it) or one column (``scan="cols"``). Every method works in two passes
(this is what makes it fast):

1. Coarse: the profile of each scan line is smoothed with a Gaussian of σ_f and its maximum
   (or, for a grating of ``n_lines`` lines, its ``n_lines`` strongest separated maxima) is
   taken; a line whose peak is not ``MIN_PEAK_SNR`` noise standard deviations above the
   line's background has no stripe (a gap or a shadow, seed 1 Fig. 4b): its centre is NaN
   and its flag says :data:`NO_STRIPE`.
2. Fine, in a band of a few σ_f around the coarse peak only:

   - ``"steger"`` (Steger 1998, "An unbiased detector of curvilinear structures"): the
     Gaussian derivatives ``I_x, I_y, I_xx, I_xy, I_yy`` at five pixels of the scan line
     around the coarse peak; the stripe normal ``n`` is the eigenvector of the Hessian of
     most negative eigenvalue (the stripe may be slanted or curved); the centre is where
     the directional derivative ``n·∇I`` crosses zero on the scan line, found by cubic
     Hermite interpolation of ``n·∇I`` and its derivative along the line (``refine=
     "hermite"``, default) or by Steger's second-order Taylor step at the nearest pixel
     (``refine="taylor"``, the classic form; its bias grows as (offset)³/s², ~0.015 px at
     half a pixel for s ≈ 2.9 px, measured in tests/calib/test_stripe.py).
   - ``"steger_full"``: the same estimator with the derivatives filtered over the whole
     frame (the reference the band method is timed against, benchmarks/bench_stripe.py).
   - ``"centroid"``: background-subtracted grey centroid in a window of ±3 stripe std.
   - ``"gauss3"``: 3-point Gaussian (log-parabola) interpolation at the brightest pixel.
   - ``"gauss_fit"``: least-squares fit of a pixel-integrated Gaussian plus background.

Centres whose filter support crosses the image border get the :data:`NEAR_BORDER` flag:
the image is extended by replicating its edge, which biases the centre there (0.09 px for a
stripe 3 px from the left edge, up to ~0.4 px in the top and bottom rows of a stripe slanted
by 23°, measured; docs/anchors.md quotes 0.08 px), so callers can drop them (``good``).
Smoothing along a curved stripe shifts Steger's centre towards the centre of curvature by
about κ·(w² + σ_f²)/2 (0.04 px at a radius of 64 px; 1e-3 px at 3000 px, measured).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from boresim.calib.laser import tolerances as tol

Array = NDArray[np.float64]
log = logging.getLogger(__name__)

Method = Literal["steger", "steger_full", "centroid", "gauss3", "gauss_fit"]
Scan = Literal["rows", "cols"]
METHODS: tuple[str, ...] = ("steger", "steger_full", "centroid", "gauss3", "gauss_fit")

# Flags (bit field, uint8). A centre is usable when it is finite; NEAR_BORDER and SATURATED
# keep the value and warn; the others come with NaN.
OK = 0
NO_STRIPE = 1  #: no peak above the threshold: gap, shadow, or the stripe left the image
NEAR_BORDER = 2  #: the filter support crosses the image border (value kept, may be biased)
SATURATED = 4  #: the peak reaches the saturation level (value kept)
NOT_RIDGE = 8  #: the Hessian shows no bright ridge across the scan line (NaN)
NOT_CONVERGED = 16  #: no zero crossing within the band / fit diverged (NaN)
FLAG_NAMES = {
    NO_STRIPE: "no stripe",
    NEAR_BORDER: "near border",
    SATURATED: "saturated",
    NOT_RIDGE: "not a ridge",
    NOT_CONVERGED: "not converged",
}

_BAND_HALF = 2  # Steger: pixels either side of the coarse peak where derivatives are taken


# --------------------------------------------------------------------------- results


@dataclass
class StripeCentres:
    """Stripe centres found on every scan line.

    Attributes
    ----------
    method : the method used (:data:`METHODS`).
    scan : "rows" (one centre per image row, the centre is a column u) or "cols".
    line_px : (L,) float64 — the scan-line coordinate: row v for "rows", column u for "cols".
    position_px : (L, K) float64 — sub-pixel centre along each scan line (u for "rows", v for
        "cols"), K = ``n_lines``, lines ordered by position; NaN where none.
    flags : (L, K) uint8 — bit field of :data:`FLAG_NAMES` (0 = OK).
    normal : (L, K, 2) float64 — unit stripe normal (u, v) from the Hessian (Steger), or the
        scan direction for the other methods; NaN where no centre.
    peak_dn : (L, K) float64 — peak of the smoothed profile above the background (DN).
    width_px : (L, K) float64 — estimated stripe std along its normal (Steger, Gaussian
        fit) or along the scan line (centroid, 3-point), px.
    background_dn : (L,) float64 — background level of each scan line (DN).
    noise_dn : float — estimated white-noise std of the image (DN).
    sigma_px : float — Gaussian-derivative / smoothing scale σ_f used (px).
    image_size : (width, height) of the image.
    options : dict — the parameters of the run (for audit).
    """

    method: str
    scan: str
    line_px: Array
    position_px: Array
    flags: NDArray[np.uint8]
    normal: Array
    peak_dn: Array
    width_px: Array
    background_dn: Array
    noise_dn: float
    sigma_px: float
    image_size: tuple[int, int]
    options: dict[str, Any] = field(default_factory=dict)

    def __bool__(self) -> bool:
        return True

    @property
    def n_lines(self) -> int:
        return int(self.position_px.shape[1])

    @property
    def valid(self) -> NDArray[np.bool_]:
        """(L, K) bool — a centre was found (finite)."""
        return np.isfinite(self.position_px)

    @property
    def good(self) -> NDArray[np.bool_]:
        """(L, K) bool — a centre was found and carries no warning flag."""
        return self.valid & (self.flags == OK)

    def points_px(self, line: int = 0, *, good_only: bool = False) -> Array:
        """(M, 2) float64 — ``(u, v)`` pixels of the centres of stripe ``line`` (finite only).

        Pixel coordinates, (0, 0) = centre of the top-left pixel.
        """
        mask = self.good[:, line] if good_only else self.valid[:, line]
        pos = self.position_px[mask, line]
        ln = self.line_px[mask]
        if self.scan == "rows":
            return np.stack([pos, ln], axis=1)
        return np.stack([ln, pos], axis=1)

    def flag_counts(self) -> dict[str, int]:
        """How many (line, stripe) slots carry each flag."""
        return {name: int(np.count_nonzero(self.flags & bit)) for bit, name in FLAG_NAMES.items()}


@dataclass
class StripeFailure:
    """Stripe extraction could not run or found nothing. Falsy; ``reason`` says why."""

    method: str
    reason: str
    options: dict[str, Any] = field(default_factory=dict)

    def __bool__(self) -> bool:
        return False


StripeExtraction = StripeCentres | StripeFailure


# --------------------------------------------------------------------------- CRLB


def crlb_centre_formula(width_px: float, amplitude: float, noise_sigma: float) -> float:
    """Cramér–Rao bound (px) on the centre of a continuous Gaussian profile, one scan line.

    ``σ ≥ C·√w·σ_n/A`` with ``C = √(2/√π) = 1.0623`` (docs/anchors.md). Derivation: for a
    profile ``f(x) = A·exp(−(x−μ)²/2w²)`` sampled at unit spacing in white noise σ_n, the
    Fisher information of μ is ``Σ (∂f/∂μ)²/σ_n² ≈ (A²/σ_n²w⁴)·∫x² e^{−x²/w²} dx =
    A²√π/(2w σ_n²)``; A, w and a background are even in x − μ while ∂f/∂μ is odd, so they
    do not raise the bound (in the continuum limit).
    """
    return tol.CRLB_CONSTANT * math.sqrt(width_px) * noise_sigma / amplitude


def _profile_and_jacobian(
    x: Array, mu: float, w: float, amplitude: float, pixel_integrated: bool
) -> tuple[Array, Array]:
    """Profile samples (n,) and their derivatives (n, 4) wrt (μ, A, w, background)."""
    from scipy.special import erf

    if pixel_integrated:
        s2 = math.sqrt(2.0) * w
        ap, am = (x + 0.5 - mu) / s2, (x - 0.5 - mu) / s2
        G = erf(ap) - erf(am)
        ep, em = np.exp(-(ap**2)), np.exp(-(am**2))
        c = w * math.sqrt(math.pi / 2.0)
        f = amplitude * c * G
        d_mu = amplitude * (em - ep)
        d_a = c * G
        d_w = amplitude * math.sqrt(math.pi / 2.0) * G + amplitude * math.sqrt(2.0) * (
            am * em - ap * ep
        )
    else:
        e = np.exp(-((x - mu) ** 2) / (2.0 * w * w))
        f = amplitude * e
        d_mu = amplitude * e * (x - mu) / (w * w)
        d_a = e
        d_w = amplitude * e * (x - mu) ** 2 / w**3
    return f, np.stack([d_mu, d_a, d_w, np.ones_like(x)], axis=1)


def crlb_centre_sampled(
    width_px: float,
    amplitude: float,
    noise_sigma: float,
    *,
    pixel_integrated: bool = True,
    nuisance: bool = True,
    n_phase: int = 32,
) -> float:
    """Cramér–Rao bound (px) on the centre of a *sampled* Gaussian profile, one scan line.

    The exact Fisher information ``JᵀJ/σ_n²`` of the pixel samples, averaged (as a variance)
    over ``n_phase`` sub-pixel positions of the centre.

    Parameters
    ----------
    width_px : std w of the Gaussian (px). amplitude : its peak A (DN); for a pixel-integrated
        profile A is the peak of the continuous intensity before integration over the pixel.
    noise_sigma : white-noise std (DN).
    pixel_integrated : samples are integrals over unit pixels (what a sensor records) rather
        than point samples. Integration widens the profile to ``√(w² + 1/12)`` and lowers its
        peak: at w = 2 px, A/σ = 100 the bound is 0.0153 px (docs/anchors.md) against 0.0150
        from :func:`crlb_centre_formula`.
    nuisance : amplitude, width and background unknown too (the bound on μ from the
        inverse of the full 4×4 Fisher matrix) rather than known.
    """
    x = np.arange(-math.ceil(8 * width_px) - 2, math.ceil(8 * width_px) + 3, dtype=np.float64)
    var = 0.0
    for phase in (np.arange(n_phase) + 0.5) / n_phase - 0.5:
        _, J = _profile_and_jacobian(x, float(phase), width_px, amplitude, pixel_integrated)
        if nuisance:
            F = J.T @ J / noise_sigma**2
            var += float(np.linalg.inv(F)[0, 0])
        else:
            var += float(noise_sigma**2 / (J[:, 0] @ J[:, 0]))
    return math.sqrt(var / n_phase)


# --------------------------------------------------------------------------- synthesis


def synthetic_stripe_image(
    shape_hw: tuple[int, int],
    centres: Callable[[Array], Array] | Sequence[Callable[[Array], Array]],
    *,
    width_px: float,
    amplitude: float,
    background: float = 0.0,
    noise_sigma: float = 0.0,
    rng: np.random.Generator | None = None,
    gaps: Sequence[tuple[float, float]] = (),
    n_sub: int = 8,
) -> tuple[Array, Array]:
    """A stripe image with exact pixel-integrated Gaussian profiles and known centrelines.

    Each stripe ``k`` runs along the columns with centreline ``u = centres[k](v)`` (may be
    slanted or curved). Its intensity is ``A·exp(−(u − c(v))²/2w_u²)`` with ``w_u = w/cosφ``
    (φ the angle of the centreline to the v axis, so the std across the stripe is w),
    integrated exactly over each pixel along u (erf) and by ``n_sub``-point Gauss–Legendre
    along v. Rows inside a gap ``(v0, v1)`` (inclusive) carry no stripe. Transpose the image
    for a stripe along the rows.

    Parameters
    ----------
    shape_hw : (H, W). centres : one callable (v → u, vectorised) or a sequence of them.
    width_px : stripe std w across the stripe (px). amplitude : peak A (DN).
    background : constant level (DN). noise_sigma : std of added white Gaussian noise (DN).
    rng : the generator for the noise (required when ``noise_sigma > 0``).

    Returns
    -------
    image : (H, W) float64 — DN.
    truth_u : (H, K) float64 — the centre u of each stripe at each row centre v (px); NaN in
        gaps.
    """
    from scipy.special import erf

    H, W = shape_hw
    funcs = [centres] if callable(centres) else list(centres)
    v_rows = np.arange(H, dtype=np.float64)
    u = np.arange(W, dtype=np.float64)
    nodes, weights = np.polynomial.legendre.leggauss(n_sub)
    img = np.full((H, W), float(background))
    truth = np.full((H, len(funcs)), np.nan)
    in_gap = np.zeros(H, dtype=bool)
    for v0, v1 in gaps:
        in_gap |= (v_rows >= v0) & (v_rows <= v1)
    for k, fn in enumerate(funcs):
        truth[:, k] = np.where(in_gap, np.nan, np.asarray(fn(v_rows), dtype=np.float64))
        for t, wt in zip(nodes, weights, strict=True):
            vs = v_rows + 0.5 * t
            c = np.asarray(fn(vs), dtype=np.float64)
            h = 1e-4
            slope = (np.asarray(fn(vs + h)) - np.asarray(fn(vs - h))) / (2 * h)
            wu = width_px * np.sqrt(1.0 + slope**2)
            s2 = math.sqrt(2.0) * wu[:, None]
            prof = (
                amplitude
                * wu[:, None]
                * math.sqrt(math.pi / 2.0)
                * (
                    erf((u[None, :] + 0.5 - c[:, None]) / s2)
                    - erf((u[None, :] - 0.5 - c[:, None]) / s2)
                )
            )
            prof[in_gap] = 0.0
            img += 0.5 * wt * prof
    if noise_sigma > 0:
        if rng is None:
            raise ValueError("noise_sigma > 0 needs an rng (numpy.random.Generator)")
        img = img + noise_sigma * rng.standard_normal(img.shape)
    return img, truth


# --------------------------------------------------------------------------- kernels


@dataclass(frozen=True)
class _Kernels:
    sigma: float
    radius: int
    g0: Array  # smoothing, Σ = 1
    g1: Array  # first derivative (correlation): Σ k·g1 = 1
    g2: Array  # second derivative: Σ g2 = 0, Σ k²·g2 = 2


def _kernels(sigma: float) -> _Kernels:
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
    return _Kernels(sigma, R, g0, g1, g2)


# --------------------------------------------------------------------------- helpers


def estimate_noise(image: NDArray[Any], row_stride: int = tol.NOISE_ROW_STRIDE) -> float:
    """Robust white-noise std (DN) of an image: MAD of horizontal pixel differences / √2.

    The stripe occupies few pixels per row, so it barely moves the median.
    """
    a = np.asarray(image[::row_stride], dtype=np.float32)
    d = np.diff(a, axis=1).ravel()
    if d.size == 0:
        return 0.0
    med = np.median(d)
    return float(1.4826 * np.median(np.abs(d - med)) / math.sqrt(2.0))


def _smooth_rows(img: NDArray[np.float32], sigma: float) -> NDArray[np.float32]:
    import cv2

    kern = _kernels(sigma)
    k = kern.g0.astype(np.float32)
    return np.asarray(
        cv2.sepFilter2D(
            img, cv2.CV_32F, k, np.ones(1, np.float32), borderType=cv2.BORDER_REFLECT_101
        )
    )


def _coarse_peaks(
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


def _estimate_width(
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


# --------------------------------------------------------------------------- fine passes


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


def _derivatives_band(
    padded: NDArray[Any], pad: int, rows: NDArray[Any], cols: NDArray[Any], kern: _Kernels
) -> dict[str, Array]:
    """Gaussian derivatives at the 2·_BAND_HALF + 1 pixels around each (row, col): (N, 5)."""
    from numpy.lib.stride_tricks import sliding_window_view

    R, M = kern.radius, _BAND_HALF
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


def _derivatives_full(img: NDArray[np.float32], kern: _Kernels) -> dict[str, NDArray[np.float32]]:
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


def _steger_solve(
    d: dict[str, Array], refine: str
) -> tuple[Array, Array, Array, NDArray[np.uint8]]:
    """Sub-pixel offset along the scan line (from the centre pixel), normal, the Hessian's
    eigenvalue across the stripe and flags.

    ``d`` holds (N, 2M+1) derivative samples at offsets −M..M along the scan line.
    """
    M = _BAND_HALF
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


def _window_profiles(
    padded: NDArray[Any], pad: int, rows: NDArray[Any], centre: NDArray[Any], half: int
) -> tuple[Array, Array]:
    """Profiles along the scan line in ``centre ± half`` (N, 2h+1) and their pixel offsets."""
    dc = np.arange(-half, half + 1)
    ri = (rows + pad).astype(np.intp)
    ci = (centre[:, None] + pad + dc[None, :]).astype(np.intp)
    return padded[ri[:, None], ci].astype(np.float64), dc.astype(np.float64)


def _centroid(
    padded: NDArray[Any], pad: int, rows: NDArray[Any], c0: NDArray[Any], bg: Array, half: int
) -> tuple[Array, Array]:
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


def _gauss3(
    padded: NDArray[Any], pad: int, rows: NDArray[Any], c0: NDArray[Any], bg: Array
) -> tuple[Array, Array]:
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


def _gauss_fit(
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


# --------------------------------------------------------------------------- driver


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
            method, f"unknown method {method!r} (one of {', '.join(METHODS)})", opts
        )
    if scan not in ("rows", "cols"):
        return StripeFailure(method, f"scan must be 'rows' or 'cols', not {scan!r}", opts)
    if refine not in ("hermite", "taylor"):
        return StripeFailure(method, f"refine must be 'hermite' or 'taylor', not {refine!r}", opts)
    arr = np.asarray(image)
    if arr.ndim != 2 or min(arr.shape) < 3:
        return StripeFailure(
            method, f"need a (H, W) image with H, W >= 3, got shape {arr.shape}", opts
        )
    if n_lines < 1:
        return StripeFailure(method, f"n_lines must be >= 1, got {n_lines}", opts)
    img = np.ascontiguousarray(arr.T if scan == "cols" else arr, dtype=np.float32)
    L, W = img.shape

    sigma_n = estimate_noise(img) if noise_dn is None else float(noise_dn)
    sig_c = float(sigma_px) if sigma_px is not None else 1.5
    sm = _smooth_rows(img, sig_c)
    bg = np.median(sm[:, :: tol.BACKGROUND_STRIDE], axis=1).astype(np.float64)
    thr = min_snr * sigma_n * float(np.sqrt(np.sum(_kernels(sig_c).g0 ** 2)))
    sep = round(
        min_separation_px
        if min_separation_px is not None
        else tol.MIN_LINE_SEPARATION_SIGMA * sig_c
    )
    cols, peaks = _coarse_peaks(sm, bg, thr, n_lines, max(sep, 1))
    found = cols >= 0
    if not np.any(found):
        best = float(np.nanmax(sm.max(axis=1) - bg)) if L else 0.0
        return StripeFailure(
            method,
            f"no stripe on any scan line: best peak {best:.3g} DN above background, "
            f"threshold {thr:.3g} DN ({min_snr} × smoothed noise {sigma_n:.3g} DN)",
            opts,
        )
    r_idx, k_idx = np.nonzero(found)
    c_idx = cols[r_idx, k_idx]
    w_est = float(width_px) if width_px is not None else _estimate_width(img, r_idx, c_idx, bg)
    sig_f = (
        float(sigma_px)
        if sigma_px is not None
        else float(np.clip(w_est, tol.STEGER_SIGMA_MIN_PX, tol.STEGER_SIGMA_MAX_PX))
    )
    kern = _kernels(sig_f)
    half_win = max(2, math.ceil(tol.WINDOW_HALF_WIDTH_SIGMA * w_est))
    support = max(kern.radius + _BAND_HALF, half_win + 2)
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
            d = _derivatives_band(padded, pad, r_idx, c_idx, kern)
        else:
            full = _derivatives_full(img, kern)
            off_c = np.arange(-_BAND_HALF, _BAND_HALF + 1)
            cc = np.clip(c_idx[:, None] + off_c[None, :], 0, W - 1)
            d = {k: v[r_idx[:, None], cc].astype(np.float64) for k, v in full.items()}
        off, n_out, lam, sub_flags = _steger_solve(d, refine)
        sub = cols_f + off
        # Across the stripe the smoothed profile has variance s² = w² + 1/12 + σ_f², and
        # S/S'' = −s² at its centre.
        with np.errstate(divide="ignore", invalid="ignore"):
            s2 = -(d["S"][:, _BAND_HALF] - bg[r_idx]) / lam
        wsub = np.sqrt(np.clip(s2 - sig_f**2 - 1.0 / 12.0, 0.0, None))
        R_b = kern.radius + _BAND_HALF
        near = (
            (c_idx < R_b)
            | (c_idx > W - 1 - R_b)
            | (r_idx < kern.radius)
            | (r_idx > L - 1 - kern.radius)
        )
    elif method == "centroid":
        sub, wsub = _centroid(padded, pad, rows_f, c_idx, bg[r_idx], half_win)
        near = (c_idx < half_win + 1) | (c_idx > W - 2 - half_win)
    elif method == "gauss3":
        sub, wsub = _gauss3(padded, pad, rows_f, c_idx, bg[r_idx])
        near = (c_idx < 2) | (c_idx > W - 3)
    else:
        init, _ = _centroid(padded, pad, rows_f, c_idx, bg[r_idx], half_win)
        sub, wsub = _gauss_fit(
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


# --------------------------------------------------------------------------- evaluation


def centre_errors(result: StripeCentres, truth: Any) -> Array:
    """Errors (L, K) px of the centres against truth centrelines, along the scan line.

    Parameters
    ----------
    result : the extraction.
    truth : for each stripe a (M, 2) float64 polyline of ``(u, v)`` pixels (the dataset's
        ``stripe_px``), or a (L, K) array of true positions per scan line. A polyline is
        interpolated at each scan-line coordinate; outside its range the error is NaN.
    """
    if (
        isinstance(truth, np.ndarray)
        and truth.ndim == 2
        and truth.shape == result.position_px.shape
    ):
        return result.position_px - truth
    if isinstance(truth, np.ndarray) and truth.ndim == 2:
        lines = [np.asarray(truth, dtype=np.float64)]
    elif isinstance(truth, np.ndarray):
        lines = [np.asarray(t, dtype=np.float64) for t in truth]
    else:
        lines = [np.asarray(t, dtype=np.float64) for t in truth]
    out = np.full(result.position_px.shape, np.nan)
    for k, poly in enumerate(lines[: result.n_lines]):
        poly = poly[np.all(np.isfinite(poly), axis=1)]
        if poly.shape[0] < 2:
            continue
        along = poly[:, 1] if result.scan == "rows" else poly[:, 0]
        across = poly[:, 0] if result.scan == "rows" else poly[:, 1]
        order = np.argsort(along)
        along, across = along[order], across[order]
        t = np.interp(result.line_px, along, across, left=np.nan, right=np.nan)
        # no truth across gaps (shadows): only within 1 px of a truth sample
        j = np.clip(np.searchsorted(along, result.line_px), 1, len(along) - 1)
        near = np.minimum(np.abs(along[j] - result.line_px), np.abs(along[j - 1] - result.line_px))
        t = np.where(near <= 1.0, t, np.nan)
        out[:, k] = result.position_px[:, k] - t
    return out


def noise_floor_dn(
    img: NDArray[Any], noise_model: dict[str, Any], exposure_s: float = 0.01
) -> float:
    """Image noise std (DN) for the stripe detector: the robust estimate from the image,
    floored at the sensor's dark noise ``K·√(σ_read² + dark·t)`` when the camera's noise
    model is known. With a black level of 0 the dark background clips at 0 DN and the
    image estimate collapses to 0, which would make every noise speck a stripe."""
    est = estimate_noise(img)
    if noise_model:
        K = float(noise_model.get("gain_dn_per_e", 0.0))
        dark = float(noise_model.get("dark_current_e_per_s", 0.0)) * float(exposure_s)
        est = max(est, K * math.sqrt(float(noise_model.get("read_noise_e", 0.0)) ** 2 + dark))
    return est
