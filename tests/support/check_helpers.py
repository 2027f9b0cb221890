"""Reduced-size preset renders for the check tests (conftest.py makes them once per session)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from boresim.scene import Scene, load_scene, with_image_scale

REPO = Path(__file__).resolve().parents[2]
SCALE = 0.25


@dataclass
class Subset:
    """A frame source limited to some of its frames (by index)."""

    source: Any
    keep: Sequence[int]

    @property
    def kind(self) -> str:
        return str(self.source.kind)

    def specs(self, scene: Scene) -> list[Any]:
        specs = self.source.specs(scene)
        return [specs[i] for i in self.keep if i < len(specs)]

    def render(self, scene: Scene, spec: Any, variant: str) -> Any:
        return self.source.render(scene, spec, variant)


def reduced(name: str, overrides: Sequence[str] = ()) -> Scene:
    return with_image_scale(load_scene(REPO / "scenes" / f"{name}.toml", list(overrides)), SCALE)


def render_preset(
    name: str,
    out: Path,
    variant: str,
    keep: dict[str, Sequence[int]] | None = None,
    overrides: Sequence[str] = (),
) -> Path:
    """Render a preset at :data:`SCALE` as ``boresim render`` does (CAD geometry), keeping
    only the frames ``keep[kind]`` of the kinds it names."""
    from boresim.geometry import build
    from boresim.render.pipeline import default_sources, render_dataset

    scene = reduced(name, overrides)
    geometry = build(scene) if scene.part is not None or scene.projector is not None else None
    sources = default_sources(scene, geometry)
    keep = keep or {}
    sources = [Subset(s, keep[s.kind]) if s.kind in keep else s for s in sources]
    render_dataset(scene, out, sources=sources, geometry=geometry, variant=variant)
    return out


#: Frames rendered per preset (all where that is cheap): the rifled bore keeps stations on
#: the pit, the scratch and the worn section; trapezoid paper one pose: its checkerboard, trapezoid
#: sets (x, y) and sinusoid set (x).
PRESETS: dict[str, dict[str, Sequence[int]]] = {
    "shao2018_cylinder": {},
    "shao2018_lightplane": {},
    "rifled_bore_scan": {"stripe": (0, 8, 21, 30, 44)},
    "shao2018_checkerboard": {"checkerboard": (0, 5, 10)},
    "trapezoid_projector_camera": {"checkerboard": (0,), "fringe": tuple(range(10))},
}
