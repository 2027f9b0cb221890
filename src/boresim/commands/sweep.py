"""``boresim sweep SWEEP.toml -o DIR``: run a parameter sweep (docs/benchmarks.md).

Every grid point × seed × algorithm becomes one row of ``DIR/results.parquet``; plots and
``DIR/report.md`` follow. Local worker processes by default (``--workers N``, 0 = in this
process), Dask with ``--scheduler ADDRESS`` or ``--dask-local N``. Rerunning an
interrupted sweep completes it. Nothing heavy is imported at module level.
"""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from boresim.workflows.sweep import SweepReport


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("sweep", help="sweep file (TOML), e.g. sweeps/zhang_sigma.toml")
    p.add_argument("-o", "--out", required=True, help="sweep folder (resumed if it exists)")
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        "--workers", type=int, default=None, help="local worker processes (0: in this process)"
    )
    g.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler (tcp://host:8786)")
    g.add_argument("--dask-local", type=int, metavar="N", help="a Dask LocalCluster of N workers")
    p.add_argument("--threads", type=int, default=None, help="Dr.Jit threads per worker")
    p.add_argument("--no-plots", action="store_true", help="skip the plots (report only)")


def _progress(console: Any) -> tuple[Any, Any]:
    """On a terminal: a progress callback and the bar it updates (one bar per kind of
    task); off one: (None, None)."""
    if not console.is_terminal:
        return None, None
    from rich.progress import Progress

    prog = Progress(console=console, transient=True)
    bars: dict[str, Any] = {}

    def progress_cb(done: int, total: int, what: str) -> None:
        if what not in bars:
            bars[what] = prog.add_task(f"{what}s", total=total)
        prog.update(bars[what], completed=done)

    return progress_cb, prog


def print_sweep(console: Any, report: SweepReport) -> None:
    """The summary table (mean over seeds) and one line: tasks run and skipped, renders,
    the executor, the table and the report."""
    from rich.table import Table

    from boresim.bench.report import summary_table

    spec, result = report.spec, report.run
    header, body = summary_table(spec, report.rows)
    table = Table(title=f"{spec.name}: mean over {len(spec.seeds)} seed(s)", title_justify="left")
    for h in header:
        if h:
            table.add_column(h)
    for r in body:
        table.add_row(*r[: len([h for h in header if h])])
    console.print(table)
    console.print(
        f"{result.n_run} task(s) run, {result.n_skipped} already done"
        + (
            f", {result.n_renders} render(s) ({result.n_renders_cached} cached)"
            if spec.kind == "stripe_render"
            else ""
        )
        + f" on {result.executor}\n→ {result.table} ({result.n_rows} rows), {report.report}",
        soft_wrap=True,
    )


def run(args: argparse.Namespace) -> int:
    from rich.console import Console

    from boresim.workflows.sweep import SweepOptions, run_sweep_file

    console = Console(file=sys.stdout)
    options = SweepOptions(
        args.sweep,
        args.out,
        workers=args.workers,
        scheduler=args.scheduler,
        dask_local=args.dask_local,
        threads=args.threads,
        plots=not args.no_plots,
    )
    progress, bar = _progress(console)
    print_sweep(console, run_sweep_file(options, progress, bar))
    return 0
