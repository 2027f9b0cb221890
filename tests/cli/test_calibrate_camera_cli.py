"""Images → corners → calibration → CLI, on checkerboards drawn exactly through the true
camera (tests/support/checkerboard_images.py) and written in the dataset layout of docs/chain.md."""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

import numpy as np
import pytest
from checkerboard_images import IMAGE_CAMERA, draw_checkerboard, write_checkerboard_dataset

from boresim.calib.camera.detect import GuardedDetector, detect_corners
from boresim.calib.camera.io import load_observations
from boresim.calib.camera.model import intrinsics_vector
from boresim.calib.camera.observations import board_points
from boresim.calib.camera.result import read_opencv_yaml
from boresim.camera import CameraModel
from boresim.cli import main
from boresim.synth.camera import random_board_poses
from boresim.transforms import apply

BOARD = (9, 6)  # nx + ny odd: the orientation is fixed by the colours
SQUARE = 10.0


@pytest.fixture(scope="module")
def poses() -> list[np.ndarray]:
    X = board_points(BOARD, SQUARE)
    return random_board_poses(
        IMAGE_CAMERA,
        X,
        8,
        np.random.default_rng(40),
        distance_mm=(190, 260),
        max_tilt_deg=40,
        margin_px=30,
    )


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory, poses: list[np.ndarray]) -> Path:
    root = tmp_path_factory.mktemp("cbdata")
    return write_checkerboard_dataset(
        root, IMAGE_CAMERA, poses, BOARD, SQUARE, np.random.default_rng(41), blank_frames=1
    )


def _dim(img: np.ndarray, peak: float, noise: float, rng: np.random.Generator) -> np.ndarray:
    dn = 10 + peak * img + noise * rng.standard_normal(img.shape)
    return np.clip(np.round(dn), 0, 4095).astype(np.uint16)


def test_detected_corners_match_truth(poses: list[np.ndarray]) -> None:
    rng = np.random.default_rng(42)
    img = draw_checkerboard(IMAGE_CAMERA, poses[0], BOARD, SQUARE)
    q_true = IMAGE_CAMERA.project(apply(poses[0], board_points(BOARD, SQUARE)))
    for peak, noise in ((3000.0, 8.0), (60.0, 3.0)):  # normal, and weak light (SNR 20)
        det = detect_corners(_dim(img, peak, noise, rng), BOARD)
        assert det, getattr(det, "reason", "")
        err = np.sqrt(np.mean(np.sum((det.corners_px - q_true) ** 2, axis=1)))
        assert err < 0.1, (peak, err)  # BlenderProc reports 0.04 px on rendered boards


def test_a_misplaced_cluster_of_corners_is_recovered(poses: list[np.ndarray]) -> None:
    """A detector that puts a whole corner of the board on the wrong features (seen on a
    full-size render: 10 corners 5-17 px off) misleads the local neighbour prediction; the
    robust whole-grid homography restarts them onto the right corners."""
    from boresim.calib.camera.detect import _refine_checked, stretch

    rng = np.random.default_rng(47)
    img = _dim(draw_checkerboard(IMAGE_CAMERA, poses[0], BOARD, SQUARE), 3000, 8, rng)
    q_true = IMAGE_CAMERA.project(apply(poses[0], board_points(BOARD, SQUARE)))
    nx, ny = BOARD
    start = q_true.reshape(ny, nx, 2).copy()
    # a 2 x 4 cluster at the board's corner placed each on its neighbour one column left
    start[:2, -4:] = q_true.reshape(ny, nx, 2)[:2, -5:-1] + 0.8
    out = _refine_checked(stretch(img), start.reshape(-1, 1, 2).astype(np.float32), nx, ny)
    assert not isinstance(out, str), out
    q, info = out
    assert info["corners_rerefined"] >= 8
    assert np.max(np.linalg.norm(q - q_true, axis=1)) < 0.3


def test_no_board_is_reported_quickly() -> None:
    rng = np.random.default_rng(43)
    dark = _dim(np.zeros((480, 640)), 0.0, 3.0, rng)
    t0 = time.perf_counter()
    det = detect_corners(dark, BOARD)
    assert not det and "not found" in det.reason
    assert time.perf_counter() - t0 < 10.0


def test_guard_abandons_a_slow_search(poses: list[np.ndarray]) -> None:
    img = _dim(
        draw_checkerboard(IMAGE_CAMERA, poses[0], BOARD, SQUARE), 3000, 8, np.random.default_rng(44)
    )
    with GuardedDetector(timeout_s=1e-3) as guard:  # less than a worker's start-up
        det = guard(img, BOARD)
    assert not det and "timed out" in det.reason


def test_dataset_detection_report(dataset: Path) -> None:
    lo = load_observations(dataset, timeout_s=None)
    assert lo.observations.n_views == 8
    bad = [f for f in lo.frames if not f.ok]
    assert len(bad) == 1 and "not found" in bad[0].reason
    from boresim.evaluate.truth import open_truth

    truth = open_truth(dataset)
    obs = lo.observations
    errs = [
        float(np.sqrt(np.mean(np.sum((q - truth.arrays(v)["corners_px"]) ** 2, axis=1))))
        for v, q in zip(obs.view_ids, obs.image_points, strict=True)
    ]
    assert max(errs) < 0.1, errs


def test_cli_calibrates_dataset(
    dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "res" / "camera.json"
    rc = main(["calibrate", "camera", str(dataset), "--method", "all", "-o", str(out)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "boards found in 8/9 images" in text and "fx" in text
    d = json.loads(out.read_text())
    assert set(d["results"]) == {"zhang", "tsai", "opencv"}
    z = d["results"]["zhang"]
    assert z["ok"] and len(z["observations"]["view_ids"]) == 8
    truth = intrinsics_vector(IMAGE_CAMERA)
    est = np.array([z["params"][k] for k in ("fx", "fy", "cx", "cy")])
    std = np.array([z["std"][k] for k in ("fx", "fy", "cx", "cy")])
    # corners from images: the error is corner noise (≈0.03 px) → within a few std
    assert np.all(np.abs(est - truth[:4]) < 5 * std + 1e-3 * truth[:4])
    assert np.all(np.abs(est[:2] - truth[:2]) / truth[:2] < 0.005)
    cam = read_opencv_yaml(out.with_suffix(".zhang.yaml"))
    np.testing.assert_allclose(cam.K, np.array(z["K"]))
    assert cam.image_size == IMAGE_CAMERA.image_size
    assert "evaluation" not in d and not list(tmp_path.glob("res/.*tmp"))
    score = json.loads((tmp_path / "res" / "camera.score.json").read_text())
    assert set(score["methods"]) == {"zhang", "tsai", "opencv"}
    assert "truth" in text  # the score is printed beside the result


def test_cli_on_a_folder_of_images(dataset: Path, tmp_path: Path) -> None:
    imgs = tmp_path / "imgs"
    shutil.copytree(dataset / "images", imgs)
    out = tmp_path / "r.json"
    assert main(["calibrate", "camera", str(imgs), "-o", str(out)]) == 2  # no board given
    rc = main(
        [
            "calibrate",
            "camera",
            str(imgs),
            "--board",
            "9x6",
            "--square-mm",
            "10",
            "--holdout",
            "-1",
            "-o",
            str(out),
            "--timeout-s",
            "30",
        ]
    )
    assert rc == 0
    d = json.loads(out.read_text())
    r = d["results"]["zhang"]
    assert r["ok"] and len(r["observations"]["view_ids"]) == 7  # 8 boards, 1 held out
    assert r["info"]["holdout_rms_px"] < 0.2
    cam = read_opencv_yaml(out.with_suffix(".yaml"))
    assert isinstance(cam, CameraModel)


def test_cli_failure_exit_codes(
    dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    small = tmp_path / "small"
    write_checkerboard_dataset(
        small,
        IMAGE_CAMERA,
        random_board_poses(
            IMAGE_CAMERA,
            board_points(BOARD, SQUARE),
            2,
            np.random.default_rng(45),
            distance_mm=(190, 260),
            margin_px=30,
        ),
        BOARD,
        SQUARE,
        np.random.default_rng(46),
        ss=2,
    )
    good = tmp_path / "s.json"
    assert main(["calibrate", "camera", str(dataset), "-o", str(good)]) == 0
    before = good.read_bytes()
    capsys.readouterr()
    rc = main(["calibrate", "camera", str(small), "-o", str(good)])
    err = capsys.readouterr().err
    assert rc == 1 and "too few usable views" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    # the failed run leaves the earlier good result alone and reports beside it
    assert good.read_bytes() == before
    failed = json.loads((tmp_path / "s.failed.json").read_text())
    assert not failed["results"]["zhang"]["ok"]
    assert main(["calibrate", "camera", str(tmp_path / "nope"), "-o", "x.json"]) == 2
    assert main(["calibrate", "camera", str(dataset), "--board", "9x6", "-o", "x.json"]) == 2
    with pytest.raises(SystemExit) as stop:  # argparse: --camera and -o are required
        main(["calibrate", "laser", str(dataset)])
    assert stop.value.code == 2
    cam = tmp_path / "res.json"
    assert main(["calibrate", "camera", str(dataset), "-o", str(cam)]) == 0
    # a checkerboard dataset has neither step-target nor cylinder frames
    assert main(["calibrate", "laser", str(dataset), "--camera", str(cam), "-o", "l.json"]) == 2
    with pytest.raises(SystemExit) as stop:  # argparse: the dataset argument is required
        main(["calibrate", "projector"])
    assert stop.value.code == 2
