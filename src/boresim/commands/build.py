"""`boresim build SCENE.toml -o DIR`: CAD parts as STEP + PLY and the feature table."""

from __future__ import annotations

import argparse

from boresim.commands import add_scene_arguments


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_scene_arguments(p)
    p.add_argument("-o", "--out", required=True, help="output directory")
    p.add_argument("--no-cache", action="store_true", help="rebuild even if cached")


def run(args: argparse.Namespace) -> int:
    from boresim.cli import UsageError

    raise UsageError("'build' is not implemented yet")
