"""`boresim render SCENE.toml -o DIR [--set ...] [--ideal]`: render a dataset.

The rig is rendered as built (docs/rig.md): the scene's tolerances draw its deviations
from the nominal rig with the scene seed; ``--ideal`` zeroes them. The dataset holds what
the rig records (images, frames.json, the nominal rig.json) and, apart, ``truth/``.
"""

from __future__ import annotations

import argparse
import sys

from boresim.commands import add_scene_arguments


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


def run(args: argparse.Namespace) -> int:
    from boresim.dataset import DatasetError
    from boresim.errors import StageFailure
    from boresim.render.pipeline import render_dataset
    from boresim.scene import SceneError, load_scene

    scene = load_scene(args.scene, args.overrides)
    from boresim.resources import check_render

    check_render(scene)  # before the CAD build, not only before the render
    if args.ideal:
        from boresim.scene import Tolerances

        scene = scene.model_copy(update={"tolerances": Tolerances.ideal()})
    geometry = None
    needs_geometry = scene.part is not None or scene.projector is not None
    if needs_geometry and not args.no_geometry:
        try:
            from boresim.geometry import build
        except ImportError:  # geometry (cadquery) not installed: sources use their own meshes
            pass
        else:
            geometry = build(scene)
    try:
        if sys.stderr.isatty():
            from rich.progress import Progress

            with Progress(transient=False) as bar:
                task = bar.add_task("rendering", total=None)

                def progress(done: int, total: int, frame_id: str, status: str) -> None:
                    bar.update(
                        task, completed=done, total=total, description=f"{status} {frame_id}"
                    )

                report = render_dataset(scene, args.out, geometry=geometry, progress=progress)
        else:
            report = render_dataset(scene, args.out, geometry=geometry)
    except (SceneError, DatasetError):
        raise  # bad input (or a folder another run holds): exit code 2
    except (ValueError, RuntimeError) as err:
        raise StageFailure(str(err)) from err
    print(
        f"{args.out}: {len(report.rendered)} frames rendered, {len(report.skipped)} already "
        f"complete (variant {report.variant})"
    )
    if args.no_check:
        return 0
    from boresim.check import check_dataset

    checked = check_dataset(args.out)
    print(checked.summary())
    if not checked.ok:
        raise StageFailure(
            f"the truth of {len(checked.failures)} frame figure(s) disagrees with the images; "
            f"`boresim check {args.out}` lists them"
        )
    return 0
