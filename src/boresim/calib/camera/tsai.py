"""Tsai's two-step calibration with the radial alignment constraint (RAC), as Shao 2018 §3.2
describes it (Eqs. 1–4; Tsai 1987).

Tsai's model: one focal length f, a horizontal scale factor ``sx``, radial distortion k1
only, no skew, no tangential distortion, and a principal point that is *given* (Tsai takes
the frame-buffer centre or a separate estimate; so do we: the image centre by default, or
``principal_point=``). Pixels are used as sensor units (dx = dy = 1), so the result maps to
``fx = sx·f``, ``fy = f``, ``(cx, cy)`` = the given point, ``dist = (k1, 0, 0, 0, 0)``.

Step 1 (Eqs. 1, 2), per view: the RAC ``X_d / Y_d = x_c / y_c`` is linear in 7 unknowns for a
non-coplanar target (``sx r11/ty, sx r12/ty, sx r13/ty, sx tx/ty, r21/ty, r22/ty, r23/ty``;
the printed Eq. 2 repeats r11 in the 4th entry: it is ``sx tx/ty``) or 5 unknowns for a
coplanar one (z_w = 0, sx = 1 assumed); orthonormality gives R, tx and ty (its sign from a
point far from the centre). Step 2 (Eq. 3): f and tz by linear least squares, k1 = 0, over
all views at once (f shared). Then Levenberg–Marquardt on (f, k1, sx, tz) with R, tx, ty
held (Eq. 4), and, with ``refine_all`` (default), on every parameter of the model.

Difference from Tsai 1987, on purpose: Eq. 4 measures the error in undistorted sensor
coordinates with Tsai's inverse radial model ``X_u = X_d(1 + k1 r_d²)``. We use the forward
Brown term ``x_d = x_u(1 + k1 r_u²)`` and minimise the error in the image (maximum
likelihood under pixel noise) so that the result *is* a :class:`CameraModel` and Tsai is
exact on every camera its model covers (k1 only, no tangential, principal point known). A
camera with tangential distortion (or k2) is outside the model: the bias shows in the
result (``notes``) and in :func:`boresim.evaluate.camera.evaluate`.
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np
from numpy.typing import NDArray

from boresim.calib.camera import tolerances as tol
from boresim.calib.camera.degeneracy import assemble, clean_observations, degeneracy, dropped
from boresim.calib.camera.model import CalibrationFlags, bundle_adjust, pose_vector
from boresim.calib.camera.observations import Observations
from boresim.calib.camera.result import Calibration, CalibrationFailure
from boresim.transforms import make_T

Array = NDArray[np.float64]
log = logging.getLogger(__name__)

#: Tsai's free intrinsics in our vector (fx = sx f, fy = f, k1).
_TSAI_FREE = np.array([True, True, False, False, False, True, False, False, False, False])


def _orthonormal(R: Array) -> Array:
    U, _, Vt = np.linalg.svd(R)
    Q = U @ Vt
    if np.linalg.det(Q) < 0:
        Q = U @ np.diag([1.0, 1.0, -1.0]) @ Vt
    return Q


def rac_pose(
    X: Array, Xd: Array, Yd: Array, coplanar: bool, sx: float = 1.0
) -> tuple[Array, float, float, float]:
    """Step 1 of Tsai for one view: R (3, 3), tx, ty and sx from the RAC.

    Parameters
    ----------
    X : (N, 3) target points, mm. Xd, Yd : (N,) centred image coordinates, px
        (``Xd = (u - cx)/sx``, ``Yd = v - cy``, Eq. 1 with dx = dy = 1).
    coplanar : use the 5-unknown system (X[:, 2] = 0); ``sx`` is then taken as given.
    """
    Xw, Yw, Zw = X[:, 0], X[:, 1], X[:, 2]
    if coplanar:
        M = np.stack([Xw * Yd, Yw * Yd, Yd, -Xw * Xd, -Yw * Xd], axis=1)
        a = np.linalg.lstsq(M, Xd, rcond=None)[0]
        r1, r2, r4, r5 = a[0], a[1], a[3], a[4]
        Sr = r1 * r1 + r2 * r2 + r4 * r4 + r5 * r5
        det = r1 * r5 - r4 * r2
        if abs(det) > 1e-12 * Sr:
            ty2 = (Sr - np.sqrt(max(Sr * Sr - 4.0 * det * det, 0.0))) / (2.0 * det * det)
        else:  # Tsai 1987 Eq. (16) special case: a row or column of C vanishes
            ty2 = 1.0 / max(r1 * r1 + r2 * r2, r4 * r4 + r5 * r5)
        ty = float(np.sqrt(ty2))
        a_full = np.array([a[0], a[1], 0.0, a[2], a[3], a[4], 0.0])
        sx_est = sx
    else:
        M = np.stack([Xw * Yd, Yw * Yd, Zw * Yd, Yd, -Xw * Xd, -Yw * Xd, -Zw * Xd], axis=1)
        a_full = np.linalg.lstsq(M, Xd, rcond=None)[0]
        ty = float(1.0 / np.linalg.norm(a_full[4:7]))
        sx_est = float(ty * np.linalg.norm(a_full[0:3]))
    # sign of ty: a point far from the centre must have x_c, X_d (and y_c, Y_d) of one sign
    k = int(np.argmax(Xd * Xd + Yd * Yd))
    for sign in (1.0, -1.0):
        t_y = sign * ty
        row1 = a_full[0:3] * t_y / sx_est
        row2 = a_full[4:7] * t_y
        t_x = a_full[3] * t_y / sx_est
        xc = row1 @ X[k] + t_x
        yc = row2 @ X[k] + t_y
        if np.sign(xc) == np.sign(Xd[k]) and np.sign(yc) == np.sign(Yd[k]):
            break
    if coplanar:
        r13 = np.sqrt(max(1.0 - row1[0] ** 2 - row1[1] ** 2, 0.0))
        r23 = np.sqrt(max(1.0 - row2[0] ** 2 - row2[1] ** 2, 0.0))
        if row1[0] * row2[0] + row1[1] * row2[1] > 0:
            r23 = -r23
        row1 = np.array([row1[0], row1[1], r13])
        row2 = np.array([row2[0], row2[1], r23])
    R = np.stack([row1, row2, np.cross(row1, row2)])
    return _orthonormal(R), float(t_x), float(t_y), float(sx_est)


def _flip_for_positive_f(R: Array) -> Array:
    """Tsai 1987: if f < 0 the sign of r13, r23 was wrong (coplanar case)."""
    R = R.copy()
    R[0, 2] = -R[0, 2]
    R[1, 2] = -R[1, 2]
    R[2] = np.cross(R[0], R[1])
    return _orthonormal(R)


def _f_tz(views: list[tuple[Array, Array, Array, float]], Yds: list[Array]) -> tuple[float, Array]:
    """Eq. 3 over all views: shared f, one tz per view, linear least squares."""
    n_views = len(views)
    rows, rhs = [], []
    for i, ((X, R, _t, ty), Yd) in enumerate(zip(views, Yds, strict=True)):
        yi = X @ R[1] + ty
        wi = X @ R[2]
        A = np.zeros((len(X), 1 + n_views))
        A[:, 0] = yi
        A[:, 1 + i] = -Yd
        rows.append(A)
        rhs.append(wi * Yd)
    sol = np.linalg.lstsq(np.concatenate(rows), np.concatenate(rhs), rcond=None)[0]
    return float(sol[0]), sol[1:]


def calibrate_tsai(
    obs: Observations,
    *,
    principal_point: tuple[float, float] | None = None,
    sx: float = 1.0,
    refine_all: bool = True,
) -> Calibration:
    """Tsai's two-step calibration (coplanar or non-coplanar target).

    Parameters
    ----------
    obs : one or more views; a view whose points are not all at z = 0 uses the 7-unknown
        non-coplanar RAC (which also estimates sx), a planar one the 5-unknown system.
    principal_point : (cx, cy) px, held fixed; default the image centre ((W-1)/2, (H-1)/2).
    sx : the scale factor assumed by the coplanar RAC (refined afterwards by LM).
    refine_all : after Tsai's LM on (f, k1, sx, tz), refine all poses too.
    """
    obs, notes = clean_observations(obs)
    w, h = obs.image_size
    cx, cy = principal_point if principal_point is not None else ((w - 1) / 2.0, (h - 1) / 2.0)
    options: dict[str, Any] = {
        "principal_point": [float(cx), float(cy)],
        "principal_point_source": "given" if principal_point is not None else "image centre",
        "sx0": sx,
        "refine_all": refine_all,
    }
    if obs.n_views < tol.MIN_VIEWS_TSAI_COPLANAR:
        return CalibrationFailure("tsai", f"no usable views{dropped(notes)}", obs, options)
    if why := degeneracy(obs, "tsai"):
        return CalibrationFailure("tsai", why, obs, options)
    views: list[tuple[Array, Array, Array, float]] = []
    Yds: list[Array] = []
    sxs: list[float] = []
    for X, q in zip(obs.object_points, obs.image_points, strict=True):
        coplanar = bool(np.allclose(X[:, 2], 0.0))
        Xd = (q[:, 0] - cx) / sx
        Yd = q[:, 1] - cy
        R, t_x, t_y, sx_v = rac_pose(X, Xd, Yd, coplanar, sx)
        if not coplanar:
            sxs.append(sx_v)
        views.append((X, R, np.array([t_x, t_y]), t_y))
        Yds.append(Yd)
    sx_est = float(np.mean(sxs)) if sxs else sx
    if sxs and abs(sx_est - sx) > 0:  # non-coplanar views: redo with the measured sx
        views, Yds = [], []
        for X, q in zip(obs.object_points, obs.image_points, strict=True):
            coplanar = bool(np.allclose(X[:, 2], 0.0))
            Xd = (q[:, 0] - cx) / sx_est
            Yd = q[:, 1] - cy
            R, t_x, t_y, _ = rac_pose(X, Xd, Yd, coplanar, sx_est)
            views.append((X, R, np.array([t_x, t_y]), t_y))
            Yds.append(Yd)
    # the sign of (r13, r23) of a coplanar view is fixed by f > 0 in that view alone
    for i, (X, R, t, ty) in enumerate(views):
        if np.allclose(X[:, 2], 0.0) and _f_tz([views[i]], [Yds[i]])[0] < 0:
            views[i] = (X, _flip_for_positive_f(R), t, ty)
    f, tz = _f_tz(views, Yds)
    if not np.isfinite(f) or f <= 0 or np.any(tz <= 0):
        return CalibrationFailure(
            "tsai", "Eq. 3 gave f <= 0 or tz <= 0 (board too fronto-parallel?)", obs, options
        )
    poses0 = np.array(
        [
            pose_vector(make_T(R, [t[0], t[1], z]))
            for (_X, R, t, _ty), z in zip(views, tz, strict=True)
        ]
    )
    intr0 = np.array([sx_est * f, f, cx, cy, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    info: dict[str, Any] = {"f0": f, "sx0": sx_est, "tz0": tz.tolist()}
    # Eq. 4: LM on f, k1, sx (through fx = sx f, fy = f) and tz, with R, tx, ty held
    n_free = 3 + obs.n_views
    if 2 * obs.n_points <= n_free:
        return CalibrationFailure("tsai", "fewer residuals than parameters", obs, options)
    tz_only = np.array([False, False, False, False, False, True])
    sol = bundle_adjust(obs, intr0, poses0, _TSAI_FREE, tz_only)
    info["step2_rms_sigma_px"] = sol.sigma_px
    if refine_all:
        sol = bundle_adjust(obs, sol.intrinsics, sol.poses, _TSAI_FREE)
    if not np.all(np.isfinite(sol.intrinsics)) or not np.isfinite(sol.sigma_px):
        return CalibrationFailure("tsai", f"refinement diverged: {sol.message}", obs, options)
    f_fin = sol.intrinsics[1]
    info["f_px"] = float(f_fin)
    info["sx"] = float(sol.intrinsics[0] / f_fin)
    notes = [
        *notes,
        f"Tsai model: k1 only, no tangential, principal point held at ({cx:.3f}, {cy:.3f}) "
        f"({options['principal_point_source']})",
    ]
    flags = CalibrationFlags(
        fix_skew=True, fix_k3=True, fix_k2=True, fix_tangential=True, fix_principal_point=True
    )
    result = assemble("tsai", obs, sol, flags, options, notes, info)
    # model adequacy: residuals well above the noise floor reveal model bias (k2, p1, p2)
    result.info["residual_sigma_px"] = sol.sigma_px
    return result
