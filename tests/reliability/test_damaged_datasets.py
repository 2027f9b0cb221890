"""Damaged datasets and calibration files, through every command that reads them.

Each case copies a small good dataset, damages one thing, plants an earlier result where
the command writes, and runs the command in this process. Bad input must exit 2 with a
message naming the damaged file (or field), raise nothing, and leave the earlier result
as it was; a dataset that is readable but unusable (blank images) is a stage failure
(exit 1) whose report goes beside the earlier result, never over it.

The datasets: Shao 2018 checkerboard, step target and calibration cylinder rendered at a
quarter size (six board poses), the rifled-bore scan at two stations, and a synthetic
fringe dataset (three poses) in the renderer's layout.
"""

from __future__ import annotations

import contextlib
import io
import json
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from boresim.cli import main
from boresim.render.pipeline import render_dataset
from boresim.scene import load_scene, scene_from_dict, scene_to_dict, with_image_scale

REPO = Path(__file__).resolve().parents[2]
SCENES = REPO / "scenes"
EARLIER = b'{"an": "earlier result"}\n'


def run(*argv: str) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        rc = main([str(a) for a in argv])
    return rc, err.getvalue()


def _scene(name: str, scale: float = 0.25, keep_poses: int | None = None, **over: Any) -> Any:
    s = with_image_scale(load_scene(SCENES / f"{name}.toml"), scale)
    d = scene_to_dict(s)
    if keep_poses is not None:
        d["trajectory"]["target_poses"] = d["trajectory"]["target_poses"][:keep_poses]
    for k, v in over.items():
        d["trajectory"][k] = v
    return scene_from_dict(d)


@pytest.fixture(scope="module")
def base(tmp_path_factory: pytest.TempPathFactory, variant: str) -> dict[str, Path]:
    """The good datasets and the good calibration files made from them."""
    from fringe_data import CAM, PROJ, T_CP, write_fringe_dataset

    root = tmp_path_factory.mktemp("good")
    render_dataset(_scene("shao2018_checkerboard", keep_poses=6), root / "cb", variant=variant)
    render_dataset(_scene("shao2018_lightplane"), root / "lp", variant=variant)
    render_dataset(_scene("shao2018_cylinder"), root / "cyl", variant=variant)
    rifled = _scene(
        "rifled_bore_scan",
        probe_scan={"z_start_mm": 20.0, "z_step_mm": 60.0, "count": 2, "rolls_deg": [0.0]},
    )
    render_dataset(rifled, root / "rifled", variant=variant)
    write_fringe_dataset(root / "fringe", 3, np.random.default_rng(7))
    cam, lsr = root / "camera.json", root / "laser.json"
    assert run("calibrate", "camera", root / "cb", "-o", cam)[0] == 0
    assert run("calibrate", "laser", root / "lp", root / "cyl", "--camera", cam, "-o", lsr)[0] == 0
    block = {
        "camera": {"image_size": list(CAM.image_size), "K": CAM.K.tolist(), "dist": [0.0] * 5},
        "projector": {
            "image_size": list(PROJ.image_size),
            "K": PROJ.K.tolist(),
            "dist": [0.0] * 5,
        },
        "T_cam_proj": T_CP.tolist(),
    }
    (root / "projector.json").write_text(json.dumps({"selected": block}))
    return {
        "cb": root / "cb",
        "lp": root / "lp",
        "cyl": root / "cyl",
        "rifled": root / "rifled",
        "fringe": root / "fringe",
        "camera": cam,
        "laser": lsr,
        "projector": root / "projector.json",
    }


# --------------------------------------------------------------------------- damages
# Each takes the copied dataset and the frame kind to hit and returns the text the message
# must contain (a file name or a field).


def _frames(d: Path) -> dict[str, Any]:
    return dict(json.loads((d / "frames.json").read_text()))


def _first(d: Path, kind: str) -> dict[str, Any]:
    return next(f for f in _frames(d)["frames"] if f.get("kind") == kind)


def _first_image(d: Path, kind: str) -> Path:
    return d / _first(d, kind)["file"]


def _edit_frames(d: Path, fn: Callable[[list[dict[str, Any]]], None]) -> None:
    fr = _frames(d)
    fn(fr["frames"])
    (d / "frames.json").write_text(json.dumps(fr))


def _edit_rig(d: Path, fn: Callable[[dict[str, Any]], None]) -> None:
    rig = json.loads((d / "rig.json").read_text())
    fn(rig)
    (d / "rig.json").write_text(json.dumps(rig))


def _rewrite(p: Path, fn: Callable[[np.ndarray], np.ndarray]) -> str:
    img = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
    cv2.imwrite(str(p), fn(img))
    return p.name


def _index_of(d: Path, kind: str) -> int:
    return next(i for i, f in enumerate(_frames(d)["frames"]) if f.get("kind") == kind)


def d_missing(d: Path, k: str) -> str:
    p = _first_image(d, k)
    p.unlink()
    return p.name


def d_zero_bytes(d: Path, k: str) -> str:
    p = _first_image(d, k)
    p.write_bytes(b"")
    return p.name


def d_truncated(d: Path, k: str) -> str:
    p = _first_image(d, k)
    p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])
    return p.name


def d_not_an_image(d: Path, k: str) -> str:
    p = _first_image(d, k)
    p.write_text("hello")
    return p.name


def d_half_size(d: Path, k: str) -> str:
    return _rewrite(_first_image(d, k), lambda im: im[::2, ::2])


def d_8_bit(d: Path, k: str) -> str:
    return _rewrite(_first_image(d, k), lambda im: (im >> 4).astype(np.uint8))


def d_over_bit_depth(d: Path, k: str) -> str:
    return _rewrite(_first_image(d, k), lambda im: np.full_like(im, 60000))


def d_folder_for_image(d: Path, k: str) -> str:
    p = _first_image(d, k)
    p.unlink()
    p.mkdir()
    return p.name


def d_frames_not_json(d: Path, k: str) -> str:
    (d / "frames.json").write_text("{not json")
    return "frames.json"


def d_frames_not_entries(d: Path, k: str) -> str:
    (d / "frames.json").write_text('{"frames": [1, 2, 3]}')
    return "frames.json"


def d_duplicate_id(d: Path, k: str) -> str:
    _edit_frames(d, lambda fr: fr.append(dict(fr[_index_of(d, k)])))
    return "duplicate"


def d_one_file_two_ids(d: Path, k: str) -> str:
    def dup(fr: list[dict[str, Any]]) -> None:
        fr.append({**fr[_index_of(d, k)], "id": "again"})

    _edit_frames(d, dup)
    return "counted twice"


def d_outside(d: Path, k: str) -> str:
    shutil.copy(_first_image(d, k), d.parent / "outside.png")
    _edit_frames(d, lambda fr: fr[_index_of(d, k)].update(file="../outside.png"))
    return "outside the dataset"


def d_absolute(d: Path, k: str) -> str:
    target = d.parent / "absolute.png"
    shutil.copy(_first_image(d, k), target)
    _edit_frames(d, lambda fr: fr[_index_of(d, k)].update(file=str(target)))
    return "outside the dataset"


def d_no_frames_json(d: Path, k: str) -> str:
    (d / "frames.json").unlink()
    return "frames.json"


def d_no_rig_json(d: Path, k: str) -> str:
    (d / "rig.json").unlink()
    return "rig.json"


def d_schema_1(d: Path, k: str) -> str:
    h = json.loads((d / "dataset.json").read_text())
    (d / "dataset.json").write_text(json.dumps({**h, "schema_version": 1}))
    return "schema_version"


def d_rig_K_nan(d: Path, k: str) -> str:
    _edit_rig(d, lambda r: r["camera"]["K"][0].__setitem__(0, float("nan")))
    return "camera.K"


def d_rig_no_size(d: Path, k: str) -> str:
    _edit_rig(d, lambda r: r["camera"].pop("image_size"))
    return "camera.image_size"


def d_rig_camera_text(d: Path, k: str) -> str:
    _edit_rig(d, lambda r: r.__setitem__("camera", "JAI"))
    return "no camera block"


def d_rig_not_object(d: Path, k: str) -> str:
    (d / "rig.json").write_text("[1, 2]")
    return "rig.json"


def d_kind_missing(d: Path, k: str) -> str:
    _edit_frames(d, lambda fr: fr[_index_of(d, k)].pop("kind"))
    return "kind"


def d_exposure_text(d: Path, k: str) -> str:
    _edit_frames(d, lambda fr: fr[_index_of(d, k)].update(exposure_s="fast"))
    return "exposure_s"


def d_stage_nan(d: Path, k: str) -> str:
    _edit_frames(d, lambda fr: fr[_index_of(d, k)].update(stage={"z_mm": None, "roll_deg": 0.0}))
    return "stage"


def d_rig_part_text(d: Path, k: str) -> str:
    _edit_rig(d, lambda r: r["part"].__setitem__("bore_diameter_mm", "wide"))
    return "part.bore_diameter_mm"


def d_rig_station_none(d: Path, k: str) -> str:
    _edit_rig(d, lambda r: r["stations"][0].__setitem__("z_mm", None))
    return "stations.0"


def d_rig_probe_text(d: Path, k: str) -> str:
    _edit_rig(d, lambda r: r.__setitem__("probe", {"laser_z_mm": "far"}))
    return "probe.laser_z_mm"


def d_no_frames_of_kind(d: Path, k: str) -> str:
    _edit_frames(d, lambda fr: [f.update(kind="other") for f in fr])
    return str(d)


def d_two_problems(d: Path, k: str) -> str:
    """Two damaged files: both are reported at once."""
    frames = [f for f in _frames(d)["frames"] if f.get("kind") == k]
    a, b = d / frames[0]["file"], d / frames[1]["file"]
    a.unlink()
    b.write_bytes(b"")
    return f"{a.name}|{b.name}"


DAMAGES = {
    name.removeprefix("d_"): fn
    for name, fn in dict(globals()).items()
    if name.startswith("d_") and callable(fn)
}

#: command → (dataset, frame kind damaged, argv builder (dataset, out folder, base),
#: the output the command writes)
COMMANDS: dict[str, tuple[str, str, Callable[..., list[Any]], str]] = {
    "camera": (
        "cb",
        "checkerboard",
        lambda d, o, b: ["calibrate", "camera", d, "-o", o / "camera.json"],
        "camera.json",
    ),
    "laser": (
        "lp",
        "light_plane",
        lambda d, o, b: ["calibrate", "laser", d, "--camera", b["camera"], "-o", o / "l.json"],
        "l.json",
    ),
    "measure": (
        "cyl",
        "stripe",
        lambda d, o, b: [
            "measure",
            d,
            "--camera",
            b["camera"],
            "--laser",
            b["laser"],
            "-o",
            o / "m",
        ],
        "m/measure.json",
    ),
    "rifled": (
        "rifled",
        "stripe",
        lambda d, o, b: ["measure", d, "--camera", b["camera"], "-o", o / "m"],
        "m/measure.json",
    ),
    "projector": (
        "fringe",
        "fringe",
        lambda d, o, b: ["calibrate", "projector", d, "-o", o / "p.json"],
        "p.json",
    ),
    "reconstruct": (
        "fringe",
        "fringe",
        lambda d, o, b: ["reconstruct", d, "--calibration", b["projector"], "-o", o / "c.ply"],
        "c.ply",
    ),
}

COMMON = [
    "missing",
    "zero_bytes",
    "truncated",
    "not_an_image",
    "half_size",
    "8_bit",
    "over_bit_depth",
    "frames_not_json",
    "frames_not_entries",
    "duplicate_id",
    "one_file_two_ids",
    "outside",
    "absolute",
    "no_frames_json",
    "rig_K_nan",
    "two_problems",
]
CASES = (
    [
        ("camera", dmg)
        for dmg in DAMAGES
        if dmg not in ("stage_nan", "rig_part_text", "rig_station_none", "rig_probe_text")
    ]
    + [("laser", dmg) for dmg in [*COMMON, "exposure_text", "no_frames_of_kind"]]
    + [
        ("measure", dmg)
        for dmg in [
            *COMMON,
            "stage_nan",
            "rig_part_text",
            "rig_station_none",
            "rig_probe_text",
            "kind_missing",
        ]
    ]
    + [("rifled", dmg) for dmg in ("truncated", "half_size", "stage_nan", "rig_part_text")]
    + [("projector", dmg) for dmg in ("missing", "truncated", "over_bit_depth", "outside")]
    + [("reconstruct", dmg) for dmg in ("missing", "half_size", "one_file_two_ids")]
)


def _setup(base: dict[str, Path], tmp: Path, command: str) -> tuple[Path, Path, list[Any], Path]:
    key, _, argv, output = COMMANDS[command]
    d = tmp / "ds"
    shutil.copytree(base[key], d, ignore=shutil.ignore_patterns(".lock"))
    out = tmp / "out"
    (out / output).parent.mkdir(parents=True, exist_ok=True)
    (out / output).write_bytes(EARLIER)
    return d, out, argv(d, out, base), out / output


def test_more_than_forty_damaged_datasets_across_the_commands() -> None:
    assert len(CASES) >= 40
    assert {c for c, _ in CASES} == set(COMMANDS)


@pytest.mark.parametrize(("command", "damage"), CASES, ids=[f"{c}-{d}" for c, d in CASES])
def test_a_damaged_dataset_is_refused_naming_the_file_and_keeps_the_result(
    base: dict[str, Path], tmp_path: Path, command: str, damage: str
) -> None:
    d, _out, argv, output = _setup(base, tmp_path, command)
    names = DAMAGES[damage](d, COMMANDS[command][1])
    rc, err = run(*argv)
    assert rc == 2, err
    assert "Traceback" not in err
    for name in names.split("|"):
        assert name in err, err
    assert output.read_bytes() == EARLIER


@pytest.mark.parametrize("command", ["camera", "laser", "measure", "projector", "reconstruct"])
def test_blank_images_are_a_failure_that_keeps_the_earlier_result(
    base: dict[str, Path], tmp_path: Path, command: str
) -> None:
    d, _out, argv, output = _setup(base, tmp_path, command)
    kind = COMMANDS[command][1]
    for f in _frames(d)["frames"]:
        if f.get("kind") == kind:
            _rewrite(d / f["file"], np.zeros_like)
    rc, err = run(*argv)
    assert rc == 1, err
    assert "failed" in err
    assert output.read_bytes() == EARLIER


# --------------------------------------------------------------------------- input files


def _camera_variant(base: dict[str, Path], fn: Callable[[dict[str, Any]], None]) -> str:
    d = json.loads(base["camera"].read_text())
    fn(d)
    return json.dumps(d)


CAMERA_FILES: dict[str, Callable[[dict[str, Path]], tuple[str | None, str]]] = {
    "not_json": lambda b: ("{", "not a JSON camera"),
    "a_list": lambda b: ("[1, 2]", "JSON object"),
    "no_K": lambda b: (_camera_variant(b, lambda d: d["camera"].pop("K")), "no successful"),
    "K_nan": lambda b: (
        _camera_variant(b, lambda d: d["camera"]["K"][0].__setitem__(0, float("nan"))),
        "not finite",
    ),
    "fx_zero": lambda b: (
        _camera_variant(b, lambda d: d["camera"]["K"][0].__setitem__(0, 0.0)),
        "positive",
    ),
    "other_size": lambda b: (
        _camera_variant(b, lambda d: d["camera"].__setitem__("image_size", [100, 50])),
        "100x50",
    ),
    "missing": lambda b: (None, "no such"),
    "a_folder": lambda b: ("", "is a folder"),
}


@pytest.mark.parametrize("case", sorted(CAMERA_FILES))
@pytest.mark.parametrize("command", ["laser", "measure"])
def test_a_bad_camera_file_is_refused(
    base: dict[str, Path], tmp_path: Path, command: str, case: str
) -> None:
    text, expect = CAMERA_FILES[case](base)
    cam = tmp_path / "bad_camera.json"
    if text == "":
        cam.mkdir()
    elif text is not None:
        cam.write_text(text)
    d = base["lp"] if command == "laser" else base["cyl"]
    out = tmp_path / "out"
    argv = (
        ["calibrate", "laser", d, "--camera", cam, "-o", out / "l.json"]
        if command == "laser"
        else ["measure", d, "--camera", cam, "-o", out]
    )
    rc, err = run(*argv)
    assert rc == 2 and expect in err and str(cam) in err, err
    assert not out.exists()


def test_a_garbage_opencv_yaml_camera_is_refused(base: dict[str, Path], tmp_path: Path) -> None:
    cam = tmp_path / "camera.yaml"
    cam.write_text("garbage: [")
    rc, err = run("measure", base["cyl"], "--camera", cam, "-o", tmp_path / "out")
    assert rc == 2 and "camera.yaml" in err, err


def _laser_variant(base: dict[str, Path], fn: Callable[[dict[str, Any]], None]) -> str:
    d = json.loads(base["laser"].read_text())
    fn(d)
    return json.dumps(d)


LASER_FILES: dict[str, Callable[[dict[str, Path]], tuple[str, str]]] = {
    "not_json": lambda b: ("{", "not a readable laser calibration"),
    "other_kind": lambda b: ('{"kind": "camera_calibration"}', "laser_calibration"),
    "plane_nan": lambda b: (
        _laser_variant(b, lambda d: d["light_plane"].__setitem__("plane_cam", [float("nan")] * 4)),
        "plane_cam",
    ),
    "no_v_ref": lambda b: (
        _laser_variant(b, lambda d: d["depth_relation"].pop("v_ref_px")),
        "v_ref_px",
    ),
    "v_ref_all_nan": lambda b: (
        _laser_variant(
            b,
            lambda d: d["depth_relation"].__setitem__(
                "v_ref_px", [None] * len(d["depth_relation"]["v_ref_px"])
            ),
        ),
        "v_ref_px",
    ),
    "coeffs_nan": lambda b: (
        _laser_variant(
            b, lambda d: d["depth_relation"]["relation"].__setitem__("coeffs", [[float("nan")]])
        ),
        "coefficients",
    ),
}


@pytest.mark.parametrize("case", sorted(LASER_FILES))
def test_a_bad_laser_file_is_refused_and_keeps_the_measurement(
    base: dict[str, Path], tmp_path: Path, case: str
) -> None:
    text, expect = LASER_FILES[case](base)
    lsr = tmp_path / "bad_laser.json"
    lsr.write_text(text)
    out = tmp_path / "m"
    out.mkdir()
    (out / "measure.json").write_bytes(EARLIER)
    rc, err = run("measure", base["cyl"], "--camera", base["camera"], "--laser", lsr, "-o", out)
    assert rc == 2 and expect in err, err
    assert (out / "measure.json").read_bytes() == EARLIER


def test_a_bad_projector_calibration_is_refused(base: dict[str, Path], tmp_path: Path) -> None:
    good = json.loads(base["projector"].read_text())
    cases = {
        "camera_file": (base["camera"].read_text(), "not a projector calibration"),
        "T_nan": (
            json.dumps({"selected": {**good["selected"], "T_cam_proj": [[float("nan")] * 4] * 4}}),
            "T_cam_proj",
        ),
        "T_shape": (
            json.dumps({"selected": {**good["selected"], "T_cam_proj": [[1.0, 0.0]]}}),
            "4x4",
        ),
    }
    for name, (text, expect) in cases.items():
        cal = tmp_path / f"{name}.json"
        cal.write_text(text)
        rc, err = run("reconstruct", base["fringe"], "--calibration", cal, "-o", tmp_path / "c.ply")
        assert rc == 2 and expect in err, (name, err)
        assert not (tmp_path / "c.ply").exists()


# --------------------------------------------------------------------------- outputs


def test_output_paths_that_cannot_be_written_are_refused_before_any_work(
    base: dict[str, Path], tmp_path: Path
) -> None:
    a_file = tmp_path / "file.txt"
    a_file.write_text("x")
    cases = [
        (["calibrate", "camera", base["cb"], "-o", tmp_path], "is a folder"),
        (["calibrate", "camera", base["cb"], "-o", a_file / "c.json"], "is a file"),
        (["measure", base["cyl"], "--camera", base["camera"], "-o", a_file], "is a file"),
        (["calibrate", "laser", base["lp"], "--camera", base["camera"], "-o", tmp_path], "folder"),
        (
            ["reconstruct", base["fringe"], "--calibration", base["projector"], "-o", tmp_path],
            "folder",
        ),
        (["render", SCENES / "shao2018_checkerboard.toml", "-o", a_file], "is a file"),
        (["check", base["cb"], "--json", tmp_path], "is a folder"),
    ]
    for argv, expect in cases:
        rc, err = run(*argv)
        assert rc == 2 and expect in err, (argv, err)
    assert a_file.read_text() == "x"


# --------------------------------------------------------------------------- truth


def test_a_damaged_truth_keeps_the_result_and_refuses_only_the_score(
    base: dict[str, Path], tmp_path: Path
) -> None:
    d = tmp_path / "cb"
    shutil.copytree(base["cb"], d, ignore=shutil.ignore_patterns(".lock"))
    (d / "truth" / "truth.json").write_text("{")
    rc, err = run("calibrate", "camera", d, "-o", tmp_path / "camera.json")
    assert rc == 2 and "not scored" in err and "truth.json" in err, err
    assert json.loads((tmp_path / "camera.json").read_text())["kind"] == "camera_calibration"
    assert not (tmp_path / "camera.score.json").exists()
    rc, err = run("score", tmp_path / "camera.json", d)
    assert rc == 2 and "truth.json" in err, err

    lp = tmp_path / "lp"
    shutil.copytree(base["lp"], lp, ignore=shutil.ignore_patterns(".lock"))
    npz = sorted((lp / "truth").glob("*.npz"))[0]
    npz.write_bytes(npz.read_bytes()[:100])
    rc, err = run("score", base["laser"], lp, base["cyl"])
    assert rc == 2 and "cannot score" in err, err

    fr = tmp_path / "fringe"
    shutil.copytree(base["fringe"], fr, ignore=shutil.ignore_patterns(".lock"))
    for npz in (fr / "truth").glob("*.npz"):
        npz.write_bytes(npz.read_bytes()[: npz.stat().st_size // 2])
    for argv, out in (
        (("calibrate", "projector", fr, "-o", tmp_path / "p.json"), tmp_path / "p.json"),
        (
            ("reconstruct", fr, "--calibration", base["projector"], "-o", tmp_path / "c.ply"),
            tmp_path / "c.ply",
        ),
    ):
        rc, err = run(*argv)
        assert rc == 2 and "not scored" in err and "damaged truth arrays" in err, (argv, err)
        assert "Traceback" not in err and out.stat().st_size > 0


def test_check_reports_every_damaged_frame_without_a_traceback(
    base: dict[str, Path], tmp_path: Path
) -> None:
    d = tmp_path / "cb"
    shutil.copytree(base["cb"], d, ignore=shutil.ignore_patterns(".lock"))
    frames = _frames(d)["frames"]
    (d / frames[0]["file"]).write_bytes(b"")
    _rewrite(d / frames[1]["file"], lambda im: im[::2, ::2])
    npz = d / "truth" / f"{Path(frames[2]['file']).stem}.npz"
    npz.write_bytes(b"PK")
    rc, err = run("check", d)
    assert rc == 1, err
    assert "Traceback" not in err


def test_check_reports_a_damaged_rig_and_blank_images(
    base: dict[str, Path], tmp_path: Path
) -> None:
    d = tmp_path / "cyl"
    shutil.copytree(base["cyl"], d, ignore=shutil.ignore_patterns(".lock"))
    d_rig_part_text(d, "stripe")
    frames = _frames(d)["frames"]
    _rewrite(d / frames[0]["file"], np.zeros_like)
    rc, err = run("check", d)
    assert rc == 1, err
    assert "part.bore_diameter_mm" in err, err
    assert "constant image" in err, err


def test_a_folder_of_images_is_checked_whole_before_detection(
    base: dict[str, Path], tmp_path: Path
) -> None:
    folder = tmp_path / "images"
    folder.mkdir()
    frames = [f for f in _frames(base["cb"])["frames"] if f.get("kind") == "checkerboard"]
    for f in frames[:4]:
        shutil.copy(base["cb"] / f["file"], folder / Path(f["file"]).name)
    (folder / "junk.png").write_text("not an image")
    small = _rewrite(folder / Path(frames[1]["file"]).name, lambda im: im[::2, ::2])
    rc, err = run(
        "calibrate",
        "camera",
        folder,
        "--board",
        "10x7",
        "--square-mm",
        "4",
        "-o",
        tmp_path / "c.json",
    )
    assert rc == 2, err
    assert "2 problem(s)" in err and "junk.png" in err and small in err, err
    assert not (tmp_path / "c.json").exists()
