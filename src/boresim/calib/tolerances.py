"""Every numerical tolerance and default of ``boresim.calib``, in one place.

Change a default here, not at the call site; tests import these names so that a tolerance
and the check that uses it cannot drift apart.
"""

from __future__ import annotations

# --- nonlinear least squares (scipy.optimize.least_squares, method "lm") -----------------
#: Relative tolerances of the bundle adjustment. 1e-12 reaches the noise-free optimum to
#: ~1e-10 relative in every intrinsic (measured), far below what any test asks.
LSQ_FTOL = 1e-12
LSQ_XTOL = 1e-12
LSQ_GTOL = 1e-12
#: Evaluation budget per free parameter (MINPACK counts function evaluations).
LSQ_MAX_NFEV_PER_PARAM = 200

# --- input checks ---------------------------------------------------------------------------
#: Fewest points in one view: a homography needs 4; 6 leaves a little redundancy.
MIN_POINTS_PER_VIEW = 6
#: Fewest views for Zhang's method: 3 in general (5 intrinsics), 2 with zero skew (Zhang 2000
#: §3.1); we ask 3 so that distortion is also constrained.
MIN_VIEWS_ZHANG = 3
#: Fewest views for the planar Tsai method (one suffices in Tsai 1987; more average noise).
MIN_VIEWS_TSAI_COPLANAR = 1
#: Smallest spread (largest pairwise angle) between the normals of the board planes. Planes
#: that are all parallel leave the B matrix of Zhang's closed form rank deficient (the
#: vanishing lines coincide), whatever the translations.
MIN_NORMAL_SPREAD_DEG = 3.0
#: Smallest tilt of a board plane to the image plane for Tsai's coplanar method: a
#: fronto-parallel board leaves the focal length and the distance inseparable (Tsai 1987
#: §III), so the largest tilt of the views must reach this.
MIN_BOARD_TILT_DEG = 3.0
#: A view whose target or image points have a second singular value below this fraction of
#: the first (centred) is a line, not a plane: it fixes no homography and is dropped.
COLLINEAR_RTOL = 1e-3
#: Smallest share of the image that the points of all views together must cover (the area
#: of their convex hull): under it the principal point and distortion are not determined.
MIN_IMAGE_COVERAGE = 0.01
#: Relative singular-value floor of Zhang's V matrix (normalised coordinates) below which the
#: closed form is rank deficient.
ZHANG_V_RANK_RTOL = 1e-9

# --- corner detection ---------------------------------------------------------------------
#: Percentiles of the contrast stretch applied before detection (weak light, 16-bit data).
STRETCH_PERCENTILES = (0.5, 99.5)
#: Wall-clock guard of one detection run in a worker process (seconds).
DETECT_TIMEOUT_S = 20.0
#: cornerSubPix termination: iterations and step (px).
SUBPIX_MAX_ITER = 100
SUBPIX_EPS_PX = 1e-4
#: Half window of cornerSubPix as a fraction of the smallest corner spacing (px), clipped.
SUBPIX_WIN_FRACTION = 0.35
SUBPIX_WIN_MIN = 2
SUBPIX_WIN_MAX = 11
#: Images at least this small side (px) are also searched at half size when the full-size
#: search fails (large squares defeat the classic detector's morphology).
DETECT_DOWNSCALE_MIN_PX = 480
#: A refined corner farther than max(MIN_PX, FRACTION · corner spacing) from the position
#: its grid neighbours predict (local affine fit) is re-refined from that prediction.
#: Perspective and lens distortion over a 5x5 neighbourhood stay well below this.
GRID_OUTLIER_MIN_PX = 1.5
GRID_OUTLIER_FRACTION = 0.05

# --- evaluation ---------------------------------------------------------------------------
#: Pose solve for the held-out view (seed 1 protocol): Gauss-Newton tolerance.
POSE_FTOL = 1e-14

# --- step-target dots (boresim.calib.dots) -------------------------------------------------
#: (The dots' darkness threshold, DOT_DARK_FRACTION, is the light-plane chain's.)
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
