"""Every numerical tolerance and default of the laser-stripe chain, in one place.

Stripe centre extraction (:mod:`boresim.calib.stripe`), the dots of the step target
(:mod:`boresim.calib.laser.dots`), light-plane calibration (:mod:`boresim.calib.laser.lightplane`)
and groove / wear measurement (:mod:`boresim.calib.laser.depth`,
:mod:`boresim.calib.measure`) read their defaults from here; tests import these names so
that a tolerance and the check that uses it cannot drift apart. (Kept apart from
:mod:`boresim.calib.camera.tolerances`, which belongs to the camera calibration; they may be
merged.)
"""

from __future__ import annotations

import math

# --- stripe centre extraction -------------------------------------------------------------
#: CRLB constant of the centre of a Gaussian profile in white noise:
#: σ ≥ C·√w·σ_n/A with C = √(2/√π) (Fisher information of the centre, docs/anchors.md).
CRLB_CONSTANT = math.sqrt(2.0 / math.sqrt(math.pi))
#: Default stripe standard deviation (px) when none is given and none can be estimated.
DEFAULT_WIDTH_PX = 2.0
#: Bounds of the Gaussian-derivative scale σ_f used by Steger's method (px). Below 1 px the
#: sampled derivative kernels are inaccurate; above 6 px the band grows for no gain.
STEGER_SIGMA_MIN_PX = 1.0
STEGER_SIGMA_MAX_PX = 6.0
#: Half support of the Gaussian kernels, in units of σ.
KERNEL_HALF_WIDTH_SIGMA = 3.5
#: A scan line has a stripe only if the smoothed peak stands this many noise standard
#: deviations (of the smoothed profile) above the line's background.
MIN_PEAK_SNR = 6.0
#: Grey-centroid and Gaussian-fit windows: half width in units of the stripe std (px).
WINDOW_HALF_WIDTH_SIGMA = 3.0
#: Gaussian least-squares fit: Gauss-Newton iterations and convergence step (px).
GAUSS_FIT_ITERATIONS = 12
GAUSS_FIT_STEP_TOL_PX = 1e-6
#: Column stride of the per-line background (median) and the row stride of the noise
#: estimate (MAD of horizontal differences): subsampling keeps both well under 1 ms.
BACKGROUND_STRIDE = 16
NOISE_ROW_STRIDE = 16
#: Lines of a grating closer than this (px, along the profile) are one line.
MIN_LINE_SEPARATION_SIGMA = 4.0

# --- light-plane calibration --------------------------------------------------------------
#: Control points are collinear (degenerate plane fit) when the second singular value of the
#: centred point cloud is below this fraction of the first.
PLANE_COLLINEAR_RTOL = 1e-3
#: Fewest control points for a plane with an uncertainty (3 define it, 4 leave a residual).
MIN_CONTROL_POINTS = 4
#: Fewest feature points on a row for the cross ratio (Shao 2018 Eq. 5 needs 3).
MIN_ROW_POINTS = 3
#: Fewest stripe points on a face to fit the stripe line there.
MIN_FACE_STRIPE_POINTS = 5
#: Stripe-line fit on a face: a stripe centre further than this (px) from the consensus line
#: is an outlier (a noise speck, a centre on a riser or a dot). A rendered stripe's centres
#: scatter ≲ 0.1 px about their line; dim frames give isolated specks anywhere in a column.
FACE_STRIPE_INLIER_PX = 1.5
#: A face's stripe crossing its row at less than this angle (deg) gives no usable crossing
#: (the cross ratio's crossing moves by δ/sin γ); such a row is a Table-2 check row when the
#: stripe also lies on its feature points.
MIN_CROSSING_ANGLE_DEG = 15.0
#: A row lies in the light plane (Shao 2018 Table 2 check) when its feature points are within
#: this (px, RMS) of the stripe line on its face.
ROW_IN_PLANE_PX = 1.0
#: Feature-point (dark disc) detection: a pixel counts as dark when it is darker than this
#: fraction of the local background (grey closing), so shading across the disc (ambient
#: occlusion by the next step's riser) does not pull the centroid.
DOT_DARK_FRACTION = 0.5

# --- grooves and wear -----------------------------------------------------------------------
#: Fewest rows in a stripe segment (a step, groove or land) for its displacement to count.
MIN_SEGMENT_ROWS = 8
#: Rows dropped at each end of a segment (edge blur, shadows at step walls).
SEGMENT_EDGE_ROWS = 3
#: A jump between neighbouring rows larger than this (px) starts a new segment.
SEGMENT_JUMP_PX = 2.0
#: The same on a triangulated depth profile (mm), when there is no reference stripe: steps
#: are 1 mm, the depth noise of one column a few µm.
SEGMENT_JUMP_MM = 0.1
#: Depth–displacement polynomial degree (no constant term). The perspective term makes the
#: relation d = Z·Δ/(f·cot β − Δ) slightly convex; degree 3 fits 0–4 mm to 0.05 µm (measured).
DEPTH_FIT_DEGREE = 3
#: Groove depth tolerance in units of the CRLB-derived σ_h (docs/anchors.md): a test passes
#: when |error| ≤ this many σ_h plus the model floor below.
DEPTH_TOL_SIGMAS = 4.0
#: Residual modelling floor of the relative method (mm): the depth–displacement relation is
#: fitted on the stepped grooves at one field position and applied elsewhere.
DEPTH_MODEL_FLOOR_MM = 0.005


# --- step-target dots (boresim.calib.laser.dots) -------------------------------------------------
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
#: much. Shao 2018's nine frames at full, half and quarter size, true and nominal camera: the
#: right labelling scores ≤ 0.15, the 180°-rotated one ≥ 0.36.
SHAPE_MARGIN = 0.15
#: Default plausibility limit of the reprojection RMS (px).
MAX_RMS_PX = 2.0
