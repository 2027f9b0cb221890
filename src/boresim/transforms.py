"""Rigid transforms between named frames.

``T_a_b`` is a 4x4 homogeneous matrix mapping points from frame ``b`` into frame ``a``:
``p_a = T_a_b @ p_b``. Chains read left to right by frame name:
``T_world_cam = T_world_probe @ T_probe_cam``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


def make_T(R: ArrayLike, t: ArrayLike) -> Array:
    """Homogeneous transform from a 3x3 rotation and a translation (mm)."""
    T = np.eye(4)
    T[:3, :3] = np.asarray(R, dtype=np.float64)
    T[:3, 3] = np.asarray(t, dtype=np.float64).reshape(3)
    return T


def invert(T: ArrayLike) -> Array:
    """Inverse of a rigid transform: ``invert(T_a_b) = T_b_a``."""
    T = np.asarray(T, dtype=np.float64)
    R = T[:3, :3]
    return make_T(R.T, -R.T @ T[:3, 3])


def apply(T: ArrayLike, points: ArrayLike) -> Array:
    """Map ``(N, 3)`` points by ``T``; ``apply(T_a_b, p_b) -> p_a``."""
    T = np.asarray(T, dtype=np.float64)
    p = np.asarray(points, dtype=np.float64)
    return p @ T[:3, :3].T + T[:3, 3]


def apply_dir(T: ArrayLike, dirs: ArrayLike) -> Array:
    """Rotate ``(N, 3)`` direction vectors by ``T`` (no translation)."""
    T = np.asarray(T, dtype=np.float64)
    return np.asarray(dirs, dtype=np.float64) @ T[:3, :3].T


def rot_x(a: float) -> Array:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> Array:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> Array:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rodrigues(rvec: ArrayLike) -> Array:
    """Rotation matrix of an axis-angle vector (rad), as OpenCV's ``Rodrigues``."""
    r = np.asarray(rvec, dtype=np.float64).reshape(3)
    theta = float(np.linalg.norm(r))
    if theta < 1e-15:
        return np.eye(3)
    k = r / theta
    Kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(theta) * Kx + (1.0 - np.cos(theta)) * (Kx @ Kx)


def rotvec(R: ArrayLike) -> Array:
    """Axis-angle vector (rad) of a rotation matrix; inverse of :func:`rodrigues`.

    The angle comes from ``atan2(sin θ, cos θ)`` (``arccos`` of the trace loses accuracy
    near 0 and π); near π the axis comes from the symmetric part ``(R + Rᵀ)/2 − cos θ·I =
    (1 − cos θ)·k kᵀ``, its sign from the skew part.
    """
    R = np.asarray(R, dtype=np.float64)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])  # 2 sin θ · k
    s = float(np.linalg.norm(w)) / 2.0
    c = float(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0))
    theta = float(np.arctan2(s, c))
    if theta < 1e-12:
        return w / 2.0
    if np.pi - theta < 1e-3:
        K = ((R + R.T) / 2.0 - c * np.eye(3)) / (1.0 - c)  # = k kᵀ
        i = int(np.argmax(np.diag(K)))
        k = K[:, i] / np.sqrt(K[i, i])
        if float(np.dot(k, w)) < 0.0:
            k = -k
        return k / np.linalg.norm(k) * theta
    return w / (2.0 * s) * theta


def euler_xyz_deg(angles_deg: ArrayLike) -> Array:
    """Rotation ``Rz @ Ry @ Rx`` of extrinsic x-y-z angles in degrees (scene files use this)."""
    ax, ay, az = np.deg2rad(np.asarray(angles_deg, dtype=np.float64).reshape(3))
    return rot_z(az) @ rot_y(ay) @ rot_x(ax)


def rotation_angle(R_a: ArrayLike, R_b: ArrayLike) -> float:
    """Angle (rad) of the relative rotation ``R_aᵀ R_b``: compare rotations as angles."""
    return float(np.linalg.norm(rotvec(np.asarray(R_a).T @ np.asarray(R_b))))


def reflection(normal: ArrayLike, point: ArrayLike) -> Array:
    """Householder reflection across the plane through ``point`` with ``normal`` (4x4).

    Used by the method of images (docs/rendering.md): a reflected camera pose is a valid
    sensor transform. Its determinant is -1; it is its own inverse.
    """
    n = np.asarray(normal, dtype=np.float64).reshape(3)
    n = n / np.linalg.norm(n)
    p = np.asarray(point, dtype=np.float64).reshape(3)
    H = np.eye(3) - 2.0 * np.outer(n, n)
    T = np.eye(4)
    T[:3, :3] = H
    T[:3, 3] = 2.0 * np.dot(n, p) * n
    return T


def is_rigid(T: ArrayLike, atol: float = 1e-9) -> bool:
    """True if ``T`` is a proper rigid transform (orthonormal rotation, det +1)."""
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4) or not np.allclose(T[3], [0.0, 0.0, 0.0, 1.0], atol=atol):
        return False
    R = T[:3, :3]
    return bool(np.allclose(R.T @ R, np.eye(3), atol=atol) and np.linalg.det(R) > 0)
