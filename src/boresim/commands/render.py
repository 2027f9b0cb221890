"""`boresim render SCENE.toml -o DIR [--set ...] [--ideal]`: render a dataset.

The rig is rendered as built (docs/rig.md): the scene's tolerances draw its deviations
from the nominal rig with the scene seed; ``--ideal`` zeroes them. The dataset holds what
the rig records (images, frames.json, the nominal rig.json) and, apart, ``truth/``.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import sys
from collections.abc import Iterator
from typing import TYPE_CHECKING, Any

from boresim.commands import add_scene_arguments

if TYPE_CHECKING:
    from boresim.render.pipeline import ProgressCallback, RenderReport


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_scene_arguments(p)
    p.add_argument("-o", "--out", required=True, help="output dataset directory")
    p.add_argument(
        "--no-geometry",
        action="store_true",
        help="do not build CAD geometry (checkerboards use built-in exact meshes)",
    )
    p.add_argument(
        "--ideal",
        action="store_true",
        help="the ideal rig: every tolerance zero, as built = nominal (the algorithm limit)",
    )
    p.add_argument(
        "--no-check",
        action="store_true",
        help="skip `boresim check` on the finished dataset (truth against image)",
    )


def _progress() -> Any:
    """A progress bar on a terminal (yielding its callback), nothing (None) off one."""
    if not sys.stderr.isatty():
        return contextlib.nullcontext()
    return _bar()


@contextlib.contextmanager
def _bar() -> Iterator[ProgressCallback]:
    from rich.progress import Progress

    with Progress(transient=False) as bar:
        task = bar.add_task("rendering", total=None)

        def progress(done: int, total: int, frame_id: str, status: str) -> None:
            bar.update(task, completed=done, total=total, description=f"{status} {frame_id}")

        yield progress


def _print_rendered(out: str, report: RenderReport) -> None:
    print(
        f"{out}: {len(report.rendered)} frames rendered, {len(report.skipped)} already "
        f"complete (variant {report.variant})"
    )


def run(args: argparse.Namespace) -> int:
    from boresim.errors import StageFailure
    from boresim.workflows.render import RenderOptions, render

    options = RenderOptions(
        args.scene,
        args.out,
        tuple(args.overrides),
        build_geometry=not args.no_geometry,
        ideal=args.ideal,
        check=not args.no_check,
    )
    done = render(options, _progress, functools.partial(_print_rendered, args.out))
    if done.check is None:
        return 0
    print(done.check.summary())
    if not done.check.ok:
        raise StageFailure(
            f"the truth of {len(done.check.failures)} frame figure(s) disagrees with the "
            f"images; `boresim check {args.out}` lists them"
        )
    return 0
