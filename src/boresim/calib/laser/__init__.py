"""The laser calibration of a mirror probe and the groove depths it measures, on
observations (stripe centres, step-target dots) with a calibrated camera.

By topic:

- :mod:`~boresim.calib.laser.plane` — planes, the least-squares plane and its covariance;
- :mod:`~boresim.calib.laser.crossratio` — Shao 2018 Eq. 5 on a line;
- :mod:`~boresim.calib.laser.lightplane` — control points on the step target and the light
  plane through them (Shao 2018 §3.3);
- :mod:`~boresim.calib.laser.table2` — Shao 2018 Table 2 (in-plane rows measured);
- :mod:`~boresim.calib.laser.depth` — the relative method's depth–displacement relation
  (Shao 2018 §4.3) and the noise floor of a depth;
- :mod:`~boresim.calib.laser.plateaus` — triangulation through the plane and the plateau
  depths of a stripe by both methods;
- :mod:`~boresim.calib.laser.dataset` — the rig's datasets read for this chain (stripe
  frames, step-target views, the part as drawn);
- :mod:`~boresim.calib.laser.tolerances` — every tolerance and default of the laser-stripe
  chain.

Synthetic stripes and views: :mod:`boresim.synth.laser`; the probe optics:
:mod:`boresim.optics`; scoring against the truth: :mod:`boresim.evaluate.laser`; the
calibration-cylinder measurement: :mod:`boresim.calib.measure.cylinder`.
"""

from __future__ import annotations

from boresim.calib.laser.crossratio import (
    apply_line_homography,
    cross_ratio,
    line_homography,
    position_from_cross_ratio,
)
from boresim.calib.laser.dataset import (
    LightPlaneDataset,
    PartInfo,
    StripeFrame,
    feature_at,
    features_of,
    light_plane_dataset,
    part_features,
    part_info,
    rig_plane_cam,
    rig_probe,
    rig_view,
    step_target_design,
    stripe_frames_profiles,
    views_from_dataset,
)
from boresim.calib.laser.depth import (
    DepthRelation,
    GrooveFailure,
    LaserCalibration,
    Segment,
    calibrate_depth_relation,
    depth_sigma_mm,
    fit_depth_relation,
    segment_profile,
    stripe_sigma_px,
    tilt_depth_ratio,
)
from boresim.calib.laser.lightplane import (
    ControlPoints,
    LightPlane,
    LightPlaneResult,
    StepTargetView,
    calibrate_light_plane,
    control_points,
    target_pose,
    triangulate,
)
from boresim.calib.laser.plane import (
    LightPlaneFailure,
    PlaneFit,
    fit_plane,
    plane_angle_rad,
    plane_covariance,
    plane_jacobian,
    plane_offset_error_mm,
    tangent_basis,
)
from boresim.calib.laser.plateaus import (
    PlateauDepth,
    cylindrical,
    plateau_depths,
    triangulate_bore,
)
from boresim.calib.laser.table2 import (
    SHAO2018_TABLE2_MM,
    in_plane_rows,
    pairwise_distances,
    table2,
    table2_distances,
    table2_std_mm,
)

__all__ = [
    "SHAO2018_TABLE2_MM",
    "ControlPoints",
    "DepthRelation",
    "GrooveFailure",
    "LaserCalibration",
    "LightPlane",
    "LightPlaneDataset",
    "LightPlaneFailure",
    "LightPlaneResult",
    "PartInfo",
    "PlaneFit",
    "PlateauDepth",
    "Segment",
    "StepTargetView",
    "StripeFrame",
    "apply_line_homography",
    "calibrate_depth_relation",
    "calibrate_light_plane",
    "control_points",
    "cross_ratio",
    "cylindrical",
    "depth_sigma_mm",
    "feature_at",
    "features_of",
    "fit_depth_relation",
    "fit_plane",
    "in_plane_rows",
    "light_plane_dataset",
    "line_homography",
    "pairwise_distances",
    "part_features",
    "part_info",
    "plane_angle_rad",
    "plane_covariance",
    "plane_jacobian",
    "plane_offset_error_mm",
    "plateau_depths",
    "position_from_cross_ratio",
    "rig_plane_cam",
    "rig_probe",
    "rig_view",
    "segment_profile",
    "step_target_design",
    "stripe_frames_profiles",
    "stripe_sigma_px",
    "table2",
    "table2_distances",
    "table2_std_mm",
    "tangent_basis",
    "target_pose",
    "tilt_depth_ratio",
    "triangulate",
    "triangulate_bore",
    "views_from_dataset",
]
