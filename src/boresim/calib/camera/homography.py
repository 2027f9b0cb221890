"""Plane-to-image homographies (normalised DLT) and what they tell about board poses
before any calibration: shared by Zhang's method, the input checks and the projector."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


def _normaliser(p: Array) -> Array:
    """Hartley normalisation: centroid to 0, mean distance √2; (3, 3)."""
    c = p.mean(axis=0)
    d = np.mean(np.linalg.norm(p - c, axis=1))
    s = np.sqrt(2.0) / d if d > 0 else 1.0
    return np.array([[s, 0.0, -s * c[0]], [0.0, s, -s * c[1]], [0.0, 0.0, 1.0]])


def homography_dlt(src_xy: ArrayLike, dst_uv: ArrayLike) -> Array:
    """Homography ``H`` (3, 3) with ``dst ~ H src`` by the normalised DLT, ``H[2, 2] = 1``.

    Parameters
    ----------
    src_xy : (N, 2) plane points (target frame x, y, mm). dst_uv : (N, 2) pixels. N >= 4.
    """
    src = np.asarray(src_xy, dtype=np.float64)
    dst = np.asarray(dst_uv, dtype=np.float64)
    Ts, Td = _normaliser(src), _normaliser(dst)
    s = src @ Ts[:2, :2].T + Ts[:2, 2]
    d = dst @ Td[:2, :2].T + Td[:2, 2]
    n = len(s)
    A = np.zeros((2 * n, 9))
    A[0::2, 0:2] = s
    A[0::2, 2] = 1.0
    A[0::2, 6:8] = -d[:, :1] * s
    A[0::2, 8] = -d[:, 0]
    A[1::2, 3:5] = s
    A[1::2, 5] = 1.0
    A[1::2, 6:8] = -d[:, 1:2] * s
    A[1::2, 8] = -d[:, 1]
    Hn = np.linalg.svd(A, full_matrices=False)[2][-1].reshape(3, 3)  # (2N, 9): thin SVD
    H = np.linalg.inv(Td) @ Hn @ Ts
    return H / H[2, 2]


def normal_spread_deg(homographies: list[Array], image_size: tuple[int, int]) -> float:
    """Largest pairwise angle between the board normals implied by the homographies.

    The normal is ``r3 ∝ Kᵀ(h1 × h2)`` (the vanishing line of the plane); with K unknown a
    nominal one (focal = image diagonal, centre) is used, which is enough to tell parallel
    planes (spread 0, Zhang's degenerate configuration) from tilted ones.
    """
    w, h = image_size
    f0 = float(np.hypot(w, h))
    K0 = np.array([[f0, 0.0, (w - 1) / 2], [0.0, f0, (h - 1) / 2], [0.0, 0.0, 1.0]])
    ns = []
    for H in homographies:
        n = K0.T @ np.cross(H[:, 0], H[:, 1])
        ns.append(n / np.linalg.norm(n))
    best = 0.0
    for a in range(len(ns)):
        for b in range(a + 1, len(ns)):
            c = abs(float(ns[a] @ ns[b]))
            best = max(best, float(np.degrees(np.arccos(min(1.0, c)))))
    return best
