"""A laser-mirror tilt in the scene shows up, on rendered frames, as the depth bias it
should (docs/geometry.md: a tilt δ turns the sheet by 2δ).

A reduced Shao 2018 calibration cylinder (stepped section 1, two 1 mm and two 2 mm ring
grooves) is rendered twice: with the nominal probe and with the laser mirror tilted 0.5°
about the probe y axis (the sheet turns 1° in the axial plane; its trace on the wall moves
1.78 mm along the axis). The operator, unaware of the tilt, calibrates the depth–displacement
relation and takes the light plane from the nominal frames, then measures the tilted frames:

- relative method (nominal relation, reference stripe re-taken on the smooth bore with the
  tilted probe): +13.3 µm per mm of depth predicted (:func:`groove.sheet_error_bias`);
- triangulation with the nominal plane: the wall reads ≈ 1.7 mm deep and a groove's depth
  (floor minus the smooth wall at the same columns) +60 µm per mm;
- triangulation with the true (tilted) plane: no bias beyond the noise tolerance.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from boresim.calib import laser as G
from boresim.calib.measure.cylinder import score_plateaus
from boresim.dataset import open_dataset
from boresim.evaluate.truth import open_truth
from boresim.geom import Plane
from boresim.optics import ProbeView, sheet_planes_probe, working_distance_mm
from boresim.render.pipeline import render_dataset
from boresim.scene import Scene, load_scene, scene_from_dict, scene_to_dict, with_image_scale
from boresim.synth.laser import sheet_error_bias
from boresim.workflows.laser import calibrate_laser_dataset

PRESET = Path(__file__).resolve().parents[2] / "scenes" / "shao2018_cylinder.toml"
TILT_DEG = 0.5
R = 50.0
#: shao2018_cylinder's section 1, then two 1 mm and two 2 mm ring grooves (3 mm wide)
SECTIONS: list[dict[str, Any]] = [
    {"kind": "stepped", "orientation": "axial", "start_mm": 20.0, "length_mm": 50.0},
    {"kind": "array", "orientation": "ring", "start_mm": 90.0, "length_mm": 13.0, "count": 2},
    {"kind": "array", "orientation": "ring", "start_mm": 120.0, "length_mm": 13.0, "count": 2},
]
SECTIONS[0].update(n_steps=4, step_depth_mm=1.0, step_width_mm=4.0)
SECTIONS[1].update(width_mm=3.0, depth_mm=1.0, pitch_mm=10.0)
SECTIONS[2].update(width_mm=3.0, depth_mm=2.0, pitch_mm=10.0)
REFERENCE_Z_MM = 80.0  # smooth bore between sections 1 and 2
STEPS_Z_MM = 45.0  # middle of section 1


def cylinder_scene(tilt_deg: float, stations: list[tuple[float, float]]) -> Scene:
    """The reduced cylinder at 1/4 scale (348×260, intrinsics scaled about the pixel
    centres), 0.4 mm sheet at 2.5 mW, 16 spp (as test_stripe_measure)."""
    d = scene_to_dict(with_image_scale(load_scene(PRESET), 0.25))  # 348x260
    d["name"] = f"mirror_tilt_{tilt_deg:g}"
    d["camera"].update(
        exposure_s=0.01,
        f_number=8.0,
    )
    d["laser"].update(thickness_mm=0.4, power_mw=2.5)
    d["render"].update(spp=16)
    d["part"].update(length_mm=150.0, sections=SECTIONS)
    d["probe"]["laser_mirror"]["tilt_error_deg"] = [tilt_deg, 0.0]
    d["trajectory"] = {"probe_poses": [{"z_mm": z, "roll_deg": r} for z, r in stations]}
    # no other deviation: the tilt is the one error this test follows (as-built, unknown
    # to the rig, whose nominal probe has none)
    d["tolerances"] = dict.fromkeys(d["tolerances"], 0.0)
    return scene_from_dict(d)


def sheet_z_mm(scene: Scene, depth_mm: float) -> float:
    """Probe-frame z where the true sheet (mirror tilt included) meets r = R + depth, θ = 0."""
    assert scene.probe is not None and scene.laser is not None
    wd = working_distance_mm(scene.probe, R)
    pl = sheet_planes_probe(scene.probe, scene.laser, wd)[0]
    return float((pl.d - pl.n[0] * (R + depth_mm)) / pl.n[2])


def stations(tilt_deg: float, with_steps: bool) -> list[tuple[float, float]]:
    """Reference, (steps at rolls −8°, 0°, +8°), then one station per ring groove with the
    stripe in the middle of the groove's floor window: the sheet must cross the mouth
    (r = R) before the groove's far edge g0 + w and reach the floor (r = R + d) after its
    near edge g0 (the wall shadows the rest), as scripts/make_presets.cylinder_stations for
    the nominal probe, but from the true sheet plane."""
    sc = cylinder_scene(tilt_deg, [(0.0, 0.0)])
    z_mouth = sheet_z_mm(sc, 0.0)
    out = [(REFERENCE_Z_MM - z_mouth, 0.0)]
    if with_steps:
        out += [(STEPS_Z_MM - z_mouth, r) for r in (-8.0, 0.0, 8.0)]
    for sec in SECTIONS[1:]:
        z_floor = sheet_z_mm(sc, sec["depth_mm"])
        for k in range(sec["count"]):
            g0 = sec["start_mm"] + k * sec["pitch_mm"]
            lo, hi = g0 - z_floor, g0 + sec["width_mm"] - z_mouth
            assert hi - lo > 0.5, "floor window too narrow for this tilt"
            out.append((round(0.5 * (lo + hi), 4), 0.0))
    return out


@pytest.fixture(scope="module")
def measured(tmp_path_factory: pytest.TempPathFactory, variant: str) -> dict[str, Any]:
    root = tmp_path_factory.mktemp("tilt")
    render_dataset(cylinder_scene(0.0, stations(0.0, True)), root / "nominal", variant=variant)
    render_dataset(
        cylinder_scene(TILT_DEG, stations(TILT_DEG, False)), root / "tilted", variant=variant
    )
    dn, dt = open_dataset(root / "nominal"), open_dataset(root / "tilted")
    camera = open_truth(root / "nominal").camera_model()
    tt = open_truth(root / "tilted")
    true_tilted = Plane.from_list(tt.frame(dt.frames[0])["laser"]["planes_cam"][0])
    # nominal frames through the rig's plane (exact: no tilt), tilted frames through their
    # own true plane (the last test); the others replace it
    fn, ft = G.stripe_frames_profiles(dn, camera), G.stripe_frames_profiles(dt, camera, true_tilted)
    run = calibrate_laser_dataset(fn, G.part_info(dn).part)
    cal = run.calibration
    assert isinstance(cal, G.LaserCalibration), getattr(cal, "reason", "")
    assert len(run.reference_frames) == 1 and len(run.step_frames) == 3
    # the operator: nominal relation and plane; the reference stripe re-taken on the smooth
    # bore with the probe as it is (the tilted probe's first frame)
    assert G.feature_at(G.part_features(dt), ft[0].z_mm, 0.0)["id"] == "bore"
    operator = dataclasses.replace(cal, v_ref_px=ft[0].v)
    view_nominal: ProbeView = fn[0].view
    noise = dn.noise_model
    feats = G.part_features(dn)
    grooves_n = [s for s in score_plateaus(fn, cal, feats, noise) if "groove" in s.feature]
    grooves_t = [s for s in score_plateaus(ft, operator, feats, noise) if "groove" in s.feature]
    # predictions from the exact sheet geometry (station-independent for constant depths)
    pred = {d: sheet_error_bias(view_nominal, ft[0].view, d) for d in (0.0, 1.0, 2.0)}
    return {
        "frames_t": ft,
        "operator": operator,
        "view_nominal": view_nominal,
        "grooves_n": grooves_n,
        "grooves_t": grooves_t,
        "pred": pred,
    }


def test_stations_put_the_tilted_stripe_on_every_floor(measured: dict[str, Any]) -> None:
    assert sorted(s.feature for s in measured["grooves_t"]) == [
        "s2.groove1",
        "s2.groove2",
        "s3.groove1",
        "s3.groove2",
    ]
    assert len(measured["grooves_n"]) == 4


def test_relative_method_bias_matches_prediction(measured: dict[str, Any]) -> None:
    pred = measured["pred"]
    noise_only = {s.feature: s.dev_relative_mm for s in measured["grooves_n"]}
    for s in measured["grooves_t"]:
        p = s.plateau
        b_pred, _ = pred[s.nominal_mm].at(np.arange(p.start, p.stop))
        # +13.3 µm per mm predicted; ±20 %: the noise-only error (same relation, nominal
        # frames) is ≤ 1.4 µm, i.e. ≤ 5 % of the 2 mm bias, and the relation's model error
        # (DEPTH_MODEL_FLOOR_MM = 5 µm) is not all common to the two frames
        assert b_pred / s.nominal_mm == pytest.approx(13.3e-3, rel=0.02)
        assert s.dev_relative_mm == pytest.approx(b_pred, rel=0.2), s.to_dict()
        # clearly above noise: ≥ 5x the noise-only error and outside the scoring tolerance
        assert abs(noise_only[s.feature]) < 0.2 * b_pred
        assert s.dev_relative_mm > s.tol_mm


def test_triangulation_with_nominal_plane_is_biased_as_predicted(
    measured: dict[str, Any],
) -> None:
    pred, ft = measured["pred"], measured["frames_t"]
    by_id = {f.frame["id"]: f for f in ft}
    plane = measured["view_nominal"].plane_cam
    ref = ft[0]
    ref_view = dataclasses.replace(ref.view, plane_cam=plane)
    for s in measured["grooves_t"]:
        f, p = by_id[s.frame], s.plateau
        cols = np.arange(p.start, p.stop)
        wrong = dataclasses.replace(f.view, plane_cam=plane)
        r, _, _ = G.cylindrical(G.triangulate_bore(wrong, np.stack([cols, f.v[cols]], 1)))
        r0, _, _ = G.cylindrical(G.triangulate_bore(ref_view, np.stack([cols, ref.v[cols]], 1)))
        floor, wall = float(np.median(r)) - R, float(np.median(r0)) - R
        _, b_floor = pred[s.nominal_mm].at(cols)
        _, b_wall = pred[0.0].at(cols)
        # the wall reads 1.7–1.8 mm deep (the trace moved 1.78 mm along the axis), the floor
        # deeper still: each within the plateau's noise tolerance of the prediction
        assert 1.65 < b_wall < 1.85
        assert wall == pytest.approx(b_wall, abs=s.tol_mm)
        assert floor - s.nominal_mm == pytest.approx(b_floor, abs=s.tol_mm)
        # the groove's depth (floor − wall, same columns): ≈ +60 µm per mm, within 20 %
        b_depth = b_floor - b_wall
        assert b_depth / s.nominal_mm == pytest.approx(60e-3, rel=0.05)
        assert floor - wall - s.nominal_mm == pytest.approx(b_depth, rel=0.2)


def test_triangulation_with_true_plane_is_unbiased(measured: dict[str, Any]) -> None:
    for s in measured["grooves_t"]:
        # the frames' own (true, tilted) light plane: within the noise tolerance
        assert abs(s.dev_triangulated_mm) <= s.tol_mm, s.to_dict()
