"""Exact (analytic) geometry of the parts: the ground truth the meshes are scored against.

Pure numpy: nothing here imports cadquery, so the renderer and the measurement code can use
the truth without the CAD stack. Everything is in the bore frame (z along the axis from the
start face, azimuth θ measured from +x towards +y, radians) and in millimetres.

Conventions fixed here (docs/geometry.md):

- Depth is radial from the nominal bore surface of radius ``R``: a floor of depth ``d`` lies
  on the cylinder ``r = R + d`` (annular-sector cuts), so depth is constant across a width.
- Widths and pitches around the circumference are arc lengths on ``R``: ``Δθ = w / R``.
- Sections and steps are numbered from 1 in ids (``s1.step2``, ``s3.groove4``); rifling
  grooves and lands from 0 (``groove0`` is centred at θ = 0 at z = 0).
- A right-hand twist makes θ grow with z: groove ``j`` is centred at
  ``θ_j(z) = 2πj/n + z·tan(α)/R`` (left hand: minus).
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from boresim.scene import (
    CalibrationCylinder,
    Crack,
    Defect,
    GrooveArray,
    Pit,
    RifledBore,
    Scratch,
    SteppedGroove,
)

FEATURES_SCHEMA_VERSION = 1

TAU = 2.0 * math.pi


def _feature(
    fid: str,
    section: int | None,
    kind: str,
    orientation: str,
    z: tuple[float, float],
    theta: tuple[float, float],
    R: float,
    depth: float,
    width: float,
) -> dict[str, Any]:
    return {
        "id": fid,
        "section": section,
        "kind": kind,
        "orientation": orientation,
        "z_mm": [z[0], z[1]],
        "theta_rad": [theta[0], theta[1]],
        "arc_mm": [theta[0] * R, theta[1] * R],
        "depth_mm": depth,
        "floor_radius_mm": R + depth,
        "width_mm": width,
    }


def section_features(cyl: CalibrationCylinder, index: int) -> list[dict[str, Any]]:
    """Every step, groove and land of section ``index`` (0-based; ids are 1-based).

    Returns
    -------
    list of dict
        One entry per feature: ``id``, ``section`` (1-based), ``kind`` (step | groove |
        land), ``orientation`` (axial | ring), ``z_mm`` (z0, z1), ``theta_rad`` (θ0, θ1;
        not wrapped, θ1 > θ0), ``arc_mm`` (the same range as arc length on R),
        ``depth_mm``, ``floor_radius_mm`` (R + depth), ``width_mm`` (arc on R for axial
        features, axial for ring features). Bore frame, mm, rad.
    """
    s = cyl.sections[index]
    R = cyl.bore_radius_mm
    sec = index + 1
    full = (0.0, TAU)
    out: list[dict[str, Any]] = []
    th0 = math.radians(s.azimuth_deg)
    if isinstance(s, SteppedGroove):
        w = s.step_width_mm
        for k in range(1, s.n_steps + 1):
            if s.orientation == "axial":
                z = (s.start_mm, s.start_mm + s.length_mm)
                th = (th0 + (k - 1) * w / R, th0 + k * w / R)
            else:
                z = (s.start_mm + (k - 1) * w, s.start_mm + k * w)
                th = full
            d = s.step_depths_mm()[k - 1]
            out.append(_feature(f"s{sec}.step{k}", sec, "step", s.orientation, z, th, R, d, w))
    else:
        assert isinstance(s, GrooveArray)
        w, p = s.width_mm, s.pitch_mm
        for j in range(1, s.count + 1):
            if s.orientation == "ring":
                z = (s.start_mm + (j - 1) * p, s.start_mm + (j - 1) * p + w)
                th = full
            else:
                z = (s.start_mm, s.start_mm + s.length_mm)
                th = (th0 + (j - 1) * p / R, th0 + ((j - 1) * p + w) / R)
            d = s.groove_depths_mm()[j - 1]
            g = _feature(f"s{sec}.groove{j}", sec, "groove", s.orientation, z, th, R, d, w)
            out.append(g)
            if j < s.count:
                if s.orientation == "ring":
                    lz = (z[1], s.start_mm + j * p)
                    lth = full
                else:
                    lz = z
                    lth = (th[1], th0 + j * p / R)
                out.append(
                    _feature(f"s{sec}.land{j}", sec, "land", s.orientation, lz, lth, R, 0.0, p - w)
                )
    return out


def feature_removed_volume_mm3(feature: dict[str, Any]) -> float:
    """Volume (mm³) of material a step/groove feature removes (annular sector prism)."""
    R = feature["floor_radius_mm"] - feature["depth_mm"]
    r1 = feature["floor_radius_mm"]
    dth = feature["theta_rad"][1] - feature["theta_rad"][0]
    dz = feature["z_mm"][1] - feature["z_mm"][0]
    return 0.5 * dth * (r1 * r1 - R * R) * dz


def cylinder_features(cyl: CalibrationCylinder) -> dict[str, Any]:
    """The calibration cylinder's feature table (the ``part`` block of features.json)."""
    R, Ro, L = cyl.bore_radius_mm, cyl.outer_diameter_mm / 2.0, cyl.length_mm
    features: list[dict[str, Any]] = []
    sections = []
    for i, s in enumerate(cyl.sections):
        feats = section_features(cyl, i)
        features += feats
        sections.append(
            {
                "section": i + 1,
                "kind": s.kind,
                "orientation": s.orientation,
                "z_mm": [s.start_mm, s.start_mm + s.length_mm],
                "azimuth_rad": math.radians(s.azimuth_deg),
                "max_depth_mm": s.max_depth_mm,
                "feature_ids": [f["id"] for f in feats],
            }
        )
    removed = sum(feature_removed_volume_mm3(f) for f in features if f["kind"] != "land")
    volume = math.pi * (Ro * Ro - R * R) * L - removed
    return {
        "kind": cyl.kind,
        "bore_radius_mm": R,
        "outer_radius_mm": Ro,
        "length_mm": L,
        "volume_mm3": volume,
        "sections": sections,
        "features": features,
    }


# --------------------------------------------------------------------------- rifling


def twist_rate_rad_per_mm(bore: RifledBore) -> float:
    """dθ/dz of the groove centres (rad/mm): ``± tan(α) / R``, + for a right-hand twist."""
    rate = math.tan(bore.helix_angle_rad) / bore.bore_radius_mm
    return rate if bore.right_hand else -rate


def groove_centres_rad(bore: RifledBore, z_mm: float = 0.0) -> NDArray[np.float64]:
    """Centre azimuths (rad, in [0, 2π)) of the ``n_grooves`` grooves at axial position z."""
    j = np.arange(bore.n_grooves)
    return np.mod(TAU * j / bore.n_grooves + twist_rate_rad_per_mm(bore) * z_mm, TAU)


def wear_radius_mm(bore: RifledBore, z_mm: ArrayLike) -> NDArray[np.float64]:
    """Radius (mm) of the revolved wear profile ``R + growth(z)/2`` (R where unworn)."""
    z = np.asarray(z_mm, dtype=np.float64)
    g = bore.wear.growth_at(z) if bore.wear is not None else np.zeros_like(z)
    return np.asarray(bore.bore_radius_mm + 0.5 * g, dtype=np.float64)


def in_groove(bore: RifledBore, z_mm: ArrayLike, theta_rad: ArrayLike) -> NDArray[np.bool_]:
    """True where (z, θ) lies inside a groove's angular span (edges excluded)."""
    z = np.asarray(z_mm, dtype=np.float64)
    th = np.asarray(theta_rad, dtype=np.float64)
    pitch = TAU / bore.n_grooves
    half = 0.5 * bore.groove_width_mm / bore.bore_radius_mm
    rel = np.mod(th - twist_rate_rad_per_mm(bore) * z + 0.5 * pitch, pitch) - 0.5 * pitch
    return np.asarray(np.abs(rel) < half)


def rifled_surface_radius_mm(
    bore: RifledBore, z_mm: ArrayLike, theta_rad: ArrayLike
) -> NDArray[np.float64]:
    """Exact radius (mm) of the rifled bore wall at (z, θ), wear included, defects excluded.

    ``max(R or R + groove_depth, R + growth(z)/2)``: wear erodes the lands, and the groove
    floors only where it exceeds the groove depth.
    """
    R = bore.bore_radius_mm
    r = np.where(in_groove(bore, z_mm, theta_rad), R + bore.groove_depth_mm, R)
    return np.maximum(r, wear_radius_mm(bore, z_mm))


def _removed_area(bore: RifledBore, rw: float) -> float:
    """Cross-section area (mm²) of the bore cavity when the wear circle has radius rw."""
    R, d, n = bore.bore_radius_mm, bore.groove_depth_mm, bore.n_grooves
    phi = bore.groove_width_mm / R  # angular width of one groove
    rw = max(rw, R)
    rg = R + d
    if rw >= rg:
        return math.pi * rw * rw
    return math.pi * rw * rw + n * 0.5 * phi * (rg * rg - rw * rw)


def rifled_cavity_volume_mm3(bore: RifledBore) -> float:
    """Exact volume (mm³) of the bore cavity over [0, L], wear included, no defects.

    The removed area is piecewise quadratic in z (the wear radius is linear between profile
    points), so Simpson's rule on the pieces between breakpoints (profile points and the
    crossings of r = R and r = R + depth) is exact.
    """
    L = bore.length_mm
    breaks = {0.0, L}
    if bore.wear is not None:
        zs, gs = bore.wear.z_mm, bore.wear.diameter_growth_mm
        breaks |= {z for z in zs if 0.0 < z < L}
        level = 2.0 * bore.groove_depth_mm
        for (z0, g0), (z1, g1) in zip(
            zip(zs, gs, strict=True), zip(zs[1:], gs[1:], strict=True), strict=False
        ):
            if (g0 - level) * (g1 - level) < 0:
                zc = z0 + (level - g0) * (z1 - z0) / (g1 - g0)
                if 0.0 < zc < L:
                    breaks.add(zc)
    pts = sorted(breaks)
    total = 0.0
    for a, b in itertools.pairwise(pts):
        fa, fm, fb = (
            _removed_area(bore, float(wear_radius_mm(bore, z))) for z in (a, 0.5 * (a + b), b)
        )
        total += (b - a) / 6.0 * (fa + 4.0 * fm + fb)
    return total


# --------------------------------------------------------------------------- defects


def _chord(f_u: Any, a: float, b: float, n: int = 4001) -> float:
    # Composite Simpson on a fine grid: the integrands are smooth except for square-root
    # end points, where the error is still far below the tessellation tolerance.
    u = np.linspace(a, b, n)
    y = f_u(u)
    h = (b - a) / (n - 1)
    return float(h / 3.0 * (y[0] + y[-1] + 4.0 * y[1:-1:2].sum() + 2.0 * y[2:-1:2].sum()))


def defect_frame(defect: Defect) -> tuple[float, float]:
    """(z, θ) of a defect's centre (mm, rad)."""
    return defect.z_mm, math.radians(defect.azimuth_deg)


def defect_footprint(defect: Defect) -> tuple[float, float, float]:
    """(length, width, angle to the axis in rad) of the defect's footprint on the surface.

    A pit is a disc (length = width = diameter). For scratches and cracks the length runs
    along the direction at ``angle_deg`` from +z towards +θ in the tangent plane.
    """
    if isinstance(defect, Pit):
        return defect.diameter_mm, defect.diameter_mm, 0.0
    return defect.length_mm, defect.width_mm, math.radians(defect.angle_deg)


def defect_floor_radius_mm(bore: RifledBore, defect: Defect) -> float:
    """Radius (mm) of a defect's floor: the wall radius at its centre plus its depth."""
    z, th = defect_frame(defect)
    return float(rifled_surface_radius_mm(bore, z, th)) + defect.depth_mm


def in_defect_footprint(defect: Defect, p_bore_mm: ArrayLike) -> NDArray[np.bool_]:
    """(N,) bool: points (bore frame) inside a defect's prism, whatever their radius.

    The prism's walls are parallel to the radial direction at the defect centre (see
    :func:`defect_removed_volume_mm3`), so the test is on the tangential and axial offsets
    from the centre: a disc for a pit, a rectangle turned by ``angle_deg`` otherwise.
    """
    p = np.asarray(p_bore_mm, dtype=np.float64).reshape(-1, 3)
    z, th = defect_frame(defect)
    u = -p[:, 0] * math.sin(th) + p[:, 1] * math.cos(th)  # along e_t
    v = p[:, 2] - z
    radial = p[:, 0] * math.cos(th) + p[:, 1] * math.sin(th) > 0
    length, width, ang = defect_footprint(defect)
    if isinstance(defect, Pit):
        return np.asarray(radial & (u * u + v * v <= (0.5 * defect.diameter_mm) ** 2))
    a = v * math.cos(ang) + u * math.sin(ang)
    b = -v * math.sin(ang) + u * math.cos(ang)
    return np.asarray(radial & (np.abs(a) <= 0.5 * length) & (np.abs(b) <= 0.5 * width))


def defect_removed_volume_mm3(defect: Defect, surface_radius_mm: float) -> float:
    """Material (mm³) a defect removes from a wall of radius ``surface_radius_mm``.

    The cut is a prism whose walls are parallel to the radial direction at the defect
    centre, footprint ``defect_footprint`` in the tangent plane (u tangential, v axial),
    floor on the cylinder ``r = r_s + depth``. The removed material at tangential offset u
    spans ``sqrt(r_s² − u²) .. sqrt((r_s + depth)² − u²)`` along the radial direction.
    Exact when the footprint lies on one surface (a land, a groove floor, the bore).
    """
    rs, rd = surface_radius_mm, surface_radius_mm + defect.depth_mm

    def thick(u: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.sqrt(rd * rd - u * u) - np.sqrt(rs * rs - u * u)

    length, width, ang = defect_footprint(defect)
    if isinstance(defect, Pit):
        a = 0.5 * defect.diameter_mm
        return _chord(lambda u: 2.0 * np.sqrt(np.clip(a * a - u * u, 0, None)) * thick(u), -a, a)
    # Rectangle with its length along (u, v) = (sin ang, cos ang): v-extent at each u.
    cu, su = math.cos(ang), math.sin(ang)
    hl, hw = 0.5 * length, 0.5 * width
    umax = abs(su) * hl + abs(cu) * hw

    def vext(u: NDArray[np.float64]) -> NDArray[np.float64]:
        # Points (u, v) with |u·su + v·cu| ≤ hl and |u·cu − v·su| ≤ hw; intersect v ranges.
        lo = np.full_like(u, -np.inf)
        hi = np.full_like(u, np.inf)
        for a_, b_, h_ in ((cu, u * su, hl), (-su, u * cu, hw)):
            if abs(a_) < 1e-15:
                bad = np.abs(b_) > h_
                lo = np.where(bad, np.inf, lo)
                continue
            v1, v2 = (-h_ - b_) / a_, (h_ - b_) / a_
            lo = np.maximum(lo, np.minimum(v1, v2))
            hi = np.minimum(hi, np.maximum(v1, v2))
        return np.clip(hi - lo, 0.0, None)

    return _chord(lambda u: vext(u) * thick(u), -umax, umax)


def rifled_defect_truth(bore: RifledBore, defect: Defect) -> dict[str, Any]:
    """Ground truth of one defect: position, size, depth and the surface it sits on."""
    z, th = defect_frame(defect)
    rs = float(rifled_surface_radius_mm(bore, z, th))
    length, width, ang = defect_footprint(defect)
    on = "groove" if bool(in_groove(bore, z, th)) else "land"
    nominal = bore.bore_radius_mm + (bore.groove_depth_mm if on == "groove" else 0.0)
    out: dict[str, Any] = {
        "id": defect.id,
        "kind": defect.kind,
        "z_mm": z,
        "azimuth_rad": th,
        "azimuth_deg": defect.azimuth_deg,
        "arc_mm": th * bore.bore_radius_mm,
        "depth_mm": defect.depth_mm,
        "surface_radius_mm": rs,
        "floor_radius_mm": rs + defect.depth_mm,
        "on": on,
        "worn": rs > nominal + 1e-12,
        "length_mm": length,
        "width_mm": width,
        "angle_rad": ang,
    }
    if isinstance(defect, Pit):
        out["diameter_mm"] = defect.diameter_mm
        out["shape"] = "flat-bottomed cylinder, axis radial"
    elif isinstance(defect, Scratch | Crack):
        out["angle_deg"] = defect.angle_deg
        out["shape"] = "rectangular prism, walls parallel to the radial at the centre"
    out["removed_volume_mm3"] = defect_removed_volume_mm3(defect, rs)
    return out


def rifled_features(bore: RifledBore) -> dict[str, Any]:
    """The rifled bore's feature table (the ``part`` block of features.json)."""
    R, Ro, L, n = bore.bore_radius_mm, bore.outer_diameter_mm / 2.0, bore.length_mm, bore.n_grooves
    phi_g = bore.groove_width_mm / R
    pitch = TAU / n
    rate = twist_rate_rad_per_mm(bore)
    grooves, lands = [], []
    for j in range(n):
        c = TAU * j / n
        grooves.append(
            {
                "id": f"groove{j}",
                "kind": "groove",
                "orientation": "helical",
                "centre_rad_at_z0": c,
                "theta_rad_at_z0": [c - 0.5 * phi_g, c + 0.5 * phi_g],
                "width_mm": bore.groove_width_mm,
                "depth_mm": bore.groove_depth_mm,
                "floor_radius_mm": R + bore.groove_depth_mm,
                "z_mm": [0.0, L],
            }
        )
        lc = c + 0.5 * pitch
        lands.append(
            {
                "id": f"land{j}",
                "kind": "land",
                "orientation": "helical",
                "centre_rad_at_z0": lc,
                "theta_rad_at_z0": [c + 0.5 * phi_g, c + pitch - 0.5 * phi_g],
                "width_mm": bore.land_width_resolved_mm,
                "depth_mm": 0.0,
                "floor_radius_mm": R,
                "z_mm": [0.0, L],
            }
        )
    defects = [rifled_defect_truth(bore, d) for d in bore.defects]
    cavity = rifled_cavity_volume_mm3(bore)
    volume = math.pi * Ro * Ro * L - cavity - sum(d["removed_volume_mm3"] for d in defects)
    wear = None
    if bore.wear is not None:
        wear = {
            "z_mm": list(bore.wear.z_mm),
            "diameter_growth_mm": list(bore.wear.diameter_growth_mm),
            "radius_mm": [float(r) for r in wear_radius_mm(bore, bore.wear.z_mm)],
            "interpolation": "linear in z between points, constant beyond the ends",
            "cad": "revolved profile r(z) = R + growth(z)/2 (conical frusta), cut from the part",
        }
    return {
        "kind": bore.kind,
        "bore_radius_mm": R,
        "land_radius_mm": R,
        "groove_floor_radius_mm": R + bore.groove_depth_mm,
        "outer_radius_mm": Ro,
        "length_mm": L,
        "n_grooves": n,
        "groove_width_mm": bore.groove_width_mm,
        "land_width_mm": bore.land_width_resolved_mm,
        "groove_depth_mm": bore.groove_depth_mm,
        "helix_angle_rad": bore.helix_angle_rad,
        "helix_angle_deg": math.degrees(bore.helix_angle_rad),
        "twist_length_mm": bore.twist_length_mm if math.isfinite(bore.twist_length_mm) else None,
        "right_hand": bore.right_hand,
        "twist_rate_rad_per_mm": rate,
        "groove_centres_rad_at_z0": [g["centre_rad_at_z0"] for g in grooves],
        "land_centres_rad_at_z0": [g["centre_rad_at_z0"] for g in lands],
        "cavity_volume_mm3": cavity,
        "volume_mm3": volume,
        "wear": wear,
        "grooves": grooves,
        "lands": lands,
        "defects": defects,
        "features": grooves + lands + defects,
    }
