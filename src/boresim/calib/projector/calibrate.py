"""Projector calibration as an inverse camera: the camera corners transferred into the DMD
(:mod:`~boresim.calib.projector.transfer`) go to the camera methods of ``boresim.calib``
(own Zhang; OpenCV as the peer), then the stereo pose
(:mod:`~boresim.calib.projector.stereo`)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from boresim.calib.camera.model import CalibrationFlags
from boresim.calib.camera.observations import Observations
from boresim.calib.camera.result import Calibration, CalibrationResult
from boresim.calib.fringe import Correspondence
from boresim.calib.projector.stereo import (
    Stereo,
    StereoFailure,
    stereo_calibrate,
    stereo_calibrate_opencv,
)
from boresim.calib.projector.transfer import CornerTransfer, projector_observations


@dataclass
class ProjectorCalibration:
    """Everything a projector calibration produced for one corner-transfer method.

    Attributes
    ----------
    transfer : "bilinear" | "homography".
    camera : camera calibration (own Zhang) from the camera corners.
    projector : projector calibration (own Zhang) from the transferred corners.
    projector_opencv : the same by ``cv2.calibrateCamera`` (peer).
    stereo : bundle adjustment of the pose (intrinsics fixed). stereo_joint : the same with
    both devices' intrinsics free (refined jointly). stereo_opencv : cv2.stereoCalibrate
    (intrinsics fixed). projector_observations : the projector's corners. transfers : per view.
    """

    transfer: str
    camera: Calibration
    projector: Calibration
    projector_opencv: Calibration
    stereo: Stereo
    stereo_opencv: Stereo
    stereo_joint: Stereo
    projector_observations: Observations
    transfers: dict[str, CornerTransfer] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    def __bool__(self) -> bool:
        return bool(self.projector) and bool(self.stereo)

    def to_dict(self) -> dict[str, Any]:
        return {
            "ok": bool(self),
            "transfer": self.transfer,
            "camera": self.camera.to_dict(include_observations=False),
            "projector": self.projector.to_dict(include_observations=False),
            "projector_opencv": self.projector_opencv.to_dict(include_observations=False),
            "stereo": self.stereo.to_dict(),
            "stereo_opencv": self.stereo_opencv.to_dict(),
            "stereo_joint": self.stereo_joint.to_dict(),
            "projector_observations": self.projector_observations.to_dict(),
            "notes": list(self.notes),
        }


def calibrate_projector(
    camera_obs: Observations,
    corrs: Mapping[str, Correspondence],
    transfer: str = "homography",
    *,
    flags: CalibrationFlags | None = None,
    projector_flags: CalibrationFlags | None = None,
    camera_calibration: Calibration | None = None,
    **transfer_kwargs: Any,
) -> ProjectorCalibration:
    """Calibrate camera, projector and their stereo pose from board views + correspondences.

    Parameters
    ----------
    camera_obs : the camera's board corners per view (view ids key ``corrs``).
    corrs : view id → :class:`~boresim.calib.fringe.Correspondence` of that pose.
    transfer : corner transfer, "homography" (Moreno–Taubin) or "bilinear" (trapezoid paper).
    flags : camera intrinsics flags (Bouguet defaults). projector_flags : the projector's
        (default: the same as ``flags``).
    camera_calibration : reuse a camera calibration instead of calibrating here.

    The result is falsy when the projector calibration or the joint stereo failed; each part
    keeps its own failure reason.
    """
    from boresim.calib.camera.opencv_ref import calibrate_opencv
    from boresim.calib.camera.zhang import calibrate_zhang

    flags = flags or CalibrationFlags()
    pflags = projector_flags or flags
    cam = (
        camera_calibration if camera_calibration is not None else calibrate_zhang(camera_obs, flags)
    )
    camera_model = cam.camera if isinstance(cam, CalibrationResult) else None
    pobs, transfers = projector_observations(
        camera_obs, corrs, transfer, camera=camera_model, **transfer_kwargs
    )
    prj = calibrate_zhang(pobs, pflags)
    prj_cv = calibrate_opencv(pobs, pflags)
    notes: list[str] = []
    stereo: Stereo
    stereo_cv: Stereo
    if isinstance(cam, CalibrationResult) and isinstance(prj, CalibrationResult):
        cam_poses = dict(zip(cam.observations.view_ids, cam.T_cam_target, strict=True))
        prj_poses = dict(zip(prj.observations.view_ids, prj.T_cam_target, strict=True))
        common = [v for v in cam.observations.view_ids if v in prj_poses]
        cobs = cam.observations.subset([cam.observations.view_ids.index(v) for v in common])
        pobs2 = prj.observations.subset([prj.observations.view_ids.index(v) for v in common])
        stereo = stereo_calibrate(
            cobs,
            pobs2,
            cam.camera,
            prj.camera,
            [cam_poses[v] for v in common],
            [prj_poses[v] for v in common],
        )
        stereo_cv = stereo_calibrate_opencv(cobs, pobs2, cam.camera, prj.camera)
        stereo_joint = stereo_calibrate(
            cobs,
            pobs2,
            cam.camera,
            prj.camera,
            [cam_poses[v] for v in common],
            [prj_poses[v] for v in common],
            free_intrinsics=True,
            flags=flags,
        )
        if stereo_joint:
            stereo_joint.method = "joint-intrinsics"
    else:
        why = getattr(cam, "reason", "") or getattr(prj, "reason", "projector calibration failed")
        stereo = StereoFailure("joint", f"no stereo: {why}")
        stereo_cv = StereoFailure("opencv", f"no stereo: {why}")
        stereo_joint = StereoFailure("joint-intrinsics", f"no stereo: {why}")
    return ProjectorCalibration(
        transfer, cam, prj, prj_cv, stereo, stereo_cv, stereo_joint, pobs, transfers, notes
    )
