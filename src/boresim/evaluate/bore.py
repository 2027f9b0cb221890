"""Score a rifled-bore measurement (``boresim measure`` measure.json) against the truth.

The truth is the as-built bore's feature table (:func:`boresim.geometry.analytic.
rifled_features` of the true scene): land and groove-floor radii with the wear profile, the
twist, the groove and land widths, and the labelled defects, which the measurement's
candidates are matched to (:func:`boresim.calib.measure.bore_truth.match_defects`).
"""

from __future__ import annotations

import math
from typing import Any

from boresim.evaluate.truth import Truth


def score_bore(payload: dict[str, Any], truth: Truth) -> dict[str, Any]:
    """The ``score`` section of a rifled-bore measurement (module docstring)."""
    from boresim.calib.laser.dataset import features_of
    from boresim.calib.measure.bore_defects import DefectCandidate
    from boresim.calib.measure.bore_truth import match_defects, truth_radius

    feats = features_of(truth.part) or {}
    radius = truth_radius(feats) if feats else None
    stations = []
    for s in payload.get("stations", []):
        if radius is None:
            break
        tl, tf = radius(s["z_mm"], False), radius(s["z_mm"], True)
        stations.append(
            {
                "station_z_mm": s["station_z_mm"],
                "z_mm": s["z_mm"],
                "land_err_um": 1e3 * (s["land_radius_mm"] - tl),
                "floor_err_um": 1e3 * (s["floor_radius_mm"] - tf),
                "depth_err_um": 1e3 * ((s["floor_radius_mm"] - s["land_radius_mm"]) - (tf - tl)),
                "diameter_err_um": 2e3 * (s["land_radius_mm"] - tl),
                "depth_tol_um": 1e3 * s.get("depth_tol_mm", math.nan),
                "diameter_tol_um": 1e3 * s.get("diameter_tol_mm", math.nan),
            }
        )
    cands = [
        DefectCandidate(
            c["z_mm"], c["theta_rad"], c["depth_mm"], c["n_points"], list(c.get("frames", []))
        )
        for c in payload.get("candidates", [])
    ]
    defects = match_defects(cands, feats.get("defects", []), [])
    h, w = payload.get("helix") or {}, payload.get("widths") or {}
    out: dict[str, Any] = {
        "kind": "measurement",
        "part": "rifled_bore",
        "stations": stations,
        "defects": [d.to_dict() for d in defects],
        "defects_found": sum(d.found for d in defects),
        "defects_total": len(defects),
        "false_alarms": sum(c.match is None for c in cands),
    }
    if "helix_angle_deg" in h and feats.get("helix_angle_deg") is not None:
        out["helix_angle_err_deg"] = h["helix_angle_deg"] - float(feats["helix_angle_deg"])
    for key in ("groove", "land"):
        t = feats.get(f"{key}_width_mm")
        m = w.get(f"{key}_median_mm")
        if t is not None and m is not None:
            out[f"{key}_width_err_um"] = 1e3 * (m - float(t))
    return out
