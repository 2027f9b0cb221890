"""`boresim calibrate` (not implemented yet)."""

from __future__ import annotations

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("args", nargs="*")


def run(args: argparse.Namespace) -> int:
    from boresim.cli import UsageError

    raise UsageError("'calibrate' is not implemented yet")
