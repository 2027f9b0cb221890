"""The feature dots of Shao 2018's step target found in a light-plane image alone (no truth).

:func:`find_step_target_dots` replaces the truth pixels that seeded
:func:`detect_dots`: a real rig knows the target's design and an
approximate camera, nothing about where the dots are. Chain:

1. **Candidates.** The darkness fraction ``f = 1 − I/b`` of a grey closing ``b`` (the
   normalisation of ``detect_dots``), on the image reduced to a short side of ≈ 300 px
   (lightly smoothed for the segmentation), kept where ``f ≥ DOT_DARK_FRACTION`` and the
   background is lit (``b`` above three times the noise, and above 3 DN for images of
   digital numbers). Connected components are dots when their area is plausible for a dot
   whose whole layout fits the image, they are ellipses (area equal to that of their moment
   ellipse, axis ratio ≥ ``MIN_AXIS_RATIO``) and a ring around them is lit background inside
   the image: noise specks, discs cut by the image edge, the black outside the mirror
   aperture and the filled concave corners of the target's silhouette all fail one of these.
2. **Rows.** The dots lie in ``n_steps`` rows of ``n_points`` collinear, equally spaced
   points. Candidate rows are sets of ``n_points`` candidates of similar size on a straight
   line of the undistorted image, their positions along it a 1D projective image of equal
   spacing.
3. **Hypotheses.** Every assignment of disjoint candidate rows (of similar dot size) to row
   indices and directions (the row directions agreeing in the image: the rows are parallel)
   is solved by PnP with the given camera (IPPE's two solutions when the layout is planar,
   else SQPnP); the layout is reprojected, the other candidates matched to it and the pose
   solved again. A hypothesis is valid when its reprojection RMS is at most ``max_rms_px``
   and every dot's face (normal ``face_normal``) faces the camera. With fewer complete rows
   than steps, the hypotheses of fewer rows are tried (at least two rows).
4. **Symmetry.** Shao 2018's rows are equally stepped (row k at ``y = k·r, z = −k·h``), so its
   twelve dots are *coplanar*: a rectangular lattice whose four symmetric labellings (row
   order, point order, both reversed) fit the dots exactly equally well. The two
   reflections turn the faces away from the camera (rejected above); the 180° rotation about
   the lattice normal is told apart by the dots' shapes: the image ellipse of each dot
   predicted from the pose (a disc on a face of normal ``face_normal``) against the blob's
   second moments. The hypotheses with the most matched dots and an RMS tied with the best
   are ranked by that shape score; when two labellings stay within ``SHAPE_MARGIN`` (a view
   along the lattice normal, or a missing end row: rows (0, 1) and (1, 2) are the same pair
   shifted by one row) the answer is an ambiguity failure, never a guess.
5. **Refinement.** Each matched dot is refined by ``detect_dots`` around its reprojected
   pixel on a patch around the row (the patch margin is the closing's reach, so the result
   is that of the whole image, to float rounding); a refined centroid farther than a dot
   radius from its blob is dropped. The pose (LM) and the RMS are solved from the refined
   centroids.

The truth is not read here; tests score the result against it.

Modules: :mod:`~boresim.calib.laser.dots.candidates` (step 1 and :func:`detect_dots`),
:mod:`~boresim.calib.laser.dots.geometry` (rows, poses, dot shapes),
:mod:`~boresim.calib.laser.dots.layout` (hypotheses, labelling, refinement); the limits named
above are in :mod:`boresim.calib.laser.tolerances`.
"""

from __future__ import annotations

from boresim.calib.laser.dots.candidates import (
    DotCandidates,
    darkness_fraction,
    detect_dots,
    find_dot_candidates,
)
from boresim.calib.laser.dots.geometry import candidate_rows, predicted_dot_cov, shape_distance
from boresim.calib.laser.dots.layout import DotFailure, DotResult, find_step_target_dots
from boresim.calib.laser.tolerances import (
    FILL_RATIO_RANGE,
    LINE_TOL_FRACTION,
    MATCH_TOL_FRACTION,
    MAX_CANDIDATES,
    MAX_DOT_SIZE_FACTOR,
    MAX_HYPOTHESES,
    MAX_RMS_PX,
    MAX_ROWS,
    MIN_AXIS_RATIO,
    MIN_BACKGROUND_DN,
    MIN_DOT_RADIUS_PX,
    MIN_PEAK_DARKNESS,
    RING_FRACTION,
    ROW_AREA_RATIO,
    ROW_SET_RADIUS_RATIO,
    SHAPE_MARGIN,
    SMOOTH_SIGMA_PX,
    TIE_RMS_FACTOR,
    TIE_RMS_PX,
    WORK_SIDE_PX,
)

__all__ = [
    "FILL_RATIO_RANGE",
    "LINE_TOL_FRACTION",
    "MATCH_TOL_FRACTION",
    "MAX_CANDIDATES",
    "MAX_DOT_SIZE_FACTOR",
    "MAX_HYPOTHESES",
    "MAX_RMS_PX",
    "MAX_ROWS",
    "MIN_AXIS_RATIO",
    "MIN_BACKGROUND_DN",
    "MIN_DOT_RADIUS_PX",
    "MIN_PEAK_DARKNESS",
    "RING_FRACTION",
    "ROW_AREA_RATIO",
    "ROW_SET_RADIUS_RATIO",
    "SHAPE_MARGIN",
    "SMOOTH_SIGMA_PX",
    "TIE_RMS_FACTOR",
    "TIE_RMS_PX",
    "WORK_SIDE_PX",
    "DotCandidates",
    "DotFailure",
    "DotResult",
    "candidate_rows",
    "darkness_fraction",
    "detect_dots",
    "find_dot_candidates",
    "find_step_target_dots",
    "predicted_dot_cov",
    "shape_distance",
]
