"""Projector calibration, stereo and triangulation against exact synthetic truth.

Set-up: the trapezoid paper camera at 1/4 scale, a 1024×768 DMD, eight board poses of the
trapezoid paper preset; fringe images of the board (printed squares modulate the albedo) with the
preset's sensor noise, decoded by trapezoid + Gray code.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from boresim.calib import fringe as F
from boresim.calib import projector as PJ
from boresim.calib.camera.observations import Observations, board_points
from boresim.calib.camera.result import CalibrationResult
from boresim.camera import CameraModel
from boresim.evaluate import projector as EP
from boresim.geom import Cylinder, Plane, Sphere
from boresim.synth import fringe as SF
from boresim.synth import projector as SP
from boresim.transforms import apply, invert

CAM, PROJ, T_CP = SP.trapezoid_rig(4)
BOARD = (8, 6)
SQUARE = 15.0
N_VIEWS = 8
SPECS = [
    F.PatternSpec("trapezoidal", "x", 32.0),
    F.PatternSpec("trapezoidal", "y", 32.0),
    F.PatternSpec("gray", "x", n_bits=10),
    F.PatternSpec("gray", "y", n_bits=10),
]
SENSOR = {"signal_dn": 800.0, "offset_dn": 20.0, "noise_dn": 0.7, "gain_dn_per_e": 0.1}
#: corner detection noise per axis at this scale (cornerSubPix on rendered boards, px)
CORNER_SIGMA_PX = 0.05


@dataclass
class Views:
    obs: Observations
    corrs: dict[str, F.Correspondence]
    proj_true: list[np.ndarray]
    syn: list[SF.SyntheticFringe]


def _views(noise: bool, seed: int) -> Views:
    rng = np.random.default_rng(seed)
    X = board_points(BOARD, SQUARE)
    objs, imgs, ids, truth, syns = [], [], [], [], []
    corrs: dict[str, F.Correspondence] = {}
    sensor = SENSOR if noise else {**SENSOR, "noise_dn": 0.0, "gain_dn_per_e": 0.0}
    for i in range(N_VIEWS):
        T = SP.trapezoid_board_pose(i)
        syn = SF.synthesize_fringe(
            CAM,
            PROJ,
            T_CP,
            Plane.from_pose(T),
            SPECS,
            rng,
            albedo=SF.checker_albedo(T, SQUARE),
            **sensor,
        )
        c = F.decode_correspondence(syn.stacks, PROJ.image_size, white=syn.white, black=syn.black)
        assert isinstance(c, F.Correspondence)
        q = CAM.project(apply(T, X))
        if noise:
            q = q + CORNER_SIGMA_PX * rng.standard_normal(q.shape)
        vid = f"view{i:02d}"
        corrs[vid] = c
        objs.append(X)
        imgs.append(q)
        ids.append(vid)
        truth.append(PROJ.project(apply(invert(T_CP), apply(T, X))))
        syns.append(syn)
    return Views(Observations(CAM.image_size, objs, imgs, ids), corrs, truth, syns)


@pytest.fixture(scope="module")
def noisy() -> Views:
    return _views(True, 11)


@pytest.fixture(scope="module")
def clean() -> Views:
    return _views(False, 12)


def test_homography_transfer_beats_bilinear(noisy: Views) -> None:
    """With exact camera corners, the transfer error is the decode's alone: the window
    homography averages it away, bilinear interpolation keeps four pixels' worth."""
    X = board_points(BOARD, SQUARE)
    errs: dict[str, list[np.ndarray]] = {"bilinear": [], "homography": []}
    for i, vid in enumerate(noisy.obs.view_ids):
        q = CAM.project(apply(SP.trapezoid_board_pose(i), X))
        for m in errs:
            t = PJ.transfer_corners(q, noisy.corrs[vid], m, camera=CAM)
            errs[m].append((t.uv_p - noisy.proj_true[i])[t.ok])
    rms = {m: float(np.sqrt(np.mean(np.sum(np.concatenate(e) ** 2, 1)))) for m, e in errs.items()}
    assert rms["homography"] < 0.03
    assert rms["homography"] < rms["bilinear"] / 3


def test_noise_free_projector_recovery(clean: Views) -> None:
    r = PJ.calibrate_projector(clean.obs, clean.corrs, "homography")
    assert r
    assert isinstance(r.projector, CalibrationResult)
    e = EP.intrinsic_errors(r.projector.camera, PROJ)
    assert max(abs(e[k]) for k in ("fx", "fy", "cx", "cy")) < 1e-3
    for s in (r.stereo, r.stereo_joint, r.stereo_opencv):
        assert s, getattr(s, "reason", "")
        pe = EP.pose_error(s.T_cam_proj, T_CP)
        assert pe["rotation_deg"] < 1e-4 and pe["translation_mm"] < 1e-3


@pytest.mark.parametrize("transfer", PJ.TRANSFER_METHODS)
def test_noisy_projector_and_stereo(noisy: Views, transfer: str) -> None:
    r = PJ.calibrate_projector(noisy.obs, noisy.corrs, transfer)
    assert r and isinstance(r.projector, CalibrationResult)
    assert isinstance(r.camera, CalibrationResult)
    e = EP.intrinsic_errors(r.projector.camera, PROJ)
    assert abs(e["fx_pct"]) < 1.0 and abs(e["fy_pct"]) < 1.0
    assert abs(e["cx"]) < 10 and abs(e["cy"]) < 10
    # own Zhang and OpenCV reach the same optimum
    assert isinstance(r.projector_opencv, CalibrationResult)
    np.testing.assert_allclose(r.projector_opencv.camera.K, r.projector.camera.K, rtol=1e-4)
    for s in (r.stereo, r.stereo_joint, r.stereo_opencv):
        assert s
        pe = EP.pose_error(s.T_cam_proj, T_CP)
        assert pe["rotation_deg"] < 0.5 and pe["translation_mm"] < 4.0
    assert isinstance(r.stereo, PJ.StereoResult) and isinstance(r.stereo_joint, PJ.StereoResult)
    # projector RMS ≈ camera RMS × magnification: the corner error is the camera's, seen
    # through the correspondence
    M = float(np.median([PJ.magnification(c) for c in noisy.corrs.values()]))
    ratio = r.stereo.rms_projector_px / r.stereo.rms_camera_px
    assert 0.7 * M < ratio < 1.4 * M


def test_stereo_failure_without_common_views(noisy: Views) -> None:
    pobs, _ = PJ.projector_observations(noisy.obs, noisy.corrs)
    other = Observations(
        pobs.image_size, pobs.object_points, pobs.image_points, [f"x{v}" for v in pobs.view_ids]
    )
    s = PJ.stereo_calibrate(noisy.obs, other, CAM, PROJ, [np.eye(4)] * N_VIEWS, [np.eye(4)])
    assert not s and "no view" in s.reason


def test_triangulation_exact_with_projector_distortion() -> None:
    proj_d = CameraModel.from_params(
        (1024, 768), 2000.0, 2010.0, 515.0, 690.0, dist=(-0.08, 0.05, 0.001, -0.0007, 0.0)
    )
    sphere = Sphere((40.0, 65.0, 420.0), 50.0)
    uv, P, mask, _ = SF.surface_truth(CAM, proj_d, T_CP, sphere)
    vv, uu = np.nonzero(mask)
    q = np.stack([uu, vv], 1).astype(float)
    Pt, uvt = P[mask], uv[mask]
    for m in ("midpoint", "linear"):
        Pm = PJ.triangulate_rays(CAM, proj_d, T_CP, q, uvt, m)
        assert np.max(np.linalg.norm(Pm - Pt, axis=1)) < 1e-6
    Pu = PJ.triangulate_column(CAM, proj_d, T_CP, q, uvt[:, 0])
    assert np.max(np.linalg.norm(Pu - Pt, axis=1)) < 1e-6


SURFACES = {
    "plane": Plane.from_pose(SP.trapezoid_board_pose(3)),
    "sphere": Sphere((40.0, 65.0, 420.0), 50.0),
    "cylinder": Cylinder((40.0, 65.0, 440.0), (0.0, 1.0, 0.0), 40.0, 60.0),
}


@pytest.mark.parametrize("name", sorted(SURFACES))
def test_reconstructed_surface_rms(name: str, tmp_path: Path) -> None:
    """RMS deviation from the true surface at the preset sensor noise (µm), true calibration."""
    sf = SURFACES[name]
    syn = SF.synthesize_fringe(
        CAM, PROJ, T_CP, sf, SPECS, np.random.default_rng(21), shading=True, **SENSOR
    )
    c = F.decode_correspondence(syn.stacks, PROJ.image_size, white=syn.white, black=syn.black)
    assert isinstance(c, F.Correspondence)
    pc = PJ.reconstruct(c, CAM, PROJ, T_CP, "uv")
    assert len(pc) > 0.9 * syn.mask.sum()  # less the 2-px rim (EDGE_ERODE_PX)
    rms_um = 1000 * float(np.sqrt(np.mean(sf.distance(pc.points) ** 2)))
    assert rms_um < 60.0
    pcu = PJ.reconstruct(c, CAM, PROJ, T_CP, "u")
    assert 1000 * float(np.sqrt(np.mean(sf.distance(pcu.points) ** 2))) < 60.0
    path = PJ.write_ply(tmp_path / f"{name}.ply", pc.points, pc.values)
    np.testing.assert_allclose(PJ.read_ply(path), pc.points, atol=1e-4 * 500)


def test_projector_image_shows_the_board(noisy: Views) -> None:
    syn = noisy.syn[0]
    img = PJ.projector_image(syn.white, noisy.corrs["view00"])
    assert img.shape == (768, 1024)
    # square centres, projected into the DMD, are light or dark as printed
    T = SP.trapezoid_board_pose(0)
    ij = np.array([(i + 0.5, j + 0.5) for i in range(BOARD[0] - 1) for j in range(BOARD[1] - 1)])
    Xc = np.concatenate([ij * SQUARE, np.zeros((len(ij), 1))], 1)
    uv = np.round(PROJ.project(apply(invert(T_CP), apply(T, Xc)))).astype(int)
    inside = (uv[:, 0] >= 0) & (uv[:, 0] < 1024) & (uv[:, 1] >= 0) & (uv[:, 1] < 768)
    vals = img[uv[inside, 1], uv[inside, 0]]
    dark = ((np.floor(ij[inside, 0]) + np.floor(ij[inside, 1]) + 2) % 2) == 0
    ok = np.isfinite(vals)
    assert ok.sum() > 10
    assert np.max(vals[ok & dark]) < np.min(vals[ok & ~dark])


def test_triangulation_through_rows_and_columns_of_a_distorted_projector() -> None:
    """Camera ray ∩ the surface of constant u_p, and of constant v_p, are both exact (the
    surfaces are curved by the projector's distortion; the iteration follows them)."""
    from boresim.camera import CameraModel
    from boresim.transforms import apply, invert, make_T, rodrigues

    cam = CameraModel.from_params((640, 480), 800, 810, 320, 240, dist=(-0.2, 0.1, 1e-3, -1e-3, 0))
    proj = CameraModel.from_params(
        (1024, 768), 1800, 1790, 512, 700, dist=(0.05, -0.02, 5e-4, 3e-4, 0)
    )
    T = make_T(rodrigues([-0.3, -0.25, 0.02]), [120.0, 0.0, 10.0])
    rng = np.random.default_rng(0)
    P = np.column_stack(
        [rng.uniform(-60, 60, 50), rng.uniform(-40, 60, 50), rng.uniform(380, 450, 50)]
    )
    q, uv = cam.project(P), proj.project(apply(invert(T), P))
    ok = (uv > 0).all(axis=1) & (uv[:, 0] < 1024) & (uv[:, 1] < 768)
    assert ok.sum() > 40
    by_u = PJ.triangulate_column(cam, proj, T, q[ok], uv[ok, 0])
    by_v = PJ.triangulate_surface(cam, proj, T, q[ok], uv[ok, 1], None, axis=1, iterations=10)
    np.testing.assert_allclose(by_u, P[ok], atol=1e-8)
    np.testing.assert_allclose(by_v, P[ok], atol=1e-8)
