"""The truth reader: a damaged truth file is a TruthError naming the file (the scorers turn it
into "written, not scored"), never a traceback."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from boresim.dataset import TRUTH_FILE
from boresim.evaluate.truth import TruthError, open_truth


def _truth(root: Path) -> Path:
    (root / "truth").mkdir(parents=True)
    arrays = root / "truth" / "f0.npz"
    np.savez_compressed(arrays, corners_px=np.arange(20.0).reshape(10, 2))
    frames = {"f0": {"arrays": "truth/f0.npz"}}
    (root / TRUTH_FILE).write_text(json.dumps({"scene": {}, "camera": {}, "frames": frames}))
    return arrays


def test_arrays_read_back(tmp_path: Path) -> None:
    _truth(tmp_path)
    a = open_truth(tmp_path).arrays("f0")
    np.testing.assert_array_equal(a["corners_px"], np.arange(20.0).reshape(10, 2))


@pytest.mark.parametrize(
    "damage",
    [
        lambda b: b[: len(b) // 2],  # truncated
        lambda b: b"",  # empty
        lambda b: b"not a zip file at all",
        lambda b: b[:40] + bytes(len(b) - 40),  # zeroed after the local header
    ],
)
def test_damaged_arrays_are_a_truth_error(tmp_path: Path, damage) -> None:  # type: ignore[no-untyped-def]
    arrays = _truth(tmp_path)
    arrays.write_bytes(damage(arrays.read_bytes()))
    with pytest.raises(TruthError, match=r"f0\.npz: damaged truth arrays"):
        open_truth(tmp_path).arrays("f0")
