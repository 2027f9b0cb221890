"""Laser-stripe centre extraction: Steger's Hessian method on a band, grey centroid, Gaussian
fit (3-point log-parabola and least squares); the Cramér–Rao bound of a stripe centre.
Exact synthetic stripe images are in :mod:`boresim.synth.stripe`, the errors of centres
against the truth in :mod:`boresim.evaluate.stripe`.

Conventions (docs/conventions.md): pixel (0, 0) is the centre of the top-left pixel; a
point is ``(u, v)`` = (column, row); images are ``(H, W)`` arrays.

A *scan line* is one image row (``scan="rows"``: the stripe runs roughly along the columns
and each row crosses it) or one column (``scan="cols"``). Every method works in two passes
(this is what makes it fast):

1. Coarse: the profile of each scan line is smoothed with a Gaussian of σ_f and its maximum
   (or, for a grating of ``n_lines`` lines, its ``n_lines`` strongest separated maxima) is
   taken; a line whose peak is not ``MIN_PEAK_SNR`` noise standard deviations above the
   line's background has no stripe (a gap or a shadow, Shao 2018 Fig. 4b): its centre is NaN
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
     half a pixel for s ≈ 2.9 px, measured in tests/calib/stripe/test_stripe.py).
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

Modules: :mod:`~boresim.calib.stripe.result` (what is returned, the flags),
:mod:`~boresim.calib.stripe.extract` (the driver), :mod:`~boresim.calib.stripe.coarse`,
:mod:`~boresim.calib.stripe.filters`, :mod:`~boresim.calib.stripe.steger`,
:mod:`~boresim.calib.stripe.fits` (the passes), :mod:`~boresim.calib.stripe.noise`,
:mod:`~boresim.calib.stripe.crlb`.
"""

from __future__ import annotations

from boresim.calib.stripe.crlb import crlb_centre_formula, crlb_centre_sampled
from boresim.calib.stripe.extract import extract_stripe
from boresim.calib.stripe.noise import estimate_noise, noise_floor_dn
from boresim.calib.stripe.result import (
    FLAG_NAMES,
    METHODS,
    NEAR_BORDER,
    NO_STRIPE,
    NOT_CONVERGED,
    NOT_RIDGE,
    OK,
    SATURATED,
    Method,
    Scan,
    StripeCentres,
    StripeExtraction,
    StripeFailure,
)

__all__ = [
    "FLAG_NAMES",
    "METHODS",
    "NEAR_BORDER",
    "NOT_CONVERGED",
    "NOT_RIDGE",
    "NO_STRIPE",
    "OK",
    "SATURATED",
    "Method",
    "Scan",
    "StripeCentres",
    "StripeExtraction",
    "StripeFailure",
    "crlb_centre_formula",
    "crlb_centre_sampled",
    "estimate_noise",
    "extract_stripe",
    "noise_floor_dn",
]
