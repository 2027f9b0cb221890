"""The bore wall the stripe frames render (:mod:`boresim.render.stripe`): its exact radius
and the heightfield mesh of it.

Surface
-------
The part is rendered as an exact heightfield mesh of the analytic bore surface
(:func:`bore_mesh`, built from :mod:`boresim.geometry.analytic`) cropped to what the camera
sees, with feature edges on grid lines (radial step walls are exact) and a chord error
bounded by :func:`builtin_mesh_tolerance_mm`; a ``geometry`` with ``meshes["part"]`` (bore frame)
may be given instead. The wall is diffuse (``albedo``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from boresim.render.common import RenderError
from boresim.scene import CalibrationCylinder, RifledBore, Scene
from boresim.transforms import Array

#: Largest stripe shift (px) the built-in mesh's chord sag may cause (see
#: :func:`builtin_mesh_tolerance_mm`).
MESH_SAG_PX = 0.005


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


def depth_levels(part: CalibrationCylinder | RifledBore) -> list[float]:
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


def builtin_mesh_tolerance_mm(scene: Scene) -> float:
    """Chord error of the built-in wall mesh: ``scene.mesh.tolerance_mm``, or less where the
    camera would see the chords' sag.

    A chord sags towards the axis by up to the tolerance, on average by 2/3 of it, and a
    radial offset δ moves the stripe along the axis by δ·tan 45° (DESIGN geometry): at the
    Shao 2018 magnification (25 px/mm) a 0.002 mm tolerance biased the stripe by +0.028 px
    against the exact-surface truth. The mesh is kept to :data:`MESH_SAG_PX` of stripe
    shift at the camera's magnification on the wall.
    """
    assert scene.part is not None and scene.probe is not None
    R = nominal_radius_mm(scene.part)
    px_per_mm = max(scene.camera.fx_px, scene.camera.fy_px) / (scene.probe.camera_mirror.z_mm + R)
    return float(min(scene.mesh.tolerance_mm, MESH_SAG_PX / px_per_mm))
