"""The ``calibrate camera`` workflow (:mod:`boresim.workflows.camera`) on its own: typed
options in, a typed report out, no files written and no truth read."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from checkerboard_images import IMAGE_CAMERA, write_checkerboard_dataset

from boresim.calib.camera import CalibrationFlags
from boresim.calib.camera.io import InputError
from boresim.calib.camera.observations import board_points
from boresim.calib.camera.result import CalibrationFailure, CalibrationResult
from boresim.synth.camera import random_board_poses
from boresim.workflows.camera import (
    CameraCalibrationOptions,
    CameraCalibrationReport,
    calibrate_camera_dataset,
)

BOARD = (9, 6)
SQUARE = 10.0


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    poses = random_board_poses(
        IMAGE_CAMERA,
        board_points(BOARD, SQUARE),
        6,
        np.random.default_rng(50),
        distance_mm=(190, 260),
        max_tilt_deg=40,
        margin_px=30,
    )
    root = tmp_path_factory.mktemp("cbflow")
    return write_checkerboard_dataset(
        root, IMAGE_CAMERA, poses, BOARD, SQUARE, np.random.default_rng(51), blank_frames=1
    )


def test_all_methods_with_holdout(dataset: Path) -> None:
    opts = CameraCalibrationOptions(dataset, method="all", holdout=-1, timeout_s=None)
    assert opts.methods == ["zhang", "tsai", "opencv"]
    report = calibrate_camera_dataset(opts)
    assert isinstance(report, CameraCalibrationReport)
    assert sum(f.ok for f in report.loaded.frames) == 6 and len(report.loaded.frames) == 7
    assert report.loaded.dataset == dataset.name and report.loaded.images is None
    assert list(report.results) == ["zhang", "tsai", "opencv"]
    assert isinstance(report.primary, CalibrationResult) and report.primary.method == "zhang"
    last = report.loaded.observations.view_ids[-1]
    assert report.holdout is not None and report.holdout.view_ids == [last]
    for m, r in report.results.items():
        if not r:
            continue
        check = report.holdout_checks[m]
        assert check.view == last and 0.0 < check.rms_px < 0.5, (m, check)
        assert r.observations.n_views == 5  # one of six held out
        assert r.info["holdout_rms_px"] == check.rms_px  # the result file says the same
    payload = report.payload()
    assert payload["kind"] == "camera_calibration" and payload["input"] == dataset.name
    assert payload["holdout"]["view_ids"] == [last]
    assert set(payload["results"]) == {"zhang", "tsai", "opencv"}
    assert report.failures == [
        f"{m}: {r.reason}" for m, r in report.results.items() if isinstance(r, CalibrationFailure)
    ]


def test_a_failing_method_is_reported_not_raised(dataset: Path) -> None:
    # OpenCV's model has no skew: estimating it is a failure of that method only
    opts = CameraCalibrationOptions(
        dataset, method="opencv", flags=CalibrationFlags(fix_skew=False), timeout_s=None
    )
    report = calibrate_camera_dataset(opts)
    assert report.primary is None and not report.holdout_checks
    assert report.failures == ["opencv: OpenCV's model has no skew (fix_skew=False)"]
    assert report.payload()["camera"] is None


def test_bad_input_raises_input_error(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such file or folder"):
        calibrate_camera_dataset(CameraCalibrationOptions(tmp_path / "nope"))
