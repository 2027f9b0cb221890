"""The ``build`` chain: scene → CAD parts (STEP, PLY) and the feature table, all or nothing.

Builds are cached by scene hash (``$BORESIM_CACHE_DIR/geometry/<hash>/``, default
``~/.cache/boresim``); the output folder is written through a temporary sibling moved into
place when complete.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from boresim.geometry import Geometry


@dataclass(frozen=True)
class BuildOptions:
    """What to build: the scene file with its ``--set`` overrides, the output folder."""

    scene: str | Path
    out: str | Path
    overrides: Sequence[str] = ()
    #: take a cached build of the same scene hash (off: rebuild)
    use_cache: bool = True


@dataclass(frozen=True)
class BuildReport:
    """What :func:`build` made: the geometry (features, cache key, whether cached) and the
    files written into ``out``."""

    out: Path
    geometry: Geometry
    files: list[Path]


def build(options: BuildOptions) -> BuildReport:
    """Build (or take from the cache) the scene's geometry and write it into ``out``.

    A scene with nothing to build is a :class:`UsageError`, found before any CAD; a CAD
    kernel or disk failure is a :class:`StageFailure`.
    """
    from boresim.errors import StageFailure, UsageError
    from boresim.scene import load_scene

    scene = load_scene(options.scene, options.overrides)  # SceneError -> exit 2, before any CAD
    if scene.part is None and scene.probe is None and scene.target is None:
        raise UsageError("the scene has no part, probe or target to build")

    from boresim import geometry

    out = Path(options.out)
    try:
        geo = geometry.build(scene, use_cache=options.use_cache)
        files = geometry.write_atomic(geo, out)
    except (RuntimeError, OSError) as err:  # CAD kernel failure, or the disk: exit 1
        raise StageFailure(str(err)) from err
    return BuildReport(out, geo, files)
