"""``boresim bench [--suite fast|full] [--update-baselines]``: the regression benchmarks.

Runs the seeded suite (``boresim.bench.regression``), prints metric / baseline / now /
tolerance / status and exits 1 when a metric regressed (or has no baseline yet, unless
``--update-baselines``). ``--suite full`` also prints the speed ratios measured in this run
(never compared: they depend on the machine). Nothing heavy is imported at module level.
"""

from __future__ import annotations

import argparse
import sys


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--suite", choices=("fast", "full"), default="fast")
    p.add_argument(
        "--update-baselines", action="store_true", help="store the values of this run as baselines"
    )
    p.add_argument(
        "--baselines", help="baselines file (default benchmarks/baselines/baselines.json)"
    )
    p.add_argument("-o", "--output", help="write the comparison as JSON here")


def run(args: argparse.Namespace) -> int:
    import json
    import math
    from pathlib import Path

    from rich.console import Console
    from rich.table import Table

    from boresim.bench import regression as R
    from boresim.errors import StageFailure

    # wide enough for the metric names when the output is a file or a pipe
    console = Console(file=sys.stdout, width=None if sys.stdout.isatty() else 132)
    path = Path(args.baselines) if args.baselines else R.DEFAULT_BASELINES / "baselines.json"

    def on_case(name: str, secs: float) -> None:
        console.print(f"[dim]{name}: {secs:.1f} s[/dim]")

    values, defs, skipped = R.run_suite(args.suite, on_case=on_case)
    skipped_metrics = {m.name for c in R.cases() if c.name in skipped for m in c.metrics}
    if args.update_baselines:
        R.update_baselines(path, values, defs, args.suite)
        console.print(f"baselines updated: {path} ({len(values)} metrics)")
    comps = R.compare(values, defs, R.load_baselines(path), skipped_metrics)
    table = Table(title=f"boresim bench --suite {args.suite}", title_justify="left")
    for h in ("metric", "baseline", "now", "tolerance", "status"):
        table.add_column(
            h, justify="left" if h in ("metric", "status") else "right", no_wrap=h == "metric"
        )
    style = {"ok": "green", "REGRESSION": "bold red", "improved": "cyan", "new": "yellow"}

    def f(v: float | None) -> str:
        return "—" if v is None or not math.isfinite(v) else f"{v:.4g}"

    for c in comps:
        s = style.get(c.status, "dim")
        table.add_row(c.name, f(c.baseline), f(c.now), f(c.tolerance), f"[{s}]{c.status}[/{s}]")
    console.print(table)
    perf = []
    if args.suite == "full":
        perf = R.perf_figures()
        pt = Table(title="speed ratios (this run)", title_justify="left")
        for h in ("figure", "ratio", "detail"):
            pt.add_column(h)
        for p in perf:
            pt.add_row(p.name, f"{p.value:.3g}", p.detail)
        console.print(pt)
    if args.output:
        Path(args.output).write_text(
            json.dumps(
                {
                    "suite": args.suite,
                    "metrics": [c.__dict__ for c in comps],
                    "perf": [p.__dict__ for p in perf],
                },
                indent=2,
            )
        )
    bad = [c.name for c in comps if c.status == "REGRESSION"]
    new = [c.name for c in comps if c.status == "new"]
    if bad:
        raise StageFailure(f"{len(bad)} metric(s) regressed: {', '.join(bad)}")
    if new:
        raise StageFailure(
            f"{len(new)} metric(s) have no baseline (run with --update-baselines): {new[0]} ..."
        )
    console.print(f"all {len(comps) - len(skipped_metrics)} metrics within tolerance")
    return 0
