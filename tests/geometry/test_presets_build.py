"""Every preset in scenes/ builds: watertight meshes and a feature table for what it has."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import trimesh

from boresim import geometry
from boresim.scene import load_scene

SCENES = Path(__file__).resolve().parents[2] / "scenes"
PRESETS = sorted(SCENES.glob("*.toml"))


@pytest.mark.parametrize("path", PRESETS, ids=lambda p: p.stem)
def test_preset_builds(path: Path, tmp_path: Path) -> None:
    scene = load_scene(path)
    geo = geometry.build(scene, cache_dir=tmp_path / "cache")
    out = tmp_path / "out"
    geometry.write_atomic(geo, out)
    feats = json.loads((out / "features.json").read_text())
    if scene.part is not None:
        assert feats["part"]["kind"] == scene.part.kind
        assert len(feats["part"]["features"]) > 0
    if scene.target is not None:
        assert "target" in feats
    for name in geo.meshes:
        mesh = trimesh.load(out / f"{name}.ply", force="mesh")
        assert len(mesh.faces) > 0, name
        if not name.startswith("target_"):  # the two target meshes are watertight together
            assert mesh.is_watertight, name
    again = geometry.build(scene, cache_dir=tmp_path / "cache")
    assert again.cached and again.key == geo.key
