"""`boresim demo -o DIR`: the end-to-end Shao 2018 pipeline with a report against ground truth."""

from __future__ import annotations

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("-o", "--out", default="out/demo", help="output directory (default out/demo)")
    p.add_argument("--fast", action="store_true", help="small images and fewer frames")
    p.add_argument(
        "--ideal",
        action="store_true",
        help="the ideal rig (every tolerance zero): the algorithm limit",
    )


def run(args: argparse.Namespace) -> int:
    import time

    from rich.table import Table

    from boresim.bench.demo import Section, run_demo
    from boresim.commands import console as commands_console

    console = commands_console()
    t0 = time.perf_counter()

    def show(s: Section) -> None:
        table = Table(title=s.title, title_justify="left")
        for h in s.header:
            table.add_column(h)
        for r in s.rows:
            table.add_row(*r)
        console.print(table)
        for n in s.notes:
            console.print(f"  {n}")
        console.print(f"  [dim]({s.seconds:.1f} s)[/dim]")

    run_demo(args.out, fast=args.fast, on_section=show, ideal=args.ideal)
    console.print(f"demo finished in {time.perf_counter() - t0:.1f} s → {args.out}")
    return 0
