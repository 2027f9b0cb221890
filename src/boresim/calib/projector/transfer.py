"""Corner transfer: the checkerboard corners the camera detects carried into the DMD by the
fringe correspondence (:mod:`boresim.calib.fringe`), so the projector "captures" the board
(trapezoid paper §2.3).

Two methods:

- ``"bilinear"`` (trapezoid paper): the correspondence maps ``u_p(u, v)``, ``v_p(u, v)`` are
  interpolated bilinearly at the sub-pixel corner. It inherits the phase noise of four
  pixels and the map's curvature between them.
- ``"homography"`` (Moreno & Taubin 2012, "Simple, accurate, and robust projector-camera
  calibration", 3DIMPVT): a homography camera → projector fitted by least squares to the
  valid pixels in a window around the corner, applied to the corner. For a planar board it
  is exact up to the lenses' distortion (the camera's is removed first when the camera
  model is given), and it averages the phase noise of the whole window.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from boresim.calib.camera.homography import homography_dlt
from boresim.calib.camera.model import rms
from boresim.calib.camera.observations import Observations
from boresim.calib.fringe import Correspondence
from boresim.calib.fringe.tolerances import (
    HOMOGRAPHY_HALF_WINDOW_PX,
    HOMOGRAPHY_MIN_PIXELS,
    HOMOGRAPHY_MIN_QUADRANT_PIXELS,
    HOMOGRAPHY_OUTLIER_PX,
)
from boresim.camera import CameraModel, undistort_normalized

Array = NDArray[np.float64]

TRANSFER_METHODS = ("bilinear", "homography")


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
    of :func:`boresim.calib.camera.homography.homography_dlt` (a thin SVD: the window fits
    are many)."""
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
    corr: Correspondence,
    method: str = "homography",
    *,
    half_window_px: int = HOMOGRAPHY_HALF_WINDOW_PX,
    min_pixels: int = HOMOGRAPHY_MIN_PIXELS,
    camera: CameraModel | None = None,
) -> CornerTransfer:
    """Carry camera corners into projector coordinates through the correspondence.

    Parameters
    ----------
    corners_px : (N, 2) camera pixels (sub-pixel), (0, 0) = centre of the top-left pixel.
    corr : the view's :class:`~boresim.calib.fringe.Correspondence`.
    method : "bilinear" (trapezoid paper) or "homography" (Moreno–Taubin).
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
            if min(int(qd.sum()) for qd in quads) < HOMOGRAPHY_MIN_QUADRANT_PIXELS:
                continue
            H = fit_homography(src, dst)
            pred = _apply_h(H, src)
            err = np.linalg.norm(pred - dst, axis=1)
            keep = err <= max(HOMOGRAPHY_OUTLIER_PX, 4.0 * float(np.median(err)))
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
    corrs: Mapping[str, Correspondence],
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
    image: ArrayLike, corr: Correspondence, *, fill_sigma_px: float | None = None
) -> Array:
    """The camera image resampled into the projector's view (trapezoid paper's "projector image").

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


def magnification(corr: Correspondence) -> float:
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
