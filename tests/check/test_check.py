"""`boresim check` on every preset (reduced size) and on deliberately broken datasets."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from check_helpers import render_preset

from boresim.check import CheckReport, check_dataset
from boresim.check.thresholds import THRESHOLDS
from boresim.cli import main
from boresim.dataset import TRUTH_DIR, TRUTH_FILE


def _frames(ds: Path) -> list[dict[str, Any]]:
    """frames.json's entries (what the rig records; no truth)."""
    return list(json.loads((ds / "frames.json").read_text())["frames"])


def _first(ds: Path, kind: str) -> dict[str, Any]:
    return next(f for f in _frames(ds) if f["kind"] == kind)


def _truth_json(ds: Path) -> dict[str, Any]:
    return dict(json.loads((ds / TRUTH_FILE).read_text()))


def _true_meta(ds: Path, frame: dict[str, Any]) -> dict[str, Any]:
    """The frame's entry in truth/truth.json (its true metadata and ``arrays``)."""
    return dict(_truth_json(ds)["frames"][frame["id"]])


def _arrays(ds: Path, frame: dict[str, Any]) -> Path:
    """The frame's truth npz."""
    return ds / _true_meta(ds, frame)["arrays"]


def _edit_truth(ds: Path, frame: dict[str, Any], **changes: Any) -> None:
    path = _arrays(ds, frame)
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    for k, fn in changes.items():
        arrays[k] = fn(arrays[k])
    np.savez_compressed(path, **arrays)


def _copy(src: Path, tmp_path: Path) -> Path:
    dst = tmp_path / src.name
    shutil.copytree(src, dst)
    return dst


#: the presets every check test runs on
PRESET_NAMES = [
    "shao2018_cylinder",
    "shao2018_lightplane",
    "rifled_bore_scan",
    "shao2018_checkerboard",
    "trapezoid_projector_camera",
]


def _failing(report: CheckReport) -> set[str]:
    return {line.split(":")[0] for line in report.failures}


@pytest.mark.slow
@pytest.mark.parametrize("name", PRESET_NAMES)
def test_every_preset_passes(preset_datasets: dict[str, Path], name: str) -> None:
    report = check_dataset(preset_datasets[name])
    assert report.ok, report.failures
    assert all(not f.problems for f in report.frames)
    measured = {g.name for f in report.frames for g in f.figures if g.value == g.value}
    expected = {
        "shao2018_cylinder": {"truth_dark", "light_untrue", "stripe_bias_px"},
        "rifled_bore_scan": {"truth_dark", "light_untrue", "stripe_bias_px"},
        "shao2018_lightplane": {"dot_bias_px", "crossing_dark"},
        "shao2018_checkerboard": {"corner_bias_px", "corner_rms_px"},
        "trapezoid_projector_camera": {"corner_bias_px", "phase_bias_dmd_px", "phase_rms_z"},
    }[name]
    assert expected <= measured
    for fc in report.of_kind("stripe"):
        figs = {g.name: g.value for g in fc.figures}
        # every truth centreline point is lit: none lies where the image is dark
        assert figs["truth_dark"] == 0.0, fc.frame_id
        assert abs(figs["stripe_bias_px"]) <= 0.02, fc.frame_id


@pytest.mark.slow
def test_rifled_truth_follows_the_pit(preset_datasets: dict[str, Path]) -> None:
    """Station 8 sees the pit: its truth centreline drops to the pit's floor, as the image
    (the CAD mesh, defects cut) does, and the check passes on that frame."""
    ds = preset_datasets["rifled_bore_scan"]
    frame = next(f for f in _frames(ds) if f["id"] == "stripe-0008")
    assert _true_meta(ds, frame)["truth_defects"] is True
    with np.load(_arrays(ds, frame)) as z:
        depth = z["depth_mm"]
    levels = np.unique(np.round(depth[np.isfinite(depth)], 6))
    assert len(levels) == 3  # land, groove floor and the pit's floor
    report = check_dataset(ds)
    assert next(f for f in report.frames if f.frame_id == "stripe-0008").ok


@pytest.mark.slow
@pytest.mark.parametrize(
    ("name", "kind", "field", "shift", "figure"),
    [
        ("shao2018_checkerboard", "checkerboard", "corners_px", 0.3, "corner_bias_px"),
        ("shao2018_cylinder", "stripe", "stripe_px", 0.3, "stripe_bias_px"),
        ("shao2018_lightplane", "light_plane", "points_px", 0.3, "dot_bias_px"),
        ("trapezoid_projector_camera", "fringe", "proj_uv", 0.3, "phase_bias_dmd_px"),
    ],
)
def test_a_shifted_truth_is_caught(
    preset_datasets: dict[str, Path],
    tmp_path: Path,
    name: str,
    kind: str,
    field: str,
    shift: float,
    figure: str,
) -> None:
    ds = _copy(preset_datasets[name], tmp_path)
    frame = _first(ds, kind)

    def moved(a: np.ndarray) -> np.ndarray:
        a = a.copy()
        a[..., 1 if kind != "fringe" else 0] += shift
        return a

    _edit_truth(ds, frame, **{field: moved})
    report = check_dataset(ds)
    assert not report.ok
    assert _failing(report) == {frame["id"]}
    bad = next(f for f in report.frames if f.frame_id == frame["id"])
    failed = [g for g in bad.figures if not g.ok]
    assert figure in {g.name for g in failed}, failed
    assert all(abs(g.value) > 0.2 for g in failed if g.name == figure)


@pytest.mark.slow
def test_a_dark_half_stripe_is_caught(preset_datasets: dict[str, Path], tmp_path: Path) -> None:
    import cv2

    ds = _copy(preset_datasets["shao2018_cylinder"], tmp_path)
    frame = _first(ds, "stripe")
    img = cv2.imread(str(ds / frame["file"]), cv2.IMREAD_UNCHANGED)
    with np.load(_arrays(ds, frame)) as z:
        cols = np.nonzero(np.isfinite(z["stripe_px"][0, :, 1]))[0]
    mid = int(np.median(cols))
    img[:, mid:] = img[:, :1].min()  # the right half of the stripe goes dark
    cv2.imwrite(str(ds / frame["file"]), img)
    report = check_dataset(ds)
    fc = next(f for f in report.frames if f.frame_id == frame["id"])
    figs = {g.name: g for g in fc.figures}
    assert not figs["truth_dark"].ok
    assert figs["truth_dark"].value == pytest.approx((cols >= mid).mean(), abs=0.02)
    assert _failing(report) == {frame["id"]}


@pytest.mark.slow
def test_light_without_truth_is_caught(preset_datasets: dict[str, Path], tmp_path: Path) -> None:
    """A second bright line where the truth has none (a wrong truth for it)."""
    import cv2

    ds = _copy(preset_datasets["shao2018_cylinder"], tmp_path)
    frame = _first(ds, "stripe")
    img = cv2.imread(str(ds / frame["file"]), cv2.IMREAD_UNCHANGED)
    with np.load(_arrays(ds, frame)) as z:
        v = z["stripe_px"][0, :, 1]
        mask = z["mask"]
    row = int(np.nanmedian(v)) + 40
    img[row, mask[row]] = img.max()
    cv2.imwrite(str(ds / frame["file"]), img)
    report = check_dataset(ds)
    fc = next(f for f in report.frames if f.frame_id == frame["id"])
    assert not {g.name: g for g in fc.figures}["light_untrue"].ok


@pytest.mark.slow
def test_a_dark_crossing_is_caught(preset_datasets: dict[str, Path], tmp_path: Path) -> None:
    """The sheet painted out (the face's level around it) where the truth says it crosses
    the rows: every crossing the check counts is dark, the dots are still found, and only
    that frame fails."""
    import cv2

    ds = _copy(preset_datasets["shao2018_lightplane"], tmp_path)
    frame = _first(ds, "light_plane")
    img = cv2.imread(str(ds / frame["file"]), cv2.IMREAD_UNCHANGED)
    with np.load(_arrays(ds, frame)) as z:
        cross = z["crossing_px"][np.isfinite(z["crossing_px"]).all(1)]
    assert len(cross)
    for u, v in np.rint(cross).astype(int):
        face = np.median(img[v - 12 : v + 13, u - 4 : u + 5])
        img[v - 4 : v + 5, u - 2 : u + 3] = face
    cv2.imwrite(str(ds / frame["file"]), img)
    report = check_dataset(ds)
    fc = next(f for f in report.frames if f.frame_id == frame["id"])
    figs = {g.name: g for g in fc.figures}
    assert figs["crossing_dark"].value == 1.0
    assert not figs["crossing_dark"].ok
    assert figs["dots_unfound"].ok
    assert _failing(report) == {frame["id"]}


@pytest.mark.slow
@pytest.mark.parametrize("damage", ["missing", "truncated_truth", "wrong_size", "outside"])
def test_damaged_files_are_named(
    preset_datasets: dict[str, Path], tmp_path: Path, damage: str
) -> None:
    import cv2

    ds = _copy(preset_datasets["shao2018_lightplane"], tmp_path)
    frames = _frames(ds)
    frame = frames[1]
    if damage == "missing":
        (ds / frame["file"]).unlink()
    elif damage == "truncated_truth":
        path = _arrays(ds, frame)
        data = path.read_bytes()
        path.write_bytes(data[: len(data) // 2])
    elif damage == "wrong_size":
        img = cv2.imread(str(ds / frame["file"]), cv2.IMREAD_UNCHANGED)
        cv2.imwrite(str(ds / frame["file"]), img[:-2, :])
    else:
        frames[1]["file"] = "../elsewhere.png"
        (ds / "frames.json").write_text(json.dumps({"frames": frames}))
    report = check_dataset(ds)
    assert _failing(report) == {frame["id"]}
    fc = next(f for f in report.frames if f.frame_id == frame["id"])
    assert len(fc.problems) == 1
    # the other frames are still checked
    assert all(f.figures for f in report.frames if f.frame_id != frame["id"])


@pytest.mark.slow
def test_cli_exit_codes(
    preset_datasets: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    good = preset_datasets["shao2018_lightplane"]
    out = tmp_path / "check.json"
    assert main(["check", str(good), "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "light_plane: 9 frames, 0 past a threshold" in text
    assert "check: ok (9 light_plane)" in text
    saved = json.loads(out.read_text())
    assert saved["ok"] is True and len(saved["frames"]) == 9

    bad = _copy(good, tmp_path)
    frame = _first(bad, "light_plane")
    _edit_truth(bad, frame, points_px=lambda a: a + 0.3)
    assert main(["check", str(bad)]) == 1
    captured = capsys.readouterr()
    assert f"boresim check: {frame['id']}: dot_bias_px" in captured.err

    assert main(["check", str(tmp_path / "nothing")]) == 2
    assert "not a boresim dataset" in capsys.readouterr().err

    no_truth = _copy(good, tmp_path / "no_truth")
    shutil.rmtree(no_truth / TRUTH_DIR)
    assert main(["check", str(no_truth)]) == 0
    captured = capsys.readouterr()
    assert "check: ok (9 light_plane; no truth/: files only)" in captured.out
    assert "Traceback" not in captured.out + captured.err


@pytest.mark.slow
@pytest.mark.parametrize("name", PRESET_NAMES)
def test_a_dataset_without_truth_gets_the_file_checks_only(
    preset_datasets: dict[str, Path], tmp_path: Path, name: str
) -> None:
    """truth/ deleted (a real rig's dataset): every frame is checked as files only, and the
    file checks still name a damaged image."""
    import cv2

    ds = _copy(preset_datasets[name], tmp_path)
    shutil.rmtree(ds / TRUTH_DIR)
    report = check_dataset(ds)
    assert report.ok, report.failures
    assert not report.has_truth and report.to_json()["truth"] is False
    assert len(report.frames) == len(_frames(ds))
    for fc in report.frames:
        assert not fc.figures and not fc.problems and "files only" in fc.note, fc

    frame = _frames(ds)[-1]
    img = cv2.imread(str(ds / frame["file"]), cv2.IMREAD_UNCHANGED)
    cv2.imwrite(str(ds / frame["file"]), img[:-2, :])
    report = check_dataset(ds)
    assert _failing(report) == {frame["id"]}


@pytest.mark.slow
@pytest.mark.parametrize(
    "damage",
    [
        "no_truth_key",
        "no_truth_entry",
        "not_an_object",
        "bad_pattern",
        "fringe_truth_gone",
        "bad_inner",
    ],
)
def test_malformed_entries_are_problems_not_tracebacks(
    preset_datasets: dict[str, Path], tmp_path: Path, damage: str
) -> None:
    ds = _copy(preset_datasets["trapezoid_projector_camera"], tmp_path)
    frames = _frames(ds)
    truth = _truth_json(ds)
    fringe = [f for f in frames if f["kind"] == "fringe"]
    board = next(f for f in frames if f["kind"] == "checkerboard")
    if damage == "no_truth_key":  # a truth entry with no arrays: that frame has no truth
        del truth["frames"][board["id"]]["arrays"]
    elif damage == "no_truth_entry":  # the dataset has truth, but none for this frame
        del truth["frames"][board["id"]]
    elif damage == "not_an_object":
        frames.append("stripe-9999")  # type: ignore[arg-type]
    elif damage == "bad_pattern":
        fringe[1]["pattern"]["count"] = None
    elif damage == "fringe_truth_gone":
        frames = [f for f in frames if f["id"] != fringe[0]["id"]]
    else:
        board["pattern"]["inner_corners"] = [3, 3]
        _edit_truth(ds, board, inner_corners=lambda a: np.array([2, 2]))
    (ds / "frames.json").write_text(json.dumps({"frames": frames}))
    (ds / TRUTH_FILE).write_text(json.dumps(truth))
    report = check_dataset(ds)
    if damage == "no_truth_key":
        fc = next(f for f in report.frames if f.frame_id == board["id"])
        assert fc.ok and not fc.figures and "files only" in fc.note
        return
    if damage == "bad_inner":  # the grid falls back to the truth's own corner count
        assert report.ok, report.failures
        return
    assert not report.ok
    expected = {
        "no_truth_entry": board["id"],
        "not_an_object": "#",
        "bad_pattern": fringe[1]["id"],
        "fringe_truth_gone": fringe[1]["id"],
    }[damage]
    assert any(line.startswith(expected) for line in report.failures), report.failures


@pytest.mark.slow
def test_a_stripe_without_truth_is_caught(preset_datasets: dict[str, Path], tmp_path: Path) -> None:
    ds = _copy(preset_datasets["shao2018_cylinder"], tmp_path)
    frame = _first(ds, "stripe")
    _edit_truth(ds, frame, stripe_px=lambda a: np.where(np.isnan(a), a, np.nan))
    fc = next(f for f in check_dataset(ds).frames if f.frame_id == frame["id"])
    assert {g.name: g for g in fc.figures}["light_untrue"].value == 1.0
    assert not fc.ok


@pytest.mark.slow
@pytest.mark.parametrize(
    ("name", "kind", "override", "checked"),
    [
        ("shao2018_cylinder", "stripe", "laser.power_mw=10", True),  # peak ≈ 30 × the noise
        ("shao2018_cylinder", "stripe", "laser.power_mw=2.5", False),  # ≈ 8 ×: too weak
        ("shao2018_checkerboard", "checkerboard", "camera.exposure_s=0.0002", True),  # ≈ 13 ×
        ("shao2018_checkerboard", "checkerboard", "camera.exposure_s=0.00005", False),  # ≈ 4 ×
    ],
)
def test_weak_light_is_checked_within_its_noise_or_not_at_all(
    tmp_path: Path, variant: str, name: str, kind: str, override: str, checked: bool
) -> None:
    """A correct truth under weak light never fails: position thresholds widen with the
    noise the image shows, and a frame too dark to verify gets a note instead of figures."""
    ds = render_preset(name, tmp_path / "ds", variant, {kind: (1, 3)}, [override])
    report = check_dataset(ds)
    assert report.ok, report.failures
    for fc in report.frames:
        if checked:
            figs = {g.name: g for g in fc.figures}
            rms = figs["stripe_rms_px" if kind == "stripe" else "corner_rms_px"]
            assert rms.threshold > THRESHOLDS[rms.name]  # widened by the measured noise
        else:
            assert not fc.figures and "too weak to check" in fc.note
    if checked:  # and a shifted truth is still caught at this light level
        frame = _first(ds, kind)
        field = "stripe_px" if kind == "stripe" else "corners_px"

        def moved(a: np.ndarray) -> np.ndarray:
            a = a.copy()
            a[..., 1] += 0.5
            return a

        _edit_truth(ds, frame, **{field: moved})
        assert frame["id"] in _failing(check_dataset(ds))
