"""The perspective bias of circle centroids: the predicted shift against what the detector
measures on exact images at strong tilt, and a calibration that removes it."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
from checkerboard_images import IMAGE_CAMERA, draw_circle_grid

from boresim.calib.camera.circle_centres import centroid_shift_px
from boresim.calib.camera.circles import detect_circles
from boresim.calib.camera.targets import TargetSpec
from boresim.cli import main
from boresim.transforms import apply, euler_xyz_deg, make_T

SPEC = TargetSpec.parse("asym-circles:4x11:10mm:8mm")  # 8 mm circles, 10 mm spacing
X = SPEC.object_points()
RADIUS = 4.0
SIGMA_DN = 1.0


def _pose(tilt_deg: float, rng: np.random.Generator) -> np.ndarray:
    centre = 0.5 * (X.min(axis=0) + X.max(axis=0))
    R = euler_xyz_deg((tilt_deg * rng.choice([-1.0, 1.0]), rng.uniform(-12, 12), 90.0))
    t = np.array([rng.uniform(-8, 8), rng.uniform(-6, 6), rng.uniform(215, 245)])
    return make_T(R, t - R @ centre)


def _image(T: np.ndarray, rng: np.random.Generator, sigma_dn: float = SIGMA_DN) -> np.ndarray:
    f = draw_circle_grid(IMAGE_CAMERA, T, SPEC, RADIUS, ss=4)
    return np.clip(np.round(255.0 * f + rng.normal(0.0, sigma_dn, f.shape)), 0, 255).astype(
        np.uint8
    )


def _rms(e: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(e**2, axis=1))))


def test_the_predicted_shift_is_what_the_detector_measures() -> None:
    rng = np.random.default_rng(1)
    before, after = [], []
    for _ in range(3):
        T = _pose(50.0, rng)
        det = detect_circles(_image(T, rng), SPEC)
        assert det, getattr(det, "reason", "")
        e = det.corners_px - IMAGE_CAMERA.project(apply(T, X))
        before.append(e)
        after.append(e - centroid_shift_px(IMAGE_CAMERA, T, X, RADIUS))
    b, a = _rms(np.concatenate(before)), _rms(np.concatenate(after))
    # at 50° the centroids sit ≈ 0.13 px from the projected centres; with the predicted shift
    # removed only noise and sampling remain (≈ 0.013 px)
    assert b > 0.08, b
    assert a < 0.25 * b and a < 0.03, (b, a)


def test_shift_vanishes_for_a_fronto_parallel_circle_on_the_axis() -> None:
    T = make_T(np.eye(3), (0.0, 0.0, 200.0))
    from boresim.camera import CameraModel

    pinhole = CameraModel.from_params((640, 480), 800.0, 800.0, 319.5, 239.5)
    s = centroid_shift_px(pinhole, T, np.zeros((1, 3)), RADIUS)
    assert np.all(np.abs(s) < 1e-9), s


def test_calibration_with_the_diameter_removes_the_bias(tmp_path: Path) -> None:
    rng = np.random.default_rng(7)
    folder = tmp_path / "images"
    folder.mkdir()
    for k in range(12):  # little noise, so that the bias is many σ of the calibration
        cv2.imwrite(str(folder / f"v{k:02d}.png"), _image(_pose(50.0, rng), rng, 0.3))
    errors = {}
    for name, spec in (("plain", "asym-circles:4x11:10mm"), ("corrected", str(SPEC))):
        out = tmp_path / f"{name}.json"
        assert main(["calibrate", "camera", str(folder), "--target", spec, "-o", str(out)]) == 0
        r = json.loads(out.read_text())["results"]["zhang"]
        z = [
            (r["params"][k] - true) / r["std"][k]
            for k, true in (("fx", IMAGE_CAMERA.fx), ("fy", IMAGE_CAMERA.fy))
        ]
        errors[name] = (z, r["info"].get("circle_centre_shift_max_px"))
    (z_plain, none), (z_fixed, shift) = errors["plain"], errors["corrected"]
    assert none is None and shift is not None and shift > 0.1, errors
    # the centroids' bias pulls both focal lengths low (≈ −0.07 %, one to two of their σ at
    # this tilt); corrected, the errors are within the noise the calibration reports
    assert np.mean(z_plain) < -1.0, errors
    assert max(map(abs, z_fixed)) < 2.0 and abs(np.mean(z_fixed)) < abs(np.mean(z_plain)), errors
