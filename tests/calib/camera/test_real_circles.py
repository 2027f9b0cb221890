"""A real camera's images: 12 views of an asymmetric 4×11 circle grid (XIMEA, 640×512, weak
uneven light). boresim's circle detection and calibration against OpenCV's findCirclesGrid +
calibrateCamera on the same images, through the command a user runs."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from boresim.calib.camera.exports import read_colmap_cameras, read_mrcal_cameramodel
from boresim.calib.camera.targets import TargetSpec
from boresim.cli import main

SET = "ximea-asym-circles-4x11"
TARGET = "asym-circles:4x11:20mm"


def _opencv(folder: Path, flags: int) -> tuple[float, np.ndarray, int]:
    spec = TargetSpec.parse(TARGET)
    X = spec.object_points().astype(np.float32)
    objs, imgs, size = [], [], None
    for f in sorted(folder.glob("*.jpg")):
        img = cv2.imread(str(f), cv2.IMREAD_GRAYSCALE)
        size = img.shape[::-1]
        ok, c = cv2.findCirclesGrid(img, spec.grid, flags=cv2.CALIB_CB_ASYMMETRIC_GRID)
        if ok:
            objs.append(X)
            imgs.append(c)
    rms, K, *_ = cv2.calibrateCamera(objs, imgs, size, None, None, flags=flags)
    return float(rms), K, len(imgs)


@pytest.mark.parametrize("k3", ["free", "fixed"])
def test_circle_grid_calibration_agrees_with_opencv(
    realdata: Path, tmp_path: Path, k3: str
) -> None:
    folder = realdata / SET
    out = tmp_path / "camera.json"
    argv = ["calibrate", "camera", str(folder), "--target", TARGET, "-o", str(out)]
    extra = ["--estimate-k3", "--export", "mrcal", "--export", "colmap"] if k3 == "free" else []
    assert main([*argv, *extra]) == 0
    res = json.loads(out.read_text())
    if k3 == "free":  # the exports hold the result's camera
        K = np.asarray(res["camera"]["K"])
        for cam in (
            read_mrcal_cameramodel(out.with_suffix(".cameramodel")),
            read_colmap_cameras(out.with_suffix(".cameras.txt"))[1],
        ):
            np.testing.assert_allclose(cam.K, K, atol=1e-9)
            np.testing.assert_allclose(cam.dist, res["camera"]["dist"], atol=1e-12)
    assert [f["ok"] for f in res["frames"]] == [True] * 12
    cam = res["camera"]
    rms_cv, K, n = _opencv(folder, 0 if k3 == "free" else cv2.CALIB_FIX_K3)
    assert n == 12
    ours = np.array([cam["params"][k] for k in ("fx", "fy", "cx", "cy")])
    ref = np.array([K[0, 0], K[1, 1], K[0, 2], K[1, 2]])
    assert np.all(np.abs(ours / ref - 1.0) < 3e-3), (ours, ref)
    assert cam["rms_px"] <= 1.1 * rms_cv, (cam["rms_px"], rms_cv)
    cv = res["results"]["zhang"]["info"]["split_half"]
    # the held-out halves reproject about as well as the fit, never better than a tenth of it
    for held, fit in zip(cv["heldout_rms_px"], cv["fit_rms_px"], strict=True):
        assert 0.5 * fit < held < 3.0 * fit, cv
    assert cv["n_views"] == [6, 6]
