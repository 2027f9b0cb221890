"""Calibrations that cannot be done return a falsy failure with a reason, never raise."""

from __future__ import annotations

import numpy as np
import pytest

from boresim.calib.camera import (
    CalibrationFailure,
    Observations,
    calibrate_camera,
    calibrate_opencv,
    calibrate_tsai,
    calibrate_zhang,
)
from boresim.calib.camera.observations import board_points, pose_from_rvec
from boresim.synth.camera import SHAO2018_CAMERA, shao2018_setup, synthesize


def _obs(n_views: int, sigma: float = 0.1) -> Observations:
    rng = np.random.default_rng(1)
    s = shao2018_setup(rng)
    return synthesize(s.camera, s.object_points, s.T_cam_target[:n_views], sigma, rng)


@pytest.mark.parametrize("fn", [calibrate_zhang, calibrate_opencv])
def test_too_few_views(fn: object) -> None:
    r = fn(_obs(2))  # type: ignore[operator]
    assert isinstance(r, CalibrationFailure) and not r
    assert "too few usable views" in r.reason


def test_parallel_planes_are_degenerate() -> None:
    X = board_points((10, 7), 4.0)
    poses = [
        pose_from_rvec([0.3, 0.2, 0.0], [-15 + 5 * k, -10 + 3 * k, 90 + 5 * k]) for k in range(6)
    ]
    obs = synthesize(SHAO2018_CAMERA, X, poses, 0.1, np.random.default_rng(2))
    r = calibrate_zhang(obs)
    assert not r and "parallel" in r.reason


def test_missing_corners_drop_views_then_fail() -> None:
    obs = _obs(4)
    imgs = [q.copy() for q in obs.image_points]
    imgs[0][:] = np.nan  # no corners at all in view 0
    imgs[1][3:] = np.nan  # only 3 corners left in view 1
    bad = Observations(obs.image_size, obs.object_points, imgs, obs.view_ids)
    r = calibrate_zhang(bad)
    assert not r and "too few usable views: 2" in r.reason
    imgs[2][5:9] = np.nan  # a few missing corners in a view are fine
    r = calibrate_zhang(
        Observations(obs.image_size, obs.object_points, [*imgs[1:], imgs[0]], obs.view_ids)
    )
    assert not r  # still only 2 usable views


def test_partial_missing_corners_ok() -> None:
    obs = _obs(6)
    imgs = [q.copy() for q in obs.image_points]
    imgs[2][5:9] = np.nan
    r = calibrate_zhang(Observations(obs.image_size, obs.object_points, imgs, obs.view_ids))
    assert r and r.observations.n_points == obs.n_points - 4


def test_nonplanar_target_for_zhang() -> None:
    obs = _obs(4)
    objs = [X + np.array([0, 0, 1.0]) * (np.arange(len(X)) % 2)[:, None] for X in obs.object_points]
    r = calibrate_zhang(Observations(obs.image_size, objs, obs.image_points))
    assert not r and "not planar" in r.reason


def test_garbage_does_not_raise() -> None:
    rng = np.random.default_rng(3)
    X = board_points((10, 7), 4.0)
    obs = Observations((1392, 1040), [X] * 4, [rng.uniform(0, 1000, (70, 2)) for _ in range(4)])
    for m in ("zhang", "tsai", "opencv", "nonsense"):
        r = calibrate_camera(obs, m)
        # random pixels fit no camera: every method fails, names itself and says why; never
        # an exception, never a result (OpenCV once returned one with NaN residuals)
        assert isinstance(r, CalibrationFailure) and not r, (m, r)
        assert r.method == m and r.reason, (m, r.reason)
    assert "unknown method 'nonsense'" in calibrate_camera(obs, "nonsense").reason


def test_tsai_fronto_parallel_board() -> None:
    X = board_points((10, 7), 4.0)
    obs = synthesize(
        SHAO2018_CAMERA,
        X,
        [pose_from_rvec([0, 0, 0], [-18, -12, 100])],
        0.0,
        np.random.default_rng(4),
    )
    r = calibrate_tsai(obs)
    # an exactly fronto-parallel plane leaves f and tz inseparable (Tsai 1987 §III): the
    # closed form cannot give them, and says so
    assert not r
    assert "fronto-parallel" in r.reason, r.reason
    # the same refusal for boards all within 3° of fronto-parallel; well-tilted boards
    # calibrate (the refusal is the tilt, not the board or the camera)
    for deg, refused in ((2.0, True), (20.0, False)):
        a = np.radians(deg)
        poses = [
            pose_from_rvec([a, 0, 0], [-18, -12, 100]),
            pose_from_rvec([0, -0.5 * a, 0], [-18, -12, 105]),
        ]
        obs = synthesize(SHAO2018_CAMERA, X, poses, 0.0, np.random.default_rng(4))
        r = calibrate_tsai(obs)
        assert bool(r) is not refused, (deg, getattr(r, "reason", ""))
        if refused:
            assert isinstance(r, CalibrationFailure) and "fronto-parallel" in r.reason
