"""Every numerical tolerance and default of the laser-stripe chain, in one place.

Stripe centre extraction (:mod:`boresim.calib.stripe`), the dots of the step target
(:mod:`boresim.calib.dots`), light-plane calibration (:mod:`boresim.calib.laser.lightplane`)
and groove / wear measurement (:mod:`boresim.calib.laser.depth`,
:mod:`boresim.calib.measure`) read their defaults from here; tests import these names so
that a tolerance and the check that uses it cannot drift apart. (Kept apart from
:mod:`boresim.calib.tolerances`, which belongs to the camera calibration; they may be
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
#: Fewest feature points on a row for the cross ratio (seed 1 Eq. 5 needs 3).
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
#: A row lies in the light plane (seed 1 Table 2 check) when its feature points are within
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
