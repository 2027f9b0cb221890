"""The ``render`` chain: scene → as-built rig → CAD geometry → dataset → ``boresim check``.

The rig is rendered as built (docs/rig.md): the scene's tolerances draw its deviations from
the nominal rig with the scene seed; ``ideal`` zeroes them. The finished dataset is checked
(truth against image) unless ``check`` is off.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Sequence
from contextlib import AbstractContextManager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from boresim.check.report import CheckReport
    from boresim.render.pipeline import ProgressCallback, RenderReport
    from boresim.scene import Scene


@dataclass(frozen=True)
class RenderOptions:
    """What to render: the scene file with its ``--set`` overrides, the dataset folder."""

    scene: str | Path
    out: str | Path
    overrides: Sequence[str] = ()
    #: build the CAD geometry (off: checkerboards use built-in exact meshes)
    build_geometry: bool = True
    #: the ideal rig: every tolerance zero, as built = nominal
    ideal: bool = False
    #: run ``boresim check`` on the finished dataset
    check: bool = True


@dataclass(frozen=True)
class RenderRun:
    """What :func:`render` did: the frames rendered or skipped, and the check (None when
    the options turned it off)."""

    out: Path
    rendered: RenderReport
    check: CheckReport | None


def _geometry(scene: Scene, build_geometry: bool) -> Any:
    """The scene's CAD geometry where its part or projector needs one (None without
    cadquery: the sources use their own meshes)."""
    needs_geometry = scene.part is not None or scene.projector is not None
    if not (needs_geometry and build_geometry):
        return None
    try:
        from boresim.geometry import build
    except ImportError:  # geometry (cadquery) not installed: sources use their own meshes
        return None
    return build(scene)


#: a progress display held open while the frames render, giving the callback that follows
#: them (None: no display)
ProgressBar = Callable[[], AbstractContextManager["ProgressCallback | None"]]


def render(
    options: RenderOptions,
    progress_bar: ProgressBar | None = None,
    on_rendered: Callable[[RenderReport], None] | None = None,
) -> RenderRun:
    """Render the dataset of ``options`` (resuming a partial one), then check it.

    ``progress_bar`` is opened while the frames render; ``on_rendered`` is told when they
    are done, before the check starts. A scene or dataset problem raises
    :class:`SceneError` / :class:`DatasetError` (bad input); a render that fails raises
    :class:`StageFailure`.
    """
    from boresim.errors import DatasetError, StageFailure
    from boresim.render.pipeline import render_dataset
    from boresim.resources import check_render
    from boresim.scene import SceneError, Tolerances, load_scene

    scene = load_scene(options.scene, options.overrides)
    check_render(scene)  # before the CAD build, not only before the render
    if options.ideal:
        scene = scene.model_copy(update={"tolerances": Tolerances.ideal()})
    geometry = _geometry(scene, options.build_geometry)
    try:
        with (progress_bar or contextlib.nullcontext)() as progress:
            report = render_dataset(scene, options.out, geometry=geometry, progress=progress)
    except (SceneError, DatasetError):
        raise  # bad input (or a folder another run holds): exit code 2
    except (ValueError, RuntimeError) as err:
        raise StageFailure(str(err)) from err
    if on_rendered is not None:
        on_rendered(report)
    if not options.check:
        return RenderRun(Path(options.out), report, None)
    from boresim.check import check_dataset

    return RenderRun(Path(options.out), report, check_dataset(options.out))
