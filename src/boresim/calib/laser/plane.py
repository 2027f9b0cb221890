"""Planes for the light-plane calibration: angle and offset between planes, the
least-squares plane through control points with its covariance, and the light plane's
falsy failure.

Plane convention: ``n·X = d`` in the camera frame, n unit, d ≥ 0 (mm). Its covariance is
``σ̂²(JᵀJ)⁻¹`` of (α, β, d), α and β the small rotations of n about two axes orthogonal
to it (rad), σ̂² the residual variance of the control points along n.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from boresim.calib.failure import Failure
from boresim.calib.laser import tolerances as tol
from boresim.geom import Plane

Array = NDArray[np.float64]


def plane_angle_rad(a: Plane, b: Plane) -> float:
    """Angle between two planes' normals (rad), sign-insensitive; compare as angles."""
    c = abs(float(a.n @ b.n))
    s = float(np.linalg.norm(np.cross(a.n, b.n)))
    return math.atan2(s, c)


def plane_offset_error_mm(est: Plane, true: Plane) -> float:
    """``d_est − d_true`` (mm) with the estimated normal turned to agree with the true one."""
    sgn = 1.0 if float(est.n @ true.n) >= 0 else -1.0
    return sgn * est.d - true.d


def tangent_basis(n: Array) -> tuple[Array, Array]:
    """Two unit axes (e1, e2) orthogonal to the unit normal ``n`` and to each other: the
    axes of the small rotations (α, β) of a plane's covariance."""
    a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(n, a)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(n, e1)


def plane_jacobian(points: ArrayLike, plane: Plane) -> Array:
    """(N, 3) Jacobian of the residuals ``n·X_i − d`` wrt (α, β, d) at ``plane``.

    α, β rotate n towards the tangent axes e1, e2 (:func:`plane_covariance` order).
    """
    X = np.asarray(points, dtype=np.float64)
    e1, e2 = tangent_basis(plane.n)
    return np.stack([X @ e1, X @ e2, -np.ones(len(X))], axis=1)


def plane_covariance(points: ArrayLike, plane: Plane, sigma_mm: float) -> Array:
    """(3, 3) ``σ²(JᵀJ)⁻¹`` of (α [rad], β [rad], d [mm]) for iid point noise σ along n."""
    J = plane_jacobian(points, plane)
    return np.asarray(float(sigma_mm) ** 2 * np.linalg.inv(J.T @ J), dtype=np.float64)


@dataclass
class PlaneFit:
    """A least-squares plane with its uncertainty.

    Attributes
    ----------
    plane : the plane (camera frame, d ≥ 0).
    covariance : (3, 3) σ̂²(JᵀJ)⁻¹ of (α, β [rad], d [mm]) (:func:`plane_jacobian`).
    sigma_mm : σ̂, residual std of the points along n (dof N − 3).
    residuals_mm : (N,) signed distances of the points.
    points : (N, 3) the points fitted (mm).
    singular_values : (3,) of the centred points (planarity and degeneracy diagnostics).
    """

    plane: Plane
    covariance: Array
    sigma_mm: float
    residuals_mm: Array
    points: Array
    singular_values: Array

    def __bool__(self) -> bool:
        return True

    @property
    def angle_std_rad(self) -> float:
        """RMS angle error of the normal predicted by the covariance: √(σ_α² + σ_β²)."""
        return float(math.sqrt(self.covariance[0, 0] + self.covariance[1, 1]))

    @property
    def offset_std_mm(self) -> float:
        return float(math.sqrt(self.covariance[2, 2]))


class LightPlaneFailure(Failure):
    """A light-plane step that could not be done. Falsy; ``reason`` says why in one line."""


def fit_plane(points: ArrayLike) -> PlaneFit | LightPlaneFailure:
    """Total-least-squares plane through (N, 3) points (mm), with σ̂²(JᵀJ)⁻¹.

    Fails (falsy, with the reason) for fewer than 3 finite points or collinear points
    (second singular value of the centred cloud below ``PLANE_COLLINEAR_RTOL`` of the first).
    """
    X = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    X = X[np.all(np.isfinite(X), axis=1)]
    if len(X) < 3:
        return LightPlaneFailure(f"{len(X)} control points: a plane needs at least 3")
    c = X.mean(axis=0)
    _, s, Vt = np.linalg.svd(X - c, full_matrices=False)
    if s[0] == 0 or s[1] < tol.PLANE_COLLINEAR_RTOL * s[0]:
        return LightPlaneFailure(
            f"the {len(X)} control points are collinear (singular values "
            f"{s[0]:.3g}, {s[1]:.3g} mm; ratio {s[1] / max(s[0], 1e-300):.2g} < "
            f"{tol.PLANE_COLLINEAR_RTOL}): use several target poses",
            {"singular_values": s.tolist()},
        )
    n = Vt[2]
    plane = Plane(n, float(n @ c)).canonical()
    r = plane.distance(X)
    dof = len(X) - 3
    sigma = float(math.sqrt(r @ r / dof)) if dof > 0 else float("nan")
    cov = plane_covariance(X, plane, sigma) if dof > 0 else np.full((3, 3), np.nan)
    return PlaneFit(plane, cov, sigma, r, X, s)
