"""Limits of the step-target dot search (:mod:`boresim.calib.dots`): candidate sizes and
shapes, row and hypothesis search bounds, tie and ambiguity margins. The dots' darkness
threshold is shared with the light-plane chain (:mod:`boresim.calib.laser_tolerances`).
"""

from __future__ import annotations

#: Candidates are searched in the image reduced by the integer factor that brings its short
#: side nearest this (px): the dots of a full 1392×1040 frame (≈ 24 px across) become ≈ 8 px.
WORK_SIDE_PX = 300
#: Gaussian smoothing (px of the reduced image) of the image the candidates are segmented in:
#: noise specks of dim faces would otherwise break the dots' outlines (their centroids and
#: shapes are measured unsmoothed, the refinement is not smoothed).
SMOOTH_SIGMA_PX = 0.8
#: Smallest dot radius (px of the reduced image) a candidate may have.
MIN_DOT_RADIUS_PX = 1.5
#: Largest dot diameter, as a multiple of the one for which the layout just spans the image's
#: short side (the layout may be foreshortened, its dots less so).
MAX_DOT_SIZE_FACTOR = 2.0
#: Background floor of images of digital numbers (DN): three quantisation steps.
MIN_BACKGROUND_DN = 3.0
#: A candidate's area over that of its moment ellipse, ``4π√det Σ`` (1 for an ellipse).
FILL_RATIO_RANGE = (0.8, 1.2)
#: Smallest minor/major axis ratio of a candidate (a disc seen ≈ 70° off its normal).
MIN_AXIS_RATIO = 0.35
#: Smallest darkness fraction at a candidate's darkest pixel (the dots: ≈ 0.94).
MIN_PEAK_DARKNESS = 0.7
#: Width of the ring around a candidate that must be lit background, as a fraction of its
#: equivalent radius (at least 2 px of the reduced image).
RING_FRACTION = 0.5
#: Candidates kept (largest integrated darkness ``Σf`` first) when an image has more.
MAX_CANDIDATES = 60
#: A candidate lies on a row's line within this fraction of its radius (at least 1 px).
LINE_TOL_FRACTION = 0.3
#: Neighbouring dots of a row differ in area by at most this factor.
ROW_AREA_RATIO = 2.5
#: The rows of one hypothesis differ in mean dot radius by at most this factor (the target's
#: depth range and foreshortening; noise specks are smaller than dots).
ROW_SET_RADIUS_RATIO = 1.6
#: Most candidate rows and row assignments examined (more: a failure, not a slow answer).
MAX_ROWS = 40
MAX_HYPOTHESES = 2000
#: A reprojected dot matches a candidate within this fraction of the median candidate
#: radius (at least 2 px).
MATCH_TOL_FRACTION = 0.5
#: Hypotheses whose RMS is within ``TIE_RMS_FACTOR·best + TIE_RMS_PX`` tie on geometry.
TIE_RMS_FACTOR = 2.0
TIE_RMS_PX = 0.2
#: Labellings that tie on geometry are told apart when their dot-shape scores (median
#: distance of predicted and measured ellipse shapes, :func:`shape_distance`) differ by this
#: much. Seed 1's nine frames at full, half and quarter size, true and nominal camera: the
#: right labelling scores ≤ 0.15, the 180°-rotated one ≥ 0.36.
SHAPE_MARGIN = 0.15
#: Default plausibility limit of the reprojection RMS (px).
MAX_RMS_PX = 2.0
