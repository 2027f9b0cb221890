"""Radiometry: from what Mitsuba returns to photons per pixel (docs/rendering.md).

Every source renders in Mitsuba with emitters scaled in SI radiometric units, so that the
film holds the mean **radiance** ``L`` (W·m⁻²·sr⁻¹) arriving over each pixel's footprint.
(Lengths in the scene are mm; radiance does not depend on the length unit. Emitters given
as irradiance or intensity must be converted by their source; e.g. an irradiance in W/m²
is a value per m², i.e. ``1e-6`` of it per mm² of scene.)

The power a pixel collects through a lens of entrance-pupil area ``A`` is ``L·G`` with the
étendue of the pixel

    G = A · Ω_px · cos θ = A · |det ∂(x, y)/∂(u, v)| · cos⁴ θ         [m²·sr]

where ``(x, y)`` are the undistorted normalised coordinates of the pixel centre, θ the
angle of its ray to the optical axis (the cos⁴ law of natural vignetting), and the
Jacobian carries ``1/(fx·fy)`` and the area change of the lens distortion. Over an exposure
``t`` at wavelength λ the mean photon count is

    μ_p = L · G · t · λ / (h·c).

The pupil is ``camera.aperture_radius_mm`` when the thin lens is on; a pinhole render (radius
0) collects light through a radiometric pupil of f-number ``camera.f_number`` (default
:data:`DEFAULT_F_NUMBER`; the focal length taken as ``√(fx·fy)`` × pixel pitch), so the
geometry stays sharp and the photon budget stays physical.

The per-pixel geometric factor (everything but the pupil area) depends only on the camera
model and is computed once per process and camera (:func:`pixel_etendue_m2sr` caches it).
"""

from __future__ import annotations

import math
from collections import OrderedDict

import numpy as np
from numpy.typing import ArrayLike, NDArray

from boresim.camera import distort_jacobian, undistort_normalized
from boresim.scene import Camera

PLANCK_J_S = 6.62607015e-34
LIGHT_SPEED_M_S = 299792458.0
#: default f-number of the radiometric pupil of a pinhole render (``camera.f_number``).
DEFAULT_F_NUMBER = 8.0
#: cameras whose per-pixel solid-angle map is kept (each map: 8 bytes per pixel).
_CACHE_SIZE = 4
_solid_angle_cache: OrderedDict[tuple[object, ...], NDArray[np.float64]] = OrderedDict()
#: wavelength assumed for broadband (white) illumination, nm.
WHITE_WAVELENGTH_NM = 550.0


def photon_energy_j(wavelength_nm: float) -> float:
    """Energy of one photon, J: ``h·c/λ``."""
    return PLANCK_J_S * LIGHT_SPEED_M_S / (wavelength_nm * 1e-9)


def focal_length_mm(camera: Camera) -> float:
    """Focal length in mm: ``√(fx·fy)`` px × pixel pitch."""
    return math.sqrt(camera.fx_px * camera.fy_px) * camera.sensor.pixel_pitch_um * 1e-3


def pupil_radius_mm(camera: Camera) -> float:
    """Radius of the entrance pupil used for the photon budget, mm."""
    if camera.aperture_radius_mm > 0:
        return float(camera.aperture_radius_mm)
    return focal_length_mm(camera) / (2.0 * float(camera.f_number))


def _pixel_solid_angle_cos(camera: Camera, w: int, h: int) -> NDArray[np.float64]:
    """``|det ∂(x,y)/∂(u,v)|·cos⁴θ`` per pixel, (H, W) float64, cached per camera model."""
    key = (
        w,
        h,
        camera.fx_px,
        camera.fy_px,
        camera.cx_px,
        camera.cy_px,
        camera.skew_px,
        tuple(camera.dist),
    )
    hit = _solid_angle_cache.get(key)
    if hit is not None:
        _solid_angle_cache.move_to_end(key)
        return hit
    model = camera.model()
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    q = np.stack([u, v], axis=-1).reshape(-1, 2)
    xy = undistort_normalized(model.pixels_to_normalized(q), model.dist)
    det_dist = np.linalg.det(distort_jacobian(xy, model.dist))
    det_uv = 1.0 / (abs(det_dist) * model.fx * model.fy)
    cos2 = 1.0 / (1.0 + np.sum(xy * xy, axis=-1))
    out = (det_uv * cos2 * cos2).reshape(h, w)
    out.setflags(write=False)
    _solid_angle_cache[key] = out
    while len(_solid_angle_cache) > _CACHE_SIZE:
        _solid_angle_cache.popitem(last=False)
    return out


def pixel_etendue_m2sr(
    camera: Camera, image_size: tuple[int, int] | None = None
) -> NDArray[np.float64]:
    """Étendue ``G`` of every pixel (see the module docstring), m²·sr.

    Returns
    -------
    (H, W) float64 (a new array; the solid-angle map behind it is cached per camera).
    """
    w, h = image_size or camera.image_size
    area_m2 = math.pi * (pupil_radius_mm(camera) * 1e-3) ** 2
    return area_m2 * _pixel_solid_angle_cos(camera, int(w), int(h))


def radiance_to_photons(
    image: ArrayLike,
    camera: Camera,
    wavelength_nm: float,
    exposure_s: float | None = None,
) -> NDArray[np.float32]:
    """Mean photons per pixel from a rendered radiance image.

    Parameters
    ----------
    image : (H, W) float — Mitsuba film values, radiance in W·m⁻²·sr⁻¹ (mean over the
        pixel footprint). Negative values (none in practice) are clipped to 0.
    camera : the scene camera (pupil, intrinsics, pixel pitch).
    wavelength_nm : wavelength of the light, nm (:data:`WHITE_WAVELENGTH_NM` for white).
    exposure_s : exposure, s (default ``camera.exposure_s``).

    Returns
    -------
    (H, W) float32 — mean photons per pixel during the exposure (noise-free).
    """
    L = np.asarray(image, dtype=np.float64)
    if L.ndim == 3:
        L = L.mean(axis=-1)
    t = camera.exposure_s if exposure_s is None else float(exposure_s)
    G = pixel_etendue_m2sr(camera, (L.shape[1], L.shape[0]))
    G *= t / photon_energy_j(wavelength_nm)
    G *= np.maximum(L, 0.0)
    return G.astype(np.float32)


def photons_to_radiance(
    photons: float, camera: Camera, wavelength_nm: float, exposure_s: float | None = None
) -> float:
    """The radiance (W·m⁻²·sr⁻¹) that gives ``photons`` at the image centre (a sizing aid)."""
    t = camera.exposure_s if exposure_s is None else float(exposure_s)
    area_m2 = math.pi * (pupil_radius_mm(camera) * 1e-3) ** 2
    G0 = area_m2 / (camera.fx_px * camera.fy_px)
    return float(photons * photon_energy_j(wavelength_nm) / (G0 * t))
