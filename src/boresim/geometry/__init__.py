"""Geometry stage: CAD parts, probe optics and targets as STEP + watertight PLY + truth.

``build(scene) -> Geometry`` (docs/decisions.md, §3). Only this package imports cadquery, and only
inside :func:`build` (``boresim.geometry.cad``), so importing ``boresim.geometry`` for its
truth helpers (:func:`mirror_plane`, ``analytic``, ``targets``) stays light.

Frames: the part in the bore frame, mirrors and housing in the probe frame, targets in the
target frame (see ``analytic``, ``mirrors`` and ``targets``, and docs/geometry.md).
"""

from __future__ import annotations

from boresim.geometry.stage import (
    GEOMETRY_HASH_FIELDS,
    Geometry,
    build,
    default_cache_dir,
    geometry_key,
    write_atomic,
)
from boresim.optics import mirror_frame, mirror_plane, reflect

__all__ = [
    "GEOMETRY_HASH_FIELDS",
    "Geometry",
    "build",
    "default_cache_dir",
    "geometry_key",
    "mirror_frame",
    "mirror_plane",
    "reflect",
    "write_atomic",
]
