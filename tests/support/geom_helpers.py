"""Measuring exported meshes: radial ray casts from the bore axis, edge bisection, sag."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import trimesh

from boresim.geometry import Geometry, write_atomic
from boresim.geometry.mesh import read_ply


def exported(geo: Geometry, out_dir: Path) -> dict[str, trimesh.Trimesh]:
    """Write the geometry and read every PLY back: tests measure the files, not the CAD."""
    write_atomic(geo, out_dir)
    return {p.stem: read_ply(p) for p in sorted(out_dir.glob("*.ply"))}


def first_hits(
    mesh: trimesh.Trimesh, origins: np.ndarray, dirs: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Distance to the first hit along each ray (inf where none) and the hit triangle (-1)."""
    origins = np.atleast_2d(np.asarray(origins, dtype=np.float64))
    dirs = np.atleast_2d(np.asarray(dirs, dtype=np.float64))
    dirs = np.broadcast_to(dirs, origins.shape)
    loc, iray, itri = mesh.ray.intersects_location(origins, dirs, multiple_hits=True)
    dist = np.full(len(origins), np.inf)
    tri = np.full(len(origins), -1)
    if len(iray):
        d = np.einsum("ij,ij->i", loc - origins[iray], dirs[iray])
        order = np.lexsort((d, iray))
        iray, d, itri = iray[order], d[order], itri[order]
        firsts = np.r_[True, iray[1:] != iray[:-1]]
        dist[iray[firsts]] = d[firsts]
        tri[iray[firsts]] = itri[firsts]
    return dist, tri


def radial_radius(mesh: trimesh.Trimesh, z: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Radius (mm) of the first wall hit by rays from the axis at (z, θ) (bore frame)."""
    z, theta = np.broadcast_arrays(np.asarray(z, float), np.asarray(theta, float))
    z, theta = z.ravel(), theta.ravel()
    origins = np.column_stack([np.zeros_like(z), np.zeros_like(z), z])
    dirs = np.column_stack([np.cos(theta), np.sin(theta), np.zeros_like(z)])
    return first_hits(mesh, origins, dirs)[0]


def bisect(f: Callable[[float], bool], a: float, b: float, tol: float = 1e-5) -> float:
    """Transition of a boolean f between a (f(a)) and b (not f(b)), to ``tol``."""
    fa = f(a)
    assert fa != f(b), "no transition in the bracket"
    while abs(b - a) > tol:
        m = 0.5 * (a + b)
        if f(m) == fa:
            a = m
        else:
            b = m
    return 0.5 * (a + b)


def sag_on_cylinder(mesh: trimesh.Trimesh, radius: float, vtol: float = 1e-4) -> tuple[int, float]:
    """(count, max chord error) of triangles with every vertex on the cylinder r = radius.

    The error of each triangle is sampled at its edge midpoints, centroid and a 6x6
    barycentric grid: max of ``radius − r`` (the exact surface bulges outwards).
    """
    v = mesh.vertices
    r = np.hypot(v[:, 0], v[:, 1])
    on = np.abs(r - radius) < vtol
    tri = mesh.faces[on[mesh.faces].all(axis=1)]
    normals = mesh.face_normals[on[mesh.faces].all(axis=1)]
    tri = tri[np.abs(normals[:, 2]) < 0.5]
    if len(tri) == 0:
        return 0, 0.0
    p = v[tri]  # (T, 3, 3)
    g = np.linspace(0, 1, 7)
    bary = np.array([(a, b, 1 - a - b) for a in g for b in g if a + b <= 1 + 1e-12])
    pts = np.einsum("kj,tjd->tkd", bary, p)
    rr = np.hypot(pts[..., 0], pts[..., 1])
    return len(tri), float((radius - rr).max())
