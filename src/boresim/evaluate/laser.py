"""Score a laser calibration and a groove measurement against the truth.

Laser calibration (``boresim calibrate laser``): the calibrated light plane against the true
sheet plane of the step-target frames (angle, offset, each in units of its reported
standard deviation), the dots found against their true pixels, Shao 2018 Table 2 beside the
Table 2 the same fit gives with the *true* camera (an evaluate-only comparison: the
difference is the camera calibration's error propagated into the plane), and the stripe
centres of the cylinder frames against their analytic truth.

Measurement (``boresim measure`` on a calibration cylinder): every plateau's depth, by both
methods, against the as-built depth of its feature (the true scene's feature table).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from boresim.evaluate.truth import Truth
from boresim.geom import Plane


def _rms(x: Any) -> float:
    a = np.asarray(x, dtype=np.float64).ravel()
    a = a[np.isfinite(a)]
    return float(np.sqrt(np.mean(a**2))) if a.size else math.nan


def _truth_with(truths: list[Truth], frame_ids: list[str]) -> Truth | None:
    for t in truths:
        if frame_ids and all(f in t.frames for f in frame_ids):
            return t
    return None


def score_light_plane(block: dict[str, Any], truth: Truth) -> dict[str, Any]:
    """The light-plane part of :func:`score_laser`."""
    from boresim.calib.laser import dataset as LD
    from boresim.calib.laser import plane as LP
    from boresim.calib.laser.lightplane import LightPlaneResult
    from boresim.dataset import open_dataset

    ids = list((block.get("dots_px") or {}).keys())
    out: dict[str, Any] = {"dataset": truth.root.name}
    planes = [truth.frames[i].get("laser", {}).get("planes_cam") for i in ids]
    true = Plane.from_list(planes[0][0]) if planes and planes[0] else None
    errs = []
    for i, dots in (block.get("dots_px") or {}).items():
        if isinstance(dots, list):
            q = np.asarray(dots, np.float64)
            t = np.asarray(truth.arrays(i)["points_px"], np.float64)
            if q.shape == t.shape:
                errs.append(q - t)
    out["dot_rms_px"] = _rms(np.concatenate([e.reshape(-1) for e in errs])) if errs else math.nan
    if true is not None:
        out["true_plane_cam"] = true.canonical().as_list()
    if block.get("ok") and true is not None:
        est = Plane.from_list(block["plane_cam"])
        a = LP.plane_angle_rad(est, true)
        o = LP.plane_offset_error_mm(est, true)
        out.update(
            angle_error_mrad=1e3 * a,
            offset_error_um=1e3 * o,
            angle_bound_ratio=1e3 * a / block["angle_std_mrad"],
            offset_bound_ratio=abs(1e3 * o) / block["offset_std_um"],
        )
        # the same procedure with the true camera: what the plane would be without the
        # camera calibration's error
        ideal = LD.light_plane_dataset(open_dataset(truth.root), truth.camera_model())
        dist = ((ideal.table2 or {}).get("distances")) or {}
        out["table2_true_camera"] = {k: v["error_mm"] for k, v in dist.items()}
        res = ideal.result
        if isinstance(res, LightPlaneResult):
            out["true_camera_angle_error_mrad"] = 1e3 * LP.plane_angle_rad(res.plane, true)
            out["true_camera_offset_error_um"] = 1e3 * LP.plane_offset_error_mm(res.plane, true)
    t2 = (block.get("table2") or {}).get("distances") or {}
    out["table2"] = {k: v["error_mm"] for k, v in t2.items()}
    return out


def score_stripes(block: dict[str, Any], truth: Truth) -> dict[str, Any]:
    """Stripe centres of the cylinder frames against the analytic truth, per frame."""
    rows = {}
    for fid, v in (block.get("stripes_v_px") or {}).items():
        if fid not in truth.frames:
            continue
        vm = np.array([math.nan if x is None else x for x in v], np.float64)
        vt = np.asarray(truth.arrays(fid)["stripe_px"], np.float64)[0, :, 1]
        e = vm - vt
        ok = np.isfinite(e)
        rows[fid] = {
            "points": int(ok.sum()),
            "bias_px": float(e[ok].mean()) if ok.any() else math.nan,
            "std_px": float(e[ok].std()) if ok.any() else math.nan,
            "max_abs_px": float(np.abs(e[ok]).max()) if ok.any() else math.nan,
        }
    return {"dataset": truth.root.name, "frames": rows}


def score_laser(payload: dict[str, Any], truths: list[Truth]) -> dict[str, Any]:
    """The ``score`` section of a laser calibration (module docstring)."""
    out: dict[str, Any] = {"kind": "laser_calibration"}
    lp = payload.get("light_plane")
    if lp:
        t = _truth_with(truths, list((lp.get("dots_px") or {}).keys()))
        if t is not None:
            out["light_plane"] = score_light_plane(lp, t)
    rel = payload.get("depth_relation")
    if rel and rel.get("ok"):
        t = _truth_with(truths, list((rel.get("stripes_v_px") or {}).keys()))
        if t is not None:
            out["stripes"] = score_stripes(rel, t)
    return out


def true_feature_depths(truth: Truth) -> dict[str, float]:
    """Feature id → as-built depth (mm) of the true part."""
    from boresim.calib.laser.dataset import features_of

    feats = features_of(truth.part) or {}
    out = {str(f["id"]): float(f["depth_mm"]) for f in feats.get("features", [])}
    out["bore"] = 0.0
    return out


def score_measurement(payload: dict[str, Any], truth: Truth) -> dict[str, Any]:
    """The ``score`` section of a calibration-cylinder measurement (module docstring)."""
    if payload.get("part") != "calibration_cylinder":
        from boresim.evaluate.bore import score_bore

        return score_bore(payload, truth)
    depth = true_feature_depths(truth)
    rows = []
    for p in payload.get("plateaus", []):
        d = depth.get(str(p.get("feature")))
        if d is None:
            continue
        rows.append(
            {
                "frame": p["frame"],
                "feature": p["feature"],
                "true_mm": d,
                "nominal_mm": p.get("nominal_mm"),
                "err_relative_mm": (p["relative_mm"] - d)
                if p.get("relative_mm") is not None
                else None,
                "err_triangulated_mm": p["triangulated_mm"] - d,
                "calibration_frame": p.get("calibration_frame", False),
                "tol_mm": p.get("tol_mm"),
            }
        )

    def summary(key: str, sel: Any) -> dict[str, float]:
        e = np.array([r[key] for r in rows if sel(r) and r[key] is not None], np.float64)
        e = e[np.isfinite(e)]
        return {
            "n": int(e.size),
            "rms_um": 1e3 * _rms(e),
            "max_abs_um": 1e3 * float(np.abs(e).max()) if e.size else math.nan,
        }

    features = [r for r in rows if r["feature"] != "bore"]
    return {
        "kind": "measurement",
        "part": "calibration_cylinder",
        "plateaus": rows,
        "summary": {
            "relative_steps": summary("err_relative_mm", lambda r: r["feature"] != "bore"),
            "triangulated_steps": summary("err_triangulated_mm", lambda r: r["feature"] != "bore"),
            "relative_grooves": summary(
                "err_relative_mm", lambda r: "groove" in r["feature"] and not r["calibration_frame"]
            ),
            "triangulated_grooves": summary(
                "err_triangulated_mm", lambda r: "groove" in r["feature"]
            ),
            "n_features": len(features),
        },
    }
