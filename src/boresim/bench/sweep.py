"""Run a sweep: every grid point × replicate seed, rows to Parquet, resumable.

Layout of a sweep folder::

    DIR/sweep.json            the resolved sweep (and its hash: a folder holds one sweep)
    DIR/parts/pNNNNN-KEY-sS.parquet   rows of one (point, seed), all algorithms; written
                              through a temporary file and an atomic rename
    DIR/renders/KEY.npz       noise-free photons + truth per render key (stripe_render)
    DIR/results.parquet       every row, combined at the end, sorted by point, seed, algorithm
    DIR/plots/*.png, DIR/report.md   (boresim.bench.report)

A rerun skips the (point, seed) parts already on disk, so an interrupted sweep completes
with no lost and no duplicated rows. Rows carry provenance columns: ``boresim_version``,
``git_sha``, ``versions`` (JSON of package versions in the worker), ``variant`` (render
kinds), ``scene_hash``, ``sweep_hash``; ``elapsed_s`` is the only column that differs
between two runs of the same sweep.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import boresim
from boresim.bench.executors import Executor, SerialExecutor
from boresim.bench.kinds import render_key, render_scene_and_scale, run_task
from boresim.bench.spec import SweepError, SweepSpec, Task, point_seed_sequence
from boresim.provenance import git_sha

log = logging.getLogger(__name__)

#: ``progress(done, total, what)`` — what is "render" or "point".
Progress = Callable[[int, int, str], None]
RESULTS = "results.parquet"
#: columns that differ between runs of one sweep (left out when comparing rows)
NONDETERMINISTIC = ("elapsed_s",)


@dataclass
class SweepRun:
    """What one :func:`run_sweep` call did."""

    out_dir: Path
    table: Path
    n_tasks: int
    n_run: int
    n_skipped: int
    n_rows: int
    n_renders: int = 0
    n_renders_cached: int = 0
    executor: str = ""
    notes: list[str] = field(default_factory=list)


#: Age (s) after which a part file's temp file counts as left by an interrupted run.
STALE_TMP_S = 600.0


def _atomic_write(path: Path, write: Callable[[str], None]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        with open(tmp, "rb") as f:  # durable before the rename marks the part done
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def rows_to_table(rows: list[dict[str, Any]]) -> Any:
    """A pyarrow table from row dicts that may lack some keys (failures)."""
    import pyarrow as pa

    keys: dict[str, None] = {}
    for r in rows:
        keys.update(dict.fromkeys(r))
    return pa.table({k: [r.get(k) for r in rows] for k in keys})


def write_parquet(path: Path, table: Any) -> None:
    import pyarrow.parquet as pq

    _atomic_write(path, lambda tmp: pq.write_table(table, tmp))


def _manifest(spec: SweepSpec, out: Path) -> None:
    path = out / "sweep.json"
    want = {"sweep_hash": spec.hash, "sweep": spec.to_dict(), "source": spec.source}
    if path.exists():
        try:
            have = json.loads(path.read_text())
        except json.JSONDecodeError:
            have = {}
        if have.get("sweep_hash") != spec.hash:
            raise SweepError(
                f"{out} holds another sweep (hash {have.get('sweep_hash')} ≠ {spec.hash}); "
                "use a new output folder"
            )
        return
    text = json.dumps(want, indent=2, default=str)

    def write(tmp: str) -> None:
        Path(tmp).write_text(text)

    _atomic_write(path, write)


def _seed_payload(ss: np.random.SeedSequence) -> dict[str, Any]:
    return {"entropy": int(ss.entropy), "spawn_key": [int(k) for k in ss.spawn_key]}  # type: ignore[arg-type]


def _row_head(spec: SweepSpec, task: Task, ss: np.random.SeedSequence, sha: str) -> dict[str, Any]:
    head: dict[str, Any] = {
        "sweep": spec.name,
        "sweep_hash": spec.hash,
        "kind": spec.kind,
        "point": task.point.index,
        "point_key": task.point.key,
        "seed": task.seed,
        "point_seed": int(ss.generate_state(1, dtype=np.uint32)[0]),
        "boresim_version": boresim.__version__,
        "git_sha": sha,
    }
    for k, v in task.point.params.items():
        head[f"param.{k}"] = v
    return head


def task_payloads(spec: SweepSpec, tasks: list[Task]) -> list[dict[str, Any]]:
    """The JSON-able payload of each task (without render data)."""
    sha = git_sha()
    out = []
    for t in tasks:
        ss = point_seed_sequence(spec.seed, t.point, t.seed)
        out.append(
            {
                "type": "point",
                "kind": spec.kind,
                "part": t.part_name,
                "params": t.point.params,
                "seed": t.seed,
                "base": spec.base,
                "algorithms": list(spec.algorithms),
                "seed_sequence": _seed_payload(ss),
                "row_head": _row_head(spec, t, ss, sha),
            }
        )
    return out


def _prepare_renders(
    spec: SweepSpec,
    out: Path,
    tasks: list[Task],
    payloads: list[dict[str, Any]],
    executor: Executor,
    progress: Progress | None,
    run: SweepRun,
) -> None:
    """Render each missing render key once (in the workers) and attach the cached photons
    to the point payloads."""
    from boresim.bench.kinds import point_scene
    from boresim.scene import scene_hash, scene_to_dict

    rdir = out / "renders"
    keys: dict[str, Any] = {}
    for t, p in zip(tasks, payloads, strict=True):
        rs, scale = render_scene_and_scale(spec, t.point.params)
        key = render_key(spec, rs)
        keys.setdefault(key, rs)
        pt = point_scene(spec, t.point.params)
        p.update(
            scene=scene_to_dict(pt),
            scene_hash=scene_hash(pt),
            render_key=key,
            photon_scale=scale,
        )
    missing = [k for k in keys if not (rdir / f"{k}.npz").exists()]
    run.n_renders = len(missing)
    run.n_renders_cached = len(keys) - len(missing)
    rtasks = [
        {
            "type": "render",
            "key": k,
            "scene": scene_to_dict(keys[k]),
            "spp": spec.base.get("spp", 4),
            "max_depth": spec.base.get("max_depth", 2),
            "variant": spec.base.get("variant"),
            "station": spec.base.get("station", 0),
        }
        for k in missing
    ]
    for n, res in enumerate(executor.map_unordered(run_task, rtasks), start=1):
        meta = {"variant": res["variant"], "render_s": res["render_s"]}

        def write(tmp: str, res: dict[str, Any] = res, meta: dict[str, Any] = meta) -> None:
            with open(tmp, "wb") as fh:
                np.savez(
                    fh,
                    photons=res["photons"],
                    stripe_px=res["stripe_px"],
                    exposure_s=np.float64(res["exposure_s"]),
                    meta=np.array(json.dumps(meta)),
                )

        _atomic_write(rdir / f"{res['key']}.npz", write)
        if progress:
            progress(n, len(rtasks), "render")
    cache: dict[str, dict[str, Any]] = {}
    for k in keys:
        with np.load(rdir / f"{k}.npz") as z:
            meta = json.loads(str(z["meta"]))
            cache[k] = {
                "photons": z["photons"],
                "stripe_px": z["stripe_px"],
                "exposure_s": float(z["exposure_s"]),
                "variant": meta["variant"],
            }
    for p in payloads:
        p["render"] = cache[p["render_key"]]


def combine(spec: SweepSpec, out: Path) -> Any:
    """Read the parts of every task of ``spec`` and write ``results.parquet``; returns it.

    Raises SweepError when a part is missing (the sweep is not complete).
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    parts = out / "parts"
    tables = []
    missing = []
    for t in spec.tasks():
        f = parts / t.part_name
        if not f.exists():
            missing.append(t.part_name)
            continue
        tables.append(pq.read_table(f))
    if missing:
        raise SweepError(f"{len(missing)} parts missing (first {missing[0]}): rerun the sweep")
    table = pa.concat_tables(tables, promote_options="permissive")
    order = {a: i for i, a in enumerate(spec.algorithms)}
    idx = pa.array([order.get(a, len(order)) for a in table.column("algorithm").to_pylist()])
    table = table.append_column("_algo", idx).sort_by(
        [("point", "ascending"), ("seed", "ascending"), ("_algo", "ascending")]
    )
    table = table.drop_columns(["_algo"])
    write_parquet(out / RESULTS, table)
    return table


def run_sweep(
    spec: SweepSpec,
    out_dir: str | Path,
    executor: Executor | None = None,
    *,
    progress: Progress | None = None,
    on_part: Callable[[str], None] | None = None,
) -> SweepRun:
    """Run every (point, seed) of ``spec`` not yet in ``out_dir`` and combine the table.

    Parameters
    ----------
    spec : the sweep.
    out_dir : the sweep folder (created; an existing folder of the same sweep is resumed,
        one of another sweep is refused).
    executor : where tasks run (default :class:`SerialExecutor`).
    progress : called after each render and each point.
    on_part : called with the part file name after each part is written (tests use it to
        interrupt a sweep).
    """
    from boresim.lock import folder_lock

    out = Path(out_dir)
    with folder_lock(out):  # a second run on this folder is refused with this one's pid
        return _run_sweep(spec, out, executor, progress, on_part)


def _run_sweep(
    spec: SweepSpec,
    out: Path,
    executor: Executor | None,
    progress: Progress | None,
    on_part: Callable[[str], None] | None,
) -> SweepRun:
    _manifest(spec, out)
    parts = out / "parts"
    parts.mkdir(exist_ok=True)
    # Temp files of an interrupted run; young ones may belong to a sweep still running on
    # this folder, whose rename would then fail, so only old ones are cleared.
    now = time.time()
    for stale in parts.glob(".*.tmp"):
        with contextlib.suppress(OSError):
            if now - stale.stat().st_mtime > STALE_TMP_S:
                stale.unlink()
    done = {p.name for p in parts.glob("*.parquet")}
    tasks = spec.tasks()
    todo = [t for t in tasks if t.part_name not in done]
    ex = executor or SerialExecutor()
    run = SweepRun(
        out_dir=out,
        table=out / RESULTS,
        n_tasks=len(tasks),
        n_run=0,
        n_skipped=len(tasks) - len(todo),
        n_rows=0,
        executor=ex.describe(),
    )
    log.info("sweep %s: %d tasks, %d to run on %s", spec.name, len(tasks), len(todo), run.executor)
    payloads = task_payloads(spec, todo)
    if spec.kind == "stripe_render" and todo:
        _prepare_renders(spec, out, todo, payloads, ex, progress, run)
    for n, res in enumerate(ex.map_unordered(run_task, payloads), start=1):
        write_parquet(parts / res["part"], rows_to_table(res["rows"]))
        run.n_run += 1
        if on_part:
            on_part(res["part"])
        if progress:
            progress(n, len(payloads), "point")
    table = combine(spec, out)
    run.n_rows = table.num_rows
    return run


def read_results(out_dir: str | Path) -> list[dict[str, Any]]:
    """The rows of a finished sweep (``results.parquet``) as dicts."""
    import pyarrow.parquet as pq

    return list(pq.read_table(Path(out_dir) / RESULTS).to_pylist())
