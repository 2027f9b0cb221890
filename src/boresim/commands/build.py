"""`boresim build SCENE.toml -o DIR`: CAD parts as STEP + PLY and the feature table.

Writes ``DIR/{part.step, part.ply, <component>.step/.ply, features.json, scene.json}`` all
or nothing (a temporary sibling directory moved into place when complete). Builds are cached
by scene hash (``$BORESIM_CACHE_DIR/geometry/<hash>/``, default ``~/.cache/boresim``).
"""

from __future__ import annotations

import argparse
import math
from typing import TYPE_CHECKING, Any

from boresim.commands import add_scene_arguments

if TYPE_CHECKING:
    from boresim.workflows.build import BuildReport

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


def print_build(report: BuildReport) -> None:
    """The part's feature table (at most :data:`MAX_ROWS` rows), its volume, the cache
    key and the files written."""
    from rich.table import Table

    from boresim.commands import console as commands_console

    console = commands_console()
    geo = report.geometry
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
    console.print(f"{state} geometry {geo.key} → {report.out}")
    for f in report.files:
        console.print(f"  {f.name}")


def run(args: argparse.Namespace) -> int:
    from boresim.workflows.build import BuildOptions, build

    options = BuildOptions(args.scene, args.out, tuple(args.overrides), not args.no_cache)
    print_build(build(options))
    return 0
