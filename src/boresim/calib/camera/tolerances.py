"""Every numerical tolerance and default of the camera calibration, in one place.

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
#: Pose solve for the held-out view (Shao 2018 protocol): Gauss-Newton tolerance.
POSE_FTOL = 1e-14
