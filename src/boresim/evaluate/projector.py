"""Score a projector calibration (``boresim calibrate projector``) against the truth:
camera and projector intrinsics, the camera–projector pose, and the decoded projector
coordinates against the per-pixel truth; and a reconstructed cloud (``boresim
reconstruct``) against the true surface."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from boresim.calib.camera.model import intrinsics_vector
from boresim.camera import CameraModel
from boresim.evaluate.truth import Truth
from boresim.geom import Plane
from boresim.transforms import rotation_angle


def pose_error(T_est: ArrayLike, T_true: ArrayLike) -> dict[str, float]:
    """Rotation error (deg, as an angle), translation error (mm, |Δt|) and baseline error."""
    A, B = np.asarray(T_est, float), np.asarray(T_true, float)
    return {
        "rotation_deg": math.degrees(rotation_angle(A[:3, :3], B[:3, :3])),
        "translation_mm": float(np.linalg.norm(A[:3, 3] - B[:3, 3])),
        "baseline_mm": float(np.linalg.norm(A[:3, 3]) - np.linalg.norm(B[:3, 3])),
    }


def intrinsic_errors(est: CameraModel, true: CameraModel) -> dict[str, float]:
    """Estimated − true intrinsics by name (px; distortion dimensionless) and fx/fy in %."""
    names = ("fx", "fy", "cx", "cy", "skew", "k1", "k2", "p1", "p2", "k3")
    d = intrinsics_vector(est) - intrinsics_vector(true)
    out = dict(zip(names, d.tolist(), strict=True))
    out["fx_pct"] = 100.0 * out["fx"] / true.fx
    out["fy_pct"] = 100.0 * out["fy"] / true.fy
    return out


@dataclass
class ProjectorScoreReport:
    """What the ``calibrate projector`` report shows against the truth.

    Attributes
    ----------
    methods : per transfer method, the error sections of :func:`score_projector`.
    true_projector : the true projector model (None when the truth has none).
    decode : per board pose, the decoded coordinates' errors (:func:`decode_errors`).
    """

    methods: dict[str, dict[str, Any]]
    true_projector: CameraModel | None
    decode: dict[int, dict[str, float]]


def compare_calibration(
    section: dict[str, Any], corrs: dict[str, Any], truth: Truth
) -> ProjectorScoreReport:
    """The report's view of a scored calibration: the score ``section`` of
    :func:`score_projector`, the true projector and the decode errors of ``corrs``."""
    return ProjectorScoreReport(
        dict(section.get("methods", {})), true_projector(truth)[0], decode_errors(corrs, truth)
    )


@dataclass
class CloudScore:
    """A reconstructed cloud against the truth: RMS distance to the true surface points and
    to the true board plane, µm (NaN where the truth does not give it)."""

    point_rms_um: float
    plane_rms_um: float


def true_projector(truth: Truth) -> tuple[CameraModel | None, Any]:
    """The true projector model and ``T_cam_proj`` (4x4) of a dataset's truth (or None)."""
    from boresim.scene import Projector

    pj = truth.scene.get("projector")
    if not isinstance(pj, dict):
        return None, None
    p = Projector.model_validate(pj)
    return p.model(), p.pose_matrix()


def _model(d: dict[str, Any]) -> CameraModel | None:
    if not d or not d.get("ok", True) or "K" not in d:
        return None
    size = d.get("image_size") or (1, 1)
    return CameraModel((int(size[0]), int(size[1])), np.asarray(d["K"]), np.asarray(d["dist"]))


def score_projector(payload: dict[str, Any], truth: Truth) -> dict[str, Any]:
    """Per transfer method: intrinsic errors of camera and projector (both solvers) and the
    stereo pose errors."""
    cam_t = truth.camera_model()
    prj_t, T_t = true_projector(truth)
    out: dict[str, Any] = {"kind": "projector_calibration", "part": None, "methods": {}}
    for tm, r in (payload.get("results") or {}).items():
        e: dict[str, Any] = {}
        for key, truth_model in (
            ("camera", cam_t),
            ("projector", prj_t),
            ("projector_opencv", prj_t),
        ):
            m = _model(r.get(key) or {})
            if m is not None and truth_model is not None:
                e[key] = {**intrinsic_errors(m, truth_model), "rms_px": r[key].get("rms_px")}
        for key in ("stereo", "stereo_joint", "stereo_opencv"):
            st = r.get(key) or {}
            if st.get("ok") and T_t is not None:
                e[key] = pose_error(np.asarray(st["T_cam_proj"]), T_t)
        out["methods"][tm] = e
    return out


def decode_errors(corrs: dict[str, Any], truth: Truth) -> dict[int, dict[str, float]]:
    """Decoded projector coordinates against the truth, per board pose (``corrs``: view id
    ``checkerboard-PPPP`` → correspondence)."""
    out: dict[int, dict[str, float]] = {}
    for vid, c in corrs.items():
        m = re.match(r"checkerboard-(\d+)$", vid)
        if m is None:
            continue
        i = int(m.group(1))
        ref = next(
            (
                fid
                for fid, meta in truth.frames.items()
                if fid.startswith(f"fringe-{i:04d}-") and meta.get("truth_frame") in (None, fid)
            ),
            None,
        )
        if ref is None:
            continue
        t = truth.arrays(ref)
        if "proj_uv" in t:
            out[i] = c.error_vs(t["proj_uv"], t.get("mask"))
    return out


def score_cloud(cloud: Any, truth: Truth, frame_ids: list[str]) -> CloudScore:
    """A reconstructed cloud of one board pose (``frame_ids``: its fringe frames) against
    the true surface points and the true board plane (RMS, µm)."""

    ref = next(
        (f for f in frame_ids if truth.frames.get(f, {}).get("truth_frame") in (None, f)), None
    )
    if ref is None:
        return CloudScore(float("nan"), float("nan"))
    meta, t = truth.frame(ref), truth.arrays(ref)
    P = np.asarray(t["position_cam_mm"])[
        cloud.pixels[:, 1].astype(int), cloud.pixels[:, 0].astype(int)
    ]
    ok = np.all(np.isfinite(P), axis=1)
    d = np.linalg.norm(cloud.points[ok] - P[ok], axis=1)
    out = CloudScore(1e3 * float(np.sqrt(np.mean(d * d))), float("nan"))
    if "T_cam_target" in meta:
        dz = Plane.from_pose(np.asarray(meta["T_cam_target"])).distance(cloud.points)
        out.plane_rms_um = 1e3 * float(np.sqrt(np.mean(dz * dz)))
    return out
