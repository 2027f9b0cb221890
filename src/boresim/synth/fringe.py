"""Synthetic fringe images of analytic surfaces with exact truth (pure numpy; the fringe
tests' set-up, docs/calibration.md).

A camera and a projector (``CameraModel`` each), a surface (:class:`~boresim.geom.Plane`,
:class:`~boresim.geom.Sphere`, :class:`~boresim.geom.Cylinder`) in the camera frame; each
camera pixel's ray meets the surface, the point is projected into the projector, the pattern
(:mod:`boresim.patterns`) is evaluated there (optionally blurred: projector defocus, exact
for these 1-D patterns; camera defocus, a Gaussian filter of the image) and seeded sensor
noise is added.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from boresim.calib.fringe import FrameStack
from boresim.camera import CameraModel
from boresim.geom import Surface
from boresim.patterns import PatternSpec
from boresim.transforms import apply, invert

Array = NDArray[np.float64]


@dataclass
class SyntheticFringe:
    """Images and exact truth of :func:`synthesize_fringe`.

    Attributes
    ----------
    stacks : one :class:`FrameStack` per (pattern set, axis), images in DN (float64).
    white, black : (H, W) full-on and full-off frames, DN.
    proj_uv : (H, W, 2) true (u_p, v_p) per camera pixel centre, NaN where the pixel sees
        no lit surface. position_cam_mm : (H, W, 3) the surface point, camera frame.
    mask : (H, W) bool — pixel sees the surface lit by the projector.
    signal_dn : (H, W) — DN of a full-white pattern above the offset (b = signal/2 for the
        sinusoid). noise_dn : the Gaussian σ added (DN).
    """

    stacks: list[FrameStack]
    white: Array
    black: Array
    proj_uv: Array
    position_cam_mm: Array
    mask: NDArray[np.bool_]
    signal_dn: Array
    noise_dn: float
    info: dict[str, Any] = field(default_factory=dict)


def surface_truth(
    camera: CameraModel,
    projector: CameraModel,
    T_cam_proj: ArrayLike,
    surface: Surface,
) -> tuple[Array, Array, NDArray[np.bool_], Array]:
    """Per camera pixel centre: true (u_p, v_p), the 3D point, the mask and cos(incidence).

    Returns
    -------
    proj_uv : (H, W, 2). points : (H, W, 3) camera frame, mm. mask : (H, W).
    cos_in : (H, W) |n·l| of the projector ray at the point (Lambertian shading).
    """
    w, h = camera.image_size
    q = camera.pixel_grid().reshape(-1, 2)
    d = camera.rays(q)
    t = surface.intersect(np.zeros_like(d), d)
    ok = np.isfinite(t)
    p = np.where(ok[:, None], t[:, None] * d, np.nan)
    T = np.asarray(T_cam_proj, dtype=np.float64)
    p_proj = apply(invert(T), np.nan_to_num(p))
    with np.errstate(invalid="ignore"):
        uv = projector.project(p_proj)
        pw, ph = projector.image_size
        ok &= (p_proj[:, 2] > 0) & np.all(np.isfinite(uv), axis=1)
        ok &= (uv[:, 0] >= -0.5) & (uv[:, 0] <= pw - 0.5) & (uv[:, 1] >= -0.5)
        ok &= uv[:, 1] <= ph - 0.5
    # the projector must see the same side of the surface as the camera (no shadowing test
    # beyond that: these convex surfaces do not shadow themselves)
    nrm = surface.normal(np.nan_to_num(p))
    to_cam = -np.nan_to_num(p)
    to_proj = T[:3, 3] - np.nan_to_num(p)
    with np.errstate(invalid="ignore"):
        cos_c = np.sum(nrm * to_cam, axis=1)
        cos_p = np.sum(nrm * to_proj, axis=1) / np.linalg.norm(to_proj, axis=1)
    ok &= np.sign(cos_c) == np.sign(cos_p)
    uv[~ok] = np.nan
    p[~ok] = np.nan
    return (
        uv.reshape(h, w, 2),
        p.reshape(h, w, 3),
        ok.reshape(h, w),
        np.abs(np.where(ok, cos_p, 0.0)).reshape(h, w),
    )


def synthesize_fringe(
    camera: CameraModel,
    projector: CameraModel,
    T_cam_proj: ArrayLike,
    surface: Surface,
    patterns: Sequence[PatternSpec],
    rng: np.random.Generator,
    *,
    signal_dn: float = 3000.0,
    offset_dn: float = 100.0,
    noise_dn: float = 5.0,
    proj_blur_px: float = 0.0,
    cam_blur_px: float = 0.0,
    shading: bool = False,
    albedo: Callable[[Array], Array] | None = None,
    gain_dn_per_e: float = 0.0,
    full_scale_dn: float | None = None,
    quantize: bool = False,
) -> SyntheticFringe:
    """Fringe images of an analytic surface with exact truth (the fringe tests' set-up).

    Parameters
    ----------
    camera, projector : the true models (projector pixels = DMD pixels).
    T_cam_proj : (4, 4) projector pose in the camera frame.
    surface : a :class:`Surface` in the camera frame.
    patterns : sets to project (a "white" and "black" frame are always made as well).
    rng : the only source of randomness. Noise per frame and pixel: Gaussian read noise
        ``noise_dn`` plus, with ``gain_dn_per_e`` > 0, shot noise of variance
        ``gain·I`` (DN², the Gaussian limit of Poisson electrons; EMVA 1288).
    signal_dn : DN of a full-white pattern (times albedo and shading) above ``offset_dn``.
    proj_blur_px : projector defocus, Gaussian σ in DMD px (applied exactly to the patterns).
    cam_blur_px : camera defocus, Gaussian σ in camera px (filter of the noise-free image).
    shading : scale the signal by cos(incidence) of the projector ray.
    albedo : optional function of the (N, 3) camera-frame points → (N,) reflectance.
    full_scale_dn : clip to [0, full_scale] (saturation); quantize : round to integers.
    """
    from scipy.ndimage import gaussian_filter

    uv, P, mask, cos_in = surface_truth(camera, projector, T_cam_proj, surface)
    sig = np.where(mask, signal_dn, 0.0)
    if shading:
        sig = sig * cos_in
    if albedo is not None:
        flat = P.reshape(-1, 3)
        a = np.zeros(len(flat))
        a[mask.ravel()] = albedo(flat[mask.ravel()])
        sig = sig * a.reshape(mask.shape)
    u = np.where(mask, uv[..., 0], 0.0)
    v = np.where(mask, uv[..., 1], 0.0)

    def image(pattern: Array) -> Array:
        clean = offset_dn + sig * pattern
        if cam_blur_px > 0:
            clean = gaussian_filter(clean, cam_blur_px, mode="nearest")
        sd = np.sqrt(noise_dn**2 + gain_dn_per_e * np.clip(clean, 0.0, None))
        img = clean + sd * rng.standard_normal(clean.shape)
        if full_scale_dn is not None:
            img = np.clip(img, 0.0, full_scale_dn)
        if quantize:
            img = np.round(img)
        return np.asarray(img)

    stacks = []
    for spec in patterns:
        if spec.kind in ("white", "black"):
            continue
        vals = spec.values(u, v, proj_blur_px)
        stacks.append(FrameStack(spec, np.stack([image(vals[k]) for k in range(len(vals))])))
    white = image(np.ones(mask.shape))
    black = image(np.zeros(mask.shape))
    return SyntheticFringe(
        stacks,
        white,
        black,
        uv,
        P,
        mask,
        sig,
        float(noise_dn),
        {"proj_blur_px": proj_blur_px, "cam_blur_px": cam_blur_px, "offset_dn": offset_dn},
    )


def checker_albedo(
    T_cam_target: ArrayLike, square_mm: float, dark: float = 0.15, light: float = 0.9
) -> Callable[[Array], Array]:
    """Albedo of a printed checkerboard (squares with i + j even dark) for
    :func:`synthesize_fringe`; square (0, 0) ends at inner corner 0, as in ``render``."""
    T_t_c = invert(np.asarray(T_cam_target, dtype=np.float64))

    def f(points: Array) -> Array:
        xy = apply(T_t_c, points)[:, :2]
        a = np.floor(xy[:, 0] / square_mm) + 1
        b = np.floor(xy[:, 1] / square_mm) + 1
        return np.asarray(np.where((a + b) % 2 == 0, dark, light))

    return f
