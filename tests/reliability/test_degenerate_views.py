"""Views that cannot calibrate a camera give a failure with the reason, never a number, for
every method: rendered boards that are all parallel (and fronto-parallel), synthetic views
of collinear points, and a board covering a sliver of the image."""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import numpy as np
import pytest

from boresim.calib.camera import calibrate_opencv, calibrate_tsai, calibrate_zhang
from boresim.calib.camera.observations import board_points, pose_from_rvec
from boresim.cli import main
from boresim.render.pipeline import render_dataset
from boresim.scene import load_scene, scene_from_dict, scene_to_dict, with_image_scale
from boresim.synth.camera import SHAO2018_CAMERA, synthesize

REPO = Path(__file__).resolve().parents[2]
METHODS = (calibrate_zhang, calibrate_opencv, calibrate_tsai)


def test_parallel_rendered_boards_fail_every_method_and_write_no_result(
    tmp_path: Path, variant: str
) -> None:
    s = with_image_scale(load_scene(REPO / "scenes" / "shao2018_checkerboard.toml"), 0.25)
    d = scene_to_dict(s)
    # four fronto-parallel boards at different places and distances: Zhang's planes are
    # parallel, Tsai's f and tz inseparable
    d["trajectory"]["target_poses"] = [
        {"rotation_deg": [0.0, 0.0, 0.0], "translation_mm": [x, y, z]}
        for x, y, z in ((-30, -20, 180), (-20, -25, 200), (-35, -15, 220), (-25, -22, 190))
    ]
    render_dataset(scene_from_dict(d), tmp_path / "ds", variant=variant)
    out = tmp_path / "camera.json"
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        rc = main(["calibrate", "camera", str(tmp_path / "ds"), "--method", "all", "-o", str(out)])
    assert rc == 1, err.getvalue()
    assert not out.exists()
    report = json.loads((tmp_path / "camera.failed.json").read_text())
    reasons = {m: r.get("reason", "") for m, r in report["results"].items()}
    assert set(reasons) == {"zhang", "tsai", "opencv"}
    assert "parallel" in reasons["zhang"] and "parallel" in reasons["opencv"], reasons
    assert "fronto-parallel" in reasons["tsai"], reasons


def _views(X: np.ndarray, rng: np.random.Generator) -> object:
    poses = [
        pose_from_rvec([0.3 * np.sin(k), 0.3 * np.cos(k), 0.1 * k], [-18, -12, 100])
        for k in range(6)
    ]
    return synthesize(SHAO2018_CAMERA, X, poses, 0.1, rng)


@pytest.mark.parametrize("method", METHODS, ids=[m.__name__ for m in METHODS])
def test_collinear_points_fail_with_the_reason(method: object) -> None:
    X = np.c_[np.arange(10) * 4.0, np.zeros(10), np.zeros(10)]
    r = method(_views(X, np.random.default_rng(1)))  # type: ignore[operator]
    assert not r
    assert "lie on a line" in r.reason, r.reason


@pytest.mark.parametrize("method", METHODS, ids=[m.__name__ for m in METHODS])
def test_a_sliver_of_the_image_fails_with_the_reason(method: object) -> None:
    r = method(_views(board_points((4, 3), 0.2), np.random.default_rng(2)))  # type: ignore[operator]
    assert not r
    assert "of the image" in r.reason, r.reason


@pytest.mark.parametrize("method", METHODS, ids=[m.__name__ for m in METHODS])
def test_well_spread_views_still_calibrate(method: object) -> None:
    r = method(_views(board_points((10, 7), 4.0), np.random.default_rng(3)))  # type: ignore[operator]
    assert r, getattr(r, "reason", "")
    assert abs(r.camera.fx / SHAO2018_CAMERA.fx - 1) < 0.01  # type: ignore[attr-defined]
