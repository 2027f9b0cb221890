"""Reading a sweep file: TOML into a validated :class:`~boresim.bench.spec.SweepSpec`.

The file's keys are checked here, the ``base`` and ``grid`` keys against the sweep's kind
(:func:`boresim.bench.kinds.validate`); docs/benchmarks.md describes the format.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from boresim.bench.kinds import validate
from boresim.bench.spec import KINDS, SweepError, SweepSpec, expand_axis


def spec_from_dict(data: dict[str, Any], source: str = "") -> SweepSpec:
    """Validate a sweep dict (parsed TOML) into a :class:`SweepSpec`."""
    allowed = {"name", "kind", "description", "seed", "seeds", "algorithms", "base", "grid"}
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise SweepError(f"unknown top-level keys {unknown} (allowed: {sorted(allowed)})")
    kind = data.get("kind")
    if kind not in KINDS:
        raise SweepError(f"kind: one of {', '.join(KINDS)}, not {kind!r}")
    algos = data.get("algorithms", list(KINDS[kind][:1]))
    if isinstance(algos, str):
        algos = [algos]
    bad = [a for a in algos if a not in KINDS[kind]]
    if bad or not algos:
        raise SweepError(f"algorithms: {bad or algos} not among {', '.join(KINDS[kind])}")
    seeds_raw = data.get("seeds", 1)
    if isinstance(seeds_raw, int) and not isinstance(seeds_raw, bool):
        if seeds_raw < 1:
            raise SweepError("seeds: at least 1")
        seeds = list(range(seeds_raw))
    elif isinstance(seeds_raw, list) and all(isinstance(s, int) for s in seeds_raw) and seeds_raw:
        if len(set(seeds_raw)) != len(seeds_raw):
            raise SweepError("seeds: duplicate replicate ids")
        seeds = [int(s) for s in seeds_raw]
    else:
        raise SweepError(f"seeds: a count or a list of ints, not {seeds_raw!r}")
    seed = data.get("seed", 0)
    if not isinstance(seed, int) or seed < 0:
        raise SweepError(f"seed: a non-negative int, not {seed!r}")
    base = data.get("base", {})
    grid_raw = data.get("grid", {})
    if not isinstance(base, dict) or not isinstance(grid_raw, dict):
        raise SweepError("base and grid are tables")
    grid = {str(k): expand_axis(str(k), v) for k, v in grid_raw.items()}
    spec = SweepSpec(
        name=str(data.get("name", Path(source).stem if source else "sweep")),
        kind=str(kind),
        seed=int(seed),
        seeds=seeds,
        algorithms=[str(a) for a in algos],
        base=dict(base),
        grid=grid,
        description=str(data.get("description", "")),
        source=source,
    )
    validate(spec)
    n = len(spec.points())
    if n * len(seeds) > 100_000:
        raise SweepError(f"{n} points × {len(seeds)} seeds is more than 100000 tasks")
    return spec


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and validate a sweep TOML file."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as err:
        raise SweepError(f"{path}: {err.strerror or err}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise SweepError(f"{path}: not valid TOML: {err}") from None
    return spec_from_dict(data, str(path))
