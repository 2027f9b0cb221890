"""Zhang's planar calibration (Zhang 2000, "A flexible new technique for camera
calibration"), in numpy/scipy.

Steps: one homography per view by the normalised DLT (Hartley); the closed-form intrinsics
from the image of the absolute conic ``B = K⁻ᵀK⁻¹`` (Zhang §3.1, Appendix B); extrinsics from
``K⁻¹H`` orthonormalised (§3.1, Appendix C); radial distortion by linear least squares
(§3.3); then the maximum-likelihood refinement of every free parameter by Levenberg–Marquardt
with an analytic Jacobian (§3.2, §3.3), covariance σ̂²(JᵀJ)⁻¹.
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np
from numpy.typing import NDArray

from boresim.calib.camera import tolerances as tol
from boresim.calib.camera.degeneracy import assemble, clean_observations, degeneracy, dropped
from boresim.calib.camera.homography import homography_dlt, normal_spread_deg
from boresim.calib.camera.model import CalibrationFlags, bundle_adjust, pose_vector
from boresim.calib.camera.observations import Observations
from boresim.calib.camera.result import Calibration, CalibrationFailure
from boresim.transforms import make_T

Array = NDArray[np.float64]
log = logging.getLogger(__name__)


def _v(H: Array, i: int, j: int) -> Array:
    """Zhang's v_ij (Eq. 8): h_iᵀ B h_j = v_ijᵀ b, b = (B11, B12, B22, B13, B23, B33)."""
    hi, hj = H[:, i], H[:, j]
    return np.array(
        [
            hi[0] * hj[0],
            hi[0] * hj[1] + hi[1] * hj[0],
            hi[1] * hj[1],
            hi[2] * hj[0] + hi[0] * hj[2],
            hi[2] * hj[1] + hi[1] * hj[2],
            hi[2] * hj[2],
        ]
    )


def intrinsics_closed_form(
    homographies: list[Array], image_size: tuple[int, int], zero_skew: bool = True
) -> Array | str:
    """Zhang's closed-form K (3, 3) from ≥ 2 (zero skew) or ≥ 3 homographies.

    Image coordinates are first mapped by an affine ``N`` (centre, scale) so that V is well
    conditioned; ``K = N⁻¹ K'``. Returns a reason string when B is not positive definite or
    V is rank deficient.
    """
    w, h = image_size
    s = 2.0 / (w + h)
    N = np.array([[s, 0.0, -s * (w - 1) / 2], [0.0, s, -s * (h - 1) / 2], [0.0, 0.0, 1.0]])
    rows = []
    for H in homographies:
        Hn = N @ H
        Hn = Hn / np.linalg.norm(Hn)
        rows.append(_v(Hn, 0, 1))
        rows.append(_v(Hn, 0, 0) - _v(Hn, 1, 1))
    V = np.array(rows)
    cols = [0, 2, 3, 4, 5] if zero_skew else [0, 1, 2, 3, 4, 5]
    Vs = V[:, cols]
    _, sv, vt = np.linalg.svd(Vs)
    if len(sv) < len(cols) or sv[-2] < tol.ZHANG_V_RANK_RTOL * sv[0]:
        return "degenerate views: Zhang's V matrix is rank deficient (parallel board planes?)"
    b = np.zeros(6)
    b[cols] = vt[-1]
    if b[0] < 0:
        b = -b
    B11, B12, B22, B13, B23, B33 = b
    den = B11 * B22 - B12 * B12
    if B11 <= 0 or den <= 0:
        return "closed form failed: B is not positive definite (degenerate or noisy views)"
    v0 = (B12 * B13 - B11 * B23) / den
    lam = B33 - (B13 * B13 + v0 * (B12 * B13 - B11 * B23)) / B11
    if lam / B11 <= 0:
        return "closed form failed: B is not positive definite (degenerate or noisy views)"
    alpha = np.sqrt(lam / B11)
    beta = np.sqrt(lam * B11 / den)
    gamma = -B12 * alpha * alpha * beta / lam
    u0 = gamma * v0 / beta - B13 * alpha * alpha / lam
    Kn = np.array([[alpha, gamma, u0], [0.0, beta, v0], [0.0, 0.0, 1.0]])
    K = np.linalg.inv(N) @ Kn
    return K / K[2, 2]


def extrinsics_from_homography(K: Array, H: Array) -> Array:
    """``T_cam_target`` (4, 4) from ``H = K [r1 r2 t]`` (Zhang Appendix C), t_z > 0."""
    A = np.linalg.solve(K, H)
    lam = 1.0 / np.linalg.norm(A[:, 0])
    if A[2, 2] * lam < 0:
        lam = -lam
    r1, r2, t = lam * A[:, 0], lam * A[:, 1], lam * A[:, 2]
    Q = np.stack([r1, r2, np.cross(r1, r2)], axis=1)
    U, _, Vt = np.linalg.svd(Q)
    R = U @ Vt
    if np.linalg.det(R) < 0:
        R = U @ np.diag([1.0, 1.0, -1.0]) @ Vt
    return make_T(R, t)


def radial_linear(obs: Observations, K: Array, poses: list[Array]) -> tuple[float, float]:
    """k1, k2 by linear least squares on the ideal projections (Zhang §3.3, Eq. 13)."""
    rows, rhs = [], []
    for X, q, T in zip(obs.object_points, obs.image_points, poses, strict=True):
        p = X @ T[:3, :3].T + T[:3, 3]
        xy = p[:, :2] / p[:, 2:3]
        r2 = np.sum(xy * xy, axis=1)
        uv = xy @ K[:2, :2].T + K[:2, 2]
        du = uv - K[:2, 2]
        for a in range(2):
            rows.append(np.stack([du[:, a] * r2, du[:, a] * r2 * r2], axis=1))
            rhs.append(q[:, a] - uv[:, a])
    k = np.linalg.lstsq(np.concatenate(rows), np.concatenate(rhs), rcond=None)[0]
    return float(k[0]), float(k[1])


def calibrate_zhang(
    obs: Observations,
    flags: CalibrationFlags | None = None,
    *,
    min_normal_spread_deg: float = tol.MIN_NORMAL_SPREAD_DEG,
) -> Calibration:
    """Calibrate a camera from views of a planar target by Zhang's method.

    Parameters
    ----------
    obs : planar target points (z = 0 in the target frame) and their pixels, ≥ 3 views.
    flags : which intrinsics are estimated (default: skew 0 and k3 fixed).

    Returns
    -------
    :class:`CalibrationResult`, or a falsy :class:`CalibrationFailure` with the reason
    (too few views or points, non-planar target, parallel planes, divergence).
    """
    flags = flags or CalibrationFlags()
    options: dict[str, Any] = {"min_normal_spread_deg": min_normal_spread_deg}
    obs, notes = clean_observations(obs)
    if obs.n_views < tol.MIN_VIEWS_ZHANG:
        return CalibrationFailure(
            "zhang",
            f"too few usable views: {obs.n_views} < {tol.MIN_VIEWS_ZHANG}{dropped(notes)}",
            obs,
        )
    if not obs.is_planar:
        return CalibrationFailure("zhang", "target points are not planar (z != 0)", obs)
    Hs = [
        homography_dlt(X[:, :2], q)
        for X, q in zip(obs.object_points, obs.image_points, strict=True)
    ]
    if why := degeneracy(obs, "zhang", homographies=Hs, min_spread_deg=min_normal_spread_deg):
        return CalibrationFailure("zhang", why, obs)
    K = intrinsics_closed_form(Hs, obs.image_size, zero_skew=flags.fix_skew)
    if isinstance(K, str):
        return CalibrationFailure("zhang", K, obs)
    poses = [extrinsics_from_homography(K, H) for H in Hs]
    free = flags.free_mask()
    k1, k2 = radial_linear(obs, K, poses) if free[5] else (0.0, 0.0)
    intr0 = np.array(
        [K[0, 0], K[1, 1], K[0, 2], K[1, 2], K[0, 1], k1, k2 if free[6] else 0.0, 0.0, 0.0, 0.0]
    )
    if flags.fix_skew:
        intr0[4] = 0.0
    info = {
        "closed_form": intr0.tolist(),
        "normal_spread_deg": normal_spread_deg(Hs, obs.image_size),
    }
    if 2 * obs.n_points <= int(free.sum()) + 6 * obs.n_views:
        return CalibrationFailure("zhang", "fewer residuals than parameters", obs)
    sol = bundle_adjust(obs, intr0, np.array([pose_vector(T) for T in poses]), free)
    if not np.all(np.isfinite(sol.intrinsics)) or not np.isfinite(sol.sigma_px):
        return CalibrationFailure("zhang", f"refinement diverged: {sol.message}", obs)
    if not np.all(np.isfinite(np.diag(sol.covariance))):
        return CalibrationFailure("zhang", "parameters not observable (singular JᵀJ)", obs)
    return assemble("zhang", obs, sol, flags, options, notes, info)
