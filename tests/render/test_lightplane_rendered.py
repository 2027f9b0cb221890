"""Light plane from rendered step-target frames (seed 1 §3.3 Eq. 5, Table 2), end to end:
dots and stripe centres detected in the images, poses by PnP, plane by SVD, scored against
the analytic sheet plane of the probe (virtual camera frame) with tolerances tied to the
plane-fit bound σ̂²(JᵀJ)⁻¹; Table 2 measured on a view with a row posed in the plane and
scored against the predicted std (plane covariance + the measured dot-centre noise).

Scene: ``scenes/seed1_lightplane.toml`` at 1/2 scale (696×520, intrinsics scaled about the
pixel centres) with a 5 ms exposure: the preset's 35 µs gives light faces ≈ 2 DN and a
stripe ≈ 4 DN of 1023 (below the detector's noise floor; the chain fails with that reason).
At 5 ms the light faces read ≈ 55 DN and the stripe peak ≈ 450 DN (no clipping).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from boresim import cli
from boresim.calib import lightplane as LP
from boresim.dataset import open_dataset
from boresim.render.pipeline import render_dataset
from boresim.render.steptarget import sheet_plane_cam
from boresim.scene import Scene, load_scene, scene_from_dict, scene_to_dict

PRESET = Path(__file__).resolve().parents[2] / "scenes" / "seed1_lightplane.toml"
#: Tolerance on the plane errors, in units of the plane-fit bound (RMS angle, offset std).
#: The bound treats the control points as iid; a view's points share its pose error, which
#: the synthetic tests measured at ≈ 1.6× (docs/calibration.md); 3× leaves room for both.
BOUND_FACTOR = 3.0
#: Table 2 tolerance in predicted stds (linear propagation, table2_std_mm).
TABLE2_SIGMAS = 4.0


def small_lightplane_scene(scale: float = 0.5, exposure_s: float = 5e-3) -> Scene:
    """The preset at ``scale`` plus one Table-2 pose: target unrotated (rows along the
    image rows, parallel to the stripe), row 1 in the true sheet plane."""
    sc = load_scene(PRESET)
    cam = sc.camera
    d = scene_to_dict(sc)
    W, H = cam.image_size
    d["camera"].update(
        image_size=[round(W * scale), round(H * scale)],
        fx_px=cam.fx_px * scale,
        fy_px=cam.fy_px * scale,
        cx_px=(cam.cx_px + 0.5) * scale - 0.5,
        cy_px=(cam.cy_px + 0.5) * scale - 0.5,
        exposure_s=exposure_s,
    )
    plane, _ = sheet_plane_cam(sc)
    assert abs(plane.n[0]) < 1e-9  # the sheet contains the camera's x axis
    t = sc.target
    y1, z1 = t.step_depth_mm, -t.step_height_mm  # row 1 in the target frame
    ty = -y1  # row 1 on the optical axis row (camera y = 0)
    tz = (plane.d - plane.n[1] * (y1 + ty)) / plane.n[2] - z1
    x_mid = 0.5 * (t.n_points - 1) * t.point_spacing_mm
    table2_pose = {"rotation_deg": [0.0, 0.0, 0.0], "translation_mm": [-x_mid, ty, tz]}
    poses = d["trajectory"]["target_poses"]
    # The preset ends with this pose already; keep exactly one, last.
    poses[:] = [p for p in poses if p["rotation_deg"] != [0.0, 0.0, 0.0]] + [table2_pose]
    return scene_from_dict(d)


def test_light_plane_from_rendered_step_target(tmp_path: Path, variant: str) -> None:
    scene = small_lightplane_scene()
    render_dataset(scene, tmp_path / "ds", variant=variant)
    ds = open_dataset(tmp_path / "ds")
    r = LP.light_plane_dataset(ds)
    res = r["result"]
    assert isinstance(res, LP.LightPlaneResult), getattr(res, "reason", "")
    # 8 crossing views × 3 rows; the Table-2 view gives none (stripe along its row)
    assert len(res.fit.points) == 3 * len(scene.trajectory.target_poses[:-1])
    assert 0 < r["dot_rms_px"] < 0.2
    tr = r["truth"]
    assert tr["angle_bound_ratio"] <= BOUND_FACTOR, tr
    assert tr["offset_bound_ratio"] <= BOUND_FACTOR, tr
    t2 = r["table2"]
    assert t2["check_views"] == [r["views"][-1]]
    assert set(t2["distances"]) == set(LP.SEED1_TABLE2_MM)
    for k, v in t2["distances"].items():
        assert 0 < v["std_mm"] < 0.02, (k, v)
        assert abs(v["error_mm"]) <= TABLE2_SIGMAS * v["std_mm"], (k, v)

    out = tmp_path / "cal"
    assert cli.main(["calibrate", "laser", str(tmp_path / "ds"), "-o", str(out)]) == 0
    js = json.loads((out / "laser_calibration.json").read_text())["light_plane"]
    assert js["ok"] and np.allclose(js["plane_cam"], res.plane.as_list())
    assert set(js["table2"]["distances"]) == set(LP.SEED1_TABLE2_MM)


def test_light_plane_preset_exposure_fails_with_reason(tmp_path: Path, variant: str) -> None:
    """At the preset's photon budget the stripe is below the noise floor: a falsy failure
    naming the missing stripe, not a wrong plane (the issue's 1044 mrad came from noise
    specks taken as stripe centres when the noise estimate of a 0-DN background is 0)."""
    d = scene_to_dict(small_lightplane_scene(scale=0.25, exposure_s=3.5e-5))
    d["trajectory"]["target_poses"] = d["trajectory"]["target_poses"][:2]
    render_dataset(scene_from_dict(d), tmp_path / "ds", variant=variant)
    res = LP.light_plane_dataset(open_dataset(tmp_path / "ds"))["result"]
    assert not res and "stripe points" in res.reason
