"""Projection with analytic Jacobian, bundle adjustment and parameter covariance.

The parameters of a calibration are the ten intrinsics of :data:`INTRINSIC_NAMES` (the
OpenCV/Bouguet model of ``boresim.camera``: ``K = [[fx, skew, cx], [0, fy, cy], [0, 0, 1]]``,
Brown ``(k1, k2, p1, p2, k3)``) and one pose ``T_cam_target`` per view, stored as an
axis-angle vector ``r`` (rad) and a translation ``t`` (mm): ``p_cam = R(r) X + t``.
Flags choose which intrinsics are free; fixed ones keep their initial value.

The residual of a point is *predicted − observed* pixels, both axes. With iid Gaussian
noise σ per axis the least-squares solution is the maximum-likelihood estimate and its
covariance is σ²(JᵀJ)⁻¹ (the Cramér–Rao bound when evaluated at the truth with the true σ).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from boresim.calib import tolerances as tol
from boresim.calib.observations import Observations
from boresim.camera import CameraModel, _distort_jacobian, distort_normalized
from boresim.transforms import make_T, rodrigues, rotvec

Array = NDArray[np.float64]
log = logging.getLogger(__name__)

INTRINSIC_NAMES: tuple[str, ...] = (
    "fx",
    "fy",
    "cx",
    "cy",
    "skew",
    "k1",
    "k2",
    "p1",
    "p2",
    "k3",
)
POSE_NAMES: tuple[str, ...] = ("rx", "ry", "rz", "tx", "ty", "tz")
_IDX = {n: i for i, n in enumerate(INTRINSIC_NAMES)}


@dataclass(frozen=True)
class CalibrationFlags:
    """Which intrinsics a calibration estimates (a fixed one keeps its initial value).

    Defaults follow Bouguet's toolbox (seed 2): zero skew and k3 fixed at 0, the other four
    Brown coefficients free.
    """

    fix_skew: bool = True
    fix_k3: bool = True
    fix_k2: bool = False
    fix_tangential: bool = False
    fix_distortion: bool = False
    fix_principal_point: bool = False

    def free_mask(self) -> NDArray[np.bool_]:
        """(10,) bool over :data:`INTRINSIC_NAMES`."""
        free = np.ones(10, dtype=bool)
        if self.fix_skew:
            free[_IDX["skew"]] = False
        if self.fix_principal_point:
            free[[_IDX["cx"], _IDX["cy"]]] = False
        if self.fix_k3 or self.fix_distortion:
            free[_IDX["k3"]] = False
        if self.fix_k2 or self.fix_distortion:
            free[_IDX["k2"]] = False
        if self.fix_tangential or self.fix_distortion:
            free[[_IDX["p1"], _IDX["p2"]]] = False
        if self.fix_distortion:
            free[_IDX["k1"]] = False
        return free

    def to_dict(self) -> dict[str, bool]:
        return {k: bool(v) for k, v in self.__dict__.items()}


def intrinsics_vector(camera: CameraModel) -> Array:
    """(10,) ``(fx, fy, cx, cy, skew, k1, k2, p1, p2, k3)`` of a camera."""
    K = camera.K
    return np.concatenate([[K[0, 0], K[1, 1], K[0, 2], K[1, 2], K[0, 1]], camera.dist])


def camera_from_vector(image_size: tuple[int, int], p: ArrayLike) -> CameraModel:
    """Inverse of :func:`intrinsics_vector`."""
    p = np.asarray(p, dtype=np.float64)
    return CameraModel.from_params(image_size, p[0], p[1], p[2], p[3], p[4], p[5:10])


def pose_vector(T: ArrayLike) -> Array:
    """(6,) ``(rx, ry, rz, tx, ty, tz)`` of ``T_cam_target`` (rad, mm)."""
    T = np.asarray(T, dtype=np.float64)
    return np.concatenate([rotvec(T[:3, :3]), T[:3, 3]])


def pose_matrix(v: ArrayLike) -> Array:
    """``T_cam_target`` (4, 4) of a pose vector."""
    v = np.asarray(v, dtype=np.float64)
    return make_T(rodrigues(v[:3]), v[3:6])


def _drot(r: Array) -> tuple[Array, Array]:
    """R(r) and dR/dr_k stacked as (3, 3, 3) [k, :, :] (Gallego & Yezzi 2015, Eq. 9)."""
    R = rodrigues(r)
    th2 = float(r @ r)

    def hat(a: Array) -> Array:
        return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])

    dR = np.empty((3, 3, 3))
    eye = np.eye(3)
    if th2 < 1e-16:
        for k in range(3):
            dR[k] = hat(eye[k]) @ R
        return R, dR
    rx = hat(r)
    for k in range(3):
        dR[k] = (r[k] * rx + hat(np.cross(r, (eye - R)[:, k]))) @ R / th2
    return R, dR


@dataclass
class _Layout:
    """Flattened observations: points, their view index and the free-parameter layout."""

    X: Array  # (N, 3)
    q: Array  # (N, 2)
    view: NDArray[np.intp]  # (N,)
    n_views: int
    free_intr: NDArray[np.bool_]  # (10,)
    free_pose: NDArray[np.bool_]  # (6,)

    @classmethod
    def of(cls, obs: Observations, free_intr: ArrayLike, free_pose: ArrayLike) -> _Layout:
        X = np.concatenate(obs.object_points, axis=0)
        q = np.concatenate(obs.image_points, axis=0)
        view = np.concatenate(
            [np.full(len(p), i, dtype=np.intp) for i, p in enumerate(obs.object_points)]
        )
        return cls(
            X, q, view, obs.n_views, np.asarray(free_intr, bool), np.asarray(free_pose, bool)
        )

    @property
    def n_free(self) -> int:
        return int(self.free_intr.sum() + self.free_pose.sum() * self.n_views)

    def pack(self, intr: Array, poses: Array) -> Array:
        return np.concatenate([intr[self.free_intr], poses[:, self.free_pose].ravel()])

    def unpack(self, x: Array, intr0: Array, poses0: Array) -> tuple[Array, Array]:
        ni = int(self.free_intr.sum())
        intr = intr0.copy()
        intr[self.free_intr] = x[:ni]
        poses = poses0.copy()
        poses[:, self.free_pose] = x[ni:].reshape(self.n_views, -1)
        return intr, poses


def project_with_jacobian(
    intr: Array, poses: Array, X: Array, view: NDArray[np.intp], want_jac: bool = True
) -> tuple[Array, Array | None, Array | None]:
    """Pixels of points ``X`` seen in views ``view`` and their derivatives.

    Parameters
    ----------
    intr : (10,) intrinsics vector. poses : (V, 6) pose vectors (rad, mm).
    X : (N, 3) target points, mm. view : (N,) view index of each point.

    Returns
    -------
    uv : (N, 2) pixels. J_intr : (N, 2, 10) d uv / d intrinsics. J_pose : (N, 2, 6)
    d uv / d (r, t) of each point's own view (None when ``want_jac`` is false).
    """
    fx, fy, _cx, _cy, skew = intr[:5]
    dist = intr[5:10]
    Rs = np.empty((len(poses), 3, 3))
    dRs = np.empty((len(poses), 3, 3, 3))
    for i, pv in enumerate(poses):
        Rs[i], dRs[i] = _drot(pv[:3])
    P = np.einsum("nij,nj->ni", Rs[view], X) + poses[view, 3:6]
    z = P[:, 2]
    xy = P[:, :2] / z[:, None]
    xyd = distort_normalized(xy, dist)
    uv = np.stack([fx * xyd[:, 0] + skew * xyd[:, 1] + intr[2], fy * xyd[:, 1] + intr[3]], axis=1)
    if not want_jac:
        return uv, None, None
    n = len(X)
    x, y = xy[:, 0], xy[:, 1]
    r2 = x * x + y * y
    A = np.array([[fx, skew], [0.0, fy]])
    # d(xd, yd)/d(k1, k2, p1, p2, k3)
    dd = np.empty((n, 2, 5))
    dd[:, 0, 0], dd[:, 1, 0] = x * r2, y * r2
    dd[:, 0, 1], dd[:, 1, 1] = x * r2**2, y * r2**2
    dd[:, 0, 2], dd[:, 1, 2] = 2 * x * y, r2 + 2 * y * y
    dd[:, 0, 3], dd[:, 1, 3] = r2 + 2 * x * x, 2 * x * y
    dd[:, 0, 4], dd[:, 1, 4] = x * r2**3, y * r2**3
    J_intr = np.zeros((n, 2, 10))
    J_intr[:, 0, 0] = xyd[:, 0]
    J_intr[:, 1, 1] = xyd[:, 1]
    J_intr[:, 0, 2] = 1.0
    J_intr[:, 1, 3] = 1.0
    J_intr[:, 0, 4] = xyd[:, 1]
    J_intr[:, :, 5:10] = np.einsum("ij,njk->nik", A, dd)
    # chain: uv <- xyd <- xy <- P <- (r, t)
    Jd = _distort_jacobian(xy, dist)  # (N, 2, 2)
    dxy_dP = np.zeros((n, 2, 3))
    dxy_dP[:, 0, 0] = 1.0 / z
    dxy_dP[:, 1, 1] = 1.0 / z
    dxy_dP[:, 0, 2] = -x / z
    dxy_dP[:, 1, 2] = -y / z
    duv_dP = np.einsum("ij,njk,nkl->nil", A, Jd, dxy_dP)  # (N, 2, 3)
    dP_dr = np.einsum("nkij,nj->nik", dRs[view], X)  # (N, 3, 3): [:, :, k] = dR/dr_k X
    J_pose = np.concatenate([duv_dP @ dP_dr, duv_dP], axis=2)
    return uv, J_intr, J_pose


def _residual_and_jacobian(
    lay: _Layout, intr: Array, poses: Array, want_jac: bool = True
) -> tuple[Array, Array | None]:
    uv, J_intr, J_pose = project_with_jacobian(intr, poses, lay.X, lay.view, want_jac)
    r = (uv - lay.q).ravel()
    if not want_jac:
        return r, None
    assert J_intr is not None and J_pose is not None
    n = len(lay.X)
    ni = int(lay.free_intr.sum())
    npf = int(lay.free_pose.sum())
    J = np.zeros((2 * n, ni + npf * lay.n_views))
    J[:, :ni] = J_intr[:, :, lay.free_intr].reshape(2 * n, ni)
    if npf:
        cols = ni + npf * lay.view[:, None] + np.arange(npf)[None, :]  # (N, npf)
        Jp = J_pose[:, :, lay.free_pose]  # (N, 2, npf)
        rows = np.arange(n)
        J[2 * rows[:, None], cols] = Jp[:, 0, :]
        J[2 * rows[:, None] + 1, cols] = Jp[:, 1, :]
    return r, J


def covariance_from_jacobian(J: Array, sigma2: float) -> Array:
    """σ²(JᵀJ)⁻¹, with column scaling for conditioning (pseudo-inverse if singular)."""
    s = np.linalg.norm(J, axis=0)
    s[s == 0] = 1.0
    Js = J / s
    JtJ = Js.T @ Js
    try:
        inv = np.linalg.inv(JtJ)
    except np.linalg.LinAlgError:
        inv = np.linalg.pinv(JtJ)
    return sigma2 * inv / np.outer(s, s)


@dataclass
class BundleSolution:
    """Output of :func:`bundle_adjust`.

    Attributes
    ----------
    intrinsics : (10,) final intrinsics. poses : (V, 6) final pose vectors.
    residuals : (N, 2) predicted − observed pixels.
    covariance : (n_free, n_free) σ̂²(JᵀJ)⁻¹ over the free parameters (intrinsics first).
    sigma_px : σ̂ per axis, sqrt(Σr² / dof). dof : 2N − n_free.
    """

    intrinsics: Array
    poses: Array
    residuals: Array
    covariance: Array
    free_intr: NDArray[np.bool_]
    free_pose: NDArray[np.bool_]
    sigma_px: float
    dof: int
    n_iterations: int
    success: bool
    message: str
    info: dict[str, Any] = field(default_factory=dict)

    def intrinsic_covariance(self) -> Array:
        """(10, 10) covariance of the intrinsics; rows/columns of fixed ones are zero."""
        ni = int(self.free_intr.sum())
        C = np.zeros((10, 10))
        idx = np.flatnonzero(self.free_intr)
        C[np.ix_(idx, idx)] = self.covariance[:ni, :ni]
        return C

    def pose_std(self) -> Array:
        """(V, 6) standard deviation of each view's pose (0 where fixed)."""
        ni = int(self.free_intr.sum())
        npf = int(self.free_pose.sum())
        out = np.zeros((len(self.poses), 6))
        d = np.sqrt(np.clip(np.diag(self.covariance)[ni:], 0.0, None))
        out[:, self.free_pose] = d.reshape(len(self.poses), npf)
        return out


def bundle_adjust(
    obs: Observations,
    intrinsics0: ArrayLike,
    poses0: ArrayLike,
    free_intr: ArrayLike,
    free_pose: ArrayLike = (True,) * 6,
) -> BundleSolution:
    """Minimise the reprojection error over the free intrinsics and poses (LM, analytic J).

    Parameters
    ----------
    obs : observations (V views).
    intrinsics0 : (10,) initial intrinsics; fixed ones stay at these values.
    poses0 : (V, 6) initial pose vectors (rad, mm) of ``T_cam_target``.
    free_intr : (10,) bool, which intrinsics are estimated.
    free_pose : (6,) bool, which pose components (rx ry rz tx ty tz) are estimated in every
        view (Tsai's second step frees ``tz`` only).
    """
    from scipy.optimize import least_squares

    intr0 = np.asarray(intrinsics0, dtype=np.float64).copy()
    P0 = np.asarray(poses0, dtype=np.float64).reshape(obs.n_views, 6).copy()
    lay = _Layout.of(obs, free_intr, free_pose)

    def fun(x: Array) -> Array:
        intr, poses = lay.unpack(x, intr0, P0)
        return _residual_and_jacobian(lay, intr, poses, want_jac=False)[0]

    def jac(x: Array) -> Array:
        intr, poses = lay.unpack(x, intr0, P0)
        J = _residual_and_jacobian(lay, intr, poses)[1]
        assert J is not None
        return J

    x0 = lay.pack(intr0, P0)
    res = least_squares(
        fun,
        x0,
        jac=jac,
        method="lm",
        x_scale="jac",
        ftol=tol.LSQ_FTOL,
        xtol=tol.LSQ_XTOL,
        gtol=tol.LSQ_GTOL,
        max_nfev=tol.LSQ_MAX_NFEV_PER_PARAM * max(1, len(x0)),
    )
    intr, poses = lay.unpack(res.x, intr0, P0)
    r, J = _residual_and_jacobian(lay, intr, poses)
    assert J is not None
    dof = int(r.size - len(x0))
    sigma2 = float(r @ r) / dof if dof > 0 else float("nan")
    cov = covariance_from_jacobian(J, sigma2)
    log.debug(
        "bundle: %d params, %d residuals, cost %.3g, %s", len(x0), r.size, res.cost, res.message
    )
    return BundleSolution(
        intrinsics=intr,
        poses=poses,
        residuals=r.reshape(-1, 2),
        covariance=cov,
        free_intr=lay.free_intr,
        free_pose=lay.free_pose,
        sigma_px=float(np.sqrt(sigma2)),
        dof=dof,
        n_iterations=int(res.nfev),
        success=bool(res.success),
        message=str(res.message),
    )


def crlb(
    camera: CameraModel,
    object_points: list[Array],
    T_cam_target: list[ArrayLike],
    sigma_px: float,
    free_intr: ArrayLike,
) -> Array:
    """Cramér–Rao bound of the intrinsics: σ²(JᵀJ)⁻¹ at the truth, (10, 10).

    The Jacobian is taken with respect to the free intrinsics *and* all six pose parameters
    of every view (the poses are nuisance parameters), then the intrinsic block is kept;
    fixed intrinsics have zero rows and columns.
    """
    obs = Observations(
        camera.image_size,
        [np.asarray(p, float) for p in object_points],
        [np.zeros((len(p), 2)) for p in object_points],
    )
    lay = _Layout.of(obs, free_intr, (True,) * 6)
    poses = np.array([pose_vector(T) for T in T_cam_target])
    J = _residual_and_jacobian(lay, intrinsics_vector(camera), poses)[1]
    assert J is not None
    cov = covariance_from_jacobian(J, sigma_px**2)
    ni = int(lay.free_intr.sum())
    C = np.zeros((10, 10))
    idx = np.flatnonzero(lay.free_intr)
    C[np.ix_(idx, idx)] = cov[:ni, :ni]
    return C


def reprojection_residuals(
    camera: CameraModel, obs: Observations, T_cam_target: Sequence[ArrayLike]
) -> list[Array]:
    """Per view (N_i, 2) predicted − observed pixels."""
    from boresim.transforms import apply

    return [
        camera.project(apply(T, X)) - q
        for X, q, T in zip(obs.object_points, obs.image_points, T_cam_target, strict=True)
    ]


def rms(res: Array) -> float:
    """RMS of the point errors |r| (OpenCV's convention: ≈ √2·σ for per-axis noise σ)."""
    r = np.asarray(res, dtype=np.float64).reshape(-1, 2)
    return float(np.sqrt(np.mean(np.sum(r * r, axis=1)))) if len(r) else float("nan")
