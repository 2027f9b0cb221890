"""Every default of the fringe decoding and the projector calibration (the one tolerance
module of the fringe area; :mod:`boresim.calib.projector` imports its defaults from here)."""

from __future__ import annotations

from boresim.patterns import BLUR_GRID_PX

#: A pixel is saturated when any frame reaches this fraction of the full-scale DN.
SATURATION_FRACTION = 0.995
#: A pixel is dark when its brightest frame is below this many DN above the black level
#: (given explicitly per decode; 0 disables the check).
DARK_DN = 0.0
#: Low modulation: b (sinusoid amplitude, or I_max − I_min of the trapezoid) below this
#: fraction of the offset a + b (0..1 contrast). Dark board squares still pass at 0.05.
MIN_CONTRAST = 0.05
#: Low modulation in absolute DN (used when the noise level is known: ~5 σ).
MIN_MODULATION_DN = 0.0
#: Low modulation relative to the frame: below this fraction of the 99th percentile of the
#: modulation over the image. Rejects unlit background even when the black level is 0 (where
#: the contrast test passes noise); a dark board square (albedo 0.15 of 0.9) keeps ~17 %.
MIN_MODULATION_OF_PEAK = 0.05
#: Gray/phase disagreement allowed beyond the half-width of a Gray cell, as a fraction of
#: the margin left to the period's half-width (T/2 − cell/2): half the margin.
GRAY_GUARD_FRACTION = 0.5
#: Temporal unwrapping: a fine period is trusted when the coarse estimate lies within this
#: fraction of the fine period of the unwrapped value (ideal ≤ 0.5 − noise).
TEMPORAL_GUARD_FRACTION = 0.35
#: Period-jump check: a pixel whose unwrapped coordinate differs from more than half of
#: its valid 8-neighbours by more than this fraction of the period is flagged.
JUMP_FRACTION = 0.5
#: Isolated-region check: regions of mutually consistent pixels (neighbours within
#: JUMP_FRACTION·T) smaller than this fraction of the largest region are flagged (a patch
#: of misread fringe order is consistent inside and jumps at its border).
ISOLATED_REGION_FRACTION = 0.02
#: Pixels within this many pixels of the border of the valid region are dropped: a camera
#: pixel straddling the edge of the board (or a depth edge) mixes two surfaces, and its
#: decoded coordinate lies between theirs (errors of 2–5 DMD px on rendered boards, measured).
EDGE_ERODE_PX = 2
#: Widest coarse period that may wrap at the DMD edge: coordinates within this fraction of
#: the period below 0 are read as negative (the DMD edge pixel's centre is at −0.5 + ε).
EDGE_WRAP_FRACTION = 0.02

# --- corner transfer / projector calibration (calib/projector) ----------------------
#: Moreno–Taubin homography window half-width, camera px (their paper: 47 at 1280×960...
#: scaled to the board squares here; also clipped to the square size by the caller).
HOMOGRAPHY_HALF_WINDOW_PX = 8
#: Fewest valid correspondence pixels in a homography window, and in each of its quadrants
#: about the corner (a corner at the edge of the lit area would be extrapolated).
HOMOGRAPHY_MIN_PIXELS = 20
HOMOGRAPHY_MIN_QUADRANT_PIXELS = 4
#: Pixels of a window farther than max(this, 4 × median) DMD px from the first fit are
#: dropped and the homography refitted (a stray decode must not move the corner).
HOMOGRAPHY_OUTLIER_PX = 1.0
#: Triangulation: fixed-point iterations of the constant-u_p surface with distortion.
TRIANGULATE_ITERATIONS = 4

__all__ = [
    "BLUR_GRID_PX",
    "DARK_DN",
    "EDGE_ERODE_PX",
    "EDGE_WRAP_FRACTION",
    "GRAY_GUARD_FRACTION",
    "HOMOGRAPHY_HALF_WINDOW_PX",
    "HOMOGRAPHY_MIN_PIXELS",
    "HOMOGRAPHY_MIN_QUADRANT_PIXELS",
    "HOMOGRAPHY_OUTLIER_PX",
    "ISOLATED_REGION_FRACTION",
    "JUMP_FRACTION",
    "MIN_CONTRAST",
    "MIN_MODULATION_DN",
    "MIN_MODULATION_OF_PEAK",
    "SATURATION_FRACTION",
    "TEMPORAL_GUARD_FRACTION",
    "TRIANGULATE_ITERATIONS",
]
