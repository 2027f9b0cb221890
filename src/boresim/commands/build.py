"""`boresim build SCENE.toml -o DIR`: CAD parts as STEP + PLY and the feature table.

Writes ``DIR/{part.step, part.ply, <component>.step/.ply, features.json, scene.json}`` all
or nothing (a temporary sibling directory moved into place when complete). Builds are cached
by scene hash (``$BORESIM_CACHE_DIR/geometry/<hash>/``, default ``~/.cache/boresim``).
"""

from __future__ import annotations

import argparse
import math
from typing import Any

from boresim.commands import add_scene_arguments

MAX_ROWS = 40


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_scene_arguments(p)
    p.add_argument("-o", "--out", required=True, help="output directory")
    p.add_argument("--no-cache", action="store_true", help="rebuild even if cached")


def _fmt_range(r: Any, scale: float = 1.0, nd: int = 3) -> str:
    if r is None:
        return "-"
    a, b = (float(v) * scale for v in r)
    return f"{a:.{nd}f} … {b:.{nd}f}"


def feature_rows(features: dict[str, Any]) -> list[tuple[str, ...]]:
    """Rows (id, kind, z range, θ range °, depth, width) of the part's feature table."""
    part = features.get("part") or {}
    rows: list[tuple[str, ...]] = []
    for f in part.get("features", []):
        if f.get("kind") in ("pit", "scratch", "crack"):
            z = f"{f['z_mm']:.3f}"
            th = f"{math.degrees(f['azimuth_rad']):.3f}"
            width = f"{f['width_mm']:.3f}"
        else:
            z = _fmt_range(f.get("z_mm"))
            th = _fmt_range(f.get("theta_rad") or f.get("theta_rad_at_z0"), 180 / math.pi)
            width = f"{f['width_mm']:.3f}"
        rows.append((f["id"], f["kind"], z, th, f"{f['depth_mm']:.3f}", width))
    return rows


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from rich.table import Table

    from boresim.commands import console as commands_console
    from boresim.errors import StageFailure, UsageError
    from boresim.scene import load_scene

    scene = load_scene(args.scene, args.overrides)  # SceneError -> exit 2, before any CAD
    if scene.part is None and scene.probe is None and scene.target is None:
        raise UsageError("the scene has no part, probe or target to build")

    from boresim import geometry

    out = Path(args.out)
    try:
        geo = geometry.build(scene, use_cache=not args.no_cache)
        files = geometry.write_atomic(geo, out)
    except (RuntimeError, OSError) as err:  # CAD kernel failure, or the disk: exit 1
        raise StageFailure(str(err)) from err

    console = commands_console()
    feats = geo.features
    part = feats.get("part")
    if part is not None:
        table = Table(title=f"{part['kind']} features (bore frame, mm; θ in degrees)")
        for col in ("id", "kind", "z (mm)", "θ (°)", "depth", "width"):
            table.add_column(col)
        rows = feature_rows(feats)
        for r in rows[:MAX_ROWS]:
            table.add_row(*r)
        if len(rows) > MAX_ROWS:
            table.add_row(f"… {len(rows) - MAX_ROWS} more", "", "", "", "", "")
        console.print(table)
        console.print(f"part volume {part['volume_mm3']:.3f} mm³ (analytic)")
    state = "cached" if geo.cached else "built"
    console.print(f"{state} geometry {geo.key} → {out}")
    for f in files:
        console.print(f"  {f.name}")
    return 0
