"""Projector calibration, camera–projector stereo and triangulation (seed 2; docs/calibration.md).

The projector is calibrated as an inverse camera: the checkerboard corners the camera
detects are carried into the DMD by the fringe correspondence (:mod:`boresim.calib.fringe`),
so the projector "captures" the board (seed 2 §2.3), and the corner sets go to the camera
methods of ``boresim.calib`` (own Zhang; OpenCV as the peer).

Corner transfer, two methods:

- ``"bilinear"`` (seed 2): the correspondence maps ``u_p(u, v)``, ``v_p(u, v)`` are
  interpolated bilinearly at the sub-pixel corner. It inherits the phase noise of four
  pixels and the map's curvature between them.
- ``"homography"`` (Moreno & Taubin 2012, "Simple, accurate, and robust projector-camera
  calibration", 3DIMPVT): a homography camera → projector fitted by least squares to the
  valid pixels in a window around the corner, applied to the corner. For a planar board it
  is exact up to the lenses' distortion (the camera's is removed first when the camera
  model is given), and it averages the phase noise of the whole window.

Stereo: ``T_cam_proj`` from the two calibrations' per-view poses (``T_cam_target ·
T_proj_target⁻¹``, averaged), then a joint bundle adjustment of ``T_proj_cam`` and every
``T_cam_target`` over the camera *and* projector corners (intrinsics fixed, or free:
``free_intrinsics=True``), residuals of each device weighted by its own σ̂. Peer:
``cv2.stereoCalibrate``.

Triangulation: the camera ray with the projector's surface of constant ``u_p`` (a plane for
an undistorted projector; with distortion the plane tangent to the iso-u_p surface, iterated),
or, with both coordinates, the midpoint of the camera and projector rays, or the linear
(DLT) two-view solution.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from boresim.calib import fringe as fr
from boresim.calib.homography import homography_dlt
from boresim.calib.model import (
    CalibrationFlags,
    covariance_from_jacobian,
    intrinsics_vector,
    pose_matrix,
    pose_vector,
    project_with_jacobian,
    rms,
)
from boresim.calib.observations import Observations
from boresim.calib.result import Calibration, CalibrationResult
from boresim.camera import CameraModel, undistort_normalized
from boresim.transforms import apply, invert, make_T, rodrigues, rotation_angle, rotvec

Array = NDArray[np.float64]
log = logging.getLogger(__name__)

TRANSFER_METHODS = ("bilinear", "homography")


# --------------------------------------------------------------------------- corner transfer


@dataclass
class CornerTransfer:
    """Corners carried from the camera into the projector.

    Attributes
    ----------
    uv_p : (N, 2) float64 — DMD px; NaN where the transfer failed.
    ok : (N,) bool. support : (N,) int — correspondence pixels used.
    fit_rms_px : (N,) — RMS residual of the local fit (homography), DMD px; NaN for bilinear.
    method : "bilinear" | "homography".
    """

    uv_p: Array
    ok: NDArray[np.bool_]
    support: NDArray[np.int64]
    fit_rms_px: Array
    method: str


def fit_homography(src: Array, dst: Array) -> Array:
    """Least-squares homography ``dst ~ H src`` (3, 3), ``H[2, 2] = 1``: the normalised DLT
    of :func:`boresim.calib.zhang.homography_dlt` (a thin SVD: the window fits are many)."""
    return homography_dlt(src, dst)


def _apply_h(H: Array, p: Array) -> Array:
    ph = np.concatenate([p, np.ones((len(p), 1))], axis=1) @ H.T
    return np.asarray(ph[:, :2] / ph[:, 2:3])


def _undistort_px(camera: CameraModel, q: Array) -> Array:
    """Pixels → ideal (undistorted) pixels through the same K."""
    xy = undistort_normalized(camera.pixels_to_normalized(q), camera.dist)
    return camera.normalized_to_pixels(xy)


def transfer_corners(
    corners_px: ArrayLike,
    corr: fr.Correspondence,
    method: str = "homography",
    *,
    half_window_px: int = fr.HOMOGRAPHY_HALF_WINDOW_PX,
    min_pixels: int = fr.HOMOGRAPHY_MIN_PIXELS,
    camera: CameraModel | None = None,
) -> CornerTransfer:
    """Carry camera corners into projector coordinates through the correspondence.

    Parameters
    ----------
    corners_px : (N, 2) camera pixels (sub-pixel), (0, 0) = centre of the top-left pixel.
    corr : the view's :class:`~boresim.calib.fringe.Correspondence`.
    method : "bilinear" (seed 2) or "homography" (Moreno–Taubin).
    half_window_px : homography window half-width (camera px; the window is square).
    min_pixels : fewest valid pixels in the window.
    camera : camera model; when given, the homography is fitted in undistorted pixels.
    """
    q = np.asarray(corners_px, dtype=np.float64).reshape(-1, 2)
    n = len(q)
    H_img, W_img = corr.mask.shape
    out = np.full((n, 2), np.nan)
    support = np.zeros(n, dtype=np.int64)
    fit = np.full(n, np.nan)
    if method == "bilinear":
        for i, (u, v) in enumerate(q):
            if not (np.isfinite(u) and np.isfinite(v)):
                continue
            x0, y0 = math.floor(u), math.floor(v)
            if x0 < 0 or y0 < 0 or x0 + 1 >= W_img or y0 + 1 >= H_img:
                continue
            m = corr.mask[y0 : y0 + 2, x0 : x0 + 2]
            if not m.all():
                continue
            a, b = u - x0, v - y0
            wts = np.array([[(1 - a) * (1 - b), a * (1 - b)], [(1 - a) * b, a * b]])
            out[i, 0] = float(np.sum(wts * corr.u_p[y0 : y0 + 2, x0 : x0 + 2]))
            out[i, 1] = float(np.sum(wts * corr.v_p[y0 : y0 + 2, x0 : x0 + 2]))
            support[i] = 4
    elif method == "homography":
        r = int(half_window_px)
        for i, (u, v) in enumerate(q):
            if not (np.isfinite(u) and np.isfinite(v)):
                continue
            xc, yc = round(u), round(v)
            x0, x1 = max(0, xc - r), min(W_img, xc + r + 1)
            y0, y1 = max(0, yc - r), min(H_img, yc + r + 1)
            if x1 <= x0 or y1 <= y0:
                continue
            m = corr.mask[y0:y1, x0:x1]
            k = int(m.sum())
            if k < min_pixels:
                continue
            yy, xx = np.nonzero(m)
            src = np.stack([xx + x0, yy + y0], axis=1).astype(np.float64)
            dst = np.stack([corr.u_p[y0:y1, x0:x1][m], corr.v_p[y0:y1, x0:x1][m]], axis=1)
            c = q[i : i + 1]
            if camera is not None:
                src = _undistort_px(camera, src)
                c = _undistort_px(camera, c)
            rel = src - c
            quads = [
                (rel[:, 0] < 0) & (rel[:, 1] < 0),
                (rel[:, 0] >= 0) & (rel[:, 1] < 0),
                (rel[:, 0] < 0) & (rel[:, 1] >= 0),
                (rel[:, 0] >= 0) & (rel[:, 1] >= 0),
            ]
            if min(int(qd.sum()) for qd in quads) < fr.HOMOGRAPHY_MIN_QUADRANT_PIXELS:
                continue
            H = fit_homography(src, dst)
            pred = _apply_h(H, src)
            err = np.linalg.norm(pred - dst, axis=1)
            keep = err <= max(fr.HOMOGRAPHY_OUTLIER_PX, 4.0 * float(np.median(err)))
            if keep.sum() < min_pixels:
                continue
            if not keep.all():
                src, dst, k = src[keep], dst[keep], int(keep.sum())
                H = fit_homography(src, dst)
                pred = _apply_h(H, src)
            cc = H @ np.array([c[0, 0], c[0, 1], 1.0])
            out[i] = cc[:2] / cc[2]
            support[i] = k
            fit[i] = rms(pred - dst)
    else:
        raise ValueError(f"unknown transfer method {method!r} (one of {TRANSFER_METHODS})")
    ok = np.all(np.isfinite(out), axis=1)
    return CornerTransfer(out, ok, support, fit, method)


def projector_observations(
    camera_obs: Observations,
    corrs: Mapping[str, fr.Correspondence],
    method: str = "homography",
    *,
    camera: CameraModel | None = None,
    **kwargs: Any,
) -> tuple[Observations, dict[str, CornerTransfer]]:
    """The projector's observations of the board: camera corners of each view transferred.

    Parameters
    ----------
    camera_obs : camera observations; views are matched to ``corrs`` by view id.
    corrs : view id → correspondence of that board pose.
    method, camera, kwargs : see :func:`transfer_corners`.

    Returns
    -------
    Observations of the projector (image size = DMD size; only corners that transferred),
    and the per-view :class:`CornerTransfer`.
    """
    objs, imgs, ids = [], [], []
    transfers: dict[str, CornerTransfer] = {}
    size: tuple[int, int] | None = None
    for vid, X, q in zip(
        camera_obs.view_ids, camera_obs.object_points, camera_obs.image_points, strict=True
    ):
        corr = corrs.get(vid)
        if corr is None:
            continue
        size = corr.projector_size
        t = transfer_corners(q, corr, method, camera=camera, **kwargs)
        transfers[vid] = t
        objs.append(X[t.ok])
        imgs.append(t.uv_p[t.ok])
        ids.append(vid)
    if size is None:  # no view matched: empty observations, the calibrations say why
        first = next(iter(corrs.values()), None)
        size = first.projector_size if first is not None else (0, 0)
    src = {**camera_obs.source, "projector_transfer": method}
    return Observations(size, objs, imgs, ids, src), transfers


def projector_image(
    image: ArrayLike, corr: fr.Correspondence, *, fill_sigma_px: float | None = None
) -> Array:
    """The camera image resampled into the projector's view (seed 2's "projector image").

    Each valid camera pixel's value is splatted at its (rounded) DMD pixel and averaged; the
    gaps between splats (a camera pixel covers several DMD pixels when the projector has the
    finer sampling on the board) are filled by normalised Gaussian convolution of width
    ``fill_sigma_px`` (default: the median DMD-per-camera-pixel magnification).

    Returns
    -------
    (H_p, W_p) float64 — NaN where no camera pixel contributes.
    """
    from scipy.ndimage import gaussian_filter

    img = np.asarray(image, dtype=np.float64)
    wp, hp = corr.projector_size
    m = corr.mask
    u = np.round(corr.u_p[m]).astype(np.int64)
    v = np.round(corr.v_p[m]).astype(np.int64)
    inside = (u >= 0) & (u < wp) & (v >= 0) & (v < hp)
    u, v, val = u[inside], v[inside], img[m][inside]
    acc = np.zeros((hp, wp))
    wt = np.zeros((hp, wp))
    np.add.at(acc, (v, u), val)
    np.add.at(wt, (v, u), 1.0)
    if fill_sigma_px is None:
        du = np.abs(np.diff(corr.u_p, axis=1))
        fill_sigma_px = float(np.nanmedian(du)) if np.isfinite(du).any() else 1.0
    s = max(0.5, float(fill_sigma_px))
    a = gaussian_filter(acc, s)
    w = gaussian_filter(wt, s)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(w > 1e-3 * w.max(initial=0.0), a / w, np.nan)
    return np.asarray(out)


# --------------------------------------------------------------------------- stereo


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


@dataclass
class StereoFailure:
    """A stereo calibration that could not be done (falsy; ``reason`` in one line)."""

    method: str
    reason: str

    def __bool__(self) -> bool:
        return False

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

    from boresim.calib.opencv_ref import opencv_flags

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


# --------------------------------------------------------------------------- full calibration


@dataclass
class ProjectorCalibration:
    """Everything a projector calibration produced for one corner-transfer method.

    Attributes
    ----------
    transfer : "bilinear" | "homography".
    camera : camera calibration (own Zhang) from the camera corners.
    projector : projector calibration (own Zhang) from the transferred corners.
    projector_opencv : the same by ``cv2.calibrateCamera`` (peer).
    stereo : bundle adjustment of the pose (intrinsics fixed). stereo_joint : the same with
    both devices' intrinsics free (refined jointly). stereo_opencv : cv2.stereoCalibrate
    (intrinsics fixed). projector_observations : the projector's corners. transfers : per view.
    """

    transfer: str
    camera: Calibration
    projector: Calibration
    projector_opencv: Calibration
    stereo: Stereo
    stereo_opencv: Stereo
    stereo_joint: Stereo
    projector_observations: Observations
    transfers: dict[str, CornerTransfer] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    def __bool__(self) -> bool:
        return bool(self.projector) and bool(self.stereo)

    def to_dict(self) -> dict[str, Any]:
        return {
            "ok": bool(self),
            "transfer": self.transfer,
            "camera": self.camera.to_dict(include_observations=False),
            "projector": self.projector.to_dict(include_observations=False),
            "projector_opencv": self.projector_opencv.to_dict(include_observations=False),
            "stereo": self.stereo.to_dict(),
            "stereo_opencv": self.stereo_opencv.to_dict(),
            "stereo_joint": self.stereo_joint.to_dict(),
            "projector_observations": self.projector_observations.to_dict(),
            "notes": list(self.notes),
        }


def calibrate_projector(
    camera_obs: Observations,
    corrs: Mapping[str, fr.Correspondence],
    transfer: str = "homography",
    *,
    flags: CalibrationFlags | None = None,
    projector_flags: CalibrationFlags | None = None,
    camera_calibration: Calibration | None = None,
    **transfer_kwargs: Any,
) -> ProjectorCalibration:
    """Calibrate camera, projector and their stereo pose from board views + correspondences.

    Parameters
    ----------
    camera_obs : the camera's board corners per view (view ids key ``corrs``).
    corrs : view id → :class:`~boresim.calib.fringe.Correspondence` of that pose.
    transfer : corner transfer, "homography" (Moreno–Taubin) or "bilinear" (seed 2).
    flags : camera intrinsics flags (Bouguet defaults). projector_flags : the projector's
        (default: the same as ``flags``).
    camera_calibration : reuse a camera calibration instead of calibrating here.

    The result is falsy when the projector calibration or the joint stereo failed; each part
    keeps its own failure reason.
    """
    from boresim.calib.opencv_ref import calibrate_opencv
    from boresim.calib.zhang import calibrate_zhang

    flags = flags or CalibrationFlags()
    pflags = projector_flags or flags
    cam = (
        camera_calibration if camera_calibration is not None else calibrate_zhang(camera_obs, flags)
    )
    camera_model = cam.camera if isinstance(cam, CalibrationResult) else None
    pobs, transfers = projector_observations(
        camera_obs, corrs, transfer, camera=camera_model, **transfer_kwargs
    )
    prj = calibrate_zhang(pobs, pflags)
    prj_cv = calibrate_opencv(pobs, pflags)
    notes: list[str] = []
    stereo: Stereo
    stereo_cv: Stereo
    if isinstance(cam, CalibrationResult) and isinstance(prj, CalibrationResult):
        cam_poses = dict(zip(cam.observations.view_ids, cam.T_cam_target, strict=True))
        prj_poses = dict(zip(prj.observations.view_ids, prj.T_cam_target, strict=True))
        common = [v for v in cam.observations.view_ids if v in prj_poses]
        cobs = cam.observations.subset([cam.observations.view_ids.index(v) for v in common])
        pobs2 = prj.observations.subset([prj.observations.view_ids.index(v) for v in common])
        stereo = stereo_calibrate(
            cobs,
            pobs2,
            cam.camera,
            prj.camera,
            [cam_poses[v] for v in common],
            [prj_poses[v] for v in common],
        )
        stereo_cv = stereo_calibrate_opencv(cobs, pobs2, cam.camera, prj.camera)
        stereo_joint = stereo_calibrate(
            cobs,
            pobs2,
            cam.camera,
            prj.camera,
            [cam_poses[v] for v in common],
            [prj_poses[v] for v in common],
            free_intrinsics=True,
            flags=flags,
        )
        if stereo_joint:
            stereo_joint.method = "joint-intrinsics"
    else:
        why = getattr(cam, "reason", "") or getattr(prj, "reason", "projector calibration failed")
        stereo = StereoFailure("joint", f"no stereo: {why}")
        stereo_cv = StereoFailure("opencv", f"no stereo: {why}")
        stereo_joint = StereoFailure("joint-intrinsics", f"no stereo: {why}")
    return ProjectorCalibration(
        transfer, cam, prj, prj_cv, stereo, stereo_cv, stereo_joint, pobs, transfers, notes
    )


def pose_error(T_est: ArrayLike, T_true: ArrayLike) -> dict[str, float]:
    """Rotation error (deg, as an angle), translation error (mm, |Δt|) and baseline error."""
    A, B = np.asarray(T_est, float), np.asarray(T_true, float)
    return {
        "rotation_deg": math.degrees(rotation_angle(A[:3, :3], B[:3, :3])),
        "translation_mm": float(np.linalg.norm(A[:3, 3] - B[:3, 3])),
        "baseline_mm": float(np.linalg.norm(A[:3, 3]) - np.linalg.norm(B[:3, 3])),
    }


def intrinsic_errors(est: CameraModel, true: CameraModel) -> dict[str, float]:
    """Estimated − true intrinsics by name (px; distortion dimensionless) and fx/fy in %."""
    names = ("fx", "fy", "cx", "cy", "skew", "k1", "k2", "p1", "p2", "k3")
    d = intrinsics_vector(est) - intrinsics_vector(true)
    out = dict(zip(names, d.tolist(), strict=True))
    out["fx_pct"] = 100.0 * out["fx"] / true.fx
    out["fy_pct"] = 100.0 * out["fy"] / true.fy
    return out


# --------------------------------------------------------------------------- triangulation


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
    iterations: int = fr.TRIANGULATE_ITERATIONS,
) -> Array:
    """Camera ray ∩ the projector's surface of constant ``u_p`` (camera frame, mm).

    For an undistorted projector that surface is the plane through the projector centre and
    the DMD column: one step is exact. With distortion it is curved: the plane tangent to it
    at the current row estimate (``v_p_hint`` or the principal row) is intersected, the point
    is projected to get a new row, and this repeats ``iterations`` times.
    """
    return _triangulate_surface(
        camera, projector, T_cam_proj, q_cam, u_p, v_p_hint, axis=0, iterations=iterations
    )


def _triangulate_surface(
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
    corr: fr.Correspondence,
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
        P = _triangulate_surface(
            camera, projector, T_cam_proj, q, vp, up, axis=1, iterations=fr.TRIANGULATE_ITERATIONS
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


def write_ply(path: str | Path, points: ArrayLike, values: ArrayLike | None = None) -> Path:
    """Write a binary little-endian PLY (float32 x y z [+ float32 value]) atomically."""

    P = np.asarray(points, dtype=np.float32).reshape(-1, 3)
    cols = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
    if values is not None:
        cols.append(("value", "<f4"))
    rec = np.empty(len(P), dtype=cols)
    rec["x"], rec["y"], rec["z"] = P[:, 0], P[:, 1], P[:, 2]
    if values is not None:
        rec["value"] = np.asarray(values, dtype=np.float32).reshape(-1)
    head = [
        "ply",
        "format binary_little_endian 1.0",
        "comment boresim point cloud, camera frame, mm",
        f"element vertex {len(P)}",
    ]
    head += [f"property float {n}" for n, _ in cols]
    head.append("end_header")
    from boresim.dataset import atomic_write_bytes

    path = Path(path)
    atomic_write_bytes(path, ("\n".join(head) + "\n").encode("ascii") + rec.tobytes())
    return path


def read_ply(path: str | Path) -> Array:
    """Read the points (N, 3) of a PLY written by :func:`write_ply`."""
    data = Path(path).read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    head = data[:end].decode("ascii").splitlines()
    n = int(next(h for h in head if h.startswith("element vertex")).split()[-1])
    props = [h.split()[-1] for h in head if h.startswith("property")]
    rec = np.frombuffer(data[end:], dtype=[(p, "<f4") for p in props], count=n)
    return np.stack([rec["x"], rec["y"], rec["z"]], axis=1).astype(np.float64)


def rotvec_deg(T: ArrayLike) -> Array:
    """Axis-angle vector of a pose's rotation, degrees (for reports)."""
    return np.degrees(rotvec(np.asarray(T)[:3, :3]))


# --------------------------------------------------------------------------- synthetic rig

#: Seed 2 Eq. 4: the Basler camera's A and kc (1296×966).
SEED2_CAMERA = CameraModel.from_params(
    (1296, 966),
    1953.98628,
    1975.60256,
    442.81141,
    143.97243,
    dist=(-0.44429, 0.48021, 0.00267, 0.00165, 0.0),
)


def seed2_rig(scale: int = 4) -> tuple[CameraModel, CameraModel, Array]:
    """The synthetic camera–projector rig of the tests.

    The seed 2 camera scaled down by ``scale`` (pixel centres kept consistent: a pixel of
    the small image covers ``scale × scale`` pixels of the full one), a 1024×768 DMD with
    f = 2000 px and an upward-throw principal point (cy = 700), 120 mm to the camera's right,
    turned 14° towards it and tilted 20° down so that its field covers the camera's view
    of a board at 400 mm (with cy = 700 and no tilt it would light only a thin strip).

    Returns
    -------
    camera, projector : CameraModel. T_cam_proj : (4, 4).
    """
    from boresim.transforms import euler_xyz_deg

    c = SEED2_CAMERA
    s = float(scale)
    w, h = c.image_size
    cam = CameraModel.from_params(
        (int(w // scale), int(h // scale)),
        c.fx / s,
        c.fy / s,
        (c.cx + 0.5) / s - 0.5,
        (c.cy + 0.5) / s - 0.5,
        dist=c.dist,
    )
    proj = CameraModel.from_params((1024, 768), 2000.0, 2000.0, 512.0, 700.0)
    T = make_T(euler_xyz_deg((-20.0, -14.0, 0.0)), (120.0, 0.0, 10.0))
    return cam, proj, T


#: Board poses (rotation_deg xyz, translation_mm): the first 12 of the seed 2 preset as first
#: written (copied here so that the tests do not move when the preset is edited).
SEED2_BOARD_POSES: tuple[tuple[tuple[float, float, float], tuple[float, float, float]], ...] = (
    ((10.234, 19.87, 3.439), (-32.433, 31.785, 439.598)),
    ((-14.616, 7.0, 6.88), (-31.269, 57.882, 411.287)),
    ((10.453, -11.458, 12.159), (55.85, 62.209, 393.201)),
    ((-14.864, -3.802, -2.922), (23.221, 16.736, 419.631)),
    ((-10.114, 5.199, -7.817), (-14.175, 61.204, 407.108)),
    ((12.14, -3.69, 5.893), (-49.585, 30.651, 369.369)),
    ((-7.345, -12.264, -3.869), (-0.399, 34.718, 395.479)),
    ((-4.479, 10.166, -8.561), (39.942, 54.788, 459.395)),
    ((17.681, 14.527, 4.186), (20.015, 68.822, 421.737)),
    ((11.089, -14.861, -9.87), (45.459, 57.732, 417.318)),
    ((16.194, -19.282, 0.701), (-56.99, 61.528, 408.679)),
    ((10.292, 17.978, 3.697), (19.925, 65.468, 421.88)),
)


def seed2_board_pose(i: int) -> Array:
    """``T_cam_target`` of :data:`SEED2_BOARD_POSES` ``i`` (9×7-square board, 15 mm)."""
    from boresim.transforms import euler_xyz_deg

    rot, t = SEED2_BOARD_POSES[i]
    return make_T(euler_xyz_deg(rot), t)


def magnification(corr: fr.Correspondence) -> float:
    """Median DMD px per camera px of a correspondence: ``sqrt|det ∂(u_p, v_p)/∂(u, v)|``.

    Camera-side errors (corner detection) reach the projector multiplied by about this
    factor, which is why projector reprojection errors exceed the camera's when the
    projector samples the board more finely than the camera.
    """
    du_x = np.diff(corr.u_p, axis=1)[:-1]
    dv_x = np.diff(corr.v_p, axis=1)[:-1]
    du_y = np.diff(corr.u_p, axis=0)[:, :-1]
    dv_y = np.diff(corr.v_p, axis=0)[:, :-1]
    det = np.abs(du_x * dv_y - du_y * dv_x)
    det = det[np.isfinite(det)]
    return float(np.sqrt(np.median(det))) if det.size else float("nan")


# --------------------------------------------------------------------------- datasets


@dataclass
class FringePose:
    """The fringe frames of one board pose of a dataset, grouped for decoding.

    Attributes
    ----------
    pose_index : the board pose (frame ids ``fringe-PPPP-…``).
    stacks : one :class:`~boresim.calib.fringe.FrameStack` per (pattern set, axis).
    white, black : (H, W) DN of the full-on / full-off frames, or None.
    frame_ids : the frames, in the order read.
    """

    pose_index: int
    stacks: list[fr.FrameStack]
    white: Array | None
    black: Array | None
    frame_ids: list[str]


def load_fringe_poses(root: str | Path) -> dict[int, FringePose]:
    """Group a dataset's ``kind = "fringe"`` frames by board pose and pattern set.

    Frame ids ``fringe-PPPP-SS-KIND-AXIS-KK`` (``boresim.render.fringe``) give the pose and
    set; each frame's ``pattern`` entry gives kind, axis, shift index, period and bit count.
    """
    import re

    from boresim.dataset import open_dataset

    ds = open_dataset(root)
    groups: dict[int, dict[tuple[int, str, str], list[tuple[int, dict[str, Any]]]]] = {}
    meta: dict[int, dict[str, Any]] = {}
    for f in ds.of_kind("fringe"):
        m = re.match(r"fringe-(\d+)-(\d+)-", str(f["id"]))
        pat = f.get("pattern", {})
        if m is None or not pat:
            log.warning("frame %s: not a fringe frame id/pattern this reader knows", f["id"])
            continue
        pose, sset = int(m.group(1)), int(m.group(2))
        key = (sset, str(pat.get("kind")), str(pat.get("axis") or "-"))
        groups.setdefault(pose, {}).setdefault(key, []).append((int(pat.get("shift_index", 0)), f))
        meta.setdefault(pose, f)
    out: dict[int, FringePose] = {}
    for pose, sets in sorted(groups.items()):
        stacks: list[fr.FrameStack] = []
        white = black = None
        ids: list[str] = []
        for (_, kind, axis), frames in sorted(sets.items()):
            frames.sort(key=lambda t: t[0])
            imgs = np.stack([ds.image(f).astype(np.float64) for _, f in frames])
            ids += [str(f["id"]) for _, f in frames]
            p0 = frames[0][1]["pattern"]
            if kind == "white":
                white = imgs[0]
            elif kind == "black":
                black = imgs[0]
            elif kind in ("trapezoidal", "sinusoidal", "gray"):
                spec = fr.PatternSpec(
                    kind,  # type: ignore[arg-type]
                    "x" if axis == "x" else "y",
                    float(p0.get("period_px") or 32.0),
                    int(p0.get("count") or len(frames)),
                    int(p0.get("n_bits") or p0.get("count") or len(frames)),
                )
                if len(frames) != spec.count:
                    log.warning(
                        "pose %d: %s/%s has %d of %d frames; skipped",
                        pose,
                        kind,
                        axis,
                        len(frames),
                        spec.count,
                    )
                    continue
                stacks.append(fr.FrameStack(spec, imgs))
        out[pose] = FringePose(pose, stacks, white, black, ids)
    return out


def saturation_level_dn(camera_json: Mapping[str, Any]) -> float | None:
    """The DN at which the sensor clips: min(ADC full scale, full well × gain + black)."""
    bits = camera_json.get("bit_depth")
    nm = camera_json.get("noise_model") or {}
    levels = []
    if bits:
        levels.append(float(2 ** int(bits) - 1))
    fw, g = nm.get("full_well_e"), nm.get("gain_dn_per_e")
    if fw and g:
        levels.append(float(fw) * float(g) + float(nm.get("black_level_dn") or 0.0))
    return min(levels) if levels else None


def decode_dataset(
    root: str | Path, *, phase: str = "trapezoidal", **kwargs: Any
) -> tuple[dict[int, fr.Correspondence | fr.FringeFailure], dict[int, FringePose]]:
    """Decode the correspondence of every board pose of a dataset."""
    from boresim.dataset import open_dataset

    ds = open_dataset(root)
    poses = load_fringe_poses(root)
    size = None
    pj = ds.rig_section("projector")
    if "resolution" in pj:
        size = (int(pj["resolution"][0]), int(pj["resolution"][1]))
    if size is None:
        raise ValueError(f"{root}: rig.json does not give the projector's resolution")
    sat = saturation_level_dn(ds.rig_camera)
    out: dict[int, fr.Correspondence | fr.FringeFailure] = {}
    for i, fp in poses.items():
        out[i] = fr.decode_correspondence(
            fp.stacks,
            size,
            phase_kind=phase,
            white=fp.white,
            black=fp.black,
            saturation_dn=sat,
            **kwargs,
        )
    return out, poses


@dataclass
class DatasetCalibration:
    """``boresim calibrate projector`` on one dataset: results per transfer method."""

    results: dict[str, ProjectorCalibration]
    decode_failures: dict[int, str]
    flag_counts: dict[int, dict[str, int]]
    magnification: float
    corrs: dict[str, fr.Correspondence] = field(default_factory=dict, repr=False)
    info: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        best = self.results.get("homography") or next(iter(self.results.values()), None)
        sel: dict[str, Any] = {}
        if best is not None:
            st = best.stereo_joint if best.stereo_joint else best.stereo
            if isinstance(st, StereoResult):
                sel = {
                    "transfer": best.transfer,
                    "stereo": st.method,
                    **{
                        k: v
                        for k, v in st.to_dict().items()
                        if k in ("camera", "projector", "T_cam_proj")
                    },
                }
        return {
            "selected": sel,
            "results": {k: v.to_dict() for k, v in self.results.items()},
            "decode_failures": {str(k): v for k, v in self.decode_failures.items()},
            "flag_counts": {str(k): v for k, v in self.flag_counts.items()},
            "magnification_dmd_per_camera_px": self.magnification,
            "info": self.info,
        }


def calibrate_projector_dataset(
    root: str | Path,
    *,
    transfers: Sequence[str] = TRANSFER_METHODS,
    phase: str = "trapezoidal",
    flags: CalibrationFlags | None = None,
    timeout_s: float | None = None,
) -> DatasetCalibration:
    """Camera, projector and stereo calibration from a dataset's checkerboard + fringe frames.

    Checkerboard frame ``checkerboard-PPPP`` and fringe frames ``fringe-PPPP-…`` of the same
    pose index PPPP are paired. Corners are detected
    (``boresim.calib.io.load_observations``).
    """
    import re

    from boresim.calib.io import load_observations

    loaded = load_observations(root, timeout_s=timeout_s)
    corrs_by_pose, _ = decode_dataset(root, phase=phase)
    corrs: dict[str, fr.Correspondence] = {}
    failures: dict[int, str] = {}
    counts: dict[int, dict[str, int]] = {}
    for vid in loaded.observations.view_ids:
        m = re.match(r"checkerboard-(\d+)$", vid)
        if m is None:
            continue
        i = int(m.group(1))
        c = corrs_by_pose.get(i)
        if isinstance(c, fr.Correspondence):
            corrs[vid] = c
    for i, c in corrs_by_pose.items():
        if not isinstance(c, fr.Correspondence):
            failures[i] = c.reason
            continue
        counts[i] = fr.flag_counts(c.flags)
    results = {}
    for tm in transfers:
        results[tm] = calibrate_projector(loaded.observations, corrs, tm, flags=flags)
    mags = [magnification(c) for c in corrs.values()]
    return DatasetCalibration(
        results,
        failures,
        counts,
        float(np.nanmedian(mags)) if np.isfinite(mags).any() else float("nan"),
        corrs,
        {"dataset": Path(root).name, "phase": phase, "views_paired": len(corrs)},
    )
