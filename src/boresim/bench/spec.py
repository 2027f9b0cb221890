"""Sweeps: what to vary, which algorithms to run, how many seeds (docs/benchmarks.md).

The types of a sweep (:class:`SweepSpec`, its points and tasks) and its seeds; a sweep file
is read and validated by :mod:`boresim.bench.sweepfile`.

A sweep file is TOML::

    name = "zhang_sigma"
    kind = "calib_points"          # calib_points | stripe_synthetic | stripe_render
    seed = 2000                    # the sweep seed; every point's generator derives from it
    seeds = 2                      # replicates per point: n (0..n-1) or a list of ints
    algorithms = ["zhang", "tsai", "opencv"]

    [base]                         # fixed settings of the kind (same keys as the grid)
    preset = "zhang2000"
    trials = 40

    [grid]                         # swept parameters: a list, or a range table
    "noise.sigma_px" = [0.1, 0.25, 0.5, 1.0]
    "views.n" = {start = 3, stop = 3, num = 1}

The grid is the Cartesian product of its axes, in file order (the last axis fastest). A
range is ``{start, stop, num}`` with optional ``scale = "log"`` and ``integer = true``.
For ``stripe_render`` the grid keys are scene override paths (``camera.sensor.read_noise_e``,
``laser.power_mw``, ...), applied with :func:`boresim.scene.apply_overrides`.

Seeds are derived per point and replicate from the sweep seed and a hash of the point's
parameters (:func:`point_seed_sequence`), never from the order of execution, so any
executor, any subset and any resume give the same rows.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from boresim.bench.digest import stable_hash

KINDS: dict[str, tuple[str, ...]] = {
    "calib_points": ("zhang", "tsai", "opencv"),
    "stripe_synthetic": ("steger", "steger_full", "centroid", "gauss3", "gauss_fit"),
    "stripe_render": ("steger", "steger_full", "centroid", "gauss3", "gauss_fit"),
}


class SweepError(ValueError):
    """A sweep file that cannot be run; the message names the bad entry."""


@dataclass(frozen=True)
class Point:
    """One grid point: its index in the grid and its parameter values (by grid key)."""

    index: int
    params: dict[str, Any]

    @property
    def key(self) -> str:
        """Hash (hex, 12 chars) of the canonical JSON of the parameters."""
        return stable_hash(self.params)[:12]


@dataclass(frozen=True)
class Task:
    """One unit of work: a point and one replicate seed (all algorithms on the same data)."""

    point: Point
    seed: int

    @property
    def part_name(self) -> str:
        return f"p{self.point.index:05d}-{self.point.key}-s{self.seed}.parquet"


@dataclass
class SweepSpec:
    """A parsed sweep file. See the module docstring for the format."""

    name: str
    kind: str
    seed: int
    seeds: list[int]
    algorithms: list[str]
    base: dict[str, Any] = field(default_factory=dict)
    grid: dict[str, list[Any]] = field(default_factory=dict)
    description: str = ""
    source: str = ""  # the file it came from (relative paths in ``base`` resolve against it)

    def points(self) -> list[Point]:
        """Every grid point, in grid order (the last axis varies fastest)."""
        keys = list(self.grid)
        combos = itertools.product(*(self.grid[k] for k in keys)) if keys else [()]
        return [Point(i, dict(zip(keys, c, strict=True))) for i, c in enumerate(combos)]

    def tasks(self) -> list[Task]:
        return [Task(p, s) for p in self.points() for s in self.seeds]

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "kind": self.kind,
            "description": self.description,
            "seed": self.seed,
            "seeds": list(self.seeds),
            "algorithms": list(self.algorithms),
            "base": self.base,
            "grid": self.grid,
        }

    @property
    def hash(self) -> str:
        """Hash of everything that determines the rows (not the description or source)."""
        d = self.to_dict()
        d.pop("description")
        return stable_hash(d)[:16]

    def swept(self) -> list[str]:
        """Grid keys with more than one value (the x axes of the plots)."""
        return [k for k, v in self.grid.items() if len(v) > 1]

    def resolve_path(self, value: str) -> Path:
        """A path from the sweep file, relative to the file's folder."""
        p = Path(value)
        if p.is_absolute() or not self.source:
            return p
        return Path(self.source).resolve().parent / p


def point_seed_sequence(sweep_seed: int, point: Point, replicate: int) -> np.random.SeedSequence:
    """The seed sequence of one (point, replicate): sweep seed + hash of the parameters.

    Independent of the point's index, the executor and the order of execution.
    """
    digest = hashlib.sha256(
        json.dumps(point.params, sort_keys=True, separators=(",", ":")).encode()
    ).digest()
    key = tuple(int.from_bytes(digest[i : i + 4], "little") for i in range(0, 16, 4))
    return np.random.SeedSequence(entropy=int(sweep_seed), spawn_key=(*key, int(replicate)))


def expand_axis(name: str, value: Any) -> list[Any]:
    """A grid axis as a list of values: a list, a scalar, or ``{start, stop, num, scale}``."""
    if isinstance(value, list):
        if not value:
            raise SweepError(f"grid.{name}: an empty list")
        return list(value)
    if isinstance(value, dict):
        unknown = set(value) - {"start", "stop", "num", "scale", "integer"}
        if unknown or not {"start", "stop", "num"} <= set(value):
            raise SweepError(
                f"grid.{name}: a range is {{start, stop, num[, scale = 'linear'|'log'"
                f", integer = true]}}, got keys {sorted(value)}"
            )
        start, stop, num = float(value["start"]), float(value["stop"]), int(value["num"])
        if num < 1:
            raise SweepError(f"grid.{name}.num: must be >= 1, got {num}")
        scale = value.get("scale", "linear")
        if scale == "log":
            if start <= 0 or stop <= 0:
                raise SweepError(f"grid.{name}: a log range needs start, stop > 0")
            vals = np.geomspace(start, stop, num)
        elif scale == "linear":
            vals = np.linspace(start, stop, num)
        else:
            raise SweepError(f"grid.{name}.scale: 'linear' or 'log', not {scale!r}")
        if value.get("integer", False):
            return sorted({round(float(v)) for v in vals})
        # round to 12 significant digits so the values (and seeds) do not depend on libm
        return [float(f"{v:.12g}") for v in vals]
    if isinstance(value, int | float | str | bool):
        return [value]
    raise SweepError(f"grid.{name}: a list, a scalar or a range table, not {type(value).__name__}")


def is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(float(v))
