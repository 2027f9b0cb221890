"""Circle grids on exact synthetic images: the detected centres against the projected true
centres, and the calibration from a folder of such images against the true camera."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
from checkerboard_images import IMAGE_CAMERA, draw_circle_grid

from boresim.calib.camera.circles import detect_circles
from boresim.calib.camera.targets import TargetSpec
from boresim.cli import main
from boresim.transforms import apply, euler_xyz_deg, make_T

SPEC = TargetSpec.parse("asym-circles:4x11:10mm")
RADIUS_MM = 3.0
SIGMA_DN = 1.5  # read noise of the 8-bit images, DN


def _poses(n: int, rng: np.random.Generator) -> list[np.ndarray]:
    X = SPEC.object_points()
    centre = 0.5 * (X.min(axis=0) + X.max(axis=0))
    out = []
    for _ in range(n):
        R = euler_xyz_deg(rng.uniform(-30, 30, 3) * np.array([1.0, 1.0, 0.3]) + [0, 0, 90])
        t = np.array([rng.uniform(-10, 10), rng.uniform(-8, 8), rng.uniform(190, 240)])
        out.append(make_T(R, t - R @ centre))
    return out


def _image(T: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    f = draw_circle_grid(IMAGE_CAMERA, T, SPEC, RADIUS_MM)
    dn = 255.0 * f + rng.normal(0.0, SIGMA_DN, f.shape)
    return np.clip(np.round(dn), 0, 255).astype(np.uint8)


def test_detected_centres_against_the_projected_centres() -> None:
    rng = np.random.default_rng(3)
    errs = []
    for T in _poses(4, rng):
        det = detect_circles(_image(T, rng), SPEC)
        assert det, getattr(det, "reason", "")
        true = IMAGE_CAMERA.project(apply(T, SPEC.object_points()))
        errs.append(det.corners_px - true)
    e = np.concatenate(errs)
    rms = float(np.sqrt(np.mean(np.sum(e**2, axis=1))))
    # blob centroids of ≈ 12 px circles at ≤ 30° tilt: the perspective shift of a projected
    # circle's centre is a few hundredths of a pixel, noise about as much
    assert rms < 0.15, rms


def test_folder_of_circle_images_calibrates_to_the_true_camera(tmp_path: Path) -> None:
    rng = np.random.default_rng(4)
    folder = tmp_path / "images"
    folder.mkdir()
    for k, T in enumerate(_poses(12, rng)):
        cv2.imwrite(str(folder / f"view{k:02d}.png"), _image(T, rng))
    out = tmp_path / "camera.json"
    rc = main(["calibrate", "camera", str(folder), "--target", str(SPEC), "-o", str(out)])
    assert rc == 0
    res = json.loads(out.read_text())
    assert all(f["ok"] for f in res["frames"])
    p = res["camera"]["params"]
    for name, true in (("fx", IMAGE_CAMERA.fx), ("fy", IMAGE_CAMERA.fy)):
        assert abs(p[name] / true - 1.0) < 5e-3, (name, p[name], true)
    assert abs(p["cx"] - IMAGE_CAMERA.cx) < 3.0 and abs(p["cy"] - IMAGE_CAMERA.cy) < 3.0
    assert "split_half" in res["results"]["zhang"]["info"]
