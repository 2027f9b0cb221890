"""The calibration chain as a user runs it, on rendered Shao 2018 datasets (half size), and the
wall between what a rig records and the truth:

- every command gives byte-identical results with ``truth/`` deleted;
- no value that exists only in the truth (the as-built camera, the drawn deviations)
  appears in any file outside ``truth/``;
- the errors against the truth include the propagated calibration error, and zeroing the
  tolerances (the ideal rig) shrinks them; on the ideal rig the chain recovers the truth
  within the noise.
"""

from __future__ import annotations

import contextlib
import io
import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from boresim.cli import main
from boresim.render.pipeline import render_dataset
from boresim.rig import as_built
from boresim.scene import Scene, Tolerances, load_scene, with_image_scale

SCENES = Path(__file__).resolve().parents[2] / "scenes"
#: the as-built camera of the half-size rig, with digits no nominal value has
CAMERA = {
    "camera.fx_px": 985.2390123,
    "camera.fy_px": 986.9550321,
    "camera.cx_px": 332.8290456,
    "camera.cy_px": 271.4015789,
}
DIST_K1 = -0.0910234567
DATASETS = (
    ("shao2018_checkerboard", "cb"),
    ("shao2018_lightplane", "lp"),
    ("shao2018_cylinder", "cyl"),
)


def rig_scene(name: str, ideal: bool) -> Scene:
    s = with_image_scale(load_scene(SCENES / f"{name}.toml"), 0.5)
    cam = s.camera.model_copy(
        update={k.split(".")[1]: v for k, v in CAMERA.items()}
        | {"dist": (DIST_K1, *s.camera.dist[1:])}
    )
    s = s.model_copy(update={"camera": cam})
    if ideal:
        s = s.model_copy(update={"tolerances": Tolerances.ideal()})
    return s


def run(*argv: str) -> int:
    with contextlib.redirect_stdout(io.StringIO()):
        return main(list(argv))


def chain(root: Path, out: Path) -> dict[str, int]:
    """The chain of docs/chain.md on the datasets in ``root``; outputs in ``out``."""
    cam = out / "camera.json"
    d = {k: str(root / k) for _, k in DATASETS}
    return {
        "camera": run("calibrate", "camera", d["cb"], "-o", str(cam)),
        "laser": run(
            "calibrate",
            "laser",
            d["lp"],
            d["cyl"],
            "--camera",
            str(cam),
            "-o",
            str(out / "laser.json"),
        ),
        "measure": run(
            "measure",
            d["cyl"],
            "--camera",
            str(cam),
            "--laser",
            str(out / "laser.json"),
            "-o",
            str(out / "measure"),
        ),
    }


def _rig(tmp_path_factory: pytest.TempPathFactory, variant: str, ideal: bool) -> dict[str, Any]:
    root = tmp_path_factory.mktemp("ideal" if ideal else "realistic")
    scenes = {}
    for name, key in DATASETS:
        scenes[key] = rig_scene(name, ideal)
        render_dataset(scenes[key], root / key, variant=variant)
    out = root / "out"
    rc = chain(root, out)
    assert rc == {"camera": 0, "laser": 0, "measure": 0}, rc

    def js(p: str) -> dict[str, Any]:
        return dict(json.loads((out / p).read_text()))

    return {
        "root": root,
        "out": out,
        "scenes": scenes,
        "laser_score": js("laser.score.json"),
        "measure_score": js("measure/measure.score.json"),
        "laser": js("laser.json"),
    }


@pytest.fixture(scope="module")
def realistic(tmp_path_factory: pytest.TempPathFactory, variant: str) -> dict[str, Any]:
    return _rig(tmp_path_factory, variant, ideal=False)


@pytest.fixture(scope="module")
def ideal(tmp_path_factory: pytest.TempPathFactory, variant: str) -> dict[str, Any]:
    return _rig(tmp_path_factory, variant, ideal=True)


RESULTS = (
    "camera.json",
    "camera.yaml",
    "laser.json",
    "measure/measure.json",
    "measure/surface.ply",
    "measure/measure.png",
)


def test_every_command_gives_the_same_result_without_truth(
    realistic: dict[str, Any], tmp_path: Path
) -> None:
    root = tmp_path / "rig"
    for _, key in DATASETS:
        shutil.copytree(realistic["root"] / key, root / key)
    out = tmp_path / "out"
    assert chain(root, out) == {"camera": 0, "laser": 0, "measure": 0}
    with_truth = {p: (out / p).read_bytes() for p in RESULTS}
    assert (out / "laser.score.json").exists() and (out / "measure/measure.score.json").exists()
    shutil.rmtree(out)
    for _, key in DATASETS:
        shutil.rmtree(root / key / "truth")
    assert chain(root, out) == {"camera": 0, "laser": 0, "measure": 0}
    for p, data in with_truth.items():
        assert (out / p).read_bytes() == data, p
    assert not list(out.rglob("*.score.json"))  # nothing to score against


def _true_only_values(scenes: dict[str, Scene]) -> list[float]:
    """The values that exist only in the truth: the as-built camera and every deviation
    the tolerances drew."""
    vals: list[float] = [*CAMERA.values(), DIST_K1]
    for sc in scenes.values():
        b = as_built(sc)
        if b.probe is not None:
            for m in (b.probe.camera_mirror, b.probe.laser_mirror):
                vals += [*m.tilt_deg, m.z_error_mm or 0.0]
            vals += list(b.probe.laser_tilt_error_deg or ())
            vals += list(b.probe.laser_offset_error_mm or ())
        t = b.target
        vals += list(getattr(t, "print_scale", None) or ())
        vals += list(getattr(t, "step_height_errors_mm", None) or ())
        vals += [x for row in getattr(t, "point_errors_mm", None) or [] for x in row]
        for sec in getattr(b.part, "sections", []):
            vals += list(getattr(sec, "step_depth_errors_mm", None) or [])
            vals += list(getattr(sec, "depth_errors_mm", None) or [])
        for p in b.trajectory.probe_stations():
            vals += list(p.stage_error or ())
    return [v for v in vals if v not in (0.0, 1.0)]


def test_no_true_value_outside_truth(realistic: dict[str, Any]) -> None:
    vals = _true_only_values(realistic["scenes"])
    assert len(vals) > 50
    # the leading digits of each value as JSON writes it (repr)
    needles = {repr(abs(v))[:10] for v in vals}
    files = [
        p
        for p in realistic["root"].rglob("*")
        if p.is_file()
        and "truth" not in p.relative_to(realistic["root"]).parts
        and not p.name.endswith(".score.json")
        and p.suffix in (".json", ".yaml", ".ply")
    ]
    assert {p.name for p in files} >= {"dataset.json", "rig.json", "frames.json", "laser.json"}
    for p in files:
        text = p.read_text(errors="replace")
        leaked = [n for n in needles if n in text]
        assert not leaked, (p, leaked[:5])
    # and the truth does hold them (the search can find what it looks for)
    truth = (realistic["root"] / "cyl" / "truth" / "truth.json").read_text()
    assert repr(CAMERA["camera.fx_px"])[:10] in truth


def _groove_rms_um(score: dict[str, Any], key: str) -> float:
    return float(score["summary"][key]["rms_um"])


def test_zeroing_the_tolerances_shrinks_the_errors(
    realistic: dict[str, Any], ideal: dict[str, Any]
) -> None:
    lr, li = realistic["laser_score"]["light_plane"], ideal["laser_score"]["light_plane"]
    # the mirror tilts move the sheet; the calibration sees it, the nominal probe does not
    assert lr["angle_error_mrad"] > li["angle_error_mrad"]
    tri_r = _groove_rms_um(realistic["measure_score"], "triangulated_grooves")
    tri_i = _groove_rms_um(ideal["measure_score"], "triangulated_grooves")
    assert tri_r > 2 * tri_i, (tri_r, tri_i)
    # the relative method does not triangulate: machining errors of the stepped grooves
    # it calibrates on (±5 µm) are what the realistic rig adds
    rel_r = _groove_rms_um(realistic["measure_score"], "relative_grooves")
    rel_i = _groove_rms_um(ideal["measure_score"], "relative_grooves")
    assert rel_r <= 5.0 + 3.0 * rel_i and rel_i < 5.0, (rel_r, rel_i)


def test_the_ideal_rig_recovers_the_truth_within_the_noise(ideal: dict[str, Any]) -> None:
    lp = ideal["laser"]["light_plane"]
    sc = ideal["laser_score"]["light_plane"]
    # the plane against the true sheet, in units of its reported standard deviation
    assert sc["angle_bound_ratio"] < 3.0 and sc["offset_bound_ratio"] < 3.0, sc
    # Table 2: every distance within 4 predicted standard deviations (plane covariance and
    # the dots' pixel noise, docs/calibration.md)
    for k, d in lp["table2"]["distances"].items():
        assert abs(d["error_mm"]) <= 4 * d["std_mm"], (k, d)
    # groove depths by the relative method: within 5 µm of the truth
    m = ideal["measure_score"]
    errs = [p["err_relative_mm"] for p in m["plateaus"] if "groove" in p["feature"]]
    assert errs and max(abs(e) for e in errs) <= 0.005, errs
    # triangulation carries the plane's offset error (σ(d) here tens of µm): within 3 σ
    tri = [p["err_triangulated_mm"] for p in m["plateaus"] if "groove" in p["feature"]]
    assert np.max(np.abs(tri)) <= 3 * lp["offset_std_um"] * 1e-3 + 0.005, tri


def test_score_command_rescores_a_result(realistic: dict[str, Any], tmp_path: Path) -> None:
    out, root = realistic["out"], realistic["root"]
    laser = tmp_path / "laser.json"
    shutil.copy(out / "laser.json", laser)
    assert run("score", str(laser), str(root / "lp"), str(root / "cyl")) == 0
    again = json.loads((tmp_path / "laser.score.json").read_text())
    assert again["light_plane"] == realistic["laser_score"]["light_plane"]
    assert run("score", str(laser), str(tmp_path)) == 2  # not a dataset with truth


def test_measure_replaces_a_symlink_instead_of_writing_through_it(
    realistic: dict[str, Any], tmp_path: Path
) -> None:
    out, root = tmp_path / "m", realistic["root"]
    out.mkdir()
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    for name in ("surface.ply", "measure.png"):
        (out / name).symlink_to(victim)
    cam, laser = realistic["out"] / "camera.json", realistic["out"] / "laser.json"
    argv = ["measure", str(root / "cyl"), "--camera", str(cam), "--laser", str(laser)]
    assert run(*argv, "-o", str(out)) == 0
    assert victim.read_text() == "keep me"
    assert not (out / "surface.ply").is_symlink() and (out / "surface.ply").stat().st_size > 0
