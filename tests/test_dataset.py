"""The on-disk dataset layout (DESIGN.md §6): atomic writes, resume, reader."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from boresim.camera import CameraModel
from boresim.dataset import DatasetError, DatasetWriter, camera_json, open_dataset

CAM = CameraModel.from_params((64, 48), 100.0, 101.0, 31.5, 23.5, dist=(0.1, 0, 0, 0, 0))


def _writer(root: Path, scene_name: str = "s") -> DatasetWriter:
    return DatasetWriter.create(
        root,
        {"scene": {"name": scene_name}, "seed": 1},
        camera_json(CAM, {"bit_depth": 12, "pixel_pitch_um": 4.65}),
    )


def test_round_trip(tmp_path: Path) -> None:
    w = _writer(tmp_path)
    img = (np.arange(48 * 64, dtype=np.uint16).reshape(48, 64) * 7) % 4096
    w.write_frame(
        "a",
        img,
        {"corners_px": np.ones((5, 2))},
        {"kind": "checkerboard", "T_cam_target": np.eye(4)},
    )
    ds = open_dataset(tmp_path)
    assert [f["id"] for f in ds.frames] == ["a"]
    f = ds.frame("a")
    assert f["kind"] == "checkerboard" and f["file"] == "images/000000.png"
    np.testing.assert_array_equal(ds.image(f), img)
    assert ds.image(f).dtype == np.uint16
    np.testing.assert_array_equal(ds.truth(f)["corners_px"], np.ones((5, 2)))
    m = ds.camera_model()
    np.testing.assert_array_equal(m.K, CAM.K)
    np.testing.assert_array_equal(m.dist, CAM.dist)
    assert ds.header["conventions"]["pixel_origin"].startswith("centre")
    assert ds.camera["bit_depth"] == 12


def test_resume_keeps_frames_and_rejects_another_scene(tmp_path: Path) -> None:
    w = _writer(tmp_path)
    img = np.zeros((48, 64), np.uint16)
    w.write_frame("a", img, {}, {"kind": "x"})
    w2 = _writer(tmp_path)
    assert w2.has_frame("a") and not w2.has_frame("b")
    w2.write_frame("b", img, {}, {"kind": "x"})
    assert [f["id"] for f in open_dataset(tmp_path).frames] == ["a", "b"]
    with pytest.raises(DatasetError, match="another scene"):
        _writer(tmp_path, "other")


def test_failed_write_leaves_no_partial_files(tmp_path: Path) -> None:
    w = _writer(tmp_path)
    with pytest.raises(ValueError, match="uint16"):
        w.write_frame("a", np.zeros((48, 64), np.float32), {}, {"kind": "x"})
    assert list((tmp_path / "images").iterdir()) == []
    assert json.loads((tmp_path / "frames.json").read_text()) == {"frames": []}
    assert not any(p.name.endswith(".tmp") for p in tmp_path.rglob("*"))


def test_not_a_dataset(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match=r"no dataset\.json"):
        open_dataset(tmp_path)


def test_resume_refuses_another_renderer(tmp_path: Path) -> None:
    header = {"scene": {"name": "s"}, "generator": {"variant": "llvm_ad_mono", "mitsuba": "3.9.1"}}
    DatasetWriter.create(tmp_path, header, camera_json(CAM))
    DatasetWriter.create(tmp_path, header, camera_json(CAM))  # same renderer: resumes
    other = {**header, "generator": {"variant": "scalar_rgb", "mitsuba": "3.9.1"}}
    with pytest.raises(DatasetError, match="variant"):
        DatasetWriter.create(tmp_path, other, camera_json(CAM))
