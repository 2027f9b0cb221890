"""Tessellation of OCCT shapes into watertight trimesh meshes, and PLY/STEP writers.

The linear deflection is absolute (``BRepMesh_IncrementalMesh(..., isRelative=False)``;
CadQuery's own ``tessellate`` uses a *relative* deflection, which would scale the tolerance
by each edge's size). Each face is triangulated on its own; nodes on shared edges come from
the same edge discretisation, so merging coincident vertices (within
:data:`MERGE_TOL_MM`) closes the mesh.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path
from typing import Any

import numpy as np
import trimesh
from numpy.typing import NDArray

log = logging.getLogger(__name__)

MERGE_TOL_MM = 1e-6
"""Vertices closer than this (mm) are one vertex after tessellation."""


def triangulate(
    shape: Any, tolerance_mm: float, angular_tolerance_deg: float
) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int64]]:
    """Triangulate every face of ``shape``.

    Returns
    -------
    vertices : (V, 3) float64, mm, the shape's frame (not yet merged across faces)
    faces : (F, 3) int64, counter-clockwise seen from outside
    face_ids : (F,) int64, index of the CAD face (``shape.Faces()`` order) of each triangle
    """
    from OCP.BRep import BRep_Tool
    from OCP.BRepMesh import BRepMesh_IncrementalMesh
    from OCP.IMeshTools import IMeshTools_Parameters
    from OCP.TopAbs import TopAbs_REVERSED
    from OCP.TopLoc import TopLoc_Location

    params = IMeshTools_Parameters()
    params.Deflection = tolerance_mm
    params.Angle = math.radians(angular_tolerance_deg)
    params.Relative = False
    params.InParallel = True
    # OCCT checks the surface deflection inside faces only for free-form surfaces unless
    # asked: a worn land (a cone trimmed by helical rifling) otherwise sagged 0.005 mm
    # between nodes 2.6° apart at a 0.002 mm tolerance.
    params.ControlSurfaceDeflection = True
    params.EnableControlSurfaceDeflectionAllSurfaces = True
    BRepMesh_IncrementalMesh(shape.wrapped, params)
    verts, tris, ids = [], [], []
    offset = 0
    for fi, f in enumerate(shape.Faces()):
        loc = TopLoc_Location()
        poly = BRep_Tool.Triangulation_s(f.wrapped, loc)
        if poly is None:
            raise RuntimeError(f"face {fi} of the shape was not triangulated")
        trsf = loc.Transformation()
        n = poly.NbNodes()
        v = np.empty((n, 3))
        for i in range(n):
            p = poly.Node(i + 1).Transformed(trsf)
            v[i] = (p.X(), p.Y(), p.Z())
        t = np.empty((poly.NbTriangles(), 3), dtype=np.int64)
        for i in range(poly.NbTriangles()):
            tri = poly.Triangle(i + 1)
            t[i] = (tri.Value(1), tri.Value(2), tri.Value(3))
        t -= 1
        if f.wrapped.Orientation() == TopAbs_REVERSED:
            t = t[:, ::-1]
        verts.append(v)
        tris.append(t + offset)
        ids.append(np.full(len(t), fi, dtype=np.int64))
        offset += n
    return np.vstack(verts), np.vstack(tris), np.concatenate(ids)


def merge_vertices(
    vertices: NDArray[np.float64], faces: NDArray[np.int64], tol: float = MERGE_TOL_MM
) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.bool_]]:
    """Weld vertices closer than ``tol`` (mm) and drop triangles that collapse.

    Returns the welded vertices, the surviving faces and the (F,) mask of survivors.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    pairs = cKDTree(vertices).query_pairs(tol, output_type="ndarray")
    n = len(vertices)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    # One representative (the first vertex) per welded group.
    _, first = np.unique(label, return_index=True)
    uniq = first
    inverse = label
    new_faces = inverse[faces]
    ok = (
        (new_faces[:, 0] != new_faces[:, 1])
        & (new_faces[:, 1] != new_faces[:, 2])
        & (new_faces[:, 0] != new_faces[:, 2])
    )
    return vertices[uniq], new_faces[ok], ok


def to_mesh(
    shape: Any, tolerance_mm: float, angular_tolerance_deg: float, name: str = "mesh"
) -> tuple[trimesh.Trimesh, NDArray[np.int64]]:
    """Watertight trimesh of ``shape`` (mm, the shape's frame) and each triangle's CAD face."""
    v, f, ids = triangulate(shape, tolerance_mm, angular_tolerance_deg)
    v, f, keep = merge_vertices(v, f)
    mesh = trimesh.Trimesh(v, f, process=False)
    check_mesh(mesh, name)
    return mesh, ids[keep]


def check_mesh(mesh: trimesh.Trimesh, name: str) -> None:
    """Log (warning) if a mesh is not watertight or not consistently wound."""
    if not mesh.is_watertight or not mesh.is_winding_consistent:
        log.warning(
            "%s mesh: watertight=%s winding_consistent=%s",
            name,
            mesh.is_watertight,
            mesh.is_winding_consistent,
        )


def write_ply(mesh: trimesh.Trimesh, path: str | Path) -> None:
    """Binary little-endian PLY: float32 x, y, z (mm) and uchar-counted int32 triangles.

    The layout Mitsuba's ``ply`` shape reads. No normals are stored: set the Mitsuba shape's
    ``face_normals = true`` for these faceted CAD meshes.
    """
    v = np.asarray(mesh.vertices, dtype="<f4")
    f = np.asarray(mesh.faces, dtype="<i4")
    header = (
        "ply\nformat binary_little_endian 1.0\ncomment boresim geometry, units mm\n"
        f"element vertex {len(v)}\nproperty float x\nproperty float y\nproperty float z\n"
        f"element face {len(f)}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    rec = np.empty(len(f), dtype=[("n", "u1"), ("i", "<i4", (3,))])
    rec["n"] = 3
    rec["i"] = f
    with open(path, "wb") as fh:
        fh.write(header.encode("ascii"))
        fh.write(v.tobytes())
        fh.write(rec.tobytes())


def read_ply(path: str | Path) -> trimesh.Trimesh:
    """Load a PLY written by :func:`write_ply` (vertices kept as written, no merging)."""
    mesh = trimesh.load(str(path), file_type="ply", process=False, force="mesh")
    if not isinstance(mesh, trimesh.Trimesh):
        raise ValueError(f"{path} is not a triangle mesh")
    return mesh


def write_step(shape: Any, path: str | Path) -> None:
    """Export a shape as STEP (AP214, mm)."""
    import cadquery as cq

    cq.exporters.export(cq.Workplane().add(shape), str(path), exportType="STEP")
