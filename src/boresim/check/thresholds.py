"""The thresholds of ``boresim check``, in one place (see docs/check.md for their basis).

Each figure passes when ``abs(value) <= threshold``. Fractions are of the points the figure
counts; positions are in pixels (camera) or DMD pixels (projector); ``z`` figures are in
units of the noise predicted from the sensor model. The position thresholds below are the
floors at high signal-to-noise; each check widens them with the noise it measures in the
image (:data:`NOISE_RMS_Z` × the predicted scatter, :data:`NOISE_BIAS_Z` × its standard
error), and a frame too dark to verify at all (:data:`MIN_CHECK_SNR`) gets no figures and a
note instead, never a pass or a failure by chance.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

#: Allowed RMS scatter, in units of the scatter the image noise predicts.
NOISE_RMS_Z = 3.0
#: Allowed bias, in standard errors of the mean (scatter / √n).
NOISE_BIAS_Z = 4.0
#: Below this contrast-to-noise ratio a checkerboard frame is not checked.
MIN_CHECK_SNR = 10.0
#: Below this peak-to-noise ratio a stripe frame is not checked (at 14 the noise alone put
#: 1–2 % of the stripe-level pixels away from the stripe, measured on Shao 2018 frames).
STRIPE_MIN_SNR = 20.0
#: Per-column centroid scatter predicted from the stripe's peak-to-noise ratio: K/SNR px
#: (measured on Shao 2018 stripe frames at quarter size, SNR 14–30: RMS·SNR = 7.3–9.0).
STRIPE_NOISE_K = 8.0
#: Corner scatter predicted from the board contrast C and the image noise σ: K·σ/C px
#: (measured on the Shao 2018 board at contrast/noise 4–100: RMS·C/σ = 0.8–2.3).
CORNER_NOISE_K = 1.0


THRESHOLDS: dict[str, float] = {
    # checkerboard: saddle-point fit around each visible truth corner
    "corner_bias_px": 0.05,  # |mean error vector|; a truth off by 0.3 px fails
    "corner_rms_px": 0.15,
    "corners_unfound": 0.0,  # fraction of visible truth corners with no saddle near them
    # stripe: truth centreline against the light in the image
    "truth_dark": 0.01,  # fraction of truth centreline points with no light
    "light_untrue": 0.01,  # fraction of lit stripe pixels with no truth nearby
    "stripe_bias_px": 0.02,  # mean centroid − truth across the line, unshadowed columns
    "stripe_rms_px": 0.25,
    # light plane (step target): dark dots and the sheet's crossings of the rows
    "dots_unfound": 0.0,  # fraction of truth dots with no dark dot at them
    "dot_bias_px": 0.1,
    "dot_rms_px": 0.25,
    "crossing_dark": 0.0,  # fraction of truth crossings with no light
    # fringe: decoded projector coordinate against the truth
    "phase_bias_dmd_px": 0.05,
    "phase_rms_z": 2.0,  # RMS of (decoded − truth) / predicted noise std
    "phase_outliers": 0.01,  # fraction of pixels off by more than 6 predicted std
}


def spread(e: NDArray[np.float64]) -> float:
    """RMS distance of (N, 2) errors from their mean: their scatter, without the bias."""
    return float(np.sqrt(np.mean(np.sum((e - e.mean(0)) ** 2, 1))))
