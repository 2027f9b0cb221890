"""The end-to-end seed 1 demo: build, render, calibrate and report against ground truth.

Each step is a function ``step(ctx) -> Section``; :func:`run_demo` runs them in order and
returns the report. The CLI (``boresim demo``) prints it; nothing here prints.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from boresim.scene import Scene, load_scene

log = logging.getLogger(__name__)

SCENES = Path(__file__).resolve().parents[3] / "scenes"


@dataclass
class Section:
    """One part of the report: a titled table (header + rows) and free-text notes."""

    title: str
    header: list[str]
    rows: list[list[str]]
    notes: list[str] = field(default_factory=list)
    seconds: float = 0.0


@dataclass
class DemoContext:
    out: Path
    fast: bool
    scenes: dict[str, Scene] = field(default_factory=dict)
    results: dict[str, Any] = field(default_factory=dict)


def _scene(ctx: DemoContext, name: str) -> Scene:
    if name not in ctx.scenes:
        ctx.scenes[name] = load_scene(SCENES / f"{name}.toml")
    return ctx.scenes[name]


def step_build(ctx: DemoContext) -> Section:
    """Build the seed 1 calibration cylinder and tabulate its features (the truth)."""
    from boresim import geometry

    scene = _scene(ctx, "seed1_cylinder")
    geo = geometry.build(scene)
    geometry.write_atomic(geo, ctx.out / "cylinder")
    ctx.results["geometry"] = geo
    part = geo.features["part"]
    rows = []
    for f in part["features"]:
        if f["kind"] == "land":
            continue
        z0, z1 = f["z_mm"]
        rows.append([f["id"], f["kind"], f.get("orientation", ""), f"{z0:.1f}–{z1:.1f}",
                     f"{f['width_mm']:.3f}", f"{f['depth_mm']:.3f}"])
    return Section(
        "Calibration cylinder (seed 1 §3.1): features, exact",
        ["feature", "kind", "orientation", "z (mm)", "width (mm)", "depth (mm)"],
        rows,
        [f"bore {scene.part.bore_diameter_mm:g} mm, volume {part['volume_mm3']:.1f} mm³;"  # type: ignore[union-attr]
         f" {'cached' if geo.cached else 'built'} → {ctx.out / 'cylinder'}"],
    )


STEPS: list[Callable[[DemoContext], Section]] = [step_build]


def run_demo(
    out: str | Path,
    fast: bool = False,
    on_section: Callable[[Section], None] | None = None,
) -> list[Section]:
    """Run every demo step, handing each finished section to ``on_section``."""
    ctx = DemoContext(Path(out), fast)
    ctx.out.mkdir(parents=True, exist_ok=True)
    sections = []
    for step in STEPS:
        t0 = time.perf_counter()
        section = step(ctx)
        section.seconds = time.perf_counter() - t0
        log.info("%s: %.1f s", section.title, section.seconds)
        sections.append(section)
        if on_section is not None:
            on_section(section)
    return sections
