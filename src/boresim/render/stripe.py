"""Laser-stripe frames of the mirror probe (``kind = "stripe"``): one per probe station.

The wall is rendered from the *virtual* camera (the camera reflected across the camera
mirror), lit only by the *virtual* laser (the laser reflected across the laser mirror), a
Mitsuba ``projector`` whose texture is the light sheet (docs/rendering.md: mirrors are unfolded
by the method of images; the laser is the only emitter). See docs/rendering.md, "Stripe
frames", and :mod:`boresim.render.probe` for the frames.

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

Surface
-------
The part is rendered as an exact heightfield mesh of the analytic bore surface
(:func:`bore_mesh`, built from :mod:`boresim.geometry.analytic`) cropped to what the camera
sees, with feature edges on grid lines (radial step walls are exact) and a chord error
bounded by :func:`builtin_mesh_tolerance_mm`; a ``geometry`` with ``meshes["part"]`` (bore frame)
may be given instead. The wall is diffuse (``albedo``).

Truth (docs/rendering.md, analytic, never from the render): per image column ``u`` the point
where the exact sheet plane meets the exact surface ``r = R + depth(z, θ)`` and projects to
column ``u`` (``stripe_px``), NaN where the point lies outside the mirror apertures, outside
the fan, outside the image or in shadow (shadows are tested against the rendered mesh).
Defects of a rifled bore (pits, scratches, cracks) are in the truth when the rendered mesh
has them (the CAD mesh, ``meta["truth_defects"]``): inside a defect's footprint the
centreline lies on the defect's floor. The built-in mesh has no defects, and nor has the
truth that goes with it.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from boresim import optics as P
from boresim.camera import CameraModel
from boresim.geom import Plane, clip_halfspace
from boresim.render import profile
from boresim.render.camera import render_pixels
from boresim.render.common import RenderError
from boresim.render.frames import FrameSpec, RenderedFrame
from boresim.scene import CalibrationCylinder, Laser, Probe, RifledBore, Scene
from boresim.transforms import Array, apply, apply_dir

log = logging.getLogger(__name__)

KIND = "stripe"

#: Texels per σ of the sheet profile in the laser texture (bilinear filtering).
TEXELS_PER_SIGMA = 3.0
#: Largest laser texture side, texels.
MAX_TEXTURE = 16384
#: Angular samples of the truth curve per image column (before refinement by bisection).
CURVE_SAMPLES_PER_COLUMN = 4
#: Largest stripe shift (px) the built-in mesh's chord sag may cause (see
#: :func:`builtin_mesh_tolerance_mm`).
MESH_SAG_PX = 0.005
#: Offset (mm) of shadow rays from the surface.
SHADOW_EPS_MM = 0.02
#: Second render pass over the stripe band (docs/rendering.md, "Speed"): samples per
#: pixel, sampler, the fraction of the first pass's peak that marks a band pixel, and the
#: dilation (px) of the band.
BAND_SPP = 64
BAND_SAMPLER = "ldsampler"
BAND_THRESHOLD = 1e-3
BAND_HALF_WIDTH_PX = 3


# --------------------------------------------------------------------------- surface


def nominal_radius_mm(part: CalibrationCylinder | RifledBore) -> float:
    """Nominal bore radius R (lands of a rifled bore), mm."""
    return float(part.bore_radius_mm)


def _cyl_features(part: CalibrationCylinder) -> list[dict[str, Any]]:
    from boresim.geometry.analytic import section_features

    out = []
    for i in range(len(part.sections)):
        out += [f for f in section_features(part, i) if f["depth_mm"] > 0]
    return out


def surface_radius_mm(
    part: CalibrationCylinder | RifledBore, z_mm: Any, theta_rad: Any
) -> NDArray[np.float64]:
    """Exact wall radius (mm) at bore-frame (z, θ): ``R + depth(z, θ)`` (wear included).

    Features are half-open ``[z0, z1) × [θ0, θ1)`` (see :mod:`boresim.geometry.analytic`).
    """
    z = np.asarray(z_mm, dtype=np.float64)
    th = np.asarray(theta_rad, dtype=np.float64)
    if isinstance(part, RifledBore):
        from boresim.geometry.analytic import rifled_surface_radius_mm

        return np.asarray(rifled_surface_radius_mm(part, z, th), dtype=np.float64)
    R = part.bore_radius_mm
    depth = np.zeros(np.broadcast(z, th).shape)
    for f in _cyl_features(part):
        z0, z1 = f["z_mm"]
        t0, t1 = f["theta_rad"]
        inside = (z >= z0) & (z < z1)
        if t1 - t0 < 2 * math.pi - 1e-12:
            inside &= np.mod(th - t0, 2 * math.pi) < (t1 - t0)
        depth = np.where(inside, np.maximum(depth, f["depth_mm"]), depth)
    return np.asarray(R + depth)


def _depth_levels(part: CalibrationCylinder | RifledBore) -> list[float]:
    if isinstance(part, RifledBore):
        return [0.0, float(part.groove_depth_mm)]
    return sorted({0.0, *(float(f["depth_mm"]) for f in _cyl_features(part))})


def _twist_rate(part: CalibrationCylinder | RifledBore) -> float:
    if isinstance(part, RifledBore):
        from boresim.geometry.analytic import twist_rate_rad_per_mm

        return float(twist_rate_rad_per_mm(part))
    return 0.0


def _breakpoints(
    part: CalibrationCylinder | RifledBore,
    z_range: tuple[float, float],
    u_range: tuple[float, float],
) -> tuple[list[float], list[float]]:
    """Feature edges: axial positions and helical azimuths ``u = θ − rate·z``."""
    zs: list[float] = [0.0, float(part.length_mm)]
    us: list[float] = []
    if isinstance(part, RifledBore):
        from boresim.geometry.analytic import groove_centres_rad

        half = 0.5 * part.groove_width_mm / part.bore_radius_mm
        for c in groove_centres_rad(part, 0.0):
            us += [c - half, c + half]
        if part.wear is not None:
            zs += list(part.wear.z_mm)
    else:
        for f in _cyl_features(part):
            zs += list(f["z_mm"])
            t0, t1 = f["theta_rad"]
            if t1 - t0 < 2 * math.pi - 1e-12:
                us += [t0, t1]
    zb = [z for z in zs if z_range[0] < z < z_range[1]]
    ub = []
    two_pi = 2 * math.pi
    for u in us:
        k0 = math.floor((u_range[0] - u) / two_pi)
        for k in range(k0, k0 + 3):
            v = u + k * two_pi
            if u_range[0] < v < u_range[1]:
                ub.append(v)
    return sorted(set(zb)), sorted(set(ub))


def _grid(lo: float, hi: float, step: float, breaks: list[float]) -> tuple[Array, Array]:
    """Grid values and side offsets (−1/0/+1): each break appears twice (left, right)."""
    n = max(2, math.ceil((hi - lo) / step) + 1)
    base = np.linspace(lo, hi, n)
    vals = np.concatenate([base, breaks, breaks])
    side = np.concatenate([np.zeros(n), -np.ones(len(breaks)), np.ones(len(breaks))])
    order = np.lexsort((side, vals))
    return vals[order], side[order]


def bore_mesh(
    part: CalibrationCylinder | RifledBore,
    z_range: tuple[float, float],
    theta_range: tuple[float, float],
    tolerance_mm: float = 0.002,
    dz_mm: float = 0.5,
) -> tuple[Array, NDArray[np.int64]]:
    """Heightfield triangle mesh of the exact bore wall over a (z, θ) window, bore frame.

    Grid lines run along z and along helices ``u = θ − rate·z`` (``rate`` = 0 for the
    calibration cylinder); every feature edge is a doubled grid line, so step and groove
    walls are exact radial faces. The θ spacing keeps the chord error below
    ``tolerance_mm``.

    Returns
    -------
    V : (N, 3) float64 — vertices, bore frame, mm.
    F : (M, 3) int64 — triangles.
    """
    R = nominal_radius_mm(part)
    rate = _twist_rate(part)
    z0, z1 = max(z_range[0], 0.0), min(z_range[1], float(part.length_mm))
    if z1 <= z0:
        raise RenderError(f"the camera sees no part of the bore (z {z_range} mm)")
    u0 = theta_range[0] - rate * (z0 if rate > 0 else z1)
    u1 = theta_range[1] - rate * (z1 if rate > 0 else z0)
    zb, ub = _breakpoints(part, (z0, z1), (u0, u1))
    dth = math.sqrt(8.0 * tolerance_mm / (R + 5.0))
    zg, zs = _grid(z0, z1, dz_mm if rate != 0.0 or isinstance(part, RifledBore) else 5.0, zb)
    ug, us = _grid(u0, u1, dth, ub)
    eps = 1e-9
    Z = (zg + zs * eps)[:, None]
    U = (ug + us * eps)[None, :]
    TH = U + rate * Z
    r = surface_radius_mm(part, np.broadcast_to(Z, TH.shape), TH)
    th_v = ug[None, :] + rate * zg[:, None]
    V = np.stack(
        [r * np.cos(th_v), r * np.sin(th_v), np.broadcast_to(zg[:, None], r.shape)], axis=-1
    ).reshape(-1, 3)
    nz, nu = r.shape
    idx = np.arange(nz * nu).reshape(nz, nu)
    a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    c, d = idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    F = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])
    e1 = V[F[:, 1]] - V[F[:, 0]]
    e2 = V[F[:, 2]] - V[F[:, 0]]
    area = np.linalg.norm(np.cross(e1, e2), axis=1)
    F = F[area > 1e-12]
    return V, F.astype(np.int64)


# --------------------------------------------------------------------------- optics


@dataclass(frozen=True)
class StationOptics:
    """Everything about one probe station that both the render and the truth use."""

    T_bore_probe: Array
    T_bore_cam_v: Array
    T_bore_laser_v: Array
    working_distance_mm: float
    planes_bore: list[Plane]
    planes_probe: list[Plane]


def station_optics(probe: Probe, laser: Laser, part: Any, T_bore_probe: Array) -> StationOptics:
    D = P.working_distance_mm(probe, nominal_radius_mm(part))
    planes_probe = P.sheet_planes_probe(probe, laser, D)
    return StationOptics(
        T_bore_probe=T_bore_probe,
        T_bore_cam_v=T_bore_probe @ P.T_probe_cam_virtual(probe),
        T_bore_laser_v=T_bore_probe @ P.T_probe_laser_virtual(probe),
        working_distance_mm=D,
        planes_bore=[pl.transformed(T_bore_probe) for pl in planes_probe],
        planes_probe=planes_probe,
    )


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


# --------------------------------------------------------------------------- truth


def _view_window(
    probe: Probe, model: CameraModel, T_bore_probe: Array, R: float
) -> tuple[tuple[float, float], tuple[float, float]]:
    """(z, θ) window of the wall seen through the camera mirror (border pixels), padded."""
    w, h = model.image_size
    k = 64
    uu = np.concatenate(
        [np.linspace(0, w - 1, k), np.full(k, w - 1.0), np.linspace(0, w - 1, k), np.zeros(k)]
    )
    vv = np.concatenate(
        [np.zeros(k), np.linspace(0, h - 1, k), np.full(k, h - 1.0), np.linspace(0, h - 1, k)]
    )
    q = np.stack([uu, vv], 1)
    pts, _ = P.wall_hits_unfolded(probe, model, q, T_bore_probe, R)
    pts = pts[np.isfinite(pts).all(1)]
    if len(pts) == 0:
        raise RenderError("no camera ray reaches the bore wall through the camera mirror")
    th = np.unwrap(np.arctan2(pts[:, 1], pts[:, 0]))
    zr = (float(pts[:, 2].min()) - 10.0, float(pts[:, 2].max()) + 10.0)
    pad = 15.0 / R
    return zr, (float(th.min()) - pad, float(th.max()) + pad)


def _curve_points(
    part: Any, plane: Plane, theta: Array, level: float, R: float
) -> tuple[Array, NDArray[np.bool_]]:
    """Points (bore frame) of the plane ∩ the cylinder of depth ``level`` at azimuths θ, and
    whether the exact surface is at that depth there."""
    n, d = plane.n, plane.d
    if abs(n[2]) < 0.05:
        raise RenderError("the light sheet is nearly perpendicular to the bore axis")
    c = n[0] * np.cos(theta) + n[1] * np.sin(theta)
    r = np.full_like(theta, R + level)
    z = (d - r * c) / n[2]
    wear = isinstance(part, RifledBore) and part.wear is not None
    for _ in range(8 if wear else 1):
        if wear:
            from boresim.geometry.analytic import wear_radius_mm

            r = np.maximum(R + level, wear_radius_mm(part, z))
            z = (d - r * c) / n[2]
    p = np.stack([r * np.cos(theta), r * np.sin(theta), z], -1)
    ok = np.abs(surface_radius_mm(part, z, theta) - r) < 1e-7
    ok &= (z >= 0) & (z <= part.length_mm)
    return p, ok


Curve = Callable[[Array], tuple[Array, NDArray[np.bool_]]]


def _surface_curves(part: Any, plane: Plane, R: float, defects: bool) -> list[tuple[Curve, float]]:
    """The sheet's curves on every surface of the part, with their depth below R.

    Each curve maps azimuths θ to points of the sheet on one cylinder and whether the exact
    surface is there: one per depth level and, with ``defects``, one per defect floor (the
    wall inside a defect's footprint is cut away down to its floor).
    """
    cuts = list(part.defects) if defects and isinstance(part, RifledBore) else []
    if cuts:
        from boresim.geometry.analytic import defect_floor_radius_mm, in_defect_footprint

    def level_curve(level: float) -> Curve:
        def curve(th: Array) -> tuple[Array, NDArray[np.bool_]]:
            p, ok = _curve_points(part, plane, th, level, R)
            for d in cuts:
                r = np.hypot(p[:, 0], p[:, 1])
                ok &= ~(in_defect_footprint(d, p) & (r < defect_floor_radius_mm(part, d)))
            return p, ok

        return curve

    def floor_curve(defect: Any, r_floor: float) -> Curve:
        def curve(th: Array) -> tuple[Array, NDArray[np.bool_]]:
            p = _cylinder_points(plane, th, r_floor)
            ok = in_defect_footprint(defect, p) & (p[:, 2] >= 0) & (p[:, 2] <= part.length_mm)
            ok &= surface_radius_mm(part, p[:, 2], th) < r_floor
            return p, ok

        return curve

    out: list[tuple[Curve, float]] = [(level_curve(lv), lv) for lv in _depth_levels(part)]
    for d in cuts:
        rf = defect_floor_radius_mm(part, d)
        out.append((floor_curve(d, rf), rf - R))
    return out


def _cylinder_points(plane: Plane, theta: Array, r: float) -> Array:
    """Points (bore frame) of the plane ∩ the cylinder of radius ``r`` at azimuths θ."""
    n, d = plane.n, plane.d
    z = (d - r * (n[0] * np.cos(theta) + n[1] * np.sin(theta))) / n[2]
    return np.stack([r * np.cos(theta), r * np.sin(theta), z], -1)


def _occluded(mesh: Any, p: Array, targets: Array) -> NDArray[np.bool_]:
    """(N,) bool: the segment p → target hits the mesh (bore frame)."""
    if mesh is None or len(p) == 0:
        return np.zeros(len(p), dtype=bool)
    d = targets - p
    L = np.linalg.norm(d, axis=1)
    d = d / L[:, None]
    o = p + SHADOW_EPS_MM * d
    _, idx_ray, loc = mesh.ray.intersects_id(o, d, multiple_hits=False, return_locations=True)
    out = np.zeros(len(p), dtype=bool)
    if len(idx_ray):
        dist = np.linalg.norm(loc - o[idx_ray], axis=1)
        out[idx_ray[dist < L[idx_ray] - 2 * SHADOW_EPS_MM]] = True
    return out


def stripe_truth(
    scene: Scene,
    optics: StationOptics,
    mesh: Any = None,
    defects: bool = False,
) -> dict[str, NDArray[Any]]:
    """Analytic stripe centreline per image column (see the module docstring).

    ``defects``: the surface has the rifled bore's defects cut into it (the CAD mesh has,
    the built-in mesh has not), so the centreline drops to each defect's floor.

    Returns
    -------
    dict with
        ``stripe_px`` : (S, W, 2) float64 — (u, v) pixel of sheet S's line in column u
        (u integer), NaN v where there is none; (0, 0) = centre of the top-left pixel.
        ``position_cam_mm`` : (S, W, 3) float64 — the points in the (virtual) camera frame.
        ``position_bore_mm`` : (S, W, 3) float64 — the same in the bore frame.
        ``depth_mm`` : (S, W) float64 — the depth level of the surface at the point.
        ``planes_cam`` : (S, 4) float64 — sheet planes ``[n, d]``, n·p = d, camera frame.
        ``planes_bore`` : (S, 4) float64 — the same in the bore frame.
    """
    assert scene.part is not None and scene.probe is not None and scene.laser is not None
    part, probe, laser = scene.part, scene.probe, scene.laser
    model = scene.camera.model()
    w, h = model.image_size
    R = nominal_radius_mm(part)
    _, th_range = _view_window(probe, model, optics.T_bore_probe, R)
    n_th = CURVE_SAMPLES_PER_COLUMN * w
    theta = np.linspace(th_range[0], th_range[1], n_th)
    Tb = optics.T_bore_probe
    Tpb = P.invert_any(Tb)
    T_cam_bore = P.invert_any(optics.T_bore_cam_v)
    S = len(optics.planes_bore)
    stripe = np.full((S, w, 2), np.nan)
    stripe[..., 0] = np.arange(w)[None, :]
    pos_cam = np.full((S, w, 3), np.nan)
    pos_bore = np.full((S, w, 3), np.nan)
    depth = np.full((S, w), np.nan)
    cm, lm = P.camera_mirror(probe), P.laser_mirror(probe)

    def valid(p_b: Array, ok: NDArray[np.bool_]) -> tuple[Array, NDArray[np.bool_]]:
        p_pr = apply(Tpb, p_b)
        ok = ok & P.camera_direction_ok(probe, p_pr) & P.laser_direction_ok(probe, laser, p_pr)
        q = model.project(apply(T_cam_bore, p_b))
        ok &= np.isfinite(q).all(1) & (q[:, 1] >= -0.5) & (q[:, 1] <= h - 0.5)
        return q, ok

    for s, plane in enumerate(optics.planes_bore):
        for curve, level in _surface_curves(part, plane, R, defects):
            p_b, ok = curve(theta)
            q, ok = valid(p_b, ok)
            u = q[:, 0]
            # column crossings between consecutive valid samples
            k = np.nonzero(ok[:-1] & ok[1:])[0]
            if len(k) == 0:
                continue
            ua, ub = u[k], u[k + 1]
            lo, hi = np.minimum(ua, ub), np.maximum(ua, ub)
            cols = [np.arange(math.ceil(a), math.floor(b) + 1) for a, b in zip(lo, hi, strict=True)]
            seg = np.repeat(k, [len(c) for c in cols])
            if len(seg) == 0:
                continue
            col = np.concatenate(cols)
            keep = (col >= 0) & (col < w)
            seg, col = seg[keep], col[keep]
            ta, tb = theta[seg].copy(), theta[seg + 1].copy()
            inc = u[seg + 1] > u[seg]
            for _ in range(50):  # bisection on θ: u(θ) = col
                tm = 0.5 * (ta + tb)
                pm, _ = curve(tm)
                um = model.project(apply(T_cam_bore, pm))[:, 0]
                below = (um < col) == inc
                ta = np.where(below, tm, ta)
                tb = np.where(below, tb, tm)
            tm = 0.5 * (ta + tb)
            pm, okm = curve(tm)
            qm, okm = valid(pm, okm)
            for j in np.nonzero(okm)[0]:
                c = int(col[j])
                if np.isfinite(stripe[s, c, 1]):
                    log.debug("column %d: sheet %d crosses the surface twice", c, s)
                    continue
                stripe[s, c, 1] = qm[j, 1]
                pos_bore[s, c] = pm[j]
                depth[s, c] = level
        # shadows: the segments to the camera and laser mirrors must be free
        good = np.isfinite(stripe[s, :, 1])
        if mesh is not None and np.any(good):
            p_b = pos_bore[s, good]
            tgt_c = _mirror_crossing(optics.T_bore_cam_v[:3, 3], p_b, cm, Tb)
            tgt_l = _mirror_crossing(optics.T_bore_laser_v[:3, 3], p_b, lm, Tb)
            shadow = _occluded(mesh, p_b, tgt_c) | _occluded(mesh, p_b, tgt_l)
            idx = np.nonzero(good)[0][shadow]
            stripe[s, idx, 1] = np.nan
            pos_bore[s, idx] = np.nan
            depth[s, idx] = np.nan
        pos_cam[s] = apply(T_cam_bore, pos_bore[s])
    planes_cam = np.array([pl.transformed(T_cam_bore).as_list() for pl in optics.planes_bore])
    planes_bore = np.array([pl.as_list() for pl in optics.planes_bore])
    return {
        "stripe_px": stripe,
        "position_cam_mm": pos_cam,
        "position_bore_mm": pos_bore,
        "depth_mm": depth,
        "planes_cam": planes_cam,
        "planes_bore": planes_bore,
    }


def _mirror_crossing(o_virtual_b: Array, p_b: Array, mirror: P.MirrorGeom, Tb: Array) -> Array:
    """Where the segment from ``p`` (bore) to a virtual device crosses the mirror plane."""
    n = Tb[:3, :3] @ mirror.normal
    c = apply(Tb, mirror.point[None])[0]
    d = o_virtual_b[None, :] - p_b
    t = ((c - p_b) @ n) / (d @ n)
    return np.asarray(p_b + t[:, None] * d)


# --------------------------------------------------------------------------- source


#: camera-mirror coverage maps kept per (probe, camera): they do not change between frames.
_coverage_cache: dict[tuple[Any, ...], Any] = {}


def camera_coverage(probe: Probe, camera: Any) -> NDArray[np.float32]:
    """:func:`boresim.render.probe.camera_aperture_coverage`, cached per probe and camera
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


def builtin_mesh_tolerance_mm(scene: Scene) -> float:
    """Chord error of the built-in wall mesh: ``scene.mesh.tolerance_mm``, or less where the
    camera would see the chords' sag.

    A chord sags towards the axis by up to the tolerance, on average by 2/3 of it, and a
    radial offset δ moves the stripe along the axis by δ·tan 45° (DESIGN geometry): at the
    seed-1 magnification (25 px/mm) a 0.002 mm tolerance biased the stripe by +0.028 px
    against the exact-surface truth. The mesh is kept to :data:`MESH_SAG_PX` of stripe
    shift at the camera's magnification on the wall.
    """
    assert scene.part is not None and scene.probe is not None
    R = nominal_radius_mm(scene.part)
    px_per_mm = max(scene.camera.fx_px, scene.camera.fy_px) / (scene.probe.camera_mirror.z_mm + R)
    return float(min(scene.mesh.tolerance_mm, MESH_SAG_PX / px_per_mm))


def _check_probe_in_bore(part: Any, probe: Probe, Tb: Array) -> None:
    pts = {
        "camera": np.zeros(3),
        "camera mirror": P.camera_mirror(probe).point,
        "laser mirror": P.laser_mirror(probe).point,
        "laser": P.T_probe_laser(probe)[:3, 3],
    }
    R = nominal_radius_mm(part)
    for name, p in pts.items():
        pb = apply(Tb, p[None])[0]
        if math.hypot(pb[0], pb[1]) >= R:
            raise RenderError(
                f"the probe's {name} at r = {math.hypot(pb[0], pb[1]):.3f} mm is not inside "
                f"the bore (R = {R} mm)"
            )


@dataclass
class StripeSource:
    """Frame source of laser-stripe images: one frame per ``trajectory.probe_stations()``.

    Parameters
    ----------
    geometry : optional ``boresim.geometry.Geometry`` whose ``meshes["part"]`` (trimesh,
        bore frame) is rendered instead of the built-in heightfield mesh.
    albedo : diffuse reflectance of the wall.
    band_spp : samples per pixel of the second pass over the stripe band (pixels of the
        first pass above :data:`BAND_THRESHOLD` of its peak, and rows within
        :data:`BAND_HALF_WIDTH_PX` of the truth centreline, dilated by that much); the rest
        of the image (indirect light only) keeps ``spp``. None or ≤ ``spp``: one pass.
    max_depth : path depth (2 = direct light only); None: ``scene.render.max_depth``.
    mesh_tolerance_mm : chord error of the built-in mesh; None:
        :func:`builtin_mesh_tolerance_mm`.
    """

    geometry: Any = None
    albedo: float = 0.5
    max_depth: int | None = None
    mesh_tolerance_mm: float | None = None
    band_spp: int | None = BAND_SPP
    kind: str = field(default=KIND, init=False)

    @staticmethod
    def band_mask(
        radiance: NDArray[np.float64], stripe_px: NDArray[np.float64], coverage: Any
    ) -> NDArray[np.bool_]:
        """(H, W) bool: the pixels of the second pass (see ``band_spp``)."""
        h, w = radiance.shape
        peak = float(radiance.max())
        band = radiance > BAND_THRESHOLD * peak if peak > 0 else np.zeros((h, w), dtype=bool)
        v = stripe_px[..., 1].ravel()
        u = stripe_px[..., 0].ravel()
        ok = np.isfinite(v)
        if ok.any():
            band[np.clip(np.rint(v[ok]).astype(np.int64), 0, h - 1), u[ok].astype(np.int64)] = True
        k = BAND_HALF_WIDTH_PX
        pad = np.pad(band, k)
        grown = np.zeros_like(band)
        for dy in range(2 * k + 1):
            for dx in range(2 * k + 1):
                grown |= pad[dy : dy + h, dx : dx + w]
        return grown & (np.asarray(coverage) > 0)

    def _check(self, scene: Scene) -> tuple[Any, Probe, Laser]:
        missing = [n for n in ("part", "probe", "laser") if getattr(scene, n) is None]
        if missing:
            raise RenderError(f"stripe frames need scene.{', scene.'.join(missing)}")
        assert scene.part is not None and scene.probe is not None and scene.laser is not None
        return scene.part, scene.probe, scene.laser

    def specs(self, scene: Scene) -> list[FrameSpec]:
        part, probe, _ = self._check(scene)
        out = []
        for i, st in enumerate(scene.trajectory.probe_stations()):
            _check_probe_in_bore(part, probe, P.T_bore_probe(st.actual()))
            out.append(FrameSpec(id=f"{KIND}-{i:04d}", kind=KIND, params={"station": i}))
        if not out:
            raise RenderError("stripe frames need probe stations (trajectory.probe_poses/scan)")
        return out

    @property
    def has_cad_mesh(self) -> bool:
        """Whether frames render the given geometry's part mesh (defects included)."""
        return self.geometry is not None and "part" in getattr(self.geometry, "meshes", {})

    def part_mesh(self, scene: Scene, T_bore_probe: Array) -> Any:
        """The part mesh (trimesh, bore frame) for one station."""
        import trimesh

        if self.has_cad_mesh:
            return self.geometry.meshes["part"]
        assert scene.part is not None and scene.probe is not None
        R = nominal_radius_mm(scene.part)
        zr, tr = _view_window(scene.probe, scene.camera.model(), T_bore_probe, R)
        tol = self.mesh_tolerance_mm or builtin_mesh_tolerance_mm(scene)
        V, F = bore_mesh(scene.part, zr, tr, tol)
        return trimesh.Trimesh(V, F, process=False)

    def render(self, scene: Scene, spec: FrameSpec, variant: str) -> RenderedFrame:
        from boresim.render.radiometry import radiance_to_photons
        from boresim.render.variant import set_variant

        part, probe, laser = self._check(scene)
        station = scene.trajectory.probe_stations()[int(spec.params["station"])].actual()
        Tb = P.T_bore_probe(station)
        _check_probe_in_bore(part, probe, Tb)
        optics = station_optics(probe, laser, part, Tb)
        with profile.stage("mesh"):
            mesh = self.part_mesh(scene, Tb)
        with profile.stage("truth"):
            truth = stripe_truth(scene, optics, mesh, defects=self.has_cad_mesh)
        n_pts = int(np.isfinite(truth["stripe_px"][..., 1]).sum())
        if n_pts == 0:
            raise RenderError(
                f"{spec.id}: the laser sheet meets the wall nowhere the camera sees "
                f"(station z = {station.z_mm} mm)"
            )
        with profile.stage("coverage"):
            coverage = camera_coverage(probe, scene.camera)
        truth["mask"] = coverage > 0.5
        spp = int(spec.params.get("spp", scene.render.spp))
        exposure_s = float(spec.params.get("exposure_s", scene.camera.exposure_s))
        mi = set_variant(variant)
        with profile.stage("texture"):
            tex = laser_texture(probe, laser, optics.working_distance_mm)
        with profile.stage("scene_dict"):
            d = self.scene_dict(scene, spec, mi, optics, mesh, tex, spp)
        with profile.stage("load_dict"):
            mscene = mi.load_dict(d)
        with profile.stage("kernel"):
            radiance = np.array(mi.render(mscene, spp=spp), dtype=np.float64)
        if radiance.ndim == 3:
            radiance = radiance.mean(axis=-1)
        band_spp = int(self.band_spp or 0)
        n_band = 0
        if band_spp > spp:
            with profile.stage("second_pass_mask"):
                band = self.band_mask(radiance, truth["stripe_px"], coverage)
            n_band = int(band.sum())
            if n_band:
                with profile.stage("second_pass"):
                    radiance[band] = render_pixels(
                        mi,
                        mscene,
                        scene.camera,
                        optics.T_bore_cam_v,
                        band,
                        band_spp,
                        seed=int(spec.params.get("render_seed", scene.seed)),
                        sampler=BAND_SAMPLER,
                    )
        radiance *= coverage * probe.camera_mirror.reflectance
        photons = radiance_to_photons(radiance, scene.camera, laser.wavelength_nm, exposure_s)
        meta = {
            "kind": KIND,
            "station": int(spec.params["station"]),
            "probe_pose": station.model_dump(mode="json"),
            **P.meta_block(probe, Tb),
            "laser": {
                "planes_cam": truth["planes_cam"].tolist(),
                "planes_bore": truth["planes_bore"].tolist(),
                "plane_convention": "n·p = d, n unit, mm; camera frame = virtual camera",
                "working_distance_mm": optics.working_distance_mm,
                "n_sheets": laser.n_sheets,
                "power_mw": laser.power_mw,
                "wavelength_nm": laser.wavelength_nm,
                "texture_size": [int(tex.data.shape[1]), int(tex.data.shape[0])],
            },
            "exposure_s": exposure_s,
            "spp": spp,
            "band_spp": band_spp if n_band else None,
            "band_pixels": n_band,
            "stripe_points": n_pts,
            "truth_defects": self.has_cad_mesh,
        }
        return RenderedFrame(photons=photons.astype(np.float32), truth=truth, meta=meta)

    def scene_dict(
        self,
        scene: Scene,
        spec: FrameSpec,
        mi: Any,
        optics: StationOptics,
        mesh: Any,
        tex: LaserTexture,
        spp: int,
    ) -> dict[str, Any]:
        """The unfolded Mitsuba scene of one frame (world = bore frame, mm)."""
        from boresim.render.camera import sensor_dict
        from boresim.render.common import diffuse, mitsuba_mesh, sampler_for

        assert scene.probe is not None
        Tb = optics.T_bore_probe
        # Geometry behind a mirror can be seen/lit only through the virtual part of a ray
        # (method of images): clip the mesh to the half-space in front of both mirrors.
        # Triangles the planes cross are cut, not dropped: a CAD tessellation has triangles
        # as long as the part, and dropping those removed whole strips of the lit wall.
        V = np.asarray(mesh.vertices, np.float64)
        F = np.asarray(mesh.faces, np.int64)
        for m in (P.camera_mirror(scene.probe), P.laser_mirror(scene.probe)):
            V, F = clip_halfspace(V, F, Tb[:3, :3] @ m.normal, apply(Tb, m.point[None])[0])
        flip = np.diag([-1.0, -1.0, 1.0, 1.0])
        bitmap = mi.Bitmap(np.ascontiguousarray(tex.data[..., None]))
        max_depth = self.max_depth if self.max_depth is not None else scene.render.max_depth
        return {
            "type": "scene",
            "integrator": {"type": "path", "max_depth": int(max_depth), "hide_emitters": True},
            "sensor": sensor_dict(
                scene.camera,
                optics.T_bore_cam_v,
                spp,
                seed=int(spec.params.get("render_seed", scene.seed)),
                sampler=sampler_for(spp),
            ),
            "laser": {
                "type": "projector",
                "fov": tex.fov_deg,
                "fov_axis": "x",
                "scale": float(tex.scale),
                "to_world": mi.ScalarTransform4f((optics.T_bore_laser_v @ flip).tolist()),
                "irradiance": {
                    "type": "bitmap",
                    "bitmap": bitmap,
                    "raw": True,
                    "filter_type": "bilinear",
                },
            },
            "part": mitsuba_mesh(mi, "part", V, F, diffuse(self.albedo)),
        }


def benchmark_scene() -> Scene:
    """The default full-size stripe scene (1392×1040, calibration cylinder, smooth region)."""
    from boresim.scene import ProbePose, Trajectory

    return Scene(
        name="bench-stripe",
        part=CalibrationCylinder(),
        probe=Probe(),
        laser=Laser(),
        trajectory=Trajectory(probe_poses=[ProbePose(z_mm=50.0)]),
    )


def render_benchmark_frame(
    variant: str | None = None, spp: int = 16, scene: Scene | None = None
) -> RenderedFrame:
    """Render one full-size (1392×1040) stripe frame (for ``benchmarks/bench_render.py``)."""
    from boresim.render.variant import choose_variant

    scene = scene or benchmark_scene()
    v = variant or choose_variant(scene.render.variant)
    spec = StripeSource().specs(scene)[0]
    spec.params["spp"] = spp
    return StripeSource().render(scene, spec, v)
