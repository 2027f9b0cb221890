"""A cache hit serves the geometry, but the written scene.json is the requesting scene's, and
a rebuild into an earlier output folder leaves none of the old build's files behind."""

from __future__ import annotations

import json
from pathlib import Path

from boresim import geometry
from boresim.scene import Checkerboard, Probe, Scene


def test_cache_hit_writes_this_scenes_json_and_swaps_old_outputs(tmp_path: Path) -> None:
    from boresim.scene import Tolerances

    a = Scene(name="a", probe=Probe(), tolerances=Tolerances.ideal())
    # same geometry key (the ideal rig: the seed draws no deviation), another scene
    b = Scene(name="b", seed=7, probe=Probe(), tolerances=Tolerances.ideal())
    cache = tmp_path / "cache"
    geometry.write_atomic(geometry.build(a, cache_dir=cache), tmp_path / "A")
    gb = geometry.build(b, cache_dir=cache)
    assert gb.cached
    out = tmp_path / "out"
    geometry.write_atomic(gb, out)
    assert json.loads((out / "scene.json").read_text())["name"] == "b"
    assert (out / "camera_mirror.ply").exists()
    # A target-only scene into the same folder: the mirrors of the probe build are gone.
    c = Scene(name="c", target=Checkerboard())
    geometry.write_atomic(geometry.build(c, cache_dir=cache), out)
    assert not (out / "camera_mirror.ply").exists()
    assert json.loads((out / "scene.json").read_text())["name"] == "c"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temp left
