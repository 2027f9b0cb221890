"""Noise-free observations: every method recovers the true camera.

Zhang and OpenCV to 1e-6 relative on the seed cameras; Tsai exactly on a camera its model
covers (k1 only, no tangential distortion, principal point given), with a coplanar board and
with a 3D (non-coplanar) target.
"""

from __future__ import annotations

import numpy as np
import pytest

from boresim.calib.camera import CalibrationFlags, calibrate_opencv, calibrate_tsai, calibrate_zhang
from boresim.calib.camera.model import intrinsics_vector
from boresim.calib.camera.observations import board_points
from boresim.camera import CameraModel
from boresim.synth.camera import (
    random_board_poses,
    shao2018_setup,
    synthesize,
    trapezoid_setup,
    zhang2000_setup,
)
from boresim.transforms import rotation_angle

REL = 1e-6


def _rel_err(cam: CameraModel, truth: CameraModel) -> np.ndarray:
    p, t = intrinsics_vector(cam), intrinsics_vector(truth)
    # distortion terms: error relative to 1 (they are dimensionless and may be 0)
    scale = np.r_[np.abs(t[:4]), t[0], np.ones(5)]
    return np.abs(p - t) / scale


@pytest.mark.parametrize("preset", ["shao2018", "trapezoid"])
@pytest.mark.parametrize("method", ["zhang", "opencv"])
def test_zhang_and_opencv_recover_truth(preset: str, method: str) -> None:
    rng = np.random.default_rng(11)
    s = shao2018_setup(rng) if preset == "shao2018" else trapezoid_setup(rng)
    obs = synthesize(s.camera, s.object_points, s.T_cam_target, 0.0, rng)
    fn = calibrate_zhang if method == "zhang" else calibrate_opencv
    r = fn(obs, CalibrationFlags())
    assert r, getattr(r, "reason", "")
    assert np.max(_rel_err(r.camera, s.camera)) < REL
    for T, Tt in zip(r.T_cam_target, s.T_cam_target, strict=True):
        assert np.degrees(rotation_angle(T[:3, :3], Tt[:3, :3])) < 1e-5
        # translations relative to the distance
        assert np.linalg.norm(T[:3, 3] - Tt[:3, 3]) < REL * np.linalg.norm(Tt[:3, 3])
    assert r.rms_px < 1e-4


def test_zhang_with_skew_recovers_zhang2000_camera() -> None:
    s = zhang2000_setup()
    obs = synthesize(s.camera, s.object_points, s.T_cam_target, 0.0, np.random.default_rng(0))
    r = calibrate_zhang(obs, CalibrationFlags(fix_skew=False, fix_distortion=True))
    assert r
    p, t = intrinsics_vector(r.camera), intrinsics_vector(s.camera)
    np.testing.assert_allclose(p[:4], t[:4], rtol=REL)
    assert abs(p[4] - t[4]) < REL * t[0]


@pytest.fixture(scope="module")
def k1_camera() -> CameraModel:
    return CameraModel.from_params(
        (1392, 1040), 1970.478, 1973.910, 666.158, 543.303, dist=(-0.091, 0, 0, 0, 0)
    )


def test_tsai_coplanar_exact_on_its_model(k1_camera: CameraModel) -> None:
    rng = np.random.default_rng(5)
    X = board_points((10, 7), 4.0)
    poses = random_board_poses(k1_camera, X, 15, rng, distance_mm=(80, 110), max_tilt_deg=40)
    obs = synthesize(k1_camera, X, poses, 0.0, rng)
    r = calibrate_tsai(obs, principal_point=(k1_camera.cx, k1_camera.cy))
    assert r, getattr(r, "reason", "")
    assert np.max(_rel_err(r.camera, k1_camera)) < 1e-9
    assert r.rms_px < 1e-6
    assert r.options["principal_point_source"] == "given"


def test_tsai_noncoplanar_single_view_exact(k1_camera: CameraModel) -> None:
    """One view of a 3D target (two offset planes): the 7-unknown RAC also gives sx."""
    rng = np.random.default_rng(6)
    plane = board_points((10, 7), 4.0)
    X = np.concatenate([plane, plane + np.array([2.0, 0.0, -10.0])])
    T = random_board_poses(k1_camera, X, 1, rng, distance_mm=(90, 100), max_tilt_deg=30)
    obs = synthesize(k1_camera, X, T, 0.0, rng)
    r = calibrate_tsai(obs, principal_point=(k1_camera.cx, k1_camera.cy))
    assert r, getattr(r, "reason", "")
    assert np.max(_rel_err(r.camera, k1_camera)) < 1e-9
    # before any nonlinear step, the RAC alone gives sx = fx/fy exactly
    assert r.info["sx0"] == pytest.approx(k1_camera.fx / k1_camera.fy, rel=1e-9)
