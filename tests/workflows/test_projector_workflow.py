"""The projector workflows (``boresim.workflows.projector``) called directly: typed options
in, typed reports out, bad input as :class:`ProjectorInputError`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fringe_data import CAM, PROJ, T_CP, write_fringe_dataset

from boresim.calib.failure import Failure
from boresim.calib.projector import TRANSFER_METHODS, read_ply
from boresim.workflows import projector as WP


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_fringe_dataset(
        tmp_path_factory.mktemp("fringe") / "ds", 2, np.random.default_rng(7)
    )


def test_calibrate_options_name_the_transfers() -> None:
    assert WP.CalibrateProjectorOptions("ds").transfers == TRANSFER_METHODS
    assert WP.CalibrateProjectorOptions("ds", "bilinear").transfers == ("bilinear",)


def test_reconstruct_report_and_its_cloud(dataset: Path, tmp_path: Path) -> None:
    devices = WP.ProjectorDevices(CAM, PROJ, T_CP)
    out = tmp_path / "c.ply"
    rep = WP.run_reconstruct(WP.ReconstructOptions(str(dataset), str(out), devices, pose=1))
    assert isinstance(rep, WP.ReconstructReport) and rep
    assert rep.pose == 1 and len(rep.cloud) > 1000
    assert rep.frame_ids and all(f.startswith("fringe-0001-") for f in rep.frame_ids)
    np.testing.assert_allclose(read_ply(out), rep.cloud.points, atol=1e-3)  # float32 file


def test_reconstruct_bad_input(dataset: Path, tmp_path: Path) -> None:
    devices = WP.ProjectorDevices(CAM, PROJ, T_CP)
    opts = WP.ReconstructOptions(str(dataset), str(tmp_path / "c.ply"), devices, pose=9)
    with pytest.raises(WP.ProjectorInputError, match="no fringe frames for pose 9"):
        WP.run_reconstruct(opts)
    opts = WP.ReconstructOptions(str(dataset), str(tmp_path / "s.ply"), devices, phase="sinusoidal")
    rep = WP.run_reconstruct(opts)
    assert isinstance(rep, WP.ReconstructFailure) and isinstance(rep, Failure) and not rep
    assert "no sinusoidal patterns" in rep.reason
    assert not (tmp_path / "s.ply").exists()


def test_stereo_failure_is_a_failure() -> None:
    from boresim.calib.projector import StereoFailure

    f = StereoFailure("joint", "no view")
    assert isinstance(f, Failure) and not f
    assert f.to_dict() == {"ok": False, "method": "joint", "reason": "no view"}
