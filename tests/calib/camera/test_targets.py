"""Target specs: parsing, refusals naming the part that is wrong, and the target points."""

from __future__ import annotations

import numpy as np
import pytest

from boresim.calib.camera.observations import board_points
from boresim.calib.camera.targets import TargetSpec, TargetSpecError


def test_specs_parse_and_print_back() -> None:
    for text in (
        "chessboard:9x6:25mm",
        "circles:7x7:15mm",
        "asym-circles:4x11:20mm",
        "asym-circles:4x11:20mm:10mm",
    ):
        spec = TargetSpec.parse(text)
        assert str(spec) == text and TargetSpec.parse(str(spec)) == spec
    assert TargetSpec.parse("Chessboard:9x6:2.5").spacing_mm == 2.5  # mm optional, any case


@pytest.mark.parametrize(
    ("text", "why"),
    [
        ("charuco:DICT_4X4_50:11x8:15mm:11mm", "not supported yet"),
        ("squares:9x6:25mm", "kind must be one of"),
        ("chessboard:9x6", "expected chessboard:COLSxROWS:SPACINGmm"),
        ("chessboard:9by6:25mm", "expected"),
        ("circles:2x7:15mm", "at least 3x3"),
        ("chessboard:9x6:0mm", "positive length"),
        ("asym-circles:4x11:1e999mm", "positive length"),
        ("chessboard:9x6:25mm:5mm", "no circle diameter"),
        ("circles:7x7:15mm:15mm", "below the spacing"),
    ],
)
def test_bad_specs_say_why(text: str, why: str) -> None:
    with pytest.raises(TargetSpecError, match=why):
        TargetSpec.parse(text)


def test_target_points() -> None:
    np.testing.assert_array_equal(
        TargetSpec.parse("chessboard:9x6:25mm").object_points(), board_points((9, 6), 25.0)
    )
    sym = TargetSpec.parse("circles:3x4:10mm").object_points()
    assert sym.shape == (12, 3) and np.all(sym[:, 2] == 0)
    np.testing.assert_array_equal(sym[:4, :2], [[0, 0], [10, 0], [20, 0], [0, 10]])
    # OpenCV's asymmetric grid: a row's circles 2s apart, odd rows shifted by s
    asym = TargetSpec.parse("asym-circles:4x11:20mm").object_points()
    assert asym.shape == (44, 3)
    np.testing.assert_array_equal(asym[:5, :2], [[0, 0], [40, 0], [80, 0], [120, 0], [20, 20]])
    assert TargetSpec.parse("asym-circles:4x11:20mm:10mm").diameter_mm == 10.0
    assert TargetSpec.parse("asym-circles:4x11:20mm").diameter_mm is None
