"""``boresim bench [--suite fast|full] [--update-baselines]``: the regression benchmarks.

Runs the seeded suite (``boresim.bench.regression``), prints metric / baseline / now /
tolerance / status and exits 1 when a metric regressed (or has no baseline yet, unless
``--update-baselines``). ``--suite full`` also prints the speed ratios measured in this run
(never compared: they depend on the machine). Nothing heavy is imported at module level.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from boresim.workflows.bench import BenchReport


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--suite", choices=("fast", "full"), default="fast")
    p.add_argument(
        "--update-baselines", action="store_true", help="store the values of this run as baselines"
    )
    p.add_argument(
        "--baselines", help="baselines file (default benchmarks/baselines/baselines.json)"
    )
    p.add_argument("-o", "--output", help="write the comparison as JSON here")


def _console() -> Any:
    """A rich console on stdout, wide enough for the metric names when the output is a
    file or a pipe."""
    from rich.console import Console

    return Console(file=sys.stdout, width=None if sys.stdout.isatty() else 132)


def _f(v: float | None) -> str:
    return "—" if v is None or not math.isfinite(v) else f"{v:.4g}"


def print_bench(console: Any, report: BenchReport) -> None:
    """The comparison table (metric, baseline, now, tolerance, status) and, for the full
    suite, the speed ratios of this run."""
    from rich.table import Table

    if report.n_updated is not None:
        console.print(f"baselines updated: {report.baselines} ({report.n_updated} metrics)")
    table = Table(title=f"boresim bench --suite {report.suite}", title_justify="left")
    for h in ("metric", "baseline", "now", "tolerance", "status"):
        table.add_column(
            h, justify="left" if h in ("metric", "status") else "right", no_wrap=h == "metric"
        )
    style = {"ok": "green", "REGRESSION": "bold red", "improved": "cyan", "new": "yellow"}
    for c in report.comparisons:
        s = style.get(c.status, "dim")
        table.add_row(c.name, _f(c.baseline), _f(c.now), _f(c.tolerance), f"[{s}]{c.status}[/{s}]")
    console.print(table)
    if report.suite == "full":
        pt = Table(title="speed ratios (this run)", title_justify="left")
        for h in ("figure", "ratio", "detail"):
            pt.add_column(h)
        for p in report.perf:
            pt.add_row(p.name, f"{p.value:.3g}", p.detail)
        console.print(pt)


def write_bench_json(path: str, report: BenchReport) -> None:
    """The comparison as JSON: the suite, every metric and the speed ratios."""
    payload = {
        "suite": report.suite,
        "metrics": [c.__dict__ for c in report.comparisons],
        "perf": [p.__dict__ for p in report.perf],
    }
    Path(path).write_text(json.dumps(payload, indent=2))


def run(args: argparse.Namespace) -> int:
    from boresim.errors import StageFailure
    from boresim.workflows.bench import BenchOptions, run_bench

    console = _console()
    options = BenchOptions(args.suite, args.baselines, args.update_baselines)
    report = run_bench(options, on_case=lambda n, s: console.print(f"[dim]{n}: {s:.1f} s[/dim]"))
    print_bench(console, report)
    if args.output:
        write_bench_json(args.output, report)
    if bad := report.regressed:
        raise StageFailure(f"{len(bad)} metric(s) regressed: {', '.join(bad)}")
    if new := report.new:
        raise StageFailure(
            f"{len(new)} metric(s) have no baseline (run with --update-baselines): {new[0]} ..."
        )
    console.print(
        f"all {len(report.comparisons) - len(report.skipped_metrics)} metrics within tolerance"
    )
    return 0
