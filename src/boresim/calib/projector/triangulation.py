"""Triangulation of camera pixels with projector coordinates: the camera ray with the
projector's surface of constant ``u_p`` (a plane for an undistorted projector; with
distortion the plane tangent to the iso-u_p surface, iterated), or, with both coordinates,
the midpoint of the camera and projector rays, or the linear (DLT) two-view solution."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from boresim.calib.fringe import Correspondence
from boresim.calib.fringe.tolerances import TRIANGULATE_ITERATIONS
from boresim.camera import CameraModel, undistort_normalized
from boresim.transforms import apply, apply_dir, invert

Array = NDArray[np.float64]


def _proj_normalized(projector: CameraModel, uv_p: Array) -> Array:
    return undistort_normalized(projector.pixels_to_normalized(uv_p), projector.dist)


def triangulate_rays(
    camera: CameraModel,
    projector: CameraModel,
    T_cam_proj: ArrayLike,
    q_cam: ArrayLike,
    uv_p: ArrayLike,
    method: str = "midpoint",
) -> Array:
    """Points (N, 3) in the camera frame (mm) from camera pixels and projector (u_p, v_p).

    ``"midpoint"``: the midpoint of the shortest segment between the two rays.
    ``"linear"``: the homogeneous DLT of the two normalised views (Hartley & Zisserman
    §12.2). Non-finite inputs give NaN.
    """
    q = np.asarray(q_cam, dtype=np.float64).reshape(-1, 2)
    uv = np.asarray(uv_p, dtype=np.float64).reshape(-1, 2)
    T = np.asarray(T_cam_proj, dtype=np.float64)
    R, c = T[:3, :3], T[:3, 3]
    xc = undistort_normalized(camera.pixels_to_normalized(q), camera.dist)
    xp = _proj_normalized(projector, uv)
    if method == "midpoint":
        d1 = np.concatenate([xc, np.ones((len(xc), 1))], axis=1)
        d2 = np.concatenate([xp, np.ones((len(xp), 1))], axis=1) @ R.T
        a = np.sum(d1 * d1, axis=1)
        b = np.sum(d1 * d2, axis=1)
        cc = np.sum(d2 * d2, axis=1)
        d = d1 @ c
        e = d2 @ c
        den = a * cc - b * b
        with np.errstate(invalid="ignore", divide="ignore"):
            s = (d * cc - b * e) / den
            t = (b * d - a * e) / den
        return np.asarray(0.5 * (s[:, None] * d1 + (c + t[:, None] * d2)))
    if method == "linear":
        Tpc = invert(T)
        P1 = np.hstack([np.eye(3), np.zeros((3, 1))])
        P2 = Tpc[:3, :]
        A = np.stack(
            [
                xc[:, :1] * P1[2] - P1[0],
                xc[:, 1:2] * P1[2] - P1[1],
                xp[:, :1] * P2[2] - P2[0],
                xp[:, 1:2] * P2[2] - P2[1],
            ],
            axis=1,
        )
        good = np.all(np.isfinite(A), axis=(1, 2))
        out = np.full((len(q), 3), np.nan)
        if good.any():
            X = np.linalg.svd(A[good])[2][:, -1, :]
            out[good] = X[:, :3] / X[:, 3:4]
        return out
    raise ValueError(f"unknown triangulation method {method!r} (midpoint, linear)")


def triangulate_column(
    camera: CameraModel,
    projector: CameraModel,
    T_cam_proj: ArrayLike,
    q_cam: ArrayLike,
    u_p: ArrayLike,
    v_p_hint: ArrayLike | None = None,
    *,
    iterations: int = TRIANGULATE_ITERATIONS,
) -> Array:
    """Camera ray ∩ the projector's surface of constant ``u_p`` (camera frame, mm).

    For an undistorted projector that surface is the plane through the projector centre and
    the DMD column: one step is exact. With distortion it is curved: the plane tangent to it
    at the current row estimate (``v_p_hint`` or the principal row) is intersected, the point
    is projected to get a new row, and this repeats ``iterations`` times.
    """
    return triangulate_surface(
        camera, projector, T_cam_proj, q_cam, u_p, v_p_hint, axis=0, iterations=iterations
    )


def triangulate_surface(
    camera: CameraModel,
    projector: CameraModel,
    T_cam_proj: ArrayLike,
    q_cam: ArrayLike,
    coord: ArrayLike,
    other_hint: ArrayLike | None,
    *,
    axis: int,
    iterations: int,
) -> Array:
    """Camera ray ∩ the projector's surface where DMD coordinate ``axis`` (0: u, 1: v)
    equals ``coord``; ``other_hint`` starts the other coordinate (see triangulate_column)."""
    q = np.asarray(q_cam, dtype=np.float64).reshape(-1, 2)
    fixed = np.asarray(coord, dtype=np.float64).reshape(-1)
    T = np.asarray(T_cam_proj, dtype=np.float64)
    R, c = T[:3, :3], T[:3, 3]
    d = camera.rays(q)
    centre = projector.cy if axis == 0 else projector.cx
    free = (
        np.full(len(fixed), centre)
        if other_hint is None
        else np.asarray(other_hint, dtype=np.float64).reshape(-1).copy()
    )
    free = np.where(np.isfinite(free), free, centre)
    Tpc = invert(T)
    P = np.full((len(fixed), 3), np.nan)
    n_it = 1 if not np.any(projector.dist) and projector.skew == 0 else max(1, iterations)
    for _ in range(n_it):
        uv = np.stack([fixed, free], axis=1) if axis == 0 else np.stack([free, fixed], axis=1)
        step = np.array([0.0, 1.0]) if axis == 0 else np.array([1.0, 0.0])
        x0 = _proj_normalized(projector, uv)
        x1 = _proj_normalized(projector, uv + step)
        r1 = np.concatenate([x0, np.ones((len(fixed), 1))], axis=1) @ R.T
        r2 = np.concatenate([x1 - x0, np.zeros((len(fixed), 1))], axis=1) @ R.T
        n = np.cross(r1, r2)
        with np.errstate(invalid="ignore", divide="ignore"):
            s = (n @ c) / np.sum(n * d, axis=1)
        P = s[:, None] * d
        new = projector.project(apply(Tpc, P))[:, 1 - axis]
        free = np.where(np.isfinite(new), new, free)
    return np.asarray(P)


@dataclass
class PointCloud:
    """Reconstructed points.

    Attributes
    ----------
    points : (N, 3) float64 — camera frame, mm. pixels : (N, 2) camera pixels they come from.
    values : (N,) float64 — an intensity per point (modulation, DN), or empty.
    """

    points: Array
    pixels: Array
    values: Array
    info: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.points)


def reconstruct(
    corr: Correspondence,
    camera: CameraModel,
    projector: CameraModel,
    T_cam_proj: ArrayLike,
    mode: str = "uv",
    *,
    method: str = "midpoint",
) -> PointCloud:
    """Triangulate every valid pixel of a correspondence.

    mode : "uv" (both coordinates: :func:`triangulate_rays` with ``method``), "u" (camera ray
        ∩ column surface, :func:`triangulate_column`), or "v" (row surface, by symmetry).
    """
    H, W = corr.mask.shape
    vv, uu = np.nonzero(corr.mask)
    q = np.stack([uu, vv], axis=1).astype(np.float64)
    up, vp = corr.u_p[corr.mask], corr.v_p[corr.mask]
    if mode == "uv":
        P = triangulate_rays(camera, projector, T_cam_proj, q, np.stack([up, vp], 1), method)
    elif mode == "u":
        P = triangulate_column(camera, projector, T_cam_proj, q, up, vp)
    elif mode == "v":
        P = triangulate_surface(
            camera, projector, T_cam_proj, q, vp, up, axis=1, iterations=TRIANGULATE_ITERATIONS
        )
    else:
        raise ValueError(f"unknown mode {mode!r} (uv, u, v)")
    ok = np.all(np.isfinite(P), axis=1)
    return PointCloud(
        P[ok],
        q[ok],
        corr.modulation[corr.mask][ok],
        {"mode": mode, "method": method if mode == "uv" else "plane", "image_size": (W, H)},
    )


def projector_ray_dirs(projector: CameraModel, T_cam_proj: ArrayLike, uv_p: ArrayLike) -> Array:
    """Unit directions (N, 3) in the camera frame of the projector rays through DMD pixels."""
    return apply_dir(np.asarray(T_cam_proj, dtype=np.float64), projector.rays(uv_p))
