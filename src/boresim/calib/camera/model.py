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

from boresim.calib.camera import tolerances as tol
from boresim.calib.camera.observations import Observations
from boresim.camera import CameraModel, distort_jacobian, distort_normalized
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

    Defaults follow Bouguet's toolbox (trapezoid paper): zero skew and k3 fixed at 0, the other four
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


def _hat(a: Array) -> Array:
    """(..., 3) vectors → (..., 3, 3) cross-product matrices."""
    out = np.zeros((*a.shape[:-1], 3, 3))
    out[..., 0, 1], out[..., 0, 2] = -a[..., 2], a[..., 1]
    out[..., 1, 0], out[..., 1, 2] = a[..., 2], -a[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -a[..., 1], a[..., 0]
    return out


def _drot_all(r: Array) -> tuple[Array, Array]:
    """R(r) (V, 3, 3) and dR/dr_k (V, 3, 3, 3) [v, k, :, :] of V rotation vectors
    (Gallego & Yezzi 2015, Eq. 9: dR/dr_k = (r_k [r]× + [r × (I − R) e_k]×) R / |r|²)."""
    r = np.asarray(r, dtype=np.float64).reshape(-1, 3)
    th2 = np.einsum("vi,vi->v", r, r)
    th = np.sqrt(th2)
    safe = np.where(th < 1e-15, 1.0, th)
    K = _hat(r / safe[:, None])
    sin, cos = np.sin(th)[:, None, None], np.cos(th)[:, None, None]
    R = np.eye(3)[None] + sin * K + (1.0 - cos) * (K @ K)  # Rodrigues, as transforms.rodrigues
    eye = np.eye(3)
    dR = np.empty((len(r), 3, 3, 3))
    small = th2 < 1e-16
    rx = _hat(r)
    IR = eye[None] - R  # (V, 3, 3); column k is (I − R) e_k
    for k in range(3):
        big = (r[:, k, None, None] * rx + _hat(np.cross(r, IR[:, :, k]))) @ R
        near0 = _hat(np.broadcast_to(eye[k], r.shape)) @ R
        dR[:, k] = np.where(
            small[:, None, None], near0, big / np.where(small, 1.0, th2)[:, None, None]
        )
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

    def sum_by_view(self, a: Array) -> Array:
        """Sum per-point rows ``a`` (N, ...) over each view's points: (V, ...)."""
        counts = np.bincount(self.view, minlength=self.n_views)
        if counts.all() and np.all(np.diff(self.view) >= 0):
            starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
            return np.asarray(np.add.reduceat(a, starts, axis=0))
        out = np.zeros((self.n_views, *a.shape[1:]))
        np.add.at(out, self.view, a)
        return out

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
    Rs, dRs = _drot_all(poses[:, :3])
    P = (Rs[view] @ X[:, :, None])[:, :, 0] + poses[view, 3:6]
    z = P[:, 2]
    xy = P[:, :2] / z[:, None]
    xyd = distort_normalized(xy, dist)
    uv = np.stack([fx * xyd[:, 0] + skew * xyd[:, 1] + intr[2], fy * xyd[:, 1] + intr[3]], axis=1)
    if not want_jac:
        return uv, None, None
    n = len(X)
    x, y = xy[:, 0], xy[:, 1]
    r2 = x * x + y * y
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
    J_intr[:, 0, 5:10] = fx * dd[:, 0] + skew * dd[:, 1]  # A @ dd, A = [[fx, skew], [0, fy]]
    J_intr[:, 1, 5:10] = fy * dd[:, 1]
    # chain: uv <- xyd <- xy <- P <- (r, t)
    Jd = distort_jacobian(xy, dist)  # (N, 2, 2)
    dxy_dP = np.zeros((n, 2, 3))
    dxy_dP[:, 0, 0] = 1.0 / z
    dxy_dP[:, 1, 1] = 1.0 / z
    dxy_dP[:, 0, 2] = -x / z
    dxy_dP[:, 1, 2] = -y / z
    M = Jd @ dxy_dP  # (N, 2, 3)
    duv_dP = np.empty_like(M)
    duv_dP[:, 0] = fx * M[:, 0] + skew * M[:, 1]
    duv_dP[:, 1] = fy * M[:, 1]
    # (N, 3, 3): [:, :, k] = dR/dr_k X
    dP_dr = (dRs[view] @ X[:, None, :, None])[..., 0].transpose(0, 2, 1)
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


def _normal_equations(lay: _Layout, intr: Array, poses: Array) -> tuple[Array, Array, Array]:
    """Residuals r (2N,), gradient Jᵀr and normal matrix JᵀJ over the free parameters.

    Built block by block from the per-point Jacobians: the intrinsics block, one pose block
    per view and their couplings (a view's points depend on its own pose only), so the
    dense (2N × n_free) Jacobian is never formed.
    """
    uv, J_intr, J_pose = project_with_jacobian(intr, poses, lay.X, lay.view)
    assert J_intr is not None and J_pose is not None
    res = uv - lay.q  # (N, 2)
    Ji = J_intr[:, :, lay.free_intr]  # (N, 2, ni)
    Jp = J_pose[:, :, lay.free_pose]  # (N, 2, npf)
    ni, npf, V = Ji.shape[2], Jp.shape[2], lay.n_views
    n = ni + npf * V
    H = np.zeros((n, n))
    g = np.zeros(n)
    Ji2 = Ji.reshape(2 * len(Ji), ni)
    r2 = res.ravel()
    H[:ni, :ni] = Ji2.T @ Ji2
    g[:ni] = Ji2.T @ r2
    if npf:
        # per-point products summed over each view's (contiguous) points
        JpT = Jp.transpose(0, 2, 1)
        B = lay.sum_by_view(Ji.transpose(0, 2, 1) @ Jp)
        D = lay.sum_by_view(JpT @ Jp)
        gp = lay.sum_by_view((JpT @ res[:, :, None])[:, :, 0])
        H[:ni, ni:] = B.transpose(1, 0, 2).reshape(ni, V * npf)
        H[ni:, :ni] = H[:ni, ni:].T
        idx = ni + np.arange(V)[:, None] * npf + np.arange(npf)[None, :]  # (V, npf)
        H[idx[:, :, None], idx[:, None, :]] = D
        g[ni:] = gp.ravel()
    return res.ravel(), g, H


@dataclass
class _LMResult:
    x: Array
    n_iterations: int
    success: bool
    message: str


def _levenberg_marquardt(
    lay: _Layout, intr0: Array, poses0: Array, max_iterations: int
) -> _LMResult:
    """Levenberg–Marquardt on the normal equations, with Marquardt's diagonal scaling
    (as MINPACK's ``x_scale="jac"``) and Nielsen's damping update.

    Stops as MINPACK's ``lmder`` does, with the tolerances of
    :mod:`boresim.calib.camera.tolerances`: the gradient's largest cosine with the residual,
    ``max_j |g_j| / (√H_jj · ‖r‖)``, below ``gtol``; or both the actual and the predicted
    relative reduction of the cost below ``ftol``; or a step below ``xtol`` relative to
    ``x``. The reduction and step tests also apply to a rejected step, so a run already at
    the floating-point floor of its optimum ends as converged, not as a failure.
    """
    x = lay.pack(intr0, poses0)
    r, g, H = _normal_equations(lay, *lay.unpack(x, intr0, poses0))
    cost = 0.5 * float(r @ r)
    diag = np.maximum(np.diag(H), 1e-30)
    mu, nu = 1e-3, 2.0
    for it in range(max_iterations):
        norm_r = float(np.sqrt(2.0 * cost))
        if (
            norm_r == 0.0
            or float(np.max(np.abs(g) / (np.sqrt(np.maximum(np.diag(H), 1e-300)) * norm_r)))
            <= tol.LSQ_GTOL
        ):
            return _LMResult(x, it, True, "gradient orthogonal to the residuals")
        scale = np.maximum(diag, np.diag(H))
        try:
            step = np.linalg.solve(H + mu * np.diag(scale), -g)
        except np.linalg.LinAlgError:
            return _LMResult(x, it, False, "singular normal equations")
        x_new = x + step
        r_new = _residual_and_jacobian(lay, *lay.unpack(x_new, intr0, poses0), want_jac=False)[0]
        cost_new = 0.5 * float(r_new @ r_new)
        predicted = 0.5 * float(step @ (mu * scale * step - g))
        rho = (cost - cost_new) / predicted if predicted > 0 else -1.0
        small_step = float(np.linalg.norm(step)) <= tol.LSQ_XTOL * (
            float(np.linalg.norm(x)) + tol.LSQ_XTOL
        )
        small_gain = (
            np.isfinite(cost_new)
            and abs(cost - cost_new) <= tol.LSQ_FTOL * cost
            and predicted <= tol.LSQ_FTOL * cost
        )
        if not np.isfinite(cost_new) or rho <= 0:
            if small_step or small_gain:
                return _LMResult(x, it + 1, True, "converged (no smaller cost to find)")
            mu *= nu
            nu *= 2.0
            if mu > 1e30:
                return _LMResult(x, it + 1, False, "no step reduces the cost")
            continue
        x, cost = x_new, cost_new
        r, g, H = _normal_equations(lay, *lay.unpack(x, intr0, poses0))
        diag = np.maximum(diag, np.diag(H))
        mu *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
        nu = 2.0
        if small_step or small_gain:
            return _LMResult(x, it + 1, True, "converged")
    return _LMResult(x, max_iterations, False, "iteration limit reached")


def covariance_from_normal(H: Array, sigma2: float) -> Array:
    """σ²·H⁻¹ for a normal matrix ``H = JᵀJ``, scaled for conditioning (pseudo-inverse if
    singular); the same as :func:`covariance_from_jacobian` without forming J."""
    s = np.sqrt(np.clip(np.diag(H), 0.0, None))
    s[s == 0] = 1.0
    Hs = H / np.outer(s, s)
    try:
        inv = np.linalg.inv(Hs)
    except np.linalg.LinAlgError:
        inv = np.linalg.pinv(Hs)
    return sigma2 * inv / np.outer(s, s)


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
    intr0 = np.asarray(intrinsics0, dtype=np.float64).copy()
    P0 = np.asarray(poses0, dtype=np.float64).reshape(obs.n_views, 6).copy()
    lay = _Layout.of(obs, free_intr, free_pose)
    n_free = lay.n_free
    res = _levenberg_marquardt(lay, intr0, P0, tol.LSQ_MAX_NFEV_PER_PARAM * max(1, n_free))
    intr, poses = lay.unpack(res.x, intr0, P0)
    r, _, H = _normal_equations(lay, intr, poses)
    dof = int(r.size - n_free)
    sigma2 = float(r @ r) / dof if dof > 0 else float("nan")
    cov = covariance_from_normal(H, sigma2)
    log.debug(
        "bundle: %d params, %d residuals, cost %.3g, %s", n_free, r.size, 0.5 * r @ r, res.message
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
        n_iterations=res.n_iterations,
        success=res.success,
        message=res.message,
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
