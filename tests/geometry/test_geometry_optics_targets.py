"""Probe mirrors (reflection geometry measured on the mesh) and targets (checkerboard squares
and step-target points measured on the dark/light meshes)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import trimesh
from geom_helpers import exported, first_hits
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from boresim.geometry import build, mirror_plane, reflect
from boresim.scene import (
    Checkerboard,
    Housing,
    MeshSettings,
    Mirror,
    Probe,
    Scene,
    StepTarget,
)
from boresim.transforms import rot_y

COARSE = MeshSettings(tolerance_mm=0.01, angular_tolerance_deg=2.0)


def angle(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return math.atan2(np.linalg.norm(np.cross(a, b)), np.dot(a, b))


def mirror_hit_reflection(mesh, origin, direction):
    """Reflect a ray off the mesh face it hits first.

    The normal is a least-squares plane fit to every vertex coplanar (1 µm) with the hit
    triangle: a single float32 triangle's normal is only good to ~1e-5 rad.
    """
    dist, tri = first_hits(mesh, [origin], [direction])
    assert np.isfinite(dist[0])
    n0 = mesh.face_normals[tri[0]]
    p0 = mesh.vertices[mesh.faces[tri[0]][0]]
    v = mesh.vertices[np.abs((mesh.vertices - p0) @ n0) < 1e-3]
    assert len(v) > 10
    n = np.linalg.svd(v - v.mean(0))[2][2]
    n = n if n @ n0 > 0 else -n
    return reflect(np.asarray(direction, float), n), n


def probe_meshes(tmp_path, probe):
    scene = Scene(name="probe", probe=probe, mesh=COARSE)
    meshes = exported(build(scene, use_cache=False), tmp_path)
    return meshes, json.loads((tmp_path / "features.json").read_text())


def test_mirror_deviations(tmp_path):
    exact = {"tilt_error_deg": (0.0, 0.0)}  # as built = nominal: no drawn tilt
    probe = Probe(housing=Housing())
    probe = probe.model_copy(
        update={
            m: getattr(probe, m).model_copy(update=exact) for m in ("camera_mirror", "laser_mirror")
        }
    )
    meshes, feats = probe_meshes(tmp_path, probe)
    for name in ("camera_mirror", "laser_mirror", "housing"):
        assert meshes[name].is_watertight, name
    # camera ray along +z leaves along +x: 90° deviation
    d_cam, n_cam = mirror_hit_reflection(meshes["camera_mirror"], [0, 0, 0], [0, 0, 1])
    assert angle(d_cam, [1, 0, 0]) < 1e-5
    assert angle(n_cam, feats["probe"]["camera_mirror"]["normal"]) < 1e-5
    # laser beam along −z leaves at 45° to the axis, outwards (+x), on towards the camera
    d_las, n_las = mirror_hit_reflection(
        meshes["laser_mirror"], [0, 0, probe.laser_z_mm], [0, 0, -1]
    )
    assert abs(angle(d_las, [0, 0, -1]) - math.radians(45.0)) < 1e-5
    assert d_las[0] > 0 and abs(d_las[1]) < 1e-6
    assert angle(n_las, feats["probe"]["laser_mirror"]["normal"]) < 1e-5
    # mirror_plane agrees with the mesh: the hit point lies on the plane
    p, n = mirror_plane(probe.camera_mirror, "camera")
    assert np.allclose(p, [0, 0, probe.camera_mirror.z_mm]) and angle(n, n_cam) < 1e-5
    # semi-axes: the reflecting face's extent along its in-plane axes
    cm = feats["probe"]["camera_mirror"]
    v = meshes["camera_mirror"].vertices - np.array(cm["centre_mm"])
    on_face = np.abs(v @ np.array(cm["normal"])) < 1e-4
    for axis, semi in zip(("axis_width", "axis_height"), cm["semi_axes_mm"], strict=True):
        assert np.abs(v[on_face] @ np.array(cm[axis])).max() == pytest.approx(
            semi, abs=COARSE.tolerance_mm
        )


def test_housing_window(tmp_path):
    probe = Probe(housing=Housing())
    meshes, _ = probe_meshes(tmp_path, probe)
    h = meshes["housing"]
    z = 50.0  # inside the window (10 … 100 mm)
    dist, _ = first_hits(h, [[0, 0, z], [0, 0, z], [0, 0, 5.0]], [[1, 0, 0], [-1, 0, 0], [1, 0, 0]])
    assert not np.isfinite(dist[0])  # the +x side is open
    assert dist[1] == pytest.approx(20.0 - 1.5, abs=0.01)  # the −x wall is there
    assert dist[2] == pytest.approx(20.0 - 1.5, abs=0.01)  # below the window: closed


@pytest.mark.parametrize("delta", [0.5, -1.2])
def test_tilt_deflects_by_twice_delta(tmp_path, delta):
    tilted = Probe(
        camera_mirror=Mirror(z_mm=30.0, angle_deg=45.0, tilt_error_deg=(delta, 0.0)),
        laser_mirror=Mirror(
            z_mm=80.0, angle_deg=22.5, width_mm=15.0, height_mm=20.0, tilt_error_deg=(delta, 0.0)
        ),
    )
    meshes, _ = probe_meshes(tmp_path, tilted)
    d_cam, _ = mirror_hit_reflection(meshes["camera_mirror"], [0, 0, 0], [0, 0, 1])
    d_las, _ = mirror_hit_reflection(meshes["laser_mirror"], [0, 0, 120.0], [0, 0, -1])
    # Turning a mirror by δ about probe y (normal to the plane of incidence) turns the
    # reflected ray by 2δ about the same axis.
    two = rot_y(math.radians(2 * delta))
    nominal_cam = np.array([1.0, 0.0, 0.0])
    nominal_las = np.array([math.sin(math.pi / 4), 0.0, -math.cos(math.pi / 4)])
    in_plane = math.atan2(-d_cam[2], d_cam[0])
    assert abs(in_plane - 2 * math.radians(delta)) < 2e-5
    assert angle(d_las, two @ nominal_las) < 2e-5
    assert abs(angle(d_las, nominal_las) - 2 * abs(math.radians(delta))) < 2e-5
    assert angle(two @ nominal_cam, d_cam) < 2e-5


def test_tilt_about_x_matches_mirror_plane(tmp_path):
    m = Mirror(z_mm=30.0, angle_deg=45.0, tilt_error_deg=(0.2, -0.7))
    meshes, feats = probe_meshes(tmp_path, Probe(camera_mirror=m))
    d, n = mirror_hit_reflection(meshes["camera_mirror"], [0, 0, 0], [0, 0, 1])
    _, n_true = mirror_plane(m, "camera")
    assert angle(n, n_true) < 2e-5
    assert angle(n, feats["probe"]["camera_mirror"]["normal"]) < 2e-5
    assert angle(d, reflect(np.array([0.0, 0.0, 1.0]), n_true)) < 4e-5


def test_checkerboard_squares_and_corners(tmp_path):
    board = Checkerboard(squares=(7, 5), square_mm=4.0, border_mm=3.0, thickness_mm=2.0)
    scene = Scene(name="cb", target=board, mesh=COARSE)
    meshes = exported(build(scene, use_cache=False), tmp_path)
    feats = json.loads((tmp_path / "features.json").read_text())["target"]
    light, dark = meshes["target_light"], meshes["target_dark"]
    corners = np.array(feats["object_points_mm"])
    assert corners.shape == (6 * 4, 3)
    assert np.allclose(corners[1] - corners[0], [4, 0, 0])  # x fastest (OpenCV order)
    assert np.allclose(corners[6] - corners[0], [0, 4, 0])

    def colour(xy):
        o = np.column_stack([xy, np.full(len(xy), -1.0)])
        dd, _ = first_hits(dark, o, [0, 0, 1])
        dl, _ = first_hits(light, o, [0, 0, 1])
        assert np.all(np.isfinite(np.minimum(dd, dl)))
        return dd < dl  # True: dark

    eps = 0.01
    for c in corners:
        quads = np.array([[-eps, -eps], [eps, -eps], [eps, eps], [-eps, eps]]) + c[:2]
        col = colour(quads)
        # around every inner corner the colours alternate: a checkerboard X-junction
        assert col[0] == col[2] and col[1] == col[3] and col[0] != col[1], c
    assert colour(np.array([[-2.0, -2.0]]))[0]  # square (0, 0) is dark
    assert not colour(np.array([[-5.5, -5.5]]))[0]  # the border is light
    # exact partition: areas add up, and merged the two meshes close the board
    nx, ny = board.squares
    assert dark.area == pytest.approx((nx * ny + 1) // 2 * 16.0, rel=1e-9)
    both = trimesh.util.concatenate([light, dark])
    both.merge_vertices()
    assert both.is_watertight and both.is_winding_consistent
    w, h = nx * 4 + 6, ny * 4 + 6
    assert both.volume == pytest.approx(w * h * 2.0, rel=1e-9)
    assert both.area == pytest.approx(2 * w * h + 2 * 2.0 * (w + h), rel=1e-9)


def test_step_target_points(tmp_path):
    t = StepTarget(n_steps=3, n_points=4, point_diameter_mm=1.0)
    scene = Scene(name="st", target=t, mesh=COARSE)
    meshes = exported(build(scene, use_cache=False), tmp_path)
    feats = json.loads((tmp_path / "features.json").read_text())["target"]
    dark = meshes["target_dark"]
    pts = np.array(feats["points_mm"])
    assert pts.shape == (12, 3)
    adj = dark.face_adjacency
    n_f = len(dark.faces)
    graph = coo_matrix((np.ones(len(adj)), (adj[:, 0], adj[:, 1])), shape=(n_f, n_f))
    n_disc, label = connected_components(graph, directed=False)
    assert n_disc == 12
    w = dark.area_faces
    cents = np.array(
        [
            (dark.triangles_center[label == k] * w[label == k, None]).sum(0) / w[label == k].sum()
            for k in range(n_disc)
        ]
    )
    for p in pts:
        assert np.linalg.norm(cents - p, axis=1).min() < 1e-3
    from boresim.rig import as_built

    built = as_built(scene).target
    assert isinstance(built, StepTarget) and built.point_errors_mm is not None
    for k, row in enumerate(feats["rows"]):
        rp = np.array(row["points_mm"])
        assert np.allclose(rp[:, 2], row["plane"]["point_mm"][2])  # on the step face
        # collinear, 4 mm apart as drilled (±10 µm each)
        dx = t.point_spacing_mm + np.diff(built.point_errors_mm[k])
        assert np.allclose(np.diff(rp, axis=0), np.column_stack([dx, 0 * dx, 0 * dx]))
        assert np.all(np.abs(dx - t.point_spacing_mm) <= 0.02)
    both = trimesh.util.concatenate([meshes["target_light"], dark])
    both.merge_vertices()
    assert both.is_watertight
