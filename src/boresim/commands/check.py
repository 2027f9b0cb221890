"""`boresim check DATASET`: does every frame's truth agree with its image?"""

from __future__ import annotations

import argparse
import sys
from typing import Any


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("dataset", help="dataset folder (rendered, or imported with truth)")
    p.add_argument("--json", metavar="FILE", help="also write the figures as JSON")
    p.add_argument(
        "--all-frames", action="store_true", help="list every frame, not only the failing ones"
    )


def print_report(report: Any, all_frames: bool = False) -> None:
    """One table per frame kind: per figure the worst frame, its value and threshold; then
    the frames past a threshold (every frame with ``all_frames``)."""
    from rich.table import Table

    from boresim.commands import console

    con = console()
    for kind in report.kinds():
        frames = report.of_kind(kind)
        stats = report.figure_stats(kind)
        n_bad = sum(not f.ok for f in frames)
        table = Table(title=f"{kind}: {len(frames)} frames, {n_bad} past a threshold")
        for col in ("figure", "worst |value|", "worst frame", "median", "threshold", "ok"):
            table.add_column(col, justify="left" if col in ("figure", "worst frame") else "right")
        for st in stats:
            table.add_row(
                st.title,
                f"{st.worst:.4g}{st.figure.unit}",
                st.worst_frame,
                f"{st.median:.4g}",
                f"{st.figure.threshold:g}",
                "yes" if st.ok else "[bold red]NO[/]",
            )
        problems = [f for f in frames if f.problems]
        if stats:
            con.print(table)
        for f in problems:
            for p in f.problems:
                con.print(f"  [red]{f.frame_id}[/]: {p}")
        for f in frames:
            if (all_frames or not f.ok) and f.figures:
                figs = ", ".join(
                    f"{g.title} {g.value:.4g}" + ("" if g.ok else " [red](past)[/]")
                    for g in f.figures
                )
                con.print(f"  {f.frame_id}: {figs}" + (f"  ({f.note})" if f.note else ""))
    con.print(report.summary())


def run(args: argparse.Namespace) -> int:
    from boresim.workflows.check import CheckOptions, check

    report = check(CheckOptions(args.dataset, args.json))
    print_report(report, args.all_frames)
    if not report.ok:
        for line in report.failures:
            print(f"boresim check: {line}", file=sys.stderr)
        return 1
    return 0
