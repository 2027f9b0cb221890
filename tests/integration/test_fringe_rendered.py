"""Fringe chain on rendered images: per-pose truth storage, analytic objects, plane RMS.

The rig is the trapezoid paper preset with the camera at 1/4 scale (intrinsics scaled, distortion
kept) and the projector at 400 mW, so that a white pattern reaches ≈ 45 % of full well
(the preset's 100 mW gives ≈ 12 %). Renders are x-axis only (three trapezoids + the six
Gray planes the decoder uses with T = 32 px): the plane is triangulated as camera ray ∩
projector column plane, exact for the undistorted projector.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from scipy import ndimage

from boresim.calib import fringe as F
from boresim.calib import projector as PJ
from boresim.geom import Cylinder, Plane, Sphere
from boresim.render.frames import FrameSpec
from boresim.render.fringe import (
    CylinderObject,
    FringeSource,
    SphereObject,
    object_truth,
    pattern_frames,
)
from boresim.render.noise import apply_sensor_noise
from boresim.scene import PatternSet, Pose, Scene, load_scene
from boresim.synth import fringe as SF
from boresim.workflows import projector as WP

PRESET = Path(__file__).resolve().parents[2] / "scenes" / "trapezoid_projector_camera.toml"
PERIOD = 32.0
POSE = Pose(rotation_deg=(-8.0, 12.0, 0.0), translation_mm=(10.0, 55.0, 430.0))


def quarter_scene(spp: int = 8) -> Scene:
    sc = load_scene(PRESET)
    c, s = sc.camera, 4
    cam = c.model_copy(
        update={
            "image_size": (c.image_size[0] // s, c.image_size[1] // s),
            "fx_px": c.fx_px / s,
            "fy_px": c.fy_px / s,
            "cx_px": (c.cx_px + 0.5) / s - 0.5,
            "cy_px": (c.cy_px + 0.5) / s - 0.5,
        }
    )
    assert sc.projector is not None
    proj = sc.projector.model_copy(
        update={
            "power_mw": 400.0,
            "patterns": [PatternSet(kind="trapezoidal", period_px=PERIOD), PatternSet(kind="gray")],
        }
    )
    return sc.model_copy(
        update={
            "camera": cam,
            "projector": proj,
            "trajectory": sc.trajectory.model_copy(update={"target_poses": [POSE]}),
            "render": sc.render.model_copy(update={"spp": spp}),
        }
    )


def render_x(
    scene: Scene, src: FringeSource, variant: str, rng: np.random.Generator
) -> tuple[list[F.FrameStack], dict[str, Any]]:
    """Trapezoid + used Gray planes along x of pose 0, with the preset's sensor noise."""
    assert scene.projector is not None
    use = F.gray_bits_for_period(PERIOD, 10)
    stacks = []
    for j, ps in enumerate(scene.projector.patterns):
        n = use if ps.kind == "gray" else 3
        frs = [f for f in pattern_frames(ps) if f["axis"] == "x"][:n]
        imgs: list[np.ndarray] = []
        for fr in frs:
            params = {"pose_index": 0, "set_index": j, "frame": fr, "render_seed": 11 + len(imgs)}
            out = src.render(scene, FrameSpec(f"t-{j}-{fr['index']}", "fringe", params), variant)
            img = apply_sensor_noise(out.photons, scene.camera.sensor, scene.camera.exposure_s, rng)
            imgs.append(img.astype(np.float64))
        spec = F.PatternSpec(ps.kind, "x", PERIOD, n_bits=10)
        stacks.append(F.FrameStack(spec, np.stack(imgs)))
    return stacks, src.truth(scene, POSE.matrix())


def trapezoid_sigma_px(images: np.ndarray, gain: float, read_e: float) -> np.ndarray:
    """Per-pixel σ of the trapezoid decode (DMD px) from the EMVA noise of the three images.

    u = (T/6)(2N ± r), r = (I_mid − I_min)/(I_max − I_min) ⇒ σ_u = (T/6)·σ_r,
    σ_r² = [σ²(I_mid) + r²σ²(I_max) + (1 − r)²σ²(I_min)]/(I_max − I_min)², σ²(I) = K·I +
    (K·σ_read)² + 1/12 (shot, read, quantisation; black level 0 in the preset).
    """
    imax, imin = images.max(0), images.min(0)
    imid = images.sum(0) - imax - imin
    d = np.maximum(imax - imin, 1.0)
    r = (imid - imin) / d

    def var(x: np.ndarray) -> np.ndarray:
        return gain * np.maximum(x, 0.0) + (gain * read_e) ** 2 + 1.0 / 12.0

    vr = (var(imid) + r**2 * var(imax) + (1 - r) ** 2 * var(imin)) / d**2
    return np.asarray(PERIOD / 6.0 * np.sqrt(vr))


def test_truth_written_once_per_pose(tmp_path: Path, variant: str) -> None:
    from boresim.render.pipeline import render_dataset

    sc = quarter_scene(spp=1)
    assert sc.projector is not None
    sets = [PatternSet(kind="trapezoidal", axis="x"), PatternSet(kind="white")]
    sc = sc.model_copy(update={"projector": sc.projector.model_copy(update={"patterns": sets})})
    render_dataset(sc, tmp_path / "ds", sources=[FringeSource()], variant=variant)
    from boresim.dataset import open_dataset
    from boresim.evaluate.truth import open_truth

    ds = open_dataset(tmp_path / "ds")
    truth = open_truth(tmp_path / "ds")
    frames = list(ds.of_kind("fringe"))
    assert len(frames) == 4
    first = frames[0]["id"]
    assert all("truth_frame" not in f for f in frames)  # truth metadata stays in truth/
    assert all(truth.frame(f)["truth_frame"] == first for f in frames)
    assert set(truth.arrays(frames[0])) == {"proj_uv", "position_cam_mm", "mask"}
    assert truth.arrays(frames[0])["mask"].shape == (241, 324)
    assert all(truth.arrays(f) == {} for f in frames[1:])
    poses = WP.load_fringe_poses(tmp_path / "ds")
    assert poses[0].frame_ids == [f["id"] for f in frames]
    assert poses[0].white is not None and len(poses[0].stacks) == 1


def test_object_truth_matches_calib_surfaces() -> None:
    """The renderer's sphere/cylinder truth equals calib.fringe's independent surfaces."""
    sc = quarter_scene()
    assert sc.projector is not None
    T = POSE.matrix()
    c = tuple(float(v) for v in T[:3, 3])
    cam, proj = sc.camera.model(), sc.projector.model()
    for obj, surf in (
        (SphereObject((0.0, 0.0, 0.0), 50.0), Sphere(c, 50.0)),  # type: ignore[arg-type]
        (
            CylinderObject((0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 40.0, 60.0),
            Cylinder(c, tuple(T[:3, 1]), 40.0, 60.0),  # type: ignore[arg-type]
        ),
    ):
        mine = object_truth(cam, sc.projector, T, obj)
        uv, _pts, mask, _ = SF.surface_truth(cam, proj, sc.projector.T_cam_proj.matrix(), surf)
        assert mine["mask"].sum() > 5000
        assert (mine["mask"] != mask).sum() <= 0.002 * mask.sum()  # grazing-rim ties only
        both = mine["mask"] & mask
        assert np.nanmax(np.abs(mine["proj_uv"][both] - uv[both])) < 1e-6
        assert np.abs(surf.distance(mine["position_cam_mm"][both])).max() < 1e-9


def test_rendered_plane_rms_from_phase_noise(variant: str) -> None:
    """Plane RMS = the decode noise propagated through the triangulation, within 25 %.

    σ_u is predicted per pixel from the EMVA noise of the rendered images; the decode error
    against the analytic proj_uv must match it (render noise at 8 spp adds a little: 0.8–1.4×),
    and the plane's RMS distance must match √mean((∂dist/∂u_p · σ_u)²), the predicted σ_u
    propagated through the same triangulation (same band).
    """
    sc = quarter_scene(spp=8)
    assert sc.projector is not None
    stacks, truth = render_x(sc, FringeSource(), variant, np.random.default_rng(3))
    ax = F.decode_axis(stacks, "x", 1024.0)
    assert isinstance(ax, F.AxisMap), ax
    m = ax.mask & ndimage.binary_erosion(truth["mask"], iterations=3)
    assert m.sum() > 0.9 * ndimage.binary_erosion(truth["mask"], iterations=3).sum()
    e = ax.coord[m] - truth["proj_uv"][..., 0][m]
    s = sc.camera.sensor
    sig = trapezoid_sigma_px(stacks[0].images, s.gain_dn_per_e, s.read_noise_e)[m]
    meas, pred = float(np.sqrt(np.mean(e**2))), float(np.sqrt(np.mean(sig**2)))
    assert 0.8 < meas / pred < 1.4, (meas, pred)
    assert np.abs(e).max() < 10 * meas  # no unwrapping error survives

    cam, proj, T_cp = sc.camera.model(), sc.projector.model(), sc.projector.T_cam_proj.matrix()
    vv, uu = np.nonzero(m)
    q = np.stack([uu, vv], 1).astype(np.float64)
    plane = Plane.from_pose(POSE.matrix())
    P = PJ.triangulate_column(cam, proj, T_cp, q, ax.coord[m])
    d = plane.distance(P)
    rms_um = 1000 * float(np.sqrt(np.mean(d**2)))
    u_t = truth["proj_uv"][..., 0][m]
    dd = plane.distance(PJ.triangulate_column(cam, proj, T_cp, q, u_t + 0.5)) - plane.distance(
        PJ.triangulate_column(cam, proj, T_cp, q, u_t - 0.5)
    )
    pred_um = 1000 * float(np.sqrt(np.mean((dd * sig) ** 2)))
    assert 0.8 < rms_um / pred_um < 1.4, (rms_um, pred_um)
    assert rms_um < 200.0
