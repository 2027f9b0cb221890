"""The mirror probe's light for rendering, shared by the stripe frames
(:mod:`boresim.render.stripe`) and the light-plane frames (:mod:`boresim.render.steptarget`):
the laser sheet as a Mitsuba ``projector`` emitter with its texture, and the camera-mirror
coverage map, both cached per scan (they do not change between stations).

Light sheet model
-----------------
- The sheet leaves the laser's pinhole with a Gaussian profile across it: ``thickness_mm``
  is the 1/e² full width (4σ) at the working distance ``D`` (laser → laser mirror → nominal
  wall along the central ray); the angular σ is ``thickness/4/D``. The fan spreads along the
  laser's x axis (probe y) over ``fan_angle_deg`` with power uniform along the line on a
  plane normal to the beam (a Powell-lens line generator).
- A grating (``n_sheets > 1``) is a set of sheets diverging from the same pinhole (a
  diffractive multi-line generator), neighbours ``sheet_spacing_mm`` apart at ``D``.
- ``power_mw`` is the total power of all sheets over the full fan. The laser-mirror aperture
  is baked into the texture (texels whose rays miss the ellipse are dark) and its
  reflectance into the scale; the camera-mirror aperture (pixel coverage) and reflectance
  multiply the rendered radiance. The projector's ``irradiance`` texture ``T`` gives
  ``E = π·scale·T`` (W·m⁻²) on the plane z = 1 of the emitter (measured on mitsuba 3.9.1),
  so ``scale = P·ρ_laser·1e6 / (π·∫∫T dx dy)`` with lengths in mm.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from boresim import optics as P
from boresim.render.common import RenderError
from boresim.scene import Laser, Probe
from boresim.transforms import Array, apply, apply_dir

log = logging.getLogger(__name__)

#: Texels per σ of the sheet profile in the laser texture (bilinear filtering).
TEXELS_PER_SIGMA = 3.0
#: Largest laser texture side, texels.
MAX_TEXTURE = 16384


@dataclass(frozen=True)
class LaserTexture:
    """The sheet texture of the projector emitter (virtual laser, OpenCV-like axes).

    ``data[i, j]`` is the value at normalised ``(x, y) = ((j + ½)·s − X, (i + ½)·s − Y)``;
    ``scale`` in W·m⁻² at z = 1 mm (see the module docstring).
    """

    data: NDArray[np.float32]
    pitch: float
    half_x: float
    half_y: float
    scale: float

    @property
    def fov_deg(self) -> float:
        return math.degrees(2.0 * math.atan(self.half_x))


#: Entries kept by each per-scan cache (coverage maps, laser textures).
_CACHE_SIZE = 4
#: laser textures kept per (probe, laser, working distance): the same for every station.
_texture_cache: dict[tuple[Any, ...], Any] = {}


def _cached(
    cache: dict[tuple[Any, ...], Any], key: tuple[Any, ...], make: Callable[[], Any]
) -> Any:
    """``cache[key]``, made on a miss; the oldest entry goes beyond :data:`_CACHE_SIZE`."""
    hit = cache.get(key)
    if hit is None:
        hit = make()
        if len(cache) >= _CACHE_SIZE:
            cache.pop(next(iter(cache)))
        cache[key] = hit
    return hit


def laser_texture(probe: Probe, laser: Laser, D_mm: float, supersample: int = 2) -> LaserTexture:
    """The sheet texture (:func:`build_laser_texture`), cached: it depends on the probe, the
    laser and the working distance only, not on the station. Callers must not modify it
    (Mitsuba's Bitmap takes only writeable arrays, so it is not flagged read-only)."""
    key = (probe.model_dump_json(), laser.model_dump_json(), float(D_mm), int(supersample))
    tex: LaserTexture = _cached(
        _texture_cache, key, lambda: build_laser_texture(probe, laser, D_mm, supersample)
    )
    return tex


def build_laser_texture(
    probe: Probe, laser: Laser, D_mm: float, supersample: int = 2
) -> LaserTexture:
    """Build the sheet texture: Gaussian profiles across, uniform along, aperture-masked."""
    sigma = laser.thickness_mm / 4.0 / D_mm
    tan_a = np.tan(P.sheet_angles_rad(laser, D_mm))
    m = P.laser_mirror(probe)
    Tl = P.T_probe_laser(probe)
    # x extent: the part of the fan that can reach the mirror ellipse (plus a margin)
    ang = np.linspace(0, 2 * math.pi, 721)
    rim = (
        m.point
        + np.outer(np.cos(ang) * m.half_w_mm, m.axis_w)
        + np.outer(np.sin(ang) * m.half_h_mm, m.axis_h)
    )
    rim_l = apply(P.invert_any(Tl), rim)
    if np.any(rim_l[:, 2] <= 0):
        raise RenderError("the laser mirror is not in front of the laser")
    fan_x = math.tan(math.radians(laser.fan_angle_deg) / 2.0)
    half_x = min(fan_x, 1.02 * float(np.max(np.abs(rim_l[:, 0] / rim_l[:, 2]))))
    half_y = float(np.max(np.abs(tan_a))) + 6.0 * sigma
    s = sigma / TEXELS_PER_SIGMA
    if 2 * half_x / s > MAX_TEXTURE:
        s = 2 * half_x / MAX_TEXTURE
        log.warning(
            "laser texture capped at %d texels: %.2f texels per sigma", MAX_TEXTURE, sigma / s
        )
    W = math.ceil(2 * half_x / s)
    H = max(2, math.ceil(2 * half_y / s))
    half_x, half_y = W * s / 2.0, H * s / 2.0
    y = (np.arange(H) + 0.5) * s - half_y
    prof = np.exp(-0.5 * ((y[:, None] - tan_a[None, :]) / sigma) ** 2).sum(axis=1)
    # aperture: the fraction of each texel's rays that meet the mirror inside the ellipse
    cover = np.zeros((H, W))
    offs = (np.arange(supersample) + 0.5) / supersample - 0.5
    xs = (np.arange(W) + 0.5) * s - half_x
    X, Y = np.meshgrid(xs, y)
    for oy in offs:
        for ox in offs:
            d = np.stack([X + ox * s, Y + oy * s, np.ones_like(X)], -1).reshape(-1, 3)
            o = np.broadcast_to(Tl[:3, 3], d.shape)
            _, _, inside = m.hit(o, apply_dir(Tl, d))
            ok = inside & (np.abs(d[:, 0]) <= fan_x)
            cover += ok.reshape(H, W)
    cover /= supersample**2
    data = (prof[:, None] * cover).astype(np.float32)
    # ∫∫ T dx dy over the whole fan (before the aperture), mm-normalised units
    full = 2.0 * fan_x * laser.n_sheets * math.sqrt(2.0 * math.pi) * sigma
    scale = laser.power_mw * 1e-3 * m.reflectance * 1e6 / (math.pi * full)
    return LaserTexture(data, s, half_x, half_y, scale)


def laser_projector(mi: Any, tex: LaserTexture, T_world_laser: Array) -> dict[str, Any]:
    """The Mitsuba ``projector`` emitter of the sheet texture ``tex`` at the (virtual) laser
    pose ``T_world_laser`` (OpenCV-like axes, turned to Mitsuba's by a flip of x and y)."""
    flip = np.diag([-1.0, -1.0, 1.0, 1.0])
    return {
        "type": "projector",
        "fov": tex.fov_deg,
        "fov_axis": "x",
        "scale": float(tex.scale),
        "to_world": mi.ScalarTransform4f((T_world_laser @ flip).tolist()),
        "irradiance": {
            "type": "bitmap",
            "bitmap": mi.Bitmap(np.ascontiguousarray(tex.data[..., None])),
            "raw": True,
            "filter_type": "bilinear",
        },
    }


#: camera-mirror coverage maps kept per (probe, camera): they do not change between frames.
_coverage_cache: dict[tuple[Any, ...], Any] = {}


def camera_coverage(probe: Probe, camera: Any) -> NDArray[np.float32]:
    """:func:`boresim.optics.camera_aperture_coverage`, cached per probe and camera
    (the same for every station of a scan). Returns a read-only (H, W) float32 array."""
    cam = camera.model_copy(update={"exposure_s": 1.0, "sensor": type(camera.sensor)()})

    def make() -> NDArray[np.float32]:
        cov = P.camera_aperture_coverage(probe, camera.model())
        cov.setflags(write=False)
        return cov

    out: NDArray[np.float32] = _cached(
        _coverage_cache, (probe.model_dump_json(), cam.model_dump_json()), make
    )
    return out
