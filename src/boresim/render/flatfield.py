"""Flat-field frames for photon-transfer (EMVA 1288) measurements.

A flat field is a uniform photon image: ``frames_per_level`` frames at each of
``photon_levels`` (mean photons per pixel, level 0 gives the dark frames). No rendering is
needed for a uniform irradiance on the sensor (the photon count is the input of the sensor
model), so these frames test exactly the noise chain the other sources go through.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from boresim.render.frames import FrameSpec, RenderedFrame
from boresim.scene import Scene

KIND = "flatfield"


@dataclass
class FlatFieldSource:
    """Uniform frames at given photon levels.

    Parameters
    ----------
    photon_levels : mean photons per pixel per frame (before quantum efficiency).
    frames_per_level : EMVA 1288 uses two frames per level (variance of the difference).
    """

    photon_levels: Sequence[float] = (0.0, 1000.0, 4000.0, 10000.0, 20000.0, 30000.0)
    frames_per_level: int = 2
    kind: str = field(default=KIND, init=False)

    def specs(self, scene: Scene) -> list[FrameSpec]:
        return [
            FrameSpec(
                id=f"{KIND}-{i:03d}-{k}",
                kind=KIND,
                params={"photons": float(level), "level_index": i, "repeat": k},
            )
            for i, level in enumerate(self.photon_levels)
            for k in range(self.frames_per_level)
        ]

    def render(self, scene: Scene, spec: FrameSpec, variant: str) -> RenderedFrame:
        w, h = scene.camera.image_size
        level = float(spec.params["photons"])
        photons = np.full((h, w), level, dtype=np.float32)
        meta = {
            "kind": KIND,
            "photons_per_pixel": level,
            "level_index": spec.params["level_index"],
            "repeat": spec.params["repeat"],
            "exposure_s": float(spec.params.get("exposure_s", scene.camera.exposure_s)),
            "spp": 0,
        }
        return RenderedFrame(
            photons=photons, truth={"photons": np.asarray(level, dtype=np.float64)}, meta=meta
        )
