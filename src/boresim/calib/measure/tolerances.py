"""Thresholds of the rifled-bore measurement (:mod:`boresim.calib.measure.bore`): level
split, segment trimming, twist search and defect search. The noise-derived tolerances of
depths and widths are in :mod:`boresim.calib.laser.tolerances`."""

from __future__ import annotations

#: Fewest millimetres between the two radius levels of a frame for it to count as lands and
#: grooves (below it the frame has one surface: wear has reached the groove floors).
MIN_LEVEL_STEP_MM = 0.03
#: Columns dropped at each end of a segment before its radius is averaged (the 2D Gaussian
#: derivatives of Steger's method mix the two levels within ≈ 2σ_f of a wall).
SEGMENT_EDGE_COLUMNS = 3
#: Fewest interior columns of a segment for its radius to count.
MIN_SEGMENT_COLUMNS = 4
#: A gap in θ larger than this many median column spacings splits a segment (missing stripe).
GAP_COLUMNS = 3.0
#: Level labels are smoothed by a running majority over this many columns (a column
#: straddling a wall can read the other level).
LABEL_SMOOTH_COLUMNS = 5
#: Half width (columns) of the window of the area edge estimate.
EDGE_WINDOW_COLUMNS = 4
#: Twist-rate search range (rad/mm) and grid size of the resultant search.
TWIST_SEARCH_RAD_PER_MM = 0.05
TWIST_SEARCH_STEPS = 4001
#: Groove centres further than this (rad) from the fitted helix are outliers.
HELIX_OUTLIER_RAD = 0.02
#: Defects: residual threshold = max(DEFECT_SIGMAS·σ_r, DEFECT_MIN_DEPTH_MM).
DEFECT_SIGMAS = 8.0
DEFECT_MIN_DEPTH_MM = 0.015
#: Points within this many column spacings of a model edge are not tested for defects.
DEFECT_EDGE_COLUMNS = 3.0
#: A point further than this (mm) from the model is stray light (inter-reflections at the
#: frame ends), not wall: it is no defect candidate.
DEFECT_MAX_DEPTH_MM = 2.0
#: Points this close (mm) to the part's end faces are not searched (the sheet runs off the
#: bore there).
DEFECT_END_MARGIN_MM = 1.0
#: Points this close (columns) to either end of a frame's stripe are not searched: the
#: stripe ends where the mirrors' field does, and stray light reads as wall there.
DEFECT_STRIPE_END_COLUMNS = 6
#: Fewest flagged points in a defect candidate.
DEFECT_MIN_POINTS = 2
#: Candidates closer than this on the surface (mm, arc and z) are one defect; a candidate
#: matches a true defect within half its extent plus this.
DEFECT_MERGE_MM = 1.5
