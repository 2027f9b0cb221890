"""``calibrate projector`` and ``reconstruct`` on a dataset in the §6 layout.

The dataset is written here with ``DatasetWriter`` in the layout ``boresim.render.fringe``
produces (frame ids ``fringe-PPPP-SS-KIND-AXIS-KK`` and ``checkerboard-PPPP``, the
``pattern`` entry, truth ``proj_uv``/``mask``/``position_cam_mm``), from the analytic
synthesis, so the reader is tested without the renderer.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pytest
from fringe_data import write_fringe_dataset

from boresim.calib import fringe as F
from boresim.calib import projector as PJ
from boresim.geom import Plane
from boresim.synth import projector as SP
from boresim.workflows import projector as WP


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_fringe_dataset(
        tmp_path_factory.mktemp("fringe") / "ds", 5, np.random.default_rng(4)
    )


def test_load_and_decode(dataset: Path) -> None:
    from boresim.evaluate.truth import open_truth

    truth = open_truth(dataset)
    corrs, poses = WP.decode_dataset(dataset)
    assert sorted(corrs) == [0, 1, 2, 3, 4]
    for i, c in corrs.items():
        assert isinstance(c, F.Correspondence)
        t = truth.arrays(poses[i].frame_ids[0])
        e = c.error_vs(t["proj_uv"], t["mask"])
        assert poses[i].white is None and len(poses[i].stacks) == 4
        assert e["coverage"] > 0.99 and e["u_max_px"] < 1.0 and e["v_max_px"] < 1.0


def test_calibrate_projector_command(
    dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from boresim.commands import calibrate_projector as cmd

    p = argparse.ArgumentParser()
    cmd.add_arguments(p)
    out = tmp_path / "proj.json"
    args = p.parse_args([str(dataset), "-o", str(out)])
    assert cmd.run(args) == 0
    text = capsys.readouterr().out
    assert "corner transfer: homography" in text and "corner transfer: bilinear" in text
    import json

    res = json.loads(out.read_text())
    assert "evaluation" not in res  # the score is a file of its own
    ev = json.loads((tmp_path / "proj.score.json").read_text())["methods"]["homography"]
    assert abs(ev["projector"]["fx_pct"]) < 1.0
    assert ev["stereo"]["rotation_deg"] < 0.5 and ev["stereo"]["translation_mm"] < 5.0
    assert res["selected"]["T_cam_proj"]

    from boresim.commands import reconstruct as rec

    p2 = argparse.ArgumentParser()
    rec.add_arguments(p2)
    ply = tmp_path / "cloud.ply"
    assert (
        rec.run(
            p2.parse_args([str(dataset), "-o", str(ply), "--calibration", str(out), "--pose", "1"])
        )
        == 0
    )
    pts = PJ.read_ply(ply)
    plane = Plane.from_pose(SP.trapezoid_board_pose(1))
    assert len(pts) > 1000
    assert np.sqrt(np.mean(plane.distance(pts) ** 2)) < 0.5  # mm, estimated calibration
    assert "distance to the true plane" in capsys.readouterr().out


def test_projector_results_are_the_same_without_truth(dataset: Path, tmp_path: Path) -> None:
    """``calibrate projector`` and ``reconstruct`` read only what the rig records: with
    ``truth/`` deleted they write the same bytes (and no score)."""
    import contextlib
    import io
    import shutil

    from boresim.cli import main

    ds = tmp_path / "ds"
    shutil.copytree(dataset, ds)

    def chain() -> dict[str, bytes]:
        out = tmp_path / "out"
        shutil.rmtree(out, ignore_errors=True)
        out.mkdir()
        with contextlib.redirect_stdout(io.StringIO()):
            assert main(["calibrate", "projector", str(ds), "-o", str(out / "p.json")]) == 0
            argv = ["reconstruct", str(ds), "--calibration", str(out / "p.json")]
            assert main([*argv, "-o", str(out / "c.ply"), "--pose", "1"]) == 0
        return {p.name: p.read_bytes() for p in out.iterdir()}

    with_truth = chain()
    assert "p.score.json" in with_truth
    shutil.rmtree(ds / "truth")
    without = chain()
    assert set(without) == set(with_truth) - {"p.score.json"}
    for name, data in without.items():
        assert data == with_truth[name], name


def test_reconstruct_on_blank_fringes_fails_and_writes_no_cloud(
    dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import json
    import shutil

    import cv2

    from boresim.cli import main

    ds = tmp_path / "ds"
    shutil.copytree(dataset, ds)
    cal = tmp_path / "p.json"
    assert main(["calibrate", "projector", str(dataset), "-o", str(cal)]) == 0
    for f in json.loads((ds / "frames.json").read_text())["frames"]:
        if f["kind"] == "fringe":  # the projector was off: a dark, flat frame
            cv2.imwrite(str(ds / f["file"]), np.full((241, 324), 20, np.uint16))
    capsys.readouterr()
    argv = ["reconstruct", str(ds), "--calibration", str(cal), "-o", str(tmp_path / "c.ply")]
    assert main([*argv, "--pose", "1"]) == 1
    err = capsys.readouterr().err
    assert "pose 1" in err and "Traceback" not in err
    assert not (tmp_path / "c.ply").exists()
