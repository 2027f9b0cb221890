"""The analytic truth of a stripe frame (:mod:`boresim.render.stripe`): the optics of one
probe station and the sheet's centreline on the exact surface, per image column.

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
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from boresim import optics as P
from boresim.camera import CameraModel
from boresim.geom import Plane
from boresim.render.bore_surface import depth_levels, nominal_radius_mm, surface_radius_mm
from boresim.render.common import RenderError
from boresim.scene import Laser, Probe, RifledBore, Scene
from boresim.transforms import Array, apply

log = logging.getLogger(__name__)

#: Angular samples of the truth curve per image column (before refinement by bisection).
CURVE_SAMPLES_PER_COLUMN = 4
#: Offset (mm) of shadow rays from the surface.
SHADOW_EPS_MM = 0.02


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


def view_window(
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

    out: list[tuple[Curve, float]] = [(level_curve(lv), lv) for lv in depth_levels(part)]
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
    _, th_range = view_window(probe, model, optics.T_bore_probe, R)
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
