"""The frame contract inside ``render``: every kind of frame (checkerboard, stripe, fringe,
flat field, ...) is produced by a *frame source* that lists frame specs and renders one.

The pipeline (``boresim.render.pipeline``) loops over specs, skips frames already on disk,
renders the noise-free linear image, applies the sensor model (``boresim.render.noise``) and
writes image + truth + metadata through ``boresim.dataset.DatasetWriter``. Sources never
apply noise themselves, so a noise sweep reuses one render.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from boresim.scene import Scene


@dataclass
class FrameSpec:
    """One frame to render. ``id`` is stable across runs (used to resume)."""

    id: str
    kind: str
    params: dict[str, Any] = field(default_factory=dict)


@dataclass
class RenderedFrame:
    """What a source returns for one frame.

    Attributes
    ----------
    photons : (H, W) float32 — mean number of photons reaching each
        pixel during the exposure (before quantum efficiency), noise-free.
    truth : arrays for truth/NNNNNN.npz (analytic, never read back from the render).
    meta : JSON-able entry for frames.json (kind, true poses, emitter state, spp, ...).
    """

    photons: NDArray[np.float32]
    truth: dict[str, NDArray[Any]]
    meta: dict[str, Any]


class FrameSource(Protocol):
    """A kind of frame. Implementations live in ``boresim.render.<kind>``."""

    kind: str

    def specs(self, scene: Scene) -> list[FrameSpec]: ...

    def render(self, scene: Scene, spec: FrameSpec, variant: str) -> RenderedFrame: ...
