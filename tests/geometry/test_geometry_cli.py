"""`boresim build`: files written all or nothing, cache hits, scene errors exit 2."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from boresim import cli

SCENE = """
schema_version = 1
name = "tiny"

[part]
kind = "calibration_cylinder"
bore_diameter_mm = 40.0
outer_diameter_mm = 50.0
length_mm = 30.0

[[part.sections]]
kind = "stepped"
orientation = "axial"
start_mm = 5.0
length_mm = 20.0
n_steps = 2

[probe]

[target]
kind = "checkerboard"
squares = [4, 3]

[mesh]
tolerance_mm = 0.01
angular_tolerance_deg = 2.0
"""

EXPECTED = {
    "part.step",
    "part.ply",
    "camera_mirror.step",
    "camera_mirror.ply",
    "laser_mirror.step",
    "laser_mirror.ply",
    "target.step",
    "target_light.ply",
    "target_dark.ply",
    "features.json",
    "scene.json",
}


@pytest.fixture
def scene_file(tmp_path, monkeypatch):
    monkeypatch.setenv("BORESIM_CACHE_DIR", str(tmp_path / "cache"))
    p = tmp_path / "tiny.toml"
    p.write_text(SCENE)
    return p


def _leftovers(parent):
    return [p.name for p in parent.iterdir() if p.name.startswith(".")]


def test_build_writes_files_then_hits_cache(scene_file, tmp_path, capsys):
    out = tmp_path / "out"
    assert cli.main(["build", str(scene_file), "-o", str(out)]) == 0
    first = capsys.readouterr().out
    assert {p.name for p in out.iterdir()} == EXPECTED
    assert "cached" not in first and "s1.step2" in first
    feats = json.loads((out / "features.json").read_text())
    assert [f["id"] for f in feats["part"]["features"]] == ["s1.step1", "s1.step2"]
    assert json.loads((out / "scene.json").read_text())["name"] == "tiny"
    assert (out / "part.step").read_text().startswith("ISO-10303-21")
    entries = list((tmp_path / "cache" / "geometry").iterdir())
    assert len(entries) == 1 and {p.name for p in entries[0].iterdir()} == EXPECTED

    out2 = tmp_path / "out2"
    assert cli.main(["build", str(scene_file), "-o", str(out2)]) == 0
    assert "cached" in capsys.readouterr().out
    assert (out2 / "part.ply").read_bytes() == (out / "part.ply").read_bytes()
    # into an existing DIR (files replaced in place), from the cache again
    assert cli.main(["build", str(scene_file), "-o", str(out)]) == 0
    assert "cached" in capsys.readouterr().out
    assert {p.name for p in out.iterdir()} == EXPECTED
    # a different mesh setting is a different key: built again
    assert (
        cli.main(["build", str(scene_file), "-o", str(out2), "--set", "mesh.tolerance_mm=0.02"])
        == 0
    )
    assert "cached" not in capsys.readouterr().out
    assert _leftovers(tmp_path) == []


def test_invalid_scene_exit_2_and_nothing_written(scene_file, tmp_path, capsys):
    out = tmp_path / "bad"
    rc = cli.main(["build", str(scene_file), "-o", str(out), "--set", "part.sections.0.n_steps=9"])
    err = capsys.readouterr().err
    assert rc == 2
    assert "part.sections.0.n_steps" in err
    assert not out.exists() and _leftovers(tmp_path) == []
    assert not (tmp_path / "cache").exists()


def test_failure_while_writing_leaves_nothing(scene_file, tmp_path, monkeypatch, capsys):
    from boresim.geometry import mesh

    real = mesh.write_ply
    calls = []

    def flaky(m, path):
        calls.append(path)
        if len(calls) == 3:
            with open(path, "wb") as fh:
                fh.write(b"ply\nhalf")  # a half-written file, then the failure
            raise RuntimeError("disk on fire")
        real(m, path)

    monkeypatch.setattr(mesh, "write_ply", flaky)
    out = tmp_path / "out"
    assert cli.main(["build", str(scene_file), "-o", str(out)]) == 1
    assert "disk on fire" in capsys.readouterr().err
    assert not out.exists() and _leftovers(tmp_path) == []
    cache = tmp_path / "cache" / "geometry"
    assert not cache.exists() or list(cache.iterdir()) == []

    # an existing DIR is left exactly as it was
    out.mkdir()
    (out / "part.ply").write_bytes(b"old")
    calls.clear()
    assert cli.main(["build", str(scene_file), "-o", str(out), "--no-cache"]) == 1
    assert [p.name for p in out.iterdir()] == ["part.ply"]
    assert (out / "part.ply").read_bytes() == b"old"
    assert _leftovers(tmp_path) == []


def test_help_does_not_import_cadquery():
    code = (
        "import sys, contextlib, io\n"
        "from boresim import cli\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    try: cli.main(['build', '--help'])\n"
        "    except SystemExit: pass\n"
        "assert 'cadquery' not in sys.modules and 'OCP' not in sys.modules\n"
        "import boresim.geometry\n"
        "assert 'cadquery' not in sys.modules, 'importing boresim.geometry loads cadquery'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_meshes_load_in_mitsuba(scene_file, tmp_path):
    pytest.importorskip("mitsuba")
    out = tmp_path / "out"
    assert cli.main(["build", str(scene_file), "-o", str(out)]) == 0
    # in a subprocess: the Mitsuba variant is process state and must not leak into other tests
    code = (
        "import sys, mitsuba as mi\n"
        "mi.set_variant('scalar_rgb')\n"
        "import trimesh\n"
        "for f in sys.argv[1:]:\n"
        "    s = mi.load_dict({'type': 'ply', 'filename': f, 'face_normals': True})\n"
        "    m = trimesh.load(f, process=False)\n"
        "    assert (s.vertex_count(), s.face_count()) == (len(m.vertices), len(m.faces)), f\n"
    )
    files = [str(p) for p in sorted(out.glob("*.ply"))]
    subprocess.run([sys.executable, "-c", code, *files], check=True, timeout=120)
