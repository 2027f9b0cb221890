"""Sweep files: grids, ranges, validation, and seeds that do not depend on execution order."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from bench_helpers import calib_sweep

from boresim.bench.spec import Point, SweepError, expand_axis, point_seed_sequence
from boresim.bench.sweepfile import load_sweep

REPO_SWEEPS = Path(__file__).resolve().parents[2] / "sweeps"


def test_ranges_and_lists() -> None:
    assert expand_axis("a", [2, 5, 10]) == [2, 5, 10]
    assert expand_axis("a", {"start": 1, "stop": 100, "num": 3, "scale": "log"}) == [1, 10, 100]
    assert expand_axis("a", {"start": 3, "stop": 15, "num": 4, "integer": True}) == [3, 7, 11, 15]
    assert expand_axis("a", 0.5) == [0.5]
    with pytest.raises(SweepError, match=r"grid\.a"):
        expand_axis("a", {"start": 1, "num": 3})
    with pytest.raises(SweepError, match="log"):
        expand_axis("a", {"start": 0, "stop": 1, "num": 3, "scale": "log"})


def test_grid_is_a_product_in_file_order() -> None:
    s = calib_sweep(grid={"noise.sigma_px": [0.1, 0.5], "views.n": [2, 3]})
    pts = s.points()
    assert [p.params for p in pts] == [
        {"noise.sigma_px": 0.1, "views.n": 2},
        {"noise.sigma_px": 0.1, "views.n": 3},
        {"noise.sigma_px": 0.5, "views.n": 2},
        {"noise.sigma_px": 0.5, "views.n": 3},
    ]
    assert len(s.tasks()) == 4 * 2
    assert s.swept() == ["noise.sigma_px", "views.n"]


def test_bad_entries_are_named() -> None:
    with pytest.raises(SweepError, match="kind"):
        calib_sweep(kind="nope")
    with pytest.raises(SweepError, match="algorithms"):
        calib_sweep(algorithms=["steger"])
    with pytest.raises(SweepError, match=r"grid: unknown keys \['camera.bogus'\]"):
        calib_sweep(grid={"camera.bogus": [1]})
    with pytest.raises(SweepError, match="preset"):
        calib_sweep(base={"preset": "nope"})


def test_seeds_depend_on_parameters_not_on_order() -> None:
    a = point_seed_sequence(5, Point(0, {"x": 1.0, "y": 2}), 0)
    b = point_seed_sequence(5, Point(7, {"y": 2, "x": 1.0}), 0)  # other index, key order
    c = point_seed_sequence(5, Point(0, {"x": 1.0, "y": 2}), 1)
    d = point_seed_sequence(6, Point(0, {"x": 1.0, "y": 2}), 0)
    draw = [np.random.default_rng(s).random() for s in (a, b, c, d)]
    assert draw[0] == draw[1]
    assert len({draw[0], draw[2], draw[3]}) == 3


def test_example_sweep_files_load() -> None:
    files = sorted(REPO_SWEEPS.glob("*.toml"))
    assert len(files) >= 3
    for f in files:
        spec = load_sweep(f)
        assert spec.points(), f
