"""Camera–projector stereo: ``T_cam_proj`` from the two calibrations' per-view poses
(``T_cam_target · T_proj_target⁻¹``, averaged), then a joint bundle adjustment of
``T_proj_cam`` and every ``T_cam_target`` over the camera *and* projector corners
(intrinsics fixed, or free: ``free_intrinsics=True``), residuals of each device weighted by
its own σ̂. Peer: ``cv2.stereoCalibrate``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from boresim.calib.camera.model import (
    CalibrationFlags,
    covariance_from_jacobian,
    intrinsics_vector,
    pose_matrix,
    pose_vector,
    project_with_jacobian,
    rms,
)
from boresim.calib.camera.observations import Observations
from boresim.calib.failure import Failure
from boresim.camera import CameraModel
from boresim.transforms import apply, invert, make_T, rodrigues, rotation_angle, rotvec

Array = NDArray[np.float64]


@dataclass
class StereoResult:
    """Camera–projector extrinsics.

    Attributes
    ----------
    method : "joint" (own bundle adjustment) | "opencv" (cv2.stereoCalibrate) | "poses"
        (the average of per-view pose pairs).
    T_cam_proj : (4, 4) projector pose in the camera frame (mm).
    camera, projector : the intrinsics used (refined when ``free_intrinsics``).
    T_cam_target : list of (4, 4) per view. view_ids : list of str.
    rms_camera_px, rms_projector_px : reprojection RMS of each device (OpenCV convention).
    sigma_camera_px, sigma_projector_px : σ̂ per axis of each device's residuals.
    pose_std : (6,) std of T_proj_cam's (rx ry rz [rad], tx ty tz [mm]) from σ̂²(JᵀJ)⁻¹.
    """

    method: str
    T_cam_proj: Array
    camera: CameraModel
    projector: CameraModel
    T_cam_target: list[Array]
    view_ids: list[str]
    rms_camera_px: float
    rms_projector_px: float
    sigma_camera_px: float = float("nan")
    sigma_projector_px: float = float("nan")
    pose_std: Array = field(default_factory=lambda: np.full(6, np.nan))
    free_intrinsics: bool = False
    notes: list[str] = field(default_factory=list)
    info: dict[str, Any] = field(default_factory=dict)

    def __bool__(self) -> bool:
        return True

    def to_dict(self) -> dict[str, Any]:
        return {
            "ok": True,
            "method": self.method,
            "T_cam_proj": self.T_cam_proj.tolist(),
            "camera": {
                "K": self.camera.K.tolist(),
                "dist": self.camera.dist.tolist(),
                "image_size": list(self.camera.image_size),
            },
            "projector": {
                "K": self.projector.K.tolist(),
                "dist": self.projector.dist.tolist(),
                "image_size": list(self.projector.image_size),
            },
            "rms_camera_px": self.rms_camera_px,
            "rms_projector_px": self.rms_projector_px,
            "sigma_camera_px": self.sigma_camera_px,
            "sigma_projector_px": self.sigma_projector_px,
            "pose_std_T_proj_cam": self.pose_std.tolist(),
            "free_intrinsics": self.free_intrinsics,
            "view_ids": list(self.view_ids),
            "notes": list(self.notes),
            "info": self.info,
        }


@dataclass(init=False)
class StereoFailure(Failure):
    """A stereo calibration that could not be done (falsy; ``reason`` in one line)."""

    method: str = ""

    def __init__(self, method: str, reason: str) -> None:
        super().__init__(reason)
        self.method = method

    def to_dict(self) -> dict[str, Any]:
        return {"ok": False, "method": self.method, "reason": self.reason}


Stereo = StereoResult | StereoFailure


def average_pose(Ts: Sequence[ArrayLike]) -> Array:
    """Mean of rigid transforms: chordal L2 mean rotation (SVD projection), mean translation."""
    Rs = np.array([np.asarray(T)[:3, :3] for T in Ts])
    U, _, Vt = np.linalg.svd(Rs.sum(axis=0))
    R = U @ Vt
    if np.linalg.det(R) < 0:
        R = U @ np.diag([1.0, 1.0, -1.0]) @ Vt
    t = np.mean([np.asarray(T)[:3, 3] for T in Ts], axis=0)
    return make_T(R, t)


def _paired(cam_obs: Observations, proj_obs: Observations) -> list[tuple[int, int]]:
    idx = {v: i for i, v in enumerate(proj_obs.view_ids)}
    return [(i, idx[v]) for i, v in enumerate(cam_obs.view_ids) if v in idx]


def _drot_fd(r: Array) -> Array:
    """dR/dr_k (3, 3, 3) by central differences (error ~1e-10, ample for LM)."""
    h = 1e-6
    out = np.empty((3, 3, 3))
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        out[k] = (rodrigues(r + e) - rodrigues(r - e)) / (2 * h)
    return out


def stereo_calibrate(
    cam_obs: Observations,
    proj_obs: Observations,
    camera: CameraModel,
    projector: CameraModel,
    T_cam_target0: Sequence[ArrayLike],
    T_proj_target0: Sequence[ArrayLike],
    *,
    free_intrinsics: bool = False,
    flags: CalibrationFlags | None = None,
    reweight: bool = True,
) -> Stereo:
    """Joint bundle adjustment of the camera–projector pose (and optionally intrinsics).

    Parameters
    ----------
    cam_obs, proj_obs : observations of the same board poses (matched by view id; a view
        may have fewer projector corners than camera corners).
    camera, projector : intrinsics (initial values when ``free_intrinsics``).
    T_cam_target0, T_proj_target0 : per-view poses of ``cam_obs`` / ``proj_obs`` (from
        their calibrations): they give the initial ``T_cam_proj`` (their average).
    free_intrinsics : also refine both devices' intrinsics (``flags`` says which).
    reweight : after a first solve, weight each device's residuals by 1/σ̂ of that device
        and solve again (the ML estimate when the two noise levels differ).

    Returns
    -------
    :class:`StereoResult` (method "joint"), or a falsy :class:`StereoFailure`.
    """
    from scipy.optimize import least_squares

    pairs = _paired(cam_obs, proj_obs)
    if len(pairs) < 1:
        return StereoFailure("joint", "no view is seen by both camera and projector")
    T0 = [np.asarray(T_cam_target0[i]) @ invert(np.asarray(T_proj_target0[j])) for i, j in pairs]
    T_cp0 = average_pose(T0)
    flags = flags or CalibrationFlags()
    free = flags.free_mask() if free_intrinsics else np.zeros(10, dtype=bool)
    V = len(pairs)
    Xc = [cam_obs.object_points[i] for i, _ in pairs]
    qc = [cam_obs.image_points[i] for i, _ in pairs]
    Xp = [proj_obs.object_points[j] for _, j in pairs]
    qp = [proj_obs.image_points[j] for _, j in pairs]
    Xc_all, qc_all = np.concatenate(Xc), np.concatenate(qc)
    Xp_all, qp_all = np.concatenate(Xp), np.concatenate(qp)
    vc = np.concatenate([np.full(len(x), k, dtype=np.intp) for k, x in enumerate(Xc)])
    vp = np.concatenate([np.full(len(x), k, dtype=np.intp) for k, x in enumerate(Xp)])
    ic0, ip0 = intrinsics_vector(camera), intrinsics_vector(projector)
    nf = int(free.sum())
    poses0 = np.array([pose_vector(T_cam_target0[i]) for i, _ in pairs])
    x0 = np.concatenate([ic0[free], ip0[free], pose_vector(invert(T_cp0)), poses0.ravel()])
    w = np.array([1.0, 1.0])

    def unpack(x: Array) -> tuple[Array, Array, Array, Array]:
        ic, ip = ic0.copy(), ip0.copy()
        ic[free] = x[:nf]
        ip[free] = x[nf : 2 * nf]
        e = x[2 * nf : 2 * nf + 6]
        P = x[2 * nf + 6 :].reshape(V, 6)
        return ic, ip, e, P

    def model(x: Array, want_jac: bool) -> tuple[Array, Array | None]:
        ic, ip, e, P = unpack(x)
        uvc, Jic, Jpc = project_with_jacobian(ic, P, Xc_all, vc, want_jac)
        Rs = np.array([rodrigues(p[:3]) for p in P])
        Pc = np.einsum("nij,nj->ni", Rs[vp], Xp_all) + P[vp, 3:6]
        uvp, Jip, Je = project_with_jacobian(ip, e[None], Pc, np.zeros(len(Pc), np.intp), want_jac)
        r = np.concatenate([w[0] * (uvc - qc_all).ravel(), w[1] * (uvp - qp_all).ravel()])
        if not want_jac:
            return r, None
        assert Jic is not None and Jpc is not None and Jip is not None and Je is not None
        nc, npp = len(Xc_all), len(Xp_all)
        J = np.zeros((2 * (nc + npp), len(x)))
        J[: 2 * nc, :nf] = Jic[:, :, free].reshape(2 * nc, nf)
        J[2 * nc :, nf : 2 * nf] = Jip[:, :, free].reshape(2 * npp, nf)
        J[2 * nc :, 2 * nf : 2 * nf + 6] = Je.reshape(2 * npp, 6)
        # camera rows: d uv / d pose of its view
        col0 = 2 * nf + 6
        rows_c = np.arange(nc)
        for k in range(6):
            J[2 * rows_c, col0 + 6 * vc + k] = Jpc[:, 0, k]
            J[2 * rows_c + 1, col0 + 6 * vc + k] = Jpc[:, 1, k]
        # projector rows: d uv / d P_cam = (d uv / d Q)·R_pc, P_cam = R_v X + t_v
        R_pc = rodrigues(e[:3])
        duv_dP = np.einsum("nij,jk->nik", Je[:, :, 3:6], R_pc)  # (Np, 2, 3)
        dR = np.array([_drot_fd(p[:3]) for p in P])  # (V, 3, 3, 3)
        dP_dr = np.einsum("nkij,nj->nik", dR[vp], Xp_all)  # (Np, 3, 3)
        Jv = np.concatenate([duv_dP @ dP_dr, duv_dP], axis=2)  # (Np, 2, 6)
        rows_p = nc + np.arange(npp)
        for k in range(6):
            J[2 * rows_p, col0 + 6 * vp + k] = Jv[:, 0, k]
            J[2 * rows_p + 1, col0 + 6 * vp + k] = Jv[:, 1, k]
        J[: 2 * nc] *= w[0]
        J[2 * nc :] *= w[1]
        return r, J

    def solve(x_init: Array) -> Any:
        return least_squares(
            lambda x: model(x, False)[0],
            x_init,
            jac=lambda x: model(x, True)[1],
            method="lm",
            x_scale="jac",
            ftol=1e-12,
            xtol=1e-12,
            gtol=1e-12,
            max_nfev=200 * len(x_init),
        )

    res = solve(x0)
    nc2 = 2 * len(Xc_all)
    notes: list[str] = []
    if reweight:
        rc, rp = res.fun[:nc2], res.fun[nc2:]
        sc = float(np.sqrt(np.mean(rc * rc))) if rc.size else 1.0
        sp = float(np.sqrt(np.mean(rp * rp))) if rp.size else 1.0
        if sc > 0 and sp > 0 and np.isfinite(sc + sp):
            w[:] = [1.0 / sc, 1.0 / sp]
            res = solve(res.x)
            notes.append(f"residuals weighted by 1/σ̂: camera {sc:.3g} px, projector {sp:.3g} px")
    if not np.all(np.isfinite(res.x)):
        return StereoFailure("joint", f"bundle adjustment diverged: {res.message}")
    ic, ip, e, P = unpack(res.x)
    w_used = w.copy()
    w[:] = 1.0
    r, J = model(res.x, True)
    assert J is not None
    rc = r[:nc2].reshape(-1, 2)
    rp = r[nc2:].reshape(-1, 2)
    n_par = len(res.x)
    dof = r.size - n_par
    sig_c = float(np.sqrt(np.sum(rc * rc) / max(1, rc.size - 6 * V - nf)))
    sig_p = float(np.sqrt(np.sum(rp * rp) / max(1, rp.size - 6 - nf)))
    # covariance in the weighted metric (unit σ after weighting), scaled by its own σ̂²
    Jw = J.copy()
    Jw[:nc2] *= w_used[0]
    Jw[nc2:] *= w_used[1]
    rw = np.concatenate([w_used[0] * r[:nc2], w_used[1] * r[nc2:]])
    cov = covariance_from_jacobian(Jw, float(rw @ rw) / max(1, dof))
    pose_std = np.sqrt(np.clip(np.diag(cov)[2 * nf : 2 * nf + 6], 0.0, None))
    size_c, size_p = camera.image_size, projector.image_size
    cam = CameraModel.from_params(size_c, ic[0], ic[1], ic[2], ic[3], ic[4], ic[5:10])
    prj = CameraModel.from_params(size_p, ip[0], ip[1], ip[2], ip[3], ip[4], ip[5:10])
    return StereoResult(
        method="joint",
        T_cam_proj=invert(pose_matrix(e)),
        camera=cam,
        projector=prj,
        T_cam_target=[pose_matrix(p) for p in P],
        view_ids=[cam_obs.view_ids[i] for i, _ in pairs],
        rms_camera_px=rms(rc),
        rms_projector_px=rms(rp),
        sigma_camera_px=sig_c,
        sigma_projector_px=sig_p,
        pose_std=pose_std,
        free_intrinsics=free_intrinsics,
        notes=notes,
        info={
            "nfev": int(res.nfev),
            "message": str(res.message),
            "T_cam_proj_from_poses": T_cp0.tolist(),
            "pose_spread_deg": float(
                max(math.degrees(rotation_angle(T[:3, :3], T_cp0[:3, :3])) for T in T0)
            ),
        },
    )


def stereo_calibrate_opencv(
    cam_obs: Observations,
    proj_obs: Observations,
    camera: CameraModel,
    projector: CameraModel,
    *,
    free_intrinsics: bool = False,
    flags: CalibrationFlags | None = None,
) -> Stereo:
    """``cv2.stereoCalibrate`` on the corners seen by both (the peer of :func:`stereo_calibrate`).

    OpenCV needs the same points in both views, so each view keeps the corners that
    transferred into the projector. Its ``R, T`` map camera → projector (``T_proj_cam``).
    """
    import cv2

    from boresim.calib.camera.opencv_ref import opencv_flags

    flags = flags or CalibrationFlags()
    objs, qa, qb, ids = [], [], [], []
    for i, j in _paired(cam_obs, proj_obs):
        Xc, Xp = cam_obs.object_points[i], proj_obs.object_points[j]
        # match points by their board coordinates
        key = {tuple(np.round(x, 6)): k for k, x in enumerate(Xc)}
        kc, kp = [], []
        for k, x in enumerate(Xp):
            m = key.get(tuple(np.round(x, 6)))
            if m is not None:
                kc.append(m)
                kp.append(k)
        if len(kc) < 6:
            continue
        objs.append(Xp[kp].astype(np.float32).reshape(-1, 1, 3))
        qa.append(cam_obs.image_points[i][kc].astype(np.float32).reshape(-1, 1, 2))
        qb.append(proj_obs.image_points[j][kp].astype(np.float32).reshape(-1, 1, 2))
        ids.append(cam_obs.view_ids[i])
    if not objs:
        return StereoFailure("opencv", "no view shares ≥ 6 corners between camera and projector")
    f = (
        cv2.CALIB_USE_INTRINSIC_GUESS | opencv_flags(flags)
        if free_intrinsics
        else (cv2.CALIB_FIX_INTRINSIC)
    )
    crit = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 500, 1e-15)
    try:
        out = cv2.stereoCalibrate(
            objs,
            qa,
            qb,
            camera.K.copy(),
            camera.dist.copy(),
            projector.K.copy(),
            projector.dist.copy(),
            camera.image_size,
            criteria=crit,
            flags=f,
        )
    except cv2.error as err:
        return StereoFailure("opencv", f"cv2.stereoCalibrate failed: {err}".strip())
    rms_cv, K1, d1, K2, d2, R, T = out[:7]
    T_proj_cam = make_T(np.asarray(R, float), np.asarray(T, float).ravel())
    d1 = np.asarray(d1, float).ravel()[:5]
    d2 = np.asarray(d2, float).ravel()[:5]
    cam = CameraModel(camera.image_size, np.asarray(K1, float), np.pad(d1, (0, 5 - d1.size)))
    prj = CameraModel(projector.image_size, np.asarray(K2, float), np.pad(d2, (0, 5 - d2.size)))
    # per-view board poses from the camera (solvePnP) to score both devices
    poses, rc, rp = [], [], []
    for X, a, b in zip(objs, qa, qb, strict=True):
        _, rv, tv = cv2.solvePnP(X, a, cam.K, cam.dist, flags=cv2.SOLVEPNP_ITERATIVE)
        T_ct = make_T(rodrigues(np.ravel(rv)), np.ravel(tv))
        poses.append(T_ct)
        Xd = X.reshape(-1, 3).astype(np.float64)
        rc.append(cam.project(apply(T_ct, Xd)) - a.reshape(-1, 2))
        rp.append(prj.project(apply(T_proj_cam @ T_ct, Xd)) - b.reshape(-1, 2))
    return StereoResult(
        method="opencv",
        T_cam_proj=invert(T_proj_cam),
        camera=cam,
        projector=prj,
        T_cam_target=poses,
        view_ids=ids,
        rms_camera_px=rms(np.concatenate(rc)),
        rms_projector_px=rms(np.concatenate(rp)),
        free_intrinsics=free_intrinsics,
        notes=["per-device RMS with camera-only board poses (solvePnP), not OpenCV's joint poses"],
        info={"opencv_rms": float(rms_cv), "opencv": cv2.__version__},
    )


def rotvec_deg(T: ArrayLike) -> Array:
    """Axis-angle vector of a pose's rotation, degrees (for reports)."""
    return np.degrees(rotvec(np.asarray(T)[:3, :3]))
