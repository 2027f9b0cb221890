"""Projection Jacobian, flags and covariance plumbing of boresim.calib.camera.model."""

from __future__ import annotations

import numpy as np

from boresim.calib.camera.model import (
    INTRINSIC_NAMES,
    CalibrationFlags,
    camera_from_vector,
    intrinsics_vector,
    pose_matrix,
    pose_vector,
    project_with_jacobian,
)
from boresim.calib.camera.observations import board_points, pose_from_rvec
from boresim.transforms import apply


def test_projection_matches_camera_model() -> None:
    intr = np.array([1000, 1010, 320, 240, 1.5, -0.2, 0.1, 0.003, -0.002, 0.05])
    cam = camera_from_vector((640, 480), intr)
    T = pose_from_rvec([0.2, -0.3, 0.1], [-20, -10, 300])
    X = board_points((5, 4), 10.0)
    uv = project_with_jacobian(intr, pose_vector(T)[None], X, np.zeros(len(X), int), False)[0]
    np.testing.assert_allclose(uv, cam.project(apply(T, X)), atol=1e-9)
    np.testing.assert_allclose(intrinsics_vector(cam), intr)
    np.testing.assert_allclose(pose_matrix(pose_vector(T)), T, atol=1e-14)


def test_analytic_jacobian_matches_central_differences() -> None:
    rng = np.random.default_rng(0)
    intr = np.array([1000, 1010, 320, 240, 1.5, -0.2, 0.1, 0.003, -0.002, 0.05])
    poses = np.array([[0.2, -0.3, 0.1, -20, -10, 300], [1e-12, 0, 0, 5, 5, 250]])
    X = np.c_[rng.uniform(-50, 50, (20, 2)), rng.uniform(-5, 5, 20)]
    view = np.r_[np.zeros(10, int), np.ones(10, int)]
    _, Ji, Jp = project_with_jacobian(intr, poses, X, view)
    assert Ji is not None and Jp is not None
    for k in range(10):
        h = 1e-6 * max(1.0, abs(intr[k]))
        a, b = intr.copy(), intr.copy()
        a[k] += h
        b[k] -= h
        num = (
            project_with_jacobian(a, poses, X, view, False)[0]
            - project_with_jacobian(b, poses, X, view, False)[0]
        ) / (2 * h)
        np.testing.assert_allclose(Ji[:, :, k], num, rtol=1e-6, atol=1e-6 * np.abs(num).max())
    for k in range(6):
        h = 1e-6
        a, b = poses.copy(), poses.copy()
        a[:, k] += h
        b[:, k] -= h
        num = (
            project_with_jacobian(intr, a, X, view, False)[0]
            - project_with_jacobian(intr, b, X, view, False)[0]
        ) / (2 * h)
        np.testing.assert_allclose(Jp[:, :, k], num, rtol=1e-6, atol=1e-6 * np.abs(num).max())


def test_flags_free_mask() -> None:
    names = np.array(INTRINSIC_NAMES)
    assert list(names[CalibrationFlags().free_mask()]) == [
        "fx",
        "fy",
        "cx",
        "cy",
        "k1",
        "k2",
        "p1",
        "p2",
    ]
    m = CalibrationFlags(fix_skew=False, fix_distortion=True).free_mask()
    assert list(names[m]) == ["fx", "fy", "cx", "cy", "skew"]
    m = CalibrationFlags(fix_tangential=True, fix_k3=False).free_mask()
    assert list(names[m]) == ["fx", "fy", "cx", "cy", "k1", "k2", "k3"]
