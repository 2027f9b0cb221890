"""The small core modules the layout split out: the stable hash, atomic writes, the folder
lock, the CLI's exceptions and the render source registry."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from boresim import dataset, errors
from boresim.atomic import atomic_write_json, dumps_json, jsonable
from boresim.bench.digest import stable_hash
from boresim.lock import folder_lock, lock_folder, unlock_folder


def test_stable_hash_ignores_key_order() -> None:
    assert stable_hash({"a": 1, "b": [1, 2]}) == stable_hash({"b": [1, 2], "a": 1})
    assert stable_hash({"a": 1}) != stable_hash({"a": 2})
    assert len(stable_hash(None)) == 64


def test_atomic_json_round_trip(tmp_path: Path) -> None:
    obj = {"x": np.arange(3), "y": np.float64(0.5), 1: (np.int64(2),)}
    assert jsonable(obj) == {"x": [0, 1, 2], "y": 0.5, "1": [2]}
    atomic_write_json(tmp_path / "a" / "b.json", obj)
    text = (tmp_path / "a" / "b.json").read_text()
    assert text == dumps_json(obj) and json.loads(text)["x"] == [0, 1, 2]
    assert [p.name for p in (tmp_path / "a").iterdir()] == ["b.json"]  # no temporary left


def test_folder_lock_is_reentrant(tmp_path: Path) -> None:
    fd = lock_folder(tmp_path)
    assert lock_folder(tmp_path) == fd
    unlock_folder(tmp_path)
    unlock_folder(tmp_path)
    with folder_lock(tmp_path) as root:
        assert root == tmp_path and (tmp_path / ".lock").read_text().isdigit()


def test_errors_are_the_ones_the_old_paths_name() -> None:
    from boresim import cli

    assert dataset.DatasetError is errors.DatasetError
    assert cli.UsageError is errors.UsageError and cli.StageFailure is errors.StageFailure
    assert issubclass(errors.DatasetError, ValueError)


def test_every_registered_source_kind_has_its_module() -> None:
    import importlib

    from boresim.render.pipeline import SOURCES

    assert set(SOURCES) == {"stripe", "fringe", "light_plane"}
    for kind, (module, _) in SOURCES.items():
        mod = importlib.import_module(f"boresim.render.{module}")
        assert kind == mod.KIND


def test_scene_package_exports_no_private_name() -> None:
    import boresim.scene as S

    assert S.__all__ and not [n for n in S.__all__ if n.startswith("_")]
    assert all(hasattr(S, n) for n in S.__all__)
    with pytest.raises(S.SceneError):
        S.scene_from_dict({"name": "x", "unknown": 1})
