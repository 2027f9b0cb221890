"""Light plane from rendered step-target frames (Shao 2018 §3.3 Eq. 5, Table 2), end to end:
dots (found from the image alone) and stripe centres detected in the images, poses by PnP,
plane by SVD, scored against the as-built sheet plane of the probe (virtual camera frame)
with tolerances tied to the plane-fit bound σ̂²(JᵀJ)⁻¹; Table 2 measured on the view with row
1 posed in the sheet and scored against the predicted std (plane covariance + dot noise).

Scene: ``scenes/shao2018_lightplane.toml`` (the realistic rig: tilted mirrors, machined step
heights) at 1/2 scale (696×520). The light plane is calibrated with the *true* camera here
(the algorithm's own error); the chain with a calibrated camera is tests/integration/test_chain.py.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from boresim import cli
from boresim.calib import laser as LP
from boresim.dataset import open_dataset
from boresim.evaluate.laser import score_light_plane
from boresim.evaluate.truth import open_truth
from boresim.render.pipeline import render_dataset
from boresim.scene import load_scene, scene_from_dict, scene_to_dict, with_image_scale

PRESET = Path(__file__).resolve().parents[2] / "scenes" / "shao2018_lightplane.toml"
#: Tolerance on the plane errors, in units of the plane-fit bound (RMS angle, offset std).
#: The bound treats the control points as iid; a view's points share its pose error, which
#: the synthetic tests measured at ≈ 1.6× (docs/calibration.md); 3× leaves room for both.
BOUND_FACTOR = 3.0
#: Table 2 tolerance in predicted stds (linear propagation, table2_std_mm).
TABLE2_SIGMAS = 4.0


def _true_camera_file(root: Path, out: Path) -> Path:
    """A camera file holding the dataset's true camera (tests only: the algorithm's limit)."""
    cam = open_truth(root).camera_model()
    block = {"ok": True, "image_size": list(cam.image_size), "K": cam.K.tolist()}
    out.write_text(json.dumps({"camera": {**block, "dist": cam.dist.tolist()}}))
    return out


def test_light_plane_from_rendered_step_target(tmp_path: Path, variant: str) -> None:
    scene = with_image_scale(load_scene(PRESET), 0.5)
    render_dataset(scene, tmp_path / "ds", variant=variant)
    ds = open_dataset(tmp_path / "ds")
    truth = open_truth(tmp_path / "ds")
    r = LP.light_plane_dataset(ds, truth.camera_model())
    res = r.result
    assert isinstance(res, LP.LightPlaneResult), getattr(res, "reason", "")
    # 8 crossing views × 3 rows; the Table-2 view gives none (stripe along its row)
    assert len(res.fit.points) == 3 * (len(scene.trajectory.target_poses) - 1)
    block = {**res.to_dict(), "dots_px": r.dots, "table2": r.table2}
    sc = score_light_plane(block, truth)
    assert 0 < sc["dot_rms_px"] < 0.2
    assert sc["angle_bound_ratio"] <= BOUND_FACTOR, sc
    assert sc["offset_bound_ratio"] <= BOUND_FACTOR, sc
    t2 = r.table2
    assert t2["check_views"] == [r.views[-1]]
    assert set(t2["distances"]) == set(LP.SHAO2018_TABLE2_MM)
    for k, v in t2["distances"].items():
        assert 0 < v["std_mm"] < 0.02, (k, v)
        assert abs(v["error_mm"]) <= TABLE2_SIGMAS * v["std_mm"], (k, v)

    cam = _true_camera_file(tmp_path / "ds", tmp_path / "camera.json")
    out = tmp_path / "laser.json"
    argv = ["calibrate", "laser", str(tmp_path / "ds"), "--camera", str(cam), "-o", str(out)]
    assert cli.main(argv) == 0
    js = json.loads(out.read_text())["light_plane"]
    assert js["ok"] and np.allclose(js["plane_cam"], res.plane.as_list())
    assert set(js["table2"]["distances"]) == set(LP.SHAO2018_TABLE2_MM)
    score = json.loads((tmp_path / "laser.score.json").read_text())["light_plane"]
    assert score["angle_error_mrad"] == sc["angle_error_mrad"]


def test_light_plane_preset_exposure_fails_with_reason(tmp_path: Path, variant: str) -> None:
    """At the preset's photon budget the stripe is below the noise floor: a falsy failure
    naming the missing stripe, not a wrong plane (the issue's 1044 mrad came from noise
    specks taken as stripe centres when the noise estimate of a 0-DN background is 0)."""
    d = scene_to_dict(with_image_scale(load_scene(PRESET), 0.25))
    d["camera"]["exposure_s"] = 3.5e-5
    d["trajectory"]["target_poses"] = d["trajectory"]["target_poses"][:2]
    render_dataset(scene_from_dict(d), tmp_path / "ds", variant=variant)
    cam = open_truth(tmp_path / "ds").camera_model()
    res = LP.light_plane_dataset(open_dataset(tmp_path / "ds"), cam).result
    assert not res and ("stripe points" in res.reason or "views" in res.reason), res.reason
    # through the CLI: exit 1, and an earlier LASER.json is not replaced by the failure
    laser = tmp_path / "laser.json"
    laser.write_text('{"kind": "laser_calibration", "earlier": true}\n')
    cam_file = _true_camera_file(tmp_path / "ds", tmp_path / "camera.json")
    argv = ["calibrate", "laser", str(tmp_path / "ds"), "--camera", str(cam_file)]
    assert cli.main([*argv, "-o", str(laser)]) == 1
    assert json.loads(laser.read_text())["earlier"] is True
    failed = json.loads((tmp_path / "laser.failed.json").read_text())
    assert failed["light_plane"]["ok"] is False and failed["light_plane"]["reason"]
