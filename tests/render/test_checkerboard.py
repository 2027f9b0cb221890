"""Rendered checkerboards agree with the analytic projection of the board (docs/rendering.md)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from render_helpers import board_poses, checkerboard_scene, distorted_camera

from boresim.render.checkerboard import (
    CheckerboardSource,
    TargetNotVisibleError,
    board_meshes,
    checkerboard_truth,
    object_points_mm,
)
from boresim.render.frames import FrameSpec
from boresim.render.noise import apply_sensor_noise
from boresim.scene import Checkerboard, Pose, RenderSettings, Scene, Trajectory

# Detector settings: the rendered print has box-filtered (pixel-integrated) edges and no lens
# blur; cornerSubPix's Sobel gradients on such sharp edges carry a sub-pixel-phase error of
# ≈0.085 px RMS (measured, noise-free). A Gaussian pre-blur of σ = 1.5 px and an 11×11 half
# window bring the detector's own error to ≈0.035 px RMS, see docs/rendering.md.
BLUR_PX = 1.5
HALF_WIN = 11
CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-5)


def detect(img: np.ndarray, inner: tuple[int, int]) -> np.ndarray | None:
    f = img.astype(np.float32)
    f = (f - f.min()) / max(float(np.ptp(f)), 1.0)
    ok, c = cv2.findChessboardCorners((f * 255).astype(np.uint8), inner)
    if not ok:
        return None
    blurred = cv2.GaussianBlur(f, (0, 0), BLUR_PX)
    c = cv2.cornerSubPix(blurred, c, (HALF_WIN, HALF_WIN), (-1, -1), CRITERIA)
    return c.reshape(-1, 2).astype(np.float64)


def match_order(c: np.ndarray, truth: np.ndarray) -> np.ndarray:
    # findChessboardCorners may start from either end of the grid
    return c if np.linalg.norm(c[0] - truth[0]) < np.linalg.norm(c[0] - truth[-1]) else c[::-1]


@pytest.fixture(scope="module")
def rendered_set(variant):
    scene = checkerboard_scene(n_poses=10, size=(640, 480), spp=36)
    src = CheckerboardSource()
    frames = []
    for k, spec in enumerate(src.specs(scene)):
        spec.params["render_seed"] = 100 + k
        frames.append(src.render(scene, spec, variant))
    return scene, src, frames


def test_detected_corners_match_analytic_projection(rendered_set):
    """≥ 10 poses, distorted camera with fx ≠ fy, skew and tangential terms, high SNR."""
    scene, _, frames = rendered_set
    cam = scene.camera
    assert cam.fx_px != cam.fy_px and cam.skew_px != 0 and cam.dist[2] != 0
    rng = np.random.default_rng(11)
    errs = []
    for f in frames:
        assert f.truth["visible"].all()
        # high SNR: the light squares near 70 % of full well (SNR ≈ 100)
        assert (
            0.5
            < np.percentile(f.photons, 99) * cam.sensor.quantum_efficiency / cam.sensor.full_well_e
            < 0.9
        )
        img = apply_sensor_noise(f.photons, cam.sensor, cam.exposure_s, rng)
        c = detect(img, scene.target.inner_corners)
        assert c is not None
        errs.append(match_order(c, f.truth["corners_px"]) - f.truth["corners_px"])
    e = np.concatenate(errs)
    bias = np.linalg.norm(e.mean(axis=0))
    rms = np.sqrt(np.mean(np.sum(e**2, axis=1)))
    print(
        f"corner bias {bias:.4f} px, RMS {rms:.4f} px, mean |e| "
        f"{np.mean(np.linalg.norm(e, axis=1)):.4f} px over {len(e)} corners"
    )
    assert bias <= 0.02, f"mean bias {bias:.4f} px"
    assert rms <= 0.05, f"RMS {rms:.4f} px"


def _reference_patch(scene, T_cam_target, u0, v0, size, n_sub, src):
    """Analytic (numpy) radiance of a pixel patch: n_sub² regular samples per pixel through
    CameraModel.rays, intersected with the board plane and classified by square."""
    model = scene.camera.model()
    board = scene.target
    off = (np.arange(n_sub) + 0.5) / n_sub - 0.5
    us = u0 + np.arange(size)[:, None] + off[None, :]
    vs = v0 + np.arange(size)[:, None] + off[None, :]
    U, V = np.meshgrid(us.ravel(), vs.ravel())
    d = model.rays(np.stack([U.ravel(), V.ravel()], axis=1))
    R, t = T_cam_target[:3, :3], T_cam_target[:3, 3]
    n = R[:, 2]
    lam = (n @ t) / (d @ n)
    X = (lam[:, None] * d - t) @ R  # target frame
    s = board.square_mm
    i = np.floor(X[:, 0] / s).astype(int) + 1
    j = np.floor(X[:, 1] / s).astype(int) + 1
    dark = (
        ((i + j) % 2 == 0) & (i >= 0) & (i < board.squares[0]) & (j >= 0) & (j < board.squares[1])
    )
    rho = np.where(dark, src.reflectance_dark, src.reflectance_light)
    L = (rho * src.light(scene)[0]).reshape(size, n_sub, size, n_sub)
    return L.mean(axis=(1, 3))


def test_render_matches_analytic_image_at_corners(rendered_set, variant):
    """Detector-independent check: the rendered radiance around corners agrees with an
    analytic supersampled image, and the same detector finds the same corners in both."""
    import mitsuba as mi

    scene, src, frames = rendered_set
    shifts, diffs, scale = [], [], []
    size, n_sub = 31, 16
    for k in (0, 5):
        spec = FrameSpec(
            id="x", kind="checkerboard", params={"pose_index": k, "render_seed": 100 + k}
        )
        L = np.array(
            mi.render(mi.load_dict(src.scene_dict(scene, spec, mi)), spp=scene.render.spp),
            dtype=np.float64,
        )[..., 0]
        truth = frames[k].truth["corners_px"]
        for q in truth[::4]:
            u0, v0 = round(q[0]) - size // 2, round(q[1]) - size // 2
            ref = _reference_patch(scene, frames[k].truth["T_cam_target"], u0, v0, size, n_sub, src)
            ren = L[v0 : v0 + size, u0 : u0 + size]
            diffs.append(ren - ref)
            scale.append(np.ptp(ref))
            c0 = np.array([[[size // 2, size // 2]]], dtype=np.float32)
            got = []
            for img in (ren, ref):
                b = cv2.GaussianBlur(img.astype(np.float32), (0, 0), BLUR_PX)
                got.append(cv2.cornerSubPix(b, c0.copy(), (9, 9), (-1, -1), CRITERIA)[0, 0])
            shifts.append(got[0] - got[1])
    d = np.concatenate([x.ravel() for x in diffs]) / np.mean(scale)
    shifts_a = np.asarray(shifts)
    edge = d[np.abs(d) > 1e-6]  # pixels an edge crosses (elsewhere the render is exact)
    assert abs(d.mean()) < 1e-3  # no bias in the rendered radiance
    assert edge.std() < 0.03  # anti-aliasing noise at 36 spp, fraction of the contrast
    # the renderer's own share of the corner error (same detector, same start on both)
    assert np.sqrt(np.mean(np.sum(shifts_a**2, axis=1))) < 0.02
    assert np.linalg.norm(shifts_a.mean(axis=0)) < 0.005


def test_corner_truth_conventions():
    """Inner corner 0 is the bottom-right corner of square (0, 0), which is dark."""
    board = Checkerboard(squares=(5, 4), square_mm=10.0, border_mm=5.0)
    obj = object_points_mm(board)
    assert obj.shape == (12, 3) and np.allclose(obj[0], 0) and np.allclose(obj[1], [10, 0, 0])
    meshes = board_meshes(board)
    Vd, Fd = meshes["target_dark"]
    first = Vd[Fd[0]]
    assert np.allclose(first.max(axis=0)[:2], [0.0, 0.0])  # square (0, 0) ends at corner 0

    # light + dark areas tile the board face exactly
    def area(V, F):
        return 0.5 * np.abs(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])[:, 2]).sum()

    total = area(*meshes["target_light"]) + area(Vd, Fd)
    assert total == pytest.approx((5 * 10 + 10) * (4 * 10 + 10))


def test_out_of_view_target_is_an_error():
    scene = checkerboard_scene(n_poses=2)
    behind = Pose(rotation_deg=(0, 0, 0), translation_mm=(0, 0, -300))
    aside = Pose(rotation_deg=(0, 0, 0), translation_mm=(5000, 0, 300))
    for bad, word in ((behind, "behind the camera"), (aside, "no corner")):
        s = scene.model_copy(deep=True)
        s.trajectory = Trajectory(target_poses=[*board_poses(1), bad])
        with pytest.raises(TargetNotVisibleError, match=rf"target_poses\.1: .*{word}"):
            CheckerboardSource().specs(s)


def test_out_of_view_target_flagged(variant):
    scene = checkerboard_scene(n_poses=1)
    scene.trajectory = Trajectory(target_poses=[Pose(translation_mm=(5000.0, 0.0, 300.0))])
    src = CheckerboardSource(on_out_of_view="flag")
    (spec,) = src.specs(scene)
    f = src.render(scene, spec, variant)
    assert f.meta["target_in_view"] is False and f.meta["corners_visible"] == 0
    assert not f.truth["visible"].any()


def test_partially_visible_corners_flagged():
    cam = distorted_camera((320, 240))
    board = Checkerboard(squares=(9, 7), square_mm=15.0, border_mm=15.0)
    T = Pose(translation_mm=(100.0, -40.0, 330.0)).matrix()  # the right part leaves the image
    t = checkerboard_truth(board, cam.model(), T)
    q, vis = t["corners_px"], t["visible"]
    assert 0 < vis.sum() < len(vis)
    inside = (q[:, 0] > -0.5) & (q[:, 0] < 319.5) & (q[:, 1] > -0.5) & (q[:, 1] < 239.5)
    assert np.array_equal(vis, inside)


def test_geometry_meshes_are_used(variant):
    """A Geometry's target_light/target_dark meshes (target frame) render like the built-in."""
    import trimesh

    scene = checkerboard_scene(n_poses=1, spp=4)
    meshes = {
        k: trimesh.Trimesh(V, F, process=False) for k, (V, F) in board_meshes(scene.target).items()
    }

    class Geo:
        pass

    geo = Geo()
    geo.meshes = meshes  # type: ignore[attr-defined]
    (spec,) = CheckerboardSource().specs(scene)
    spec.params["render_seed"] = 1
    a = CheckerboardSource().render(scene, spec, variant).photons
    b = CheckerboardSource(geometry=geo).render(scene, spec, variant).photons
    assert np.allclose(a, b, rtol=1e-5, atol=1e-3)
    # and swapping the materials shows it really read them
    geo.meshes = {"target_light": meshes["target_dark"], "target_dark": meshes["target_light"]}  # type: ignore[attr-defined]
    c = CheckerboardSource(geometry=geo).render(scene, spec, variant).photons
    assert not np.allclose(a, c)


def test_photons_scale_with_exposure(variant):
    scene = checkerboard_scene(n_poses=1, spp=4)
    (spec,) = CheckerboardSource().specs(scene)
    spec.params["render_seed"] = 1
    a = CheckerboardSource().render(scene, spec, variant).photons
    spec.params["exposure_s"] = scene.camera.exposure_s / 4
    b = CheckerboardSource().render(scene, spec, variant).photons
    assert np.allclose(b, a / 4, rtol=1e-5)
    s2 = Scene(**{**scene.model_dump(), "render": RenderSettings(spp=4)})
    assert s2.render.spp == 4


def test_edge_pass_matches_single_pass_and_mask_is_complete(variant):
    """Two-pass render (few samples, then edge pixels at edge_spp) agrees with a one-pass
    render; every pixel a board edge touches is in the analytic edge mask."""
    from boresim.render.checkerboard import edge_pixel_mask

    scene = checkerboard_scene(n_poses=1, spp=64)
    (spec,) = CheckerboardSource().specs(scene)
    spec.params["render_seed"] = 3
    one = CheckerboardSource(edge_spp=None)
    ref = one.render(scene, spec, variant)
    T = scene.trajectory.target_poses[0].matrix()
    mask = edge_pixel_mask(scene.target, scene.camera.model(), T)
    impure = ~one._pure(
        scene, np.array(np.asarray(_radiance_of(one, scene, spec, variant)), dtype=np.float64)
    )
    assert impure.any() and not (impure & ~mask).any()
    spec.params["spp"] = 1
    two = CheckerboardSource(edge_spp=256).render(scene, spec, variant)
    assert two.meta["edge_pixels"] >= mask.sum() and two.meta["edge_spp"] == 256
    off = ~mask
    assert np.allclose(two.photons[off], ref.photons[off], rtol=1e-5)
    contrast = float(ref.photons.max())
    diff = (two.photons[mask] - ref.photons[mask]) / contrast
    assert abs(diff.mean()) < 2e-3 and diff.std() < 0.03


def _radiance_of(src, scene, spec, variant):
    import mitsuba as mi

    from boresim.render.variant import set_variant

    set_variant(variant)
    img = np.array(mi.render(mi.load_dict(src.scene_dict(scene, spec, mi)), spp=64))
    return img.mean(axis=-1) if img.ndim == 3 else img


def test_f_number_and_lighting_set_the_photon_budget(variant):
    """Weak light is fewer photons: f/16 gives 1/4 of f/8; half the radiance, half."""
    from boresim.scene import Lighting

    scene = checkerboard_scene(n_poses=1, spp=1)
    (spec,) = CheckerboardSource(edge_spp=None).specs(scene)
    spec.params["render_seed"] = 1
    src = CheckerboardSource(edge_spp=None)
    a = src.render(scene, spec, variant).photons
    cam16 = scene.camera.model_copy(update={"f_number": 16.0})
    b = src.render(scene.model_copy(update={"camera": cam16}), spec, variant).photons
    assert np.allclose(b, a / 4, rtol=1e-5)
    dim = scene.model_copy(update={"lighting": Lighting(radiance_w_m2_sr=2.5)})
    c = src.render(dim, spec, variant)
    assert np.allclose(c.photons, a / 2, rtol=1e-5)
    assert c.meta["light"]["radiance_w_m2_sr"] == 2.5
    with pytest.raises(ValueError):
        scene.camera.model_copy().__class__(**{**scene.camera.model_dump(), "f_number": 0.0})
