"""The camera model: OpenCV/Bouguet pinhole with 5-parameter Brown distortion.

Pixel (0, 0) is the centre of the top-left pixel; camera frame x right, y down, z forward
(docs/conventions.md). ``K = [[fx, skew, cx], [0, fy, cy], [0, 0, 1]]`` and
``dist = (k1, k2, p1, p2, k3)`` as in OpenCV (p1, p2 are Bouguet's kc(3), kc(4)).

This module is shared by ``render`` (to shoot rays) and ``calib`` (to score results), so it
depends on numpy only.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


def distort_normalized(xy: ArrayLike, dist: ArrayLike) -> Array:
    """Apply Brown distortion to ``(N, 2)`` normalised image coordinates ``(x/z, y/z)``."""
    xy = np.asarray(xy, dtype=np.float64)
    k1, k2, p1, p2, k3 = np.asarray(dist, dtype=np.float64).reshape(5)
    x, y = xy[..., 0], xy[..., 1]
    r2 = x * x + y * y
    radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
    return np.stack([xd, yd], axis=-1)


def distort_jacobian(xy: Array, dist: Array) -> Array:
    """The Jacobian d(xd, yd)/d(x, y) of :func:`distort_normalized` at ``(N, 2)`` normalised
    points ``xy``, shape (N, 2, 2)."""
    k1, k2, p1, p2, k3 = dist
    x, y = xy[..., 0], xy[..., 1]
    r2 = x * x + y * y
    radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    dradial_dr2 = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2)
    J = np.empty((*xy.shape[:-1], 2, 2))
    J[..., 0, 0] = radial + 2.0 * x * x * dradial_dr2 + 2.0 * p1 * y + 6.0 * p2 * x
    J[..., 0, 1] = 2.0 * x * y * dradial_dr2 + 2.0 * p1 * x + 2.0 * p2 * y
    J[..., 1, 0] = 2.0 * x * y * dradial_dr2 + 2.0 * p1 * x + 2.0 * p2 * y
    J[..., 1, 1] = radial + 2.0 * y * y * dradial_dr2 + 6.0 * p1 * y + 2.0 * p2 * x
    return J


def undistort_normalized(xy_d: ArrayLike, dist: ArrayLike, iterations: int = 20) -> Array:
    """Invert :func:`distort_normalized` by Newton's method (to ~1e-14 in normalised units).

    Points outside the region where the distortion is monotonic have no unique inverse;
    Newton then returns the root nearest the distorted point. Points where it does not
    converge (beyond the fold of a strong barrel distortion, where the Jacobian is
    singular) come back as NaN rather than as a wrong ray.
    """
    xy_d = np.asarray(xy_d, dtype=np.float64)
    d = np.asarray(dist, dtype=np.float64).reshape(5)
    xy = xy_d.copy()
    for _ in range(iterations):
        r = distort_normalized(xy, d) - xy_d
        if np.max(np.abs(r), initial=0.0) < 1e-15:
            break
        J = distort_jacobian(xy, d)
        det = J[..., 0, 0] * J[..., 1, 1] - J[..., 0, 1] * J[..., 1, 0]
        ok = np.abs(det) > 1e-12
        det = np.where(ok, det, 1.0)
        step_x = (J[..., 1, 1] * r[..., 0] - J[..., 0, 1] * r[..., 1]) / det
        step_y = (J[..., 0, 0] * r[..., 1] - J[..., 1, 0] * r[..., 0]) / det
        step = np.stack([np.where(ok, step_x, 0.0), np.where(ok, step_y, 0.0)], axis=-1)
        xy = xy - step
    residual = np.abs(distort_normalized(xy, d) - xy_d).max(axis=-1, initial=0.0)
    return np.where((residual < 1e-9)[..., None], xy, np.nan)


@dataclass(frozen=True)
class CameraModel:
    """Intrinsics of one camera.

    Attributes
    ----------
    image_size : (width, height) in pixels.
    K : (3, 3) float64 — camera matrix, pixels.
    dist : (5,) float64 — Brown distortion (k1, k2, p1, p2, k3), dimensionless.
    """

    image_size: tuple[int, int]
    K: Array
    dist: Array = field(default_factory=lambda: np.zeros(5))

    @classmethod
    def from_params(
        cls,
        image_size: tuple[int, int],
        fx: float,
        fy: float,
        cx: float,
        cy: float,
        skew: float = 0.0,
        dist: ArrayLike = (0.0, 0.0, 0.0, 0.0, 0.0),
    ) -> CameraModel:
        K = np.array([[fx, skew, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
        return cls((int(image_size[0]), int(image_size[1])), K, np.asarray(dist, float))

    @property
    def fx(self) -> float:
        return float(self.K[0, 0])

    @property
    def fy(self) -> float:
        return float(self.K[1, 1])

    @property
    def cx(self) -> float:
        return float(self.K[0, 2])

    @property
    def cy(self) -> float:
        return float(self.K[1, 2])

    @property
    def skew(self) -> float:
        return float(self.K[0, 1])

    def normalized_to_pixels(self, xy: ArrayLike) -> Array:
        """``(N, 2)`` distorted normalised coordinates → pixels."""
        xy = np.asarray(xy, dtype=np.float64)
        u = self.K[0, 0] * xy[..., 0] + self.K[0, 1] * xy[..., 1] + self.K[0, 2]
        v = self.K[1, 1] * xy[..., 1] + self.K[1, 2]
        return np.stack([u, v], axis=-1)

    def pixels_to_normalized(self, q_px: ArrayLike) -> Array:
        """Pixels → distorted normalised coordinates (inverse of the affine part of K)."""
        q = np.asarray(q_px, dtype=np.float64)
        y = (q[..., 1] - self.K[1, 2]) / self.K[1, 1]
        x = (q[..., 0] - self.K[0, 2] - self.K[0, 1] * y) / self.K[0, 0]
        return np.stack([x, y], axis=-1)

    def project(self, p_cam: ArrayLike) -> Array:
        """Project ``(N, 3)`` points in the camera frame (mm) to ``(N, 2)`` pixels.

        Points at or behind the centre (z <= 0) give NaN.
        """
        p = np.asarray(p_cam, dtype=np.float64)
        z = p[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            xy = p[..., :2] / np.where(z > 0, z, np.nan)[..., None]
        return self.normalized_to_pixels(distort_normalized(xy, self.dist))

    def rays(self, q_px: ArrayLike) -> Array:
        """Unit ray directions ``(N, 3)`` in the camera frame through pixels ``q_px``."""
        xy = undistort_normalized(self.pixels_to_normalized(q_px), self.dist)
        d = np.concatenate([xy, np.ones((*xy.shape[:-1], 1))], axis=-1)
        return d / np.linalg.norm(d, axis=-1, keepdims=True)

    def unproject(self, q_px: ArrayLike, depth_z: ArrayLike) -> Array:
        """Points ``(N, 3)`` in the camera frame at pixels ``q_px`` and depths ``z`` (mm)."""
        xy = undistort_normalized(self.pixels_to_normalized(q_px), self.dist)
        z = np.asarray(depth_z, dtype=np.float64)
        return np.concatenate([xy * z[..., None], z[..., None]], axis=-1)

    def pixel_grid(self) -> Array:
        """``(H, W, 2)`` pixel-centre coordinates (u, v) of every pixel."""
        w, h = self.image_size
        u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
        return np.stack([u, v], axis=-1)


def camera_json(model: CameraModel, sensor: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """A camera block (rig.json's nominal camera or truth.json's true one): image size, K,
    dist, pixel pitch, bit depth and the sensor's noise model."""
    sensor = dict(sensor or {})
    return {
        "image_size": list(model.image_size),
        "K": model.K.tolist(),
        "dist": model.dist.tolist(),
        "pixel_pitch_um": sensor.get("pixel_pitch_um"),
        "bit_depth": sensor.get("bit_depth", 16),
        "noise_model": {"kind": "emva1288", **sensor},
    }
