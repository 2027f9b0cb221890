"""`boresim scene SCENE.toml [--set ...] [--json]`: validate and print the resolved scene."""

from __future__ import annotations

import argparse

from boresim.commands import add_scene_arguments


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_scene_arguments(p)
    p.add_argument("--json", action="store_true", help="print JSON instead of TOML")
    p.add_argument("--hash", action="store_true", help="print the scene hash only")


def run(args: argparse.Namespace) -> int:
    from boresim.scene import dumps_json, dumps_toml, load_scene, scene_hash

    scene = load_scene(args.scene, args.overrides)
    if args.hash:
        print(scene_hash(scene))
    else:
        print(dumps_json(scene) if args.json else dumps_toml(scene), end="")
    return 0
