"""`boresim measure` on a calibration cylinder: every plateau of every stripe frame, by the
relative method and by triangulation, next to the depth of its feature as drawn
(features.json of the rig's part, not the truth), and the triangulated surface.

The tolerance of each plateau comes from its own noise floor (docs/anchors.md,
:func:`~boresim.calib.laser.depth.depth_sigma_mm`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from boresim.calib.laser import tolerances as tol
from boresim.calib.laser.dataset import (
    StripeFrame,
    feature_at,
    part_features,
    stripe_frames_profiles,
)
from boresim.calib.laser.depth import (
    GrooveFailure,
    LaserCalibration,
    depth_sigma_mm,
    stripe_sigma_px,
)
from boresim.calib.laser.plateaus import PlateauDepth, plateau_depths, triangulate_bore
from boresim.camera import CameraModel
from boresim.geom import Plane

Array = NDArray[np.float64]


@dataclass
class DepthScore:
    """One plateau measured by both methods, next to the depth of its feature as drawn.

    ``feature`` is the features.json id (``bore`` on the smooth wall); ``nominal_mm`` its
    depth; ``sigma_h_mm`` the noise floor of this plateau (:func:`depth_sigma_mm` with the
    plateau's own σ_v, Z and L); ``tol_mm = DEPTH_TOL_SIGMAS·σ_h + DEPTH_MODEL_FLOOR_MM``.
    """

    frame: str
    feature: str
    section: int | None
    plateau: PlateauDepth
    nominal_mm: float
    sigma_v_px: float
    sigma_h_mm: float
    tol_mm: float

    @property
    def dev_relative_mm(self) -> float:
        return self.plateau.relative_mm - self.nominal_mm

    @property
    def dev_triangulated_mm(self) -> float:
        return self.plateau.triangulated_mm - self.nominal_mm

    def to_dict(self) -> dict[str, Any]:
        p = self.plateau
        return {
            "frame": self.frame,
            "feature": self.feature,
            "section": self.section,
            "z_mm": p.z_mm,
            "theta_rad": p.theta_rad,
            "columns": [p.start, p.stop],
            "n": p.n,
            "arc_mm": p.arc_mm,
            "relative_mm": p.relative_mm,
            "triangulated_mm": p.triangulated_mm,
            "nominal_mm": self.nominal_mm,
            "dev_relative_mm": self.dev_relative_mm,
            "dev_triangulated_mm": self.dev_triangulated_mm,
            "sigma_v_px": self.sigma_v_px,
            "sigma_h_mm": self.sigma_h_mm,
            "tol_mm": self.tol_mm,
        }


def score_plateaus(
    frames: Sequence[StripeFrame],
    calibration: LaserCalibration | None,
    features: dict[str, Any] | None,
    noise_model: dict[str, Any],
) -> list[DepthScore]:
    """Plateau depths of every frame by both methods, matched to features.json, with the
    noise-derived tolerance of each (docs/anchors.md)."""
    out = []
    for f in frames:
        v, view = f.v, f.view
        rel = calibration.relation if calibration is not None else None
        ref = calibration.v_ref_px if calibration is not None else None
        for p in plateau_depths(v, ref, rel, view):
            if not np.isfinite(p.triangulated_mm):
                continue
            feat = feature_at(features, p.z_mm, p.theta_rad)
            cols = np.arange(p.start, p.stop)
            sv = stripe_sigma_px(f.result, noise_model, cols) if f.result else math.nan
            X = view.plane_cam.intersect_rays(
                view.camera.rays(np.stack([cols.astype(float), v[cols]], 1))
            )
            Z = (
                float(np.median(X[np.isfinite(X[:, 2]), 2]))
                if np.isfinite(X[:, 2]).any()
                else math.nan
            )
            pl_b = view.plane_cam.transformed(view.T_bore_cam, "bore")
            beta = math.asin(min(1.0, abs(float(pl_b.n[2]))))
            f_px = float(view.camera.K[1, 1])
            sh = depth_sigma_mm(sv, Z, f_px, beta, p.n) if np.isfinite(sv) else math.nan
            out.append(
                DepthScore(
                    f.frame["id"],
                    str(feat["id"]),
                    feat.get("section"),
                    p,
                    float(feat["depth_mm"]) if features is not None else math.nan,
                    sv,
                    sh,
                    tol.DEPTH_TOL_SIGMAS * sh + tol.DEPTH_MODEL_FLOOR_MM,
                )
            )
    return out


@dataclass
class CylinderMeasurement:
    """`boresim measure` on a calibration cylinder: every plateau of every stripe frame
    scored against features.json, and the triangulated surface.

    Attributes
    ----------
    frames : the stripe frames (:func:`stripe_frames_profiles`; for plots).
    scores : per plateau, both methods against the CAD depth (:class:`DepthScore`).
    points_bore_mm : (N, 3) float64 — every stripe column triangulated, bore frame, mm.
    calibration_frames : ids of the frames the laser calibration was made on.
    """

    frames: list[StripeFrame]
    scores: list[DepthScore]
    points_bore_mm: Array
    calibration_frames: set[str]

    def __bool__(self) -> bool:
        return True


def measure_cylinder(
    ds: Any,
    camera: CameraModel,
    calibration: LaserCalibration | None,
    plane_cam: Plane | None = None,
    method: str = "steger",
) -> CylinderMeasurement | GrooveFailure:
    """Measure a calibration-cylinder dataset: plateau depths by the relative method (with
    ``calibration``; NaN without) and by triangulation through ``camera`` and ``plane_cam``
    (:func:`stripe_frames_profiles`), each next to the depth the drawing gives."""
    frames = stripe_frames_profiles(ds, camera, plane_cam, method)
    if not frames:
        return GrooveFailure("no stripe frames")
    scores = score_plateaus(frames, calibration, part_features(ds), ds.noise_model)
    cloud = []
    for f in frames:
        v = f.v
        ok = np.isfinite(v)
        if ok.any():
            cloud.append(triangulate_bore(f.view, np.stack([np.nonzero(ok)[0], v[ok]], 1)))
    pts = np.concatenate(cloud) if cloud else np.zeros((0, 3))
    cal_frames = set(calibration.calibration_frames) if calibration is not None else set()
    return CylinderMeasurement(frames, scores, pts, cal_frames)


def write_ply(path: Any, points_mm: ArrayLike, comment: str = "bore frame, mm") -> None:
    """Write (N, 3) points (mm) as an ASCII PLY point cloud, atomically (a temporary file
    renamed into place: an existing file or symlink at ``path`` is replaced, never written
    through)."""
    import io
    from pathlib import Path

    from boresim.dataset import atomic_write_bytes

    pts = np.asarray(points_mm, dtype=np.float64).reshape(-1, 3)
    buf = io.StringIO()
    buf.write(
        f"ply\nformat ascii 1.0\ncomment {comment}\nelement vertex {len(pts)}\n"
        "property float x\nproperty float y\nproperty float z\nend_header\n"
    )
    np.savetxt(buf, pts, fmt="%.5f")
    atomic_write_bytes(Path(path), buf.getvalue().encode())
