"""CLI subcommands. Each module defines ``add_arguments(parser)`` and ``run(args) -> int``
and imports nothing heavy at module level (``boresim --help`` must stay fast)."""

from __future__ import annotations

import argparse


def add_scene_arguments(p: argparse.ArgumentParser) -> None:
    """The scene argument and ``--set`` overrides shared by every scene-driven command."""
    p.add_argument("scene", help="scene file (.toml or .json), e.g. scenes/seed1_cylinder.toml")
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="PATH=VALUE",
        help="override a scene field, e.g. --set camera.fx_px=1960 (repeatable)",
    )
