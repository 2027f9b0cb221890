"""The render stage (Mitsuba 3): scene → images + analytic truth on disk.

Importing this package is cheap; mitsuba and drjit load inside the functions that render.
Modules: ``variant`` (back-end choice), ``camera`` (the exact camera as a Mitsuba sensor),
``radiometry`` (radiance → photons), ``noise`` (EMVA 1288 sensor), ``frames`` (the frame
source contract), ``checkerboard`` and ``flatfield`` (sources), ``pipeline`` (the stage).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from boresim.dataset import Dataset
    from boresim.render.pipeline import ProgressCallback
    from boresim.scene import Scene

__all__ = ["render"]


def render(
    scene: Scene,
    out_dir: str | Path,
    geometry: Any = None,
    progress: ProgressCallback | None = None,
) -> Dataset:
    """Render ``scene`` into the dataset folder ``out_dir`` (resumable); see
    :func:`boresim.render.pipeline.render`."""
    from boresim.render.pipeline import render as _render

    return _render(scene, out_dir, geometry=geometry, progress=progress)
