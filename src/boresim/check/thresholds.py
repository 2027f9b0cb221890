"""The thresholds of ``boresim check``, in one place (see docs/check.md for their basis).

Each figure passes when ``abs(value) <= threshold``. Fractions are of the points the figure
counts; positions are in pixels (camera) or DMD pixels (projector); ``z`` figures are in
units of the noise predicted from the sensor model.
"""

from __future__ import annotations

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
