"""``build(scene) -> Geometry``: solids, meshes and the feature table, with an on-disk cache.

A build is keyed by ``scene_hash(scene, GEOMETRY_HASH_FIELDS)``; cache entries live in
``$BORESIM_CACHE_DIR/geometry/<key>/`` (default ``~/.cache/boresim/geometry/<key>/``) and
are written atomically (a temporary directory renamed into place), so an entry is either
complete or absent. An entry written by another ``GEOMETRY_VERSION`` is rebuilt.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from boresim.scene import Scene, dumps_json, scene_hash

log = logging.getLogger(__name__)

GEOMETRY_HASH_FIELDS = ["part", "probe", "target", "mesh"]
GEOMETRY_VERSION = 2
"""Bumped whenever the CAD construction changes what a scene builds (invalidates caches)."""

FRAMES = {
    "part": "bore",
    "camera_mirror": "probe",
    "laser_mirror": "probe",
    "housing": "probe",
    "target": "target",
    "target_light": "target",
    "target_dark": "target",
}


def geometry_key(scene: Scene) -> str:
    """Cache key of a scene's geometry: the hash of its part, probe, target and mesh."""
    return scene_hash(scene, GEOMETRY_HASH_FIELDS)


def default_cache_dir() -> Path:
    """``$BORESIM_CACHE_DIR/geometry`` or ``~/.cache/boresim/geometry``."""
    env = os.environ.get("BORESIM_CACHE_DIR")
    root = Path(env) if env else Path.home() / ".cache" / "boresim"
    return root / "geometry"


@dataclass
class Geometry:
    """The built geometry of a scene.

    Attributes
    ----------
    meshes : dict[str, trimesh.Trimesh]
        Watertight meshes (mm) by component: ``part`` (bore frame), ``camera_mirror``,
        ``laser_mirror``, ``housing`` (probe frame), ``target_light``, ``target_dark``
        (target frame; together they close the target solid).
    features : dict
        The features.json content (ground truth; see docs/geometry.md).
    shapes : dict[str, cadquery.Shape]
        The CAD solids by STEP name (``part``, ``camera_mirror``, ``laser_mirror``,
        ``housing``, ``target``); empty when the geometry came from the cache.
    step_files : dict[str, Path]
        STEP files already on disk (the cache entry), by the same names.
    scene_json : str
        The resolved scene, written as scene.json.
    key : str
        The cache key (:func:`geometry_key`).
    cached : bool
        True when loaded from the cache.
    source_dir : Path or None
        A directory holding every output file (the cache entry); :meth:`write` copies from it.
    """

    meshes: dict[str, trimesh.Trimesh]
    features: dict[str, Any]
    shapes: dict[str, Any] = field(default_factory=dict)
    step_files: dict[str, Path] = field(default_factory=dict)
    scene_json: str = ""
    key: str = ""
    cached: bool = False
    source_dir: Path | None = None

    def file_names(self) -> list[str]:
        """Names of the files :meth:`write` produces."""
        steps = sorted(set(self.shapes) | set(self.step_files))
        return (
            [f"{n}.step" for n in steps]
            + [f"{n}.ply" for n in sorted(self.meshes)]
            + ["features.json", "scene.json"]
        )

    def write(self, out_dir: str | Path) -> list[Path]:
        """Write every file into ``out_dir`` (created if needed); returns the paths.

        Not atomic by itself: use :func:`write_atomic` for an all-or-nothing directory.
        """
        from boresim.geometry import mesh as meshing

        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        written = []
        if self.source_dir is not None:
            for name in self.file_names():
                if name == "scene.json":  # this scene's, not the cache entry's
                    (out / name).write_text(self.scene_json)
                else:
                    _copy(self.source_dir / name, out / name)
                written.append(out / name)
            return written
        for name, shape in sorted(self.shapes.items()):
            meshing.write_step(shape, out / f"{name}.step")
            written.append(out / f"{name}.step")
        for name, path in sorted(self.step_files.items()):
            if name not in self.shapes:
                _copy(path, out / f"{name}.step")
                written.append(out / f"{name}.step")
        for name, m in sorted(self.meshes.items()):
            meshing.write_ply(m, out / f"{name}.ply")
            written.append(out / f"{name}.ply")
        (out / "features.json").write_text(json.dumps(self.features, indent=1) + "\n")
        (out / "scene.json").write_text(self.scene_json)
        written += [out / "features.json", out / "scene.json"]
        return written


def _copy(src: Path, dst: Path) -> None:
    # Copies, not hard links: a user editing an output file in place must not corrupt the
    # cache entry (and rename() between two links to one inode is a silent no-op).
    shutil.copyfile(src, dst)


def write_atomic(geometry: Geometry, out_dir: str | Path) -> list[Path]:
    """Write ``geometry`` into ``out_dir`` all or nothing.

    Files are written into a temporary sibling directory and moved into place only when
    every file is complete. If writing fails, ``out_dir`` is untouched (and not created if
    it did not exist) and the temporary directory is removed.
    """
    out = Path(out_dir)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.parent / f".{out.name}.tmp-{uuid.uuid4().hex[:8]}"
    try:
        files = geometry.write(tmp)
        if not out.exists():
            tmp.rename(out)
        elif (out / "features.json").exists():
            # An earlier build's folder: swap it whole, so no file of the old build (a
            # component the new scene lacks) is left behind, and nothing mixes old and new.
            old = out.parent / f".{out.name}.old-{uuid.uuid4().hex[:8]}"
            out.rename(old)
            tmp.rename(out)
            shutil.rmtree(old, ignore_errors=True)
            files = [out / f.name for f in files]
        else:
            for f in files:
                dst = out / f.name
                if dst.exists() and os.path.samefile(f, dst):
                    f.unlink()
                else:
                    os.replace(f, dst)
            tmp.rmdir()
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return [out / f.name for f in files]


def _submesh(mesh: trimesh.Trimesh, mask: np.ndarray) -> trimesh.Trimesh:
    sub = trimesh.Trimesh(mesh.vertices, mesh.faces[mask], process=False)
    sub.remove_unreferenced_vertices()
    return sub


def _mesh_stats(name: str, m: trimesh.Trimesh) -> dict[str, Any]:
    closed = bool(m.is_watertight)
    return {
        "file": f"{name}.ply",
        "frame": FRAMES.get(name, "?"),
        "n_vertices": len(m.vertices),
        "n_faces": len(m.faces),
        "watertight": closed,
        "area_mm2": float(m.area),
        "volume_mm3": float(m.volume) if closed else None,
    }


def _build_fresh(scene: Scene) -> Geometry:
    from boresim.geometry import analytic, cad, mirrors, targets
    from boresim.geometry import mesh as meshing
    from boresim.scene import CalibrationCylinder, Checkerboard

    if scene.part is None and scene.probe is None and scene.target is None:
        raise ValueError("the scene has no part, probe or target to build")
    tol, ang = scene.mesh.tolerance_mm, scene.mesh.angular_tolerance_deg
    shapes: dict[str, Any] = {}
    meshes: dict[str, trimesh.Trimesh] = {}
    feats: dict[str, Any] = {
        "schema_version": analytic.FEATURES_SCHEMA_VERSION,
        "geometry_version": GEOMETRY_VERSION,
        "units": "mm",
        "angles": "rad",
        "frame": "bore",
        "key": geometry_key(scene),
        "tessellation": {
            "tolerance_mm": tol,
            "angular_tolerance_deg": ang,
            "deflection": "absolute (BRepMesh_IncrementalMesh, isRelative=False)",
        },
        "part": None,
        "probe": None,
        "target": None,
    }
    t0 = time.perf_counter()
    if scene.part is not None:
        shapes["part"] = cad.part_solid(scene.part)
        meshes["part"], _ = meshing.to_mesh(shapes["part"], tol, ang, "part")
        feats["part"] = (
            analytic.cylinder_features(scene.part)
            if isinstance(scene.part, CalibrationCylinder)
            else analytic.rifled_features(scene.part)
        )
        feats["part"]["frame"] = "bore"
    if scene.probe is not None:
        for name, s in cad.probe_solids(scene.probe).items():
            shapes[name] = s
            meshes[name], _ = meshing.to_mesh(s, tol, ang, name)
        feats["probe"] = mirrors.probe_truth(scene.probe)
    if scene.target is not None:
        t = scene.target
        shapes["target"] = cad.target_solid(t)
        whole, face_ids = meshing.to_mesh(shapes["target"], tol, ang, "target")
        dark = np.asarray(cad.target_dark_faces(t, shapes["target"]), dtype=bool)[face_ids]
        meshes["target_light"] = _submesh(whole, ~dark)
        meshes["target_dark"] = _submesh(whole, dark)
        feats["target"] = (
            targets.checkerboard_truth(t)
            if isinstance(t, Checkerboard)
            else targets.step_target_truth(t)
        )
    feats["meshes"] = {n: _mesh_stats(n, m) for n, m in sorted(meshes.items())}
    log.info("built geometry %s in %.2f s", feats["key"], time.perf_counter() - t0)
    g = Geometry(
        meshes=meshes,
        features=feats,
        shapes=shapes,
        scene_json=dumps_json(scene) + "\n",
        key=feats["key"],
    )
    feats["files"] = g.file_names()
    return g


def _load_cached(entry: Path, key: str) -> Geometry | None:
    from boresim.geometry import mesh as meshing

    try:
        feats = json.loads((entry / "features.json").read_text())
    except (OSError, json.JSONDecodeError):
        return None
    if feats.get("geometry_version") != GEOMETRY_VERSION:
        return None
    names = feats.get("files", [])
    if not all((entry / n).is_file() for n in names):
        return None
    try:  # a concurrent build may swap the entry while it is read: then it is a miss
        meshes = {n[:-4]: meshing.read_ply(entry / n) for n in names if n.endswith(".ply")}
        scene_json = (entry / "scene.json").read_text()
    except OSError:
        return None
    steps = {n[:-5]: entry / n for n in names if n.endswith(".step")}
    return Geometry(
        meshes=meshes,
        features=feats,
        step_files=steps,
        scene_json=scene_json,
        key=key,
        cached=True,
        source_dir=entry,
    )


def build(scene: Scene, cache_dir: str | Path | None = None, use_cache: bool = True) -> Geometry:
    """Build (or load from the cache) the geometry of ``scene``.

    Parameters
    ----------
    scene : Scene
        A validated scene; its ``part``, ``probe``, ``target`` and ``mesh`` are built as
        built (:func:`boresim.rig.as_built`: machining and assembly deviations included).
    cache_dir : path, optional
        Cache root (entries are ``cache_dir/<key>/``); default :func:`default_cache_dir`.
    use_cache : bool
        Read and write the cache. False builds afresh and leaves the cache alone.

    Returns
    -------
    Geometry
        Meshes in mm in each component's frame, the feature table, and the solids (fresh
        build) or STEP paths (cached).

    Raises
    ------
    ValueError
        If the scene has nothing to build.
    RuntimeError
        If the CAD kernel produces an invalid solid.
    """
    from boresim.rig import as_built

    scene = as_built(scene)
    key = geometry_key(scene)
    if not use_cache:
        return _build_fresh(scene)
    root = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    entry = root / key
    if entry.is_dir():
        g = _load_cached(entry, key)
        if g is not None:
            log.info("geometry %s: cache hit (%s)", key, entry)
            # The entry is shared by every scene with this geometry (the key hashes only
            # part, probe, target and mesh): its scene.json is another scene's.
            g.scene_json = dumps_json(scene) + "\n"
            return g
        log.warning("geometry cache entry %s is stale or incomplete; rebuilding", entry)
    g = _build_fresh(scene)
    root.mkdir(parents=True, exist_ok=True)
    if entry.exists() and _load_cached(entry, key) is None:
        # Stale or incomplete. (A complete entry that appeared while this build ran was
        # written by a concurrent build of the same key: write_atomic swaps it whole.)
        shutil.rmtree(entry, ignore_errors=True)
    try:
        write_atomic(g, entry)
    except OSError as err:  # a read-only or full cache must not fail the build
        log.warning("could not write the geometry cache %s: %s", entry, err)
        return g
    step_files = {n: entry / f"{n}.step" for n in g.shapes}
    return Geometry(
        meshes=g.meshes,
        features=g.features,
        shapes=g.shapes,
        step_files=step_files,
        scene_json=g.scene_json,
        key=key,
        cached=False,
        source_dir=entry,
    )
