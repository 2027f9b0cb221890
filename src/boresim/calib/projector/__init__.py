"""Projector calibration, camera–projector stereo and triangulation (trapezoid paper;
docs/calibration.md).

The projector is calibrated as an inverse camera: the checkerboard corners the camera
detects are carried into the DMD by the fringe correspondence (:mod:`boresim.calib.fringe`),
so the projector "captures" the board (trapezoid paper §2.3), and the corner sets go to the camera
methods of ``boresim.calib`` (own Zhang; OpenCV as the peer). Algorithms on observations
only; never imports ``render``.

Submodules, by topic:

- :mod:`~boresim.calib.projector.transfer` — corner transfer (trapezoid paper's bilinear
  interpolation, Moreno–Taubin local homographies), the projector's observations and image;
- :mod:`~boresim.calib.projector.stereo` — the camera–projector pose (own joint bundle
  adjustment, ``cv2.stereoCalibrate`` as the peer);
- :mod:`~boresim.calib.projector.calibrate` — camera, projector and stereo in one call;
- :mod:`~boresim.calib.projector.triangulation` — point clouds from a correspondence;
- :mod:`~boresim.calib.projector.ply` — writing and reading them as PLY.

Elsewhere: the synthetic trapezoid paper rig is :mod:`boresim.synth.projector`, scoring
against truth :mod:`boresim.evaluate.projector`, and the dataset-level chains of ``boresim calibrate
projector`` and ``boresim reconstruct`` :mod:`boresim.workflows.projector`. Defaults live in
:mod:`boresim.calib.fringe.tolerances`.
"""

from __future__ import annotations

from boresim.calib.projector.calibrate import ProjectorCalibration, calibrate_projector
from boresim.calib.projector.ply import read_ply, write_ply
from boresim.calib.projector.stereo import (
    Stereo,
    StereoFailure,
    StereoResult,
    average_pose,
    rotvec_deg,
    stereo_calibrate,
    stereo_calibrate_opencv,
)
from boresim.calib.projector.transfer import (
    TRANSFER_METHODS,
    CornerTransfer,
    fit_homography,
    magnification,
    projector_image,
    projector_observations,
    transfer_corners,
)
from boresim.calib.projector.triangulation import (
    PointCloud,
    projector_ray_dirs,
    reconstruct,
    triangulate_column,
    triangulate_rays,
    triangulate_surface,
)

__all__ = [
    "TRANSFER_METHODS",
    "CornerTransfer",
    "PointCloud",
    "ProjectorCalibration",
    "Stereo",
    "StereoFailure",
    "StereoResult",
    "average_pose",
    "calibrate_projector",
    "fit_homography",
    "magnification",
    "projector_image",
    "projector_observations",
    "projector_ray_dirs",
    "read_ply",
    "reconstruct",
    "rotvec_deg",
    "stereo_calibrate",
    "stereo_calibrate_opencv",
    "transfer_corners",
    "triangulate_column",
    "triangulate_rays",
    "triangulate_surface",
    "write_ply",
]
