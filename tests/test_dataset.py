"""The on-disk dataset layout (docs/dataset.md): atomic writes, resume, the reader, the wall
between what the rig records and truth/."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from boresim.camera import CameraModel, camera_json
from boresim.dataset import DatasetError, DatasetWriter, open_dataset
from boresim.evaluate.truth import TruthError, has_truth, open_truth

CAM = CameraModel.from_params((64, 48), 100.0, 101.0, 31.5, 23.5, dist=(0.1, 0, 0, 0, 0))
NOMINAL = CameraModel.from_params((64, 48), 98.0, 98.0, 31.5, 23.5)


def _writer(root: Path, scene_name: str = "s", header: dict | None = None) -> DatasetWriter:
    return DatasetWriter.create(
        root,
        header or {"name": scene_name},
        {"camera": camera_json(NOMINAL, {"bit_depth": 12, "pixel_pitch_um": 4.65})},
        {"scene": {"name": scene_name}, "camera": camera_json(CAM, {"bit_depth": 12})},
    )


def test_round_trip(tmp_path: Path) -> None:
    w = _writer(tmp_path)
    img = (np.arange(48 * 64, dtype=np.uint16).reshape(48, 64) * 7) % 4096
    w.write_frame(
        "a",
        img,
        {"corners_px": np.ones((5, 2))},
        {"kind": "checkerboard", "pose_index": 0},
        {"T_cam_target": np.eye(4)},
    )
    ds = open_dataset(tmp_path)
    assert [f["id"] for f in ds.frames] == ["a"]
    f = ds.frame("a")
    assert f["kind"] == "checkerboard" and f["file"] == "images/000000.png"
    assert "T_cam_target" not in f and "truth" not in f  # the true pose stays in truth/
    np.testing.assert_array_equal(ds.image(f), img)
    assert ds.image(f).dtype == np.uint16
    np.testing.assert_array_equal(ds.nominal_camera().K, NOMINAL.K)
    assert ds.header["conventions"]["pixel_origin"].startswith("centre")
    assert ds.rig_camera["bit_depth"] == 12
    truth = open_truth(tmp_path)
    np.testing.assert_array_equal(truth.arrays("a")["corners_px"], np.ones((5, 2)))
    np.testing.assert_array_equal(truth.frame("a")["T_cam_target"], np.eye(4))
    np.testing.assert_array_equal(truth.camera_model().K, CAM.K)
    np.testing.assert_array_equal(truth.camera_model().dist, CAM.dist)


def test_a_dataset_without_truth_opens_and_says_so(tmp_path: Path) -> None:
    import shutil

    w = _writer(tmp_path)
    w.write_frame("a", np.zeros((48, 64), np.uint16), {}, {"kind": "x"})
    shutil.rmtree(tmp_path / "truth")
    ds = open_dataset(tmp_path)
    assert [f["id"] for f in ds.frames] == ["a"] and ds.image(ds.frame("a")).shape == (48, 64)
    assert not has_truth(tmp_path)
    with pytest.raises(TruthError, match="no truth"):
        open_truth(tmp_path)


def test_resume_keeps_frames_and_rejects_another_scene(tmp_path: Path) -> None:
    w = _writer(tmp_path)
    img = np.zeros((48, 64), np.uint16)
    w.write_frame("a", img, {}, {"kind": "x"})
    w2 = _writer(tmp_path)
    assert w2.has_frame("a") and not w2.has_frame("b")
    w2.write_frame("b", img, {}, {"kind": "x"})
    assert [f["id"] for f in open_dataset(tmp_path).frames] == ["a", "b"]
    assert set(open_truth(tmp_path).frames) == {"a", "b"}
    with pytest.raises(DatasetError, match="another scene"):
        _writer(tmp_path, "other")


def test_a_frame_without_its_truth_is_not_complete(tmp_path: Path) -> None:
    w = _writer(tmp_path)
    w.write_frame("a", np.zeros((48, 64), np.uint16), {}, {"kind": "x"})
    (tmp_path / "truth" / "000000.npz").unlink()
    assert not _writer(tmp_path).has_frame("a")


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


def test_a_schema_1_dataset_is_refused_with_a_reason(tmp_path: Path) -> None:
    for name, obj in (
        ("dataset.json", {"schema_version": 1}),
        ("camera.json", camera_json(CAM)),
        ("frames.json", {"frames": []}),
    ):
        (tmp_path / name).write_text(json.dumps(obj))
    with pytest.raises(DatasetError, match=r"schema-1 dataset.*render it again"):
        open_dataset(tmp_path)


def test_bad_frames_json_is_a_dataset_error(tmp_path: Path) -> None:
    _writer(tmp_path)
    for bad in ({"frames": [1, 2, 3]}, {"frames": [{"id": "a", "file": "x"}] * 2}, "[[["):
        text = bad if isinstance(bad, str) else json.dumps(bad)
        (tmp_path / "frames.json").write_text(text)
        with pytest.raises(DatasetError, match=r"frames\.json"):
            open_dataset(tmp_path)


def test_an_image_of_another_size_is_refused(tmp_path: Path) -> None:
    w = _writer(tmp_path)
    w.write_frame("a", np.zeros((24, 32), np.uint16), {}, {"kind": "x"})
    ds = open_dataset(tmp_path)
    with pytest.raises(DatasetError, match="32x24, the rig's camera is 64x48"):
        ds.image(ds.frame("a"))


def test_resume_refuses_another_renderer(tmp_path: Path) -> None:
    header = {"name": "s", "generator": {"variant": "llvm_ad_mono", "mitsuba": "3.9.1"}}
    w = _writer(tmp_path, header=header)
    w.write_frame("a", np.zeros((48, 64), np.uint16), {}, {"kind": "x"})
    assert _writer(tmp_path, header=header).has_frame("a")  # same renderer: resumes
    other = {**header, "generator": {"variant": "scalar_rgb", "mitsuba": "3.9.1"}}
    with pytest.raises(DatasetError, match="variant"):
        _writer(tmp_path, header=other)


@pytest.mark.parametrize("name", ["../outside.png", "/etc/hostname", "images/../../x.png"])
def test_a_frame_file_outside_the_dataset_is_refused(tmp_path: Path, name: str) -> None:
    root = tmp_path / "ds"
    w = _writer(root)
    w.write_frame("a", np.zeros((48, 64), np.uint16), {}, {"kind": "x"})
    (tmp_path / "outside.png").write_bytes((root / "images" / "000000.png").read_bytes())
    frames = json.loads((root / "frames.json").read_text())
    frames["frames"][0]["file"] = name
    (root / "frames.json").write_text(json.dumps(frames))
    ds = open_dataset(root)
    with pytest.raises(DatasetError, match="outside the dataset"):
        ds.image(ds.frame("a"))


def test_a_second_run_on_a_folder_being_written_is_refused_with_the_pid(tmp_path: Path) -> None:
    import subprocess
    import sys
    import time

    root = tmp_path / "ds"
    code = (
        "import sys, time\n"
        "from boresim.dataset import DatasetWriter\n"
        "w = DatasetWriter.create(sys.argv[1], {'name': 'other'}, {}, {'scene': {'name': 'o'}})\n"
        "print('locked', flush=True)\n"
        "time.sleep(30)\n"
    )
    holder = subprocess.Popen([sys.executable, "-c", code, str(root)], stdout=subprocess.PIPE)
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == b"locked"
        with pytest.raises(
            DatasetError, match=rf"being written by another run \(pid {holder.pid}\)"
        ):
            _writer(root)
        # nothing of this run was written over the other's files
        assert json.loads((root / "dataset.json").read_text())["name"] == "other"
    finally:
        holder.kill()
        holder.wait()
        if holder.stdout is not None:
            holder.stdout.close()
    time.sleep(0.1)
    with _writer(root, "other-scene-after") as w:  # the holder is gone: its skeleton is free
        assert w.root == root


def test_a_failed_runs_skeleton_does_not_poison_the_folder(tmp_path: Path) -> None:
    _writer(tmp_path, "first").close()  # the run failed before its first frame
    w = _writer(tmp_path, "corrected")  # another scene: starts afresh, no error
    w.write_frame("a", np.zeros((48, 64), np.uint16), {}, {"kind": "x"})
    w.close()
    assert open_truth(tmp_path).scene["name"] == "corrected"
    with pytest.raises(DatasetError, match="another scene"):  # now it has a frame
        _writer(tmp_path, "first")
