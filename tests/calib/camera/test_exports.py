"""Exports of a calibrated camera: mrcal's .cameramodel and COLMAP's cameras.txt, read back by
readers written to their specifications and, where mrcal is installed (Debian's
python3-mrcal, which ``make setup`` installs), loaded and projected by mrcal itself."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from boresim.calib.camera.exports import (
    ExportError,
    colmap_cameras_text,
    read_colmap_cameras,
    read_mrcal_cameramodel,
    write_colmap_cameras,
    write_mrcal_cameramodel,
)
from boresim.camera import CameraModel

CAM = CameraModel.from_params(
    (640, 512), 531.23, 531.49, 314.33, 255.11, dist=(-0.066, -0.044, 0.0017, 0.0009, 1.34)
)
POINTS = np.array([[x, y, 400.0] for x in (-150, 0, 120) for y in (-100, 0, 90)])


def _same(a: CameraModel, b: CameraModel) -> None:
    assert a.image_size == b.image_size
    np.testing.assert_allclose(a.K, b.K, atol=1e-12)
    np.testing.assert_allclose(a.dist, b.dist, atol=1e-15)
    np.testing.assert_allclose(a.project(POINTS), b.project(POINTS), atol=1e-9)


def test_mrcal_round_trip(tmp_path: Path) -> None:
    p = write_mrcal_cameramodel(tmp_path / "c.cameramodel", CAM, "a comment\nof two lines")
    assert p.read_text().startswith("# a comment\n# of two lines\n{")
    _same(read_mrcal_cameramodel(p), CAM)


def test_colmap_round_trip_and_its_half_pixel(tmp_path: Path) -> None:
    p = write_colmap_cameras(tmp_path / "cameras.txt", CAM)
    line = next(x for x in p.read_text().splitlines() if not x.startswith("#")).split()
    assert line[:4] == ["1", "FULL_OPENCV", "640", "512"]  # k3 ≠ 0 needs FULL_OPENCV
    assert float(line[6]) == pytest.approx(CAM.cx + 0.5) and float(line[7]) == pytest.approx(
        CAM.cy + 0.5
    )  # COLMAP: the top-left pixel's centre is (0.5, 0.5)
    _same(read_colmap_cameras(p)[1], CAM)
    no_k3 = CameraModel.from_params((640, 512), 500.0, 500.0, 320.0, 256.0, dist=(0.1, 0, 0, 0, 0))
    assert " OPENCV 640 512 " in colmap_cameras_text(no_k3)


def test_skew_and_bad_files_are_refused(tmp_path: Path) -> None:
    skewed = CameraModel.from_params((640, 512), 500.0, 500.0, 320.0, 256.0, 0.5)
    with pytest.raises(ExportError, match="skew"):
        write_mrcal_cameramodel(tmp_path / "s.cameramodel", skewed)
    with pytest.raises(ExportError, match="skew"):
        colmap_cameras_text(skewed)
    assert not (tmp_path / "s.cameramodel").exists()
    (tmp_path / "bad.cameramodel").write_text("{'lensmodel': 'LENSMODEL_SPLINED'}")
    with pytest.raises(ExportError, match="needs lensmodel"):
        read_mrcal_cameramodel(tmp_path / "bad.cameramodel")
    (tmp_path / "bad.txt").write_text("1 SIMPLE_RADIAL 640 512 500 320 256 0.1\n")
    with pytest.raises(ExportError, match="SIMPLE_RADIAL"):
        read_colmap_cameras(tmp_path / "bad.txt")


def _system_mrcal() -> str | None:
    py = shutil.which("python3", path="/usr/bin")
    if py is None:
        return None
    ok = subprocess.run([py, "-c", "import mrcal"], capture_output=True, check=False)
    return py if ok.returncode == 0 else None


def test_mrcal_loads_the_export_and_projects_as_boresim(tmp_path: Path) -> None:
    py = _system_mrcal()
    if py is None:
        pytest.skip("mrcal is not installed here (Debian: apt-get install python3-mrcal)")
    p = write_mrcal_cameramodel(tmp_path / "c.cameramodel", CAM)
    np.save(tmp_path / "p.npy", POINTS)
    code = (
        "import sys, json, numpy as np, mrcal;"
        "m = mrcal.cameramodel(sys.argv[1]); lens, intr = m.intrinsics();"
        "q = mrcal.project(np.load(sys.argv[2]), lens, intr);"
        "size = [int(v) for v in m.imagersize()];"
        "print(json.dumps({'lens': lens, 'size': size, 'q': q.tolist()}))"
    )
    r = subprocess.run(
        [py, "-c", code, str(p), str(tmp_path / "p.npy")],
        capture_output=True,
        text=True,
        check=True,
    )
    out = json.loads(r.stdout)
    assert out["lens"] == "LENSMODEL_OPENCV5" and out["size"] == [640, 512]
    np.testing.assert_allclose(np.array(out["q"]), CAM.project(POINTS), atol=1e-9)
