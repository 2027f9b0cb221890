"""The laser-stripe chain end to end on rendered frames of the Shao 2018 cylinder: the
depth–displacement relation calibrated on the stepped grooves, then the depths of the
1 mm and 2 mm groove arrays by the relative method and by triangulation, scored against
the as-built features with the noise-derived tolerance (docs/calibration.md). The rig is
ideal (as built = nominal) and the camera the true one: what is left is the algorithm's
own error, within the noise. The realistic rig's chain is tests/integration/test_chain.py."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from boresim.calib import laser as G
from boresim.calib.laser import tolerances as tol
from boresim.calib.measure.cylinder import score_plateaus
from boresim.dataset import open_dataset
from boresim.evaluate.truth import open_truth
from boresim.render.pipeline import render_dataset
from boresim.scene import Scene, load_scene, scene_from_dict, scene_to_dict, with_image_scale
from boresim.workflows.laser import calibrate_laser_dataset

PRESET = Path(__file__).resolve().parents[2] / "scenes" / "shao2018_cylinder.toml"


def small_cylinder_scene(stations: list[tuple[float, float]], spp: int = 16) -> Scene:
    """shao2018_cylinder at 1/4 scale (348×260, intrinsics scaled about the pixel centres),
    a 0.4 mm sheet (σ ≈ 1 px here) at 2.5 mW (peak ≈ 75 % of full scale, no clipping)."""
    d = scene_to_dict(with_image_scale(load_scene(PRESET), 0.25))  # 348x260
    d["name"] = "shao2018_cylinder_small"
    d["camera"].update(
        # the photon level this test was sized for (the preset itself uses 35 µs at f/11)
        exposure_s=0.01,
        f_number=8.0,
    )
    d["laser"].update(thickness_mm=0.4, power_mw=2.5)
    d["render"].update(spp=spp)
    d["trajectory"] = {"probe_poses": [{"z_mm": z, "roll_deg": r} for z, r in stations]}
    d["tolerances"] = dict.fromkeys(d["tolerances"], 0.0)
    return scene_from_dict(d)


#: smooth bore (reference) | stepped section 1 at three rolls | 1 mm groove | 2 mm groove.
#: The sheet meets the nominal wall 30 mm ahead of the probe; a groove floor of depth d is
#: lit where the sheet enters the groove at least d before its far edge, so the stations
#: put the sheet 1 mm (d = 1) and 0.5 mm (d = 2) inside the groove's +z edge.
STATIONS = [(50.0, 0.0), (20.0, -8.0), (20.0, 0.0), (20.0, 8.0), (132.0, 0.0), (202.5, 0.0)]


def test_groove_depths_on_rendered_cylinder(tmp_path: Path, variant: str) -> None:
    scene = small_cylinder_scene(STATIONS)
    render_dataset(scene, tmp_path / "ds", variant=variant)
    ds = open_dataset(tmp_path / "ds")
    camera = open_truth(tmp_path / "ds").camera_model()
    frames = G.stripe_frames_profiles(ds, camera)  # the rig's plane: exact on the ideal rig
    assert len(frames) == len(STATIONS)
    run = calibrate_laser_dataset(frames, G.part_info(ds).part)
    cal = run.calibration
    assert isinstance(cal, G.LaserCalibration), getattr(cal, "reason", "")
    assert len(run.reference_frames) == 1 and len(run.step_frames) == 3
    assert cal.relation.residual_mm < tol.DEPTH_MODEL_FLOOR_MM
    scores = score_plateaus(frames, cal, G.part_features(ds), ds.noise_model)
    grooves = {s.feature: s for s in scores if "groove" in s.feature}
    assert "s3.groove1" in grooves and "s4.groove1" in grooves, sorted(grooves)
    for s in grooves.values():
        # the noise floor is well below the model floor at this photon budget
        assert 0 < s.sigma_h_mm < tol.DEPTH_MODEL_FLOOR_MM
        assert abs(s.dev_relative_mm) <= s.tol_mm, s.to_dict()
        assert abs(s.dev_triangulated_mm) <= s.tol_mm, s.to_dict()
    # every plateau (steps, lands, bore) is matched to the CAD table and within tolerance
    for s in scores:
        assert abs(s.dev_triangulated_mm) <= s.tol_mm, s.to_dict()
        assert np.isfinite(s.dev_relative_mm) and abs(s.dev_relative_mm) <= s.tol_mm

    # The same chain through the CLI: calibrate laser, then measure with that calibration.
    import json

    from boresim import cli

    cam_json = tmp_path / "camera.json"
    block = {"ok": True, "image_size": list(camera.image_size), "K": camera.K.tolist()}
    cam_json.write_text(json.dumps({"camera": {**block, "dist": camera.dist.tolist()}}))
    ds_arg, laser, out = str(tmp_path / "ds"), tmp_path / "laser.json", tmp_path / "measure"
    argv = ["calibrate", "laser", ds_arg, "--camera", str(cam_json), "-o", str(laser)]
    assert cli.main(argv) == 0
    argv = ["measure", ds_arg, "--camera", str(cam_json), "--laser", str(laser), "-o", str(out)]
    assert cli.main(argv) == 0
    js = json.loads((out / "measure.json").read_text())
    assert (out / "surface.ply").stat().st_size > 0 and (out / "measure.png").exists()
    tol_by_frame = {(p["frame"], p["feature"]): p["tol_mm"] for p in js["plateaus"]}
    score = json.loads((out / "measure.score.json").read_text())
    grooves = [p for p in score["plateaus"] if "groove" in p["feature"]]
    assert grooves
    for p in grooves:
        t = tol_by_frame[(p["frame"], p["feature"])]
        assert abs(p["err_relative_mm"]) <= t and abs(p["err_triangulated_mm"]) <= t, p
