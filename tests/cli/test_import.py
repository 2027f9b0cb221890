"""``boresim import``: real images into an observation-only dataset that ``calibrate camera``
reads as a folder of the same images; bad input refused before anything is written."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from boresim.cli import main
from boresim.dataset import open_dataset

SET = "ximea-asym-circles-4x11"
TARGET = "asym-circles:4x11:20mm"


def test_import_then_calibrate_gives_the_folder_result(realdata: Path, tmp_path: Path) -> None:
    ds = tmp_path / "ds"
    assert main(["import", str(realdata / SET), "--target", TARGET, "-o", str(ds)]) == 0
    d = open_dataset(ds, validate=True)  # every file checked: a valid dataset
    assert len(d.frames) == 12 and not (ds / "truth").exists()
    assert {f["kind"] for f in d.frames} == {"circle_grid"}
    assert d.rig["camera"]["image_size"] == [640, 512] and d.rig["camera"]["bit_depth"] == 8
    src = cv2.imread(str(realdata / SET / "left01.jpg"), cv2.IMREAD_GRAYSCALE)
    np.testing.assert_array_equal(d.image(d.frames[0]), src)  # the pixels, losslessly
    a, b = tmp_path / "a" / "camera.json", tmp_path / "b" / "camera.json"
    assert main(["calibrate", "camera", str(ds), "-o", str(a)]) == 0
    assert main(["calibrate", "camera", str(realdata / SET), "--target", TARGET, "-o", str(b)]) == 0
    ra, rb = json.loads(a.read_text()), json.loads(b.read_text())
    assert ra["camera"]["K"] == rb["camera"]["K"] and ra["camera"]["dist"] == rb["camera"]["dist"]
    assert (
        ra["results"]["zhang"]["info"]["split_half"] == rb["results"]["zhang"]["info"]["split_half"]
    )
    assert not (tmp_path / "a" / "camera.score.json").exists()  # nothing scored without truth


def test_sixteen_bit_images_keep_their_depth(tmp_path: Path) -> None:
    folder = tmp_path / "in"
    folder.mkdir()
    rng = np.random.default_rng(0)
    for k in range(2):
        cv2.imwrite(str(folder / f"{k}.png"), rng.integers(0, 4000, (48, 64)).astype(np.uint16))
    ds = tmp_path / "ds"
    assert (
        main(
            [
                "import",
                str(folder),
                "--target",
                "chessboard:9x6:25mm",
                "-o",
                str(ds),
                "--focal-px",
                "80",
            ]
        )
        == 0
    )
    d = open_dataset(ds, validate=True)
    assert d.rig["camera"]["bit_depth"] == 12  # the depth the largest value needs
    assert d.rig["camera"]["K"][0][0] == 80.0
    assert d.frames[0]["pattern"] == {
        "target": "chessboard:9x6:25mm",
        "inner_corners": [9, 6],
        "square_mm": 25.0,
    }
    assert d.image(d.frames[1]).dtype == np.uint16


def test_bad_input_writes_nothing(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    folder = tmp_path / "in"
    folder.mkdir()
    cv2.imwrite(str(folder / "a.png"), np.zeros((48, 64), np.uint8))
    cv2.imwrite(str(folder / "b.png"), np.zeros((40, 64), np.uint8))
    (folder / "c.png").write_bytes(b"not an image")
    out = tmp_path / "ds"
    assert main(["import", str(folder), "--target", "chessboard:9x6:25mm", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "b.png: image is 64x40" in err and "c.png: not a readable image" in err, err
    assert not out.exists() and not list(tmp_path.glob(".ds.importing-*"))
    full = tmp_path / "full"
    full.mkdir()
    (full / "x").write_text("x")
    shutil.copy(folder / "a.png", tmp_path / "one.png")
    rc = main(
        ["import", str(tmp_path / "one.png"), "--target", "circles:7x7:15mm", "-o", str(full)]
    )
    assert rc == 2 and "not an empty folder" in capsys.readouterr().err
    assert (
        main(["import", str(tmp_path / "nothing"), "--target", "circles:7x7:15mm", "-o", str(out)])
        == 2
    )
    assert "no such file or folder" in capsys.readouterr().err and not out.exists()
