"""The ``sweep`` chain: a sweep file → every grid point × seed × algorithm as one row of
``OUT/results.parquet`` (resuming an interrupted sweep), then the plots and ``report.md``.

Local worker processes by default, Dask with a scheduler address or a local cluster
(docs/benchmarks.md).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from boresim.bench.spec import SweepSpec
    from boresim.bench.sweep import SweepRun


@dataclass(frozen=True)
class SweepOptions:
    """The sweep file, its folder and where it runs: ``workers`` local processes (0: in
    this process; None: the default), a Dask ``scheduler`` address or a local Dask
    cluster of ``dask_local`` workers; ``threads`` Dr.Jit threads per worker."""

    sweep: str | Path
    out: str | Path
    workers: int | None = None
    scheduler: str | None = None
    dask_local: int | None = None
    threads: int | None = None
    plots: bool = True


@dataclass(frozen=True)
class SweepReport:
    """What :func:`run_sweep_file` did: the sweep, the run (tasks run and skipped, renders,
    the table), the rows of the table and the report file."""

    spec: SweepSpec
    run: SweepRun
    rows: list[dict[str, Any]]
    report: Path


def run_sweep_file(
    options: SweepOptions,
    progress: Callable[[int, int, str], None] | None = None,
    display: contextlib.AbstractContextManager[Any] | None = None,
) -> SweepReport:
    """Run the sweep of ``options`` and write its report.

    ``progress(done, total, what)`` follows the tasks; ``display`` (a progress bar) is held
    open while they run. A bad sweep file or option is a :class:`UsageError`, an executor
    that does not start a :class:`StageFailure`.
    """
    from boresim.bench.executors import make_executor
    from boresim.bench.report import write_report
    from boresim.bench.spec import SweepError
    from boresim.bench.sweep import read_results, run_sweep
    from boresim.bench.sweepfile import load_sweep
    from boresim.errors import StageFailure, UsageError

    try:
        spec = load_sweep(options.sweep)
    except SweepError as err:
        raise UsageError(str(err)) from None
    if options.workers is not None and options.workers < 0:
        raise UsageError("--workers must be >= 0")
    try:
        ex = make_executor(
            options.workers,
            scheduler=options.scheduler,
            dask_local=options.dask_local,
            threads=options.threads,
        )
    except (RuntimeError, OSError) as err:
        raise StageFailure(f"cannot start the executor: {err}") from None
    try:
        with ex, display if display is not None else contextlib.nullcontext():
            result = run_sweep(spec, options.out, ex, progress=progress)
    except SweepError as err:
        raise UsageError(str(err)) from None
    rows = read_results(options.out)
    report = write_report(spec, rows, options.out, plots=options.plots)
    return SweepReport(spec, result, rows, report)
