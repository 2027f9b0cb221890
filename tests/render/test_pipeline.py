"""The render stage on disk: reproducible, resumable, interrupt-safe (docs/chain.md)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from render_helpers import checkerboard_scene

from boresim.dataset import open_dataset
from boresim.render.checkerboard import CheckerboardSource
from boresim.render.pipeline import frame_seeds, render_dataset
from boresim.scene import save_scene


def _images(ds):
    return {f["id"]: ds.image(f) for f in ds.frames}


def test_same_scene_and_seed_give_identical_images(tmp_path, variant):
    from boresim.render import render

    scene = checkerboard_scene(n_poses=2)
    a = render(scene, tmp_path / "a")
    b = render(scene, tmp_path / "b")
    ia, ib = _images(a), _images(b)
    assert ia.keys() == ib.keys() and len(ia) == 2
    for k in ia:
        assert ia[k].dtype == np.uint16
        assert np.array_equal(ia[k], ib[k])
    c = render(scene.model_copy(update={"seed": scene.seed + 1}), tmp_path / "c")
    assert not np.array_equal(ia["checkerboard-0000"], _images(c)["checkerboard-0000"])
    # header, camera and frames
    from boresim.evaluate.truth import open_truth
    from boresim.rig import as_built
    from boresim.scene import scene_to_dict

    h = a.header
    assert h["schema_version"] == 2 and "scene" not in h and "seed" not in h
    assert h["name"] == scene.name and h["units"]["length"] == "mm"
    g = h["generator"]
    assert g["variant"] == variant and g["mitsuba"] and g["drjit"] and g["version"]
    assert "git_sha" in g
    assert a.rig_camera["bit_depth"] == scene.camera.sensor.bit_depth
    f = a.frames[0]
    assert f["kind"] == "checkerboard" and "T_cam_target" not in f and "spp" not in f
    assert f["pattern"] == {"inner_corners": [8, 6], "square_mm": 15.0}
    assert f["exposure_s"] == scene.camera.exposure_s
    truth = open_truth(a.root)
    assert truth.scene == scene_to_dict(as_built(scene))
    tf = truth.frame(f)
    assert np.asarray(tf["T_cam_target"]).shape == (4, 4) and tf["spp"] == scene.render.spp
    t = truth.arrays(f)
    assert t["corners_px"].shape == (48, 2) and t["object_points_mm"].shape == (48, 3)
    assert t["visible"].dtype == bool


def test_frame_seeds_depend_on_seed_and_id_only():
    s1, r1 = frame_seeds(7, "checkerboard-0001")
    s2, r2 = frame_seeds(7, "checkerboard-0001")
    s3, _ = frame_seeds(7, "checkerboard-0002")
    s4, _ = frame_seeds(8, "checkerboard-0001")
    assert s1 == s2 and r1.random() == r2.random()
    assert len({s1, s3, s4}) == 3


class _Boom(RuntimeError):
    pass


class FailingSource(CheckerboardSource):
    """Raises while rendering the frame with pose index ``fail_at``."""

    def __init__(self, fail_at: int) -> None:
        super().__init__()
        self.fail_at = fail_at
        self.calls = 0

    def render(self, scene, spec, variant):  # type: ignore[no-untyped-def]
        self.calls += 1
        if spec.params["pose_index"] == self.fail_at:
            raise _Boom("simulated crash mid-run")
        return super().render(scene, spec, variant)


def test_interrupted_render_leaves_complete_frames_and_resumes(tmp_path, variant):
    scene = checkerboard_scene(n_poses=4)
    out = tmp_path / "ds"
    with pytest.raises(_Boom):
        render_dataset(scene, out, sources=[FailingSource(fail_at=2)])
    ds = open_dataset(out)
    assert [f["id"] for f in ds.frames] == ["checkerboard-0000", "checkerboard-0001"]
    assert sorted(p.name for p in (out / "images").iterdir()) == ["000000.png", "000001.png"]
    # no temporary files left behind: two frames' arrays and truth.json
    assert sorted(p.name for p in (out / "truth").iterdir()) == [
        "000000.npz",
        "000001.npz",
        "truth.json",
    ]
    for f in ds.frames:
        assert ds.image(f).shape == (240, 320)
    # resume: the two finished frames are skipped, the other two rendered
    src = CheckerboardSource()
    report = render_dataset(scene, out, sources=[src])
    assert report.skipped == ["checkerboard-0000", "checkerboard-0001"]
    assert report.rendered == ["checkerboard-0002", "checkerboard-0003"]
    again = render_dataset(scene, out, sources=[src])
    assert len(again.skipped) == 4 and not again.rendered
    # the resumed dataset equals one rendered in a single run
    full = render_dataset(scene, tmp_path / "full")
    assert len(full.rendered) == 4
    a, b = _images(open_dataset(out)), _images(open_dataset(tmp_path / "full"))
    assert all(np.array_equal(a[k], b[k]) for k in b)


def test_a_failed_write_is_reported_and_not_counted(tmp_path, variant, monkeypatch):
    """Noise and writing run in a writer thread: a frame whose write fails is neither
    reported as rendered nor left behind, and the error surfaces before more work."""
    from boresim.dataset import DatasetWriter

    scene = checkerboard_scene(n_poses=4)
    real = DatasetWriter.write_frame

    def write(self, frame_id, *a, **k):  # type: ignore[no-untyped-def]
        if frame_id == "checkerboard-0001":
            raise OSError("simulated full disk")
        return real(self, frame_id, *a, **k)

    monkeypatch.setattr(DatasetWriter, "write_frame", write)
    seen: list[tuple[str, str]] = []
    src = CheckerboardSource()
    calls = {"n": 0}
    render = src.render

    def counted(*a):  # type: ignore[no-untyped-def]
        calls["n"] += 1
        return render(*a)

    monkeypatch.setattr(src, "render", counted)
    with pytest.raises(OSError, match="full disk"):
        render_dataset(
            scene, tmp_path / "ds", sources=[src], progress=lambda n, t, f, s: seen.append((f, s))
        )
    assert seen == [("checkerboard-0000", "rendered")]
    assert calls["n"] <= 3  # at most the frame after the failed one was rendered
    assert [f["id"] for f in open_dataset(tmp_path / "ds").frames] == ["checkerboard-0000"]


def test_cli_render(tmp_path, variant):
    scene = checkerboard_scene(n_poses=1)
    path = tmp_path / "scene.toml"
    save_scene(scene, path)
    out = tmp_path / "ds"
    env = {**os.environ, "BORESIM_VARIANT": variant}
    argv = [sys.executable, "-m", "boresim.cli", "render", str(path), "-o", str(out)]
    argv += ["--set", "render.spp=1"]

    def render() -> subprocess.CompletedProcess[str]:
        return subprocess.run(argv, capture_output=True, text=True, env=env, check=False)

    r = render()
    assert r.returncode == 0, r.stderr
    assert "1 frames rendered" in r.stdout
    truth = json.loads((out / "truth" / "truth.json").read_text())
    assert truth["scene"]["render"]["spp"] == 1
    r2 = render()
    assert "0 frames rendered, 1 already complete" in r2.stdout


def test_nothing_to_render_is_an_error(tmp_path):
    from boresim.scene import Scene

    with pytest.raises(ValueError, match="nothing to render"):
        render_dataset(Scene(name="empty"), tmp_path / "x", variant="none")
