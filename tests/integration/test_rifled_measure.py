"""Rifled-bore measurement end to end on a rendered scan: a reduced copy of the
``rifled_bore_scan`` preset (60 mm of bore, 3 stations × 2 rolls, 348×260 with the
intrinsics scaled about the pixel centres), rendered from the CAD mesh (which carries the
defects). Groove depth, diameter / wear, widths and twist are scored against features.json
with the noise-derived tolerances of :mod:`boresim.calib.measure.bore`; the pit lies under a stripe
and must be found, with no false alarms. The rig is ideal (as built = nominal) and the
camera the true one: the measurement algorithm's own error. The measurement sees the bore
as drawn (no defects, no wear); the truth's feature table scores it."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from boresim.calib import laser as G
from boresim.calib.laser import tolerances as tol
from boresim.calib.measure import bore as B
from boresim.dataset import open_dataset
from boresim.evaluate.truth import open_truth
from boresim.render.pipeline import render_dataset
from boresim.scene import Scene, load_scene, scene_from_dict, scene_to_dict, with_image_scale

PRESET = Path(__file__).resolve().parents[2] / "scenes" / "rifled_bore_scan.toml"


def small_rifled_scene() -> Scene:
    """The preset at 1/4 scale; a 0.2 mm sheet (≈ 1 px std here) at 120 µs (peak ≈ 57 %
    of full well, measured); bore cut to 60 mm (wear profile kept, truncated), the pit kept
    at z = 40 mm, 10° (under the stripe of station 25 mm, roll 0), the scratch moved to
    z = 30 mm (station 15 mm, roll 90) and the crack to 190° (no stripe covers it)."""
    d = scene_to_dict(with_image_scale(load_scene(PRESET), 0.25))  # 348x260
    d["name"] = "rifled_bore_small"
    d["camera"].update(
        exposure_s=120e-6,
    )
    d["laser"].update(thickness_mm=0.2)
    part = d["part"]
    part["length_mm"] = 60.0
    part["wear"] = {"z_mm": [0.0, 30.0, 60.0], "diameter_growth_mm": [0.6, 0.4, 0.22]}
    for df in part["defects"]:
        if df["kind"] == "scratch":
            df["z_mm"] = 30.0
        if df["kind"] == "crack":
            df.update(z_mm=20.0, azimuth_deg=190.0)
    d["trajectory"] = {
        "probe_scan": {"z_start_mm": 5.0, "z_step_mm": 10.0, "count": 3, "rolls_deg": [0.0, 90.0]}
    }
    d["tolerances"] = dict.fromkeys(d["tolerances"], 0.0)
    return scene_from_dict(d)


def test_rifled_bore_measurement_on_rendered_scan(tmp_path: Path, variant: str) -> None:
    import boresim.geometry as geo

    scene = small_rifled_scene()
    render_dataset(
        scene, tmp_path / "ds", geometry=geo.build(scene, use_cache=False), variant=variant
    )
    ds = open_dataset(tmp_path / "ds")
    truth = open_truth(tmp_path / "ds")
    frames = G.stripe_frames_profiles(ds, truth.camera_model())
    assert len(frames) == 6
    design = ds.rig_section("part")
    assert "defects" not in design and "wear" not in design  # what inspection must find
    feats = G.features_of(truth.part)
    assert feats is not None
    m = B.measure_rifled_bore(frames, design, ds.noise_model, feats)
    assert isinstance(m, B.BoreMeasurement), getattr(m, "reason", "")
    assert len(m.points_bore_mm) > 1000

    # groove depth and diameter (wear) per station, against the CAD
    assert len(m.stations) == 3
    for st in m.stations:
        assert st.sigma_depth_mm < 0.5 * tol.DEPTH_MODEL_FLOOR_MM  # noise well below floor
        assert abs(st.depth_mm - st.truth_depth_mm) <= st.depth_tol_mm, st.to_dict()
        err_d = 2 * (st.land_radius_mm - st.truth_land_mm)
        assert abs(err_d) <= st.diameter_tol_mm, st.to_dict()
    # wear is visible: the diameter grows towards the origin of rifling
    growth = [2 * st.land_radius_mm - 30.0 for st in m.stations]
    assert growth[0] > growth[-1] + 0.05

    # twist: helix angle from the groove centres over z
    h = m.helix
    assert isinstance(h, B.Helix), getattr(h, "reason", "")
    alpha = math.degrees(h.helix_angle_rad(15.0))
    sigma_alpha = math.degrees(h.sigma_rate * 15.0)
    assert abs(alpha - feats["helix_angle_deg"]) <= 5 * sigma_alpha + 0.005, (alpha, sigma_alpha)

    # widths: median arcs on R within the edge-location tolerance (column spacing)
    w = m.widths
    assert len(w.groove_mm) >= 4 and len(w.land_mm) >= 4
    assert abs(float(np.median(w.groove_mm)) - feats["groove_width_mm"]) <= w.tol_mm
    assert abs(float(np.median(w.land_mm)) - feats["land_width_mm"]) <= w.tol_mm

    # defects: the pit is under a stripe and found on its footprint; the crack is not covered
    rows = {r.id: r for r in m.defects}
    pit = rows["pit1"]
    assert pit.covered_points > 0 and pit.candidate is not None, pit
    assert pit.found and pit.to_dict()["found"] is True
    assert pit.candidate.outside_footprint_mm <= 0.1, pit
    assert abs(pit.candidate.depth_mm - 0.3) <= 0.02, pit
    assert rows["crack1"].covered_points == 0 and not rows["crack1"].found
    assert "measured_z_mm" not in rows["crack1"].to_dict()
    if rows["scratch1"].covered_points > 0:
        assert rows["scratch1"].found, rows["scratch1"]
    assert [c for c in m.candidates if c.match is None] == []
