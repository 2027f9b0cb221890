"""Pins the conventions of docs/conventions.md: T_a_b, composition, inversion, pixel centre,
the camera model against OpenCV, units."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from boresim.camera import CameraModel, distort_normalized, undistort_normalized
from boresim.transforms import (
    apply,
    euler_xyz_deg,
    invert,
    is_rigid,
    make_T,
    reflection,
    rodrigues,
    rot_x,
    rot_y,
    rot_z,
    rotation_angle,
    rotvec,
)

vec3 = arrays(np.float64, 3, elements=st.floats(-3.0, 3.0))
trans = arrays(np.float64, 3, elements=st.floats(-500.0, 500.0))


def random_T(r: np.ndarray, t: np.ndarray) -> np.ndarray:
    return make_T(rodrigues(r), t)


@settings(max_examples=60, deadline=None)
@given(vec3, trans, vec3, trans)
def test_composition_reads_by_frame_names(r1, t1, r2, t2) -> None:  # type: ignore[no-untyped-def]
    T_world_probe = random_T(r1, t1)
    T_probe_cam = random_T(r2, t2)
    p_cam = np.array([[1.0, -2.0, 30.0]])
    p_probe = apply(T_probe_cam, p_cam)
    p_world = apply(T_world_probe, p_probe)
    T_world_cam = T_world_probe @ T_probe_cam
    np.testing.assert_allclose(apply(T_world_cam, p_cam), p_world, atol=1e-9)
    # exact up to rounding, which grows with the translation (up to ~1500 mm here)
    rounding = 16 * np.finfo(float).eps * (1.0 + np.abs(T_world_cam[:3, 3]).sum())
    np.testing.assert_allclose(T_world_cam @ invert(T_world_cam), np.eye(4), atol=rounding)
    np.testing.assert_allclose(
        invert(T_world_cam), invert(T_probe_cam) @ invert(T_world_probe), atol=1e-9
    )
    assert is_rigid(T_world_cam)


@settings(max_examples=80, deadline=None)
@given(vec3)
def test_rodrigues_matches_opencv_and_inverts(r) -> None:  # type: ignore[no-untyped-def]
    R = rodrigues(r)
    R_cv, _ = cv2.Rodrigues(r.reshape(3, 1))
    np.testing.assert_allclose(R, R_cv, atol=1e-12)
    np.testing.assert_allclose(rodrigues(rotvec(R)), R, atol=1e-9)
    assert rotation_angle(R, R) == pytest.approx(0.0, abs=1e-7)


def test_rotation_angle_is_an_angle() -> None:
    assert rotation_angle(np.eye(3), rot_z(0.3)) == pytest.approx(0.3, abs=1e-12)
    assert rotation_angle(rot_x(0.1), rot_x(-0.1)) == pytest.approx(0.2, abs=1e-12)
    assert rotation_angle(np.eye(3), rot_y(np.pi)) == pytest.approx(np.pi, abs=1e-9)


def test_euler_order_is_extrinsic_xyz() -> None:
    np.testing.assert_allclose(
        euler_xyz_deg((10, 20, 30)),
        rot_z(np.radians(30)) @ rot_y(np.radians(20)) @ rot_x(np.radians(10)),
    )


def test_reflection_is_a_mirror() -> None:
    n, p0 = np.array([1.0, 0.0, -1.0]) / np.sqrt(2), np.array([0.0, 0.0, 30.0])  # 45° mirror
    M = reflection(n, p0)
    assert np.linalg.det(M[:3, :3]) == pytest.approx(-1.0)
    np.testing.assert_allclose(M @ M, np.eye(4), atol=1e-12)
    # A ray along +z from the origin is sent along +x by a 45° mirror at z = 30: the
    # virtual camera (the image of the origin) sits behind the mirror at (-30, 0, 30) and
    # looks along +x, so it sees the wall point (R, 0, 30) at distance 30 + R.
    np.testing.assert_allclose(apply(M, np.zeros((1, 3)))[0], [-30.0, 0.0, 30.0], atol=1e-12)
    np.testing.assert_allclose(M[:3, :3] @ [0, 0, 1.0], [1.0, 0.0, 0.0], atol=1e-12)


CAM = CameraModel.from_params(
    (1392, 1040),
    1970.5,
    1973.9,
    666.2,
    543.3,
    skew=0.7,
    dist=(-0.091, 0.168, 0.0012, -0.0008, 0.01),
)


def test_principal_point_is_where_the_axis_lands() -> None:
    q = CAM.project(np.array([[0.0, 0.0, 100.0]]))
    np.testing.assert_allclose(q[0], [CAM.cx, CAM.cy], atol=1e-12)


def test_pixel_centre_convention() -> None:
    # With cx = (W-1)/2 the optical axis meets the centre of the image: pixel (0, 0) is the
    # centre of the top-left pixel, so the image spans -0.5 .. W-0.5.
    w, h = 64, 48
    m = CameraModel.from_params((w, h), 50.0, 50.0, (w - 1) / 2, (h - 1) / 2)
    corners = m.project(np.array([[-1.0, -1.0, 1.0], [1.0, 1.0, 1.0]]) * [w / 100, h / 100, 1])
    np.testing.assert_allclose(corners, [[-0.5, -0.5], [w - 0.5, h - 0.5]], atol=1e-12)
    grid = m.pixel_grid()
    assert grid.shape == (h, w, 2) and tuple(grid[0, 0]) == (0.0, 0.0)
    assert tuple(grid[h - 1, w - 1]) == (w - 1, h - 1)


def test_units_are_millimetres_and_pixels() -> None:
    m = CameraModel.from_params((100, 100), 2000.0, 2000.0, 50.0, 50.0)
    # 1 mm off axis at 1000 mm is 1/1000 rad: fx/1000 = 2 px.
    q = m.project(np.array([[1.0, 0.0, 1000.0]]))
    assert q[0, 0] - 50.0 == pytest.approx(2.0, abs=1e-12)


def test_project_matches_opencv() -> None:
    # cv2.projectPoints ignores K[0, 1] (skew), so compare on the zero-skew camera.
    cam = CameraModel(CAM.image_size, CAM.K * [[1, 0, 1], [1, 1, 1], [1, 1, 1]], CAM.dist)
    rng = np.random.default_rng(0)
    p = np.column_stack(
        [rng.uniform(-40, 40, 200), rng.uniform(-30, 30, 200), rng.uniform(80, 200, 200)]
    )
    ours = cam.project(p)
    cv, _ = cv2.projectPoints(p, np.zeros(3), np.zeros(3), cam.K, cam.dist)
    np.testing.assert_allclose(ours, cv.reshape(-1, 2), atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(st.floats(-0.3, 0.3), st.floats(-0.25, 0.25), st.floats(10.0, 1000.0))
def test_project_unproject_round_trip(x, y, z) -> None:  # type: ignore[no-untyped-def]
    p = np.array([[x * z, y * z, z]])
    q = CAM.project(p)
    np.testing.assert_allclose(CAM.unproject(q, np.array([z])), p, atol=1e-9 * z)
    np.testing.assert_allclose(CAM.project(CAM.unproject(q, np.array([5.0]))), q, atol=1e-9)
    d = CAM.rays(q)[0]
    np.testing.assert_allclose(d, p[0] / np.linalg.norm(p[0]), atol=1e-12)


def test_undistort_handles_strong_distortion() -> None:
    # Trapezoid paper's lens (kc of Eq. 4) over its image: Newton converges to 1e-12.
    dist = np.array([-0.44429, 0.48021, 0.00267, 0.00165, 0.0])
    g = np.stack(np.meshgrid(np.linspace(-0.45, 0.45, 31), np.linspace(-0.42, 0.42, 31)), -1)
    xy = g.reshape(-1, 2)
    back = undistort_normalized(distort_normalized(xy, dist), dist)
    np.testing.assert_allclose(back, xy, atol=1e-12)


@settings(max_examples=80, deadline=None)
@given(vec3, st.floats(-1e-4, 1e-4))
def test_rotvec_is_accurate_near_180_degrees(axis, delta) -> None:  # type: ignore[no-untyped-def]
    n = float(np.linalg.norm(axis))
    if n < 1e-3:
        return
    k = axis / n
    R = rodrigues(k * (np.pi - abs(delta)))
    np.testing.assert_allclose(rodrigues(rotvec(R)), R, atol=1e-9)


def test_undistort_beyond_the_fold_is_nan_not_a_wrong_ray() -> None:
    # k1 = -0.3: x_d = x(1 - 0.3 x²) peaks at x = 1/√0.9 (x_d ≈ 0.703); nothing maps beyond.
    dist = np.array([-0.3, 0.0, 0.0, 0.0, 0.0])
    out = undistort_normalized(np.array([[0.5, 0.0], [0.8, 0.0]]), dist)
    np.testing.assert_allclose(distort_normalized(out[:1], dist), [[0.5, 0.0]], atol=1e-12)
    assert np.isnan(out[1]).all()
