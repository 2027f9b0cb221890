"""Monte-Carlo checks of accuracy and of the reported uncertainty (Zhang 2000 §5.1 setup).

With iid Gaussian pixel noise σ the ML estimate's covariance approaches the Cramér–Rao bound
σ²(JᵀJ)⁻¹ at the truth. Tolerances follow from the number of trials n: the sample standard
deviation of n normal draws has a relative standard error of 1/√(2(n−1)), so with n = 200 a
±15 % band is ≈ 3 standard errors (≈ 5 % at n = 200).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from boresim.calib.camera import (
    CalibrationFlags,
    calibrate_opencv,
    calibrate_tsai,
    calibrate_zhang,
    crlb,
)
from boresim.calib.camera.model import intrinsics_vector
from boresim.calib.camera.observations import board_points
from boresim.camera import CameraModel
from boresim.evaluate.camera import evaluate
from boresim.synth.camera import random_board_poses, shao2018_setup, synthesize, zhang2000_setup

ZHANG_FLAGS = CalibrationFlags(fix_skew=False, fix_distortion=True)  # Zhang 2000 §5.1
N_TRIALS = 200


def _mc(sigma: float, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Errors (n, 5) of (fx fy cx cy skew) and reported stds (n, 5)."""
    s = zhang2000_setup()
    rng = np.random.default_rng(seed)
    errs, stds = [], []
    for _ in range(n):
        r = calibrate_zhang(
            synthesize(s.camera, s.object_points, s.T_cam_target, sigma, rng), ZHANG_FLAGS
        )
        assert r, getattr(r, "reason", "")
        errs.append((intrinsics_vector(r.camera) - intrinsics_vector(s.camera))[:5])
        stds.append(r.std[:5])
    return np.array(errs), np.array(stds)


@pytest.fixture(scope="module")
def mc_half_pixel() -> tuple[np.ndarray, np.ndarray]:
    return _mc(0.5, N_TRIALS, seed=0)


def _crlb_std(sigma: float) -> np.ndarray:
    s = zhang2000_setup()
    C = crlb(s.camera, [s.object_points] * 3, s.T_cam_target, sigma, ZHANG_FLAGS.free_mask())
    return np.sqrt(np.diag(C))[:5]


def test_empirical_std_attains_crlb(mc_half_pixel: tuple[np.ndarray, np.ndarray]) -> None:
    errs, _ = mc_half_pixel
    ratio = errs.std(axis=0, ddof=1) / _crlb_std(0.5)
    # fx, fy, cx, cy (and skew): within 15 % of the bound (3 standard errors at n = 200)
    assert np.all(np.abs(ratio - 1.0) < 0.15), ratio
    # no bias beyond the Monte-Carlo error of the mean (4 standard errors)
    assert np.all(np.abs(errs.mean(axis=0)) < 4 * errs.std(axis=0) / np.sqrt(N_TRIALS))


def test_reported_std_is_honest(mc_half_pixel: tuple[np.ndarray, np.ndarray]) -> None:
    """(estimate − truth)/std has unit standard deviation (σ̂ from residuals, 2N − P dof)."""
    errs, stds = mc_half_pixel
    z = errs / stds
    tolerance = 3.0 / np.sqrt(2 * (N_TRIALS - 1))  # 3 standard errors of a sample std
    assert np.all(np.abs(z.std(axis=0, ddof=1) - 1.0) < tolerance), z.std(axis=0, ddof=1)


def test_errors_grow_linearly_with_sigma() -> None:
    sigmas = np.array([0.1, 0.5, 1.0, 1.5])
    n = 100
    rms = []
    for k, sig in enumerate(sigmas):
        errs, _ = _mc(float(sig), n, seed=100 + k)
        rms.append(np.sqrt(np.mean(errs[:, :4] ** 2, axis=0)))
        # at each σ the spread is the CRLB, itself ∝ σ (±25 %: 3.5 standard errors at n=100)
        ratio = errs.std(axis=0, ddof=1)[:4] / _crlb_std(float(sig))[:4]
        assert np.all(np.abs(ratio - 1.0) < 0.25), (sig, ratio)
    R = np.array(rms)  # (4 sigmas, 4 params)
    slope = (R * sigmas[:, None]).sum(axis=0) / (sigmas**2).sum()  # fit rms = a·σ
    rel_dev = np.abs(R - slope * sigmas[:, None]) / (slope * sigmas[:, None])
    assert np.all(rel_dev < 0.2), rel_dev


def test_zhang_agrees_with_opencv() -> None:
    """Same observations: own Zhang and cv2.calibrateCamera within 5 % of the std."""
    rng = np.random.default_rng(7)
    s = shao2018_setup(rng)
    for _ in range(3):
        obs = synthesize(s.camera, s.object_points, s.T_cam_target, 0.2, rng)
        a, b = calibrate_zhang(obs), calibrate_opencv(obs)
        assert a and b
        d = np.abs(intrinsics_vector(a.camera) - intrinsics_vector(b.camera))
        free = a.free
        assert np.all(d[free] < 0.05 * a.std[free]), d[free] / a.std[free]
        # and both report the same uncertainty (OpenCV also uses σ̂²(JᵀJ)⁻¹)
        np.testing.assert_allclose(a.std[free], b.std[free], rtol=0.02)


def test_rms_is_sqrt2_sigma() -> None:
    """OpenCV's RMS convention: sqrt(mean |r|²) ≈ √2·σ for per-axis noise σ (DESIGN §8)."""
    rng = np.random.default_rng(8)
    s = shao2018_setup(rng)
    sigma = 0.3
    r = calibrate_zhang(synthesize(s.camera, s.object_points, s.T_cam_target, sigma, rng))
    assert r
    dof_factor = np.sqrt(r.dof / (2 * r.observations.n_points))  # fitted residuals shrink
    assert r.rms_px == pytest.approx(np.sqrt(2) * sigma * dof_factor, rel=0.08)
    assert r.sigma_px == pytest.approx(sigma, rel=0.08)


def test_tsai_shows_model_bias_with_tangential_distortion() -> None:
    """Tsai has no tangential term: on such a lens its errors exceed the noise-only error."""
    sigma = 0.1
    base: dict[str, Any] = {
        "image_size": (1392, 1040),
        "fx": 1970.478,
        "fy": 1973.910,
        "cx": 666.158,
        "cy": 543.303,
    }
    clean = CameraModel.from_params(**base, dist=(-0.091, 0, 0, 0, 0))
    tang = CameraModel.from_params(**base, dist=(-0.091, 0, 0.002, -0.0015, 0))
    X = board_points((10, 7), 4.0)
    rng = np.random.default_rng(9)
    poses = random_board_poses(clean, X, 14, rng, distance_mm=(80, 110), max_tilt_deg=40)
    ev = {}
    for name, cam in (("clean", clean), ("tangential", tang)):
        obs = synthesize(cam, X, poses, sigma, np.random.default_rng(10))
        r = calibrate_tsai(obs, principal_point=(cam.cx, cam.cy))
        assert r
        ev[name] = evaluate(cam, r, truth_poses=poses)
    e_clean = max(abs(ev["clean"].params[n].abs_error) for n in ("fx", "fy"))
    e_tang = max(abs(ev["tangential"].params[n].abs_error) for n in ("fx", "fy"))
    assert e_tang > 5 * e_clean
    assert ev["clean"].model_bias["max_abs_z"] < 4.0  # noise only: errors within the std
    assert ev["tangential"].model_bias["max_abs_z"] > 5.0  # bias: many reported stds
    assert ev["clean"].model_bias["sigma_ratio"] == pytest.approx(1.0, abs=0.1)
    # σ̂ of ~2000 dof has a 1.6 % standard error: 1.2 is far outside noise-only residuals
    assert ev["tangential"].model_bias["sigma_ratio"] > 1.2
