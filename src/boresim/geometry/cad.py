"""CadQuery solids of the parts, probe optics and targets (the only module importing cadquery).

Every builder returns OCCT-backed ``cadquery.Shape`` objects in the component's own frame
(bore, probe or target; mm). Cutting tools overlap the cavity they open into by
:data:`TOOL_MARGIN_MM` and run past the part's end faces by the same margin, so no boolean
ever has to resolve coincident faces.
"""

from __future__ import annotations

import logging
import math
from typing import Any

import cadquery as cq
import numpy as np

from boresim.geometry import analytic, mirrors, targets
from boresim.scene import (
    CalibrationCylinder,
    Checkerboard,
    Defect,
    GrooveArray,
    Housing,
    Pit,
    Probe,
    RifledBore,
    SteppedGroove,
    StepTarget,
)

log = logging.getLogger(__name__)

TOOL_MARGIN_MM = 1.0
"""How far cutting tools reach into the open cavity and past the part's end faces (mm)."""


def _P(r: float, th: float, z: float = 0.0) -> cq.Vector:
    return cq.Vector(r * math.cos(th), r * math.sin(th), z)


def _arc(r: float, t0: float, t1: float, z: float = 0.0) -> cq.Edge:
    return cq.Edge.makeThreePointArc(_P(r, t0, z), _P(r, 0.5 * (t0 + t1), z), _P(r, t1, z))


def _line(a: cq.Vector, b: cq.Vector) -> cq.Edge:
    return cq.Edge.makeLine(a, b)


def _staircase_face(r_in: float, radii: list[float], thetas: list[float]) -> cq.Face:
    """Face in z = 0 bounded by arcs of ``radii[k]`` over ``[thetas[k], thetas[k+1]]``.

    The outline climbs from ``r_in`` to each radius in turn (radial walls at each θ) and
    returns along ``r_in``: an annular-sector staircase.
    """
    edges = [_line(_P(r_in, thetas[0]), _P(radii[0], thetas[0]))]
    for k, r in enumerate(radii):
        edges.append(_arc(r, thetas[k], thetas[k + 1]))
        r_next = radii[k + 1] if k + 1 < len(radii) else r_in
        edges.append(_line(_P(r, thetas[k + 1]), _P(r_next, thetas[k + 1])))
    edges.append(_arc(r_in, thetas[-1], thetas[0]))
    return cq.Face.makeFromWires(cq.Wire.assembleEdges(edges))


def _extrude_z(face: cq.Face, z0: float, z1: float) -> cq.Solid:
    solid = cq.Solid.extrudeLinear(face, cq.Vector(0, 0, z1 - z0))
    return solid.translate(cq.Vector(0, 0, z0))


def _revolve_rz(points: list[tuple[float, float]]) -> cq.Solid:
    """Solid of revolution about z of the closed polygon ``(r, z)`` (mm)."""
    wire = cq.Wire.makePolygon([cq.Vector(r, 0, z) for r, z in points], close=True)
    face = cq.Face.makeFromWires(wire)
    return cq.Solid.revolve(face, 360.0, cq.Vector(0, 0, 0), cq.Vector(0, 0, 1))


def _z_span(z0: float, z1: float, length: float) -> tuple[float, float]:
    m = TOOL_MARGIN_MM
    return (z0 - m if z0 <= 1e-9 else z0, z1 + m if z1 >= length - 1e-9 else z1)


def _tube(r_in: float, r_out: float, z0: float, z1: float) -> cq.Shape:
    outer = cq.Solid.makeCylinder(r_out, z1 - z0, cq.Vector(0, 0, z0))
    m = TOOL_MARGIN_MM
    inner = cq.Solid.makeCylinder(r_in, z1 - z0 + 2 * m, cq.Vector(0, 0, z0 - m))
    return outer.cut(inner)


# --------------------------------------------------------------------------- cylinder


def section_tools(cyl: CalibrationCylinder, index: int) -> list[cq.Solid]:
    """Cutting tools of one section: the volume its grooves remove (plus the margin)."""
    s = cyl.sections[index]
    R, L = cyl.bore_radius_mm, cyl.length_mm
    r_in = R - min(TOOL_MARGIN_MM, 0.25 * R)
    th0 = math.radians(s.azimuth_deg)
    tools: list[cq.Solid] = []
    if isinstance(s, SteppedGroove):
        radii = [R + d for d in s.step_depths_mm()]
        if s.orientation == "axial":
            thetas = [th0 + k * s.step_width_mm / R for k in range(s.n_steps + 1)]
            z0, z1 = _z_span(s.start_mm, s.start_mm + s.length_mm, L)
            tools.append(_extrude_z(_staircase_face(r_in, radii, thetas), z0, z1))
        else:
            zs = [s.start_mm + k * s.step_width_mm for k in range(s.n_steps + 1)]
            zs[0], zs[-1] = _z_span(zs[0], zs[-1], L)
            pts = [(r_in, zs[0])]
            for k, r in enumerate(radii):
                pts += [(r, zs[k]), (r, zs[k + 1])]
            pts.append((r_in, zs[-1]))
            tools.append(_revolve_rz(pts))
    else:
        assert isinstance(s, GrooveArray)
        for j, depth in enumerate(s.groove_depths_mm()):
            r1 = R + depth
            if s.orientation == "ring":
                a = s.start_mm + j * s.pitch_mm
                z0, z1 = _z_span(a, a + s.width_mm, L)
                tools.append(_revolve_rz([(r_in, z0), (r1, z0), (r1, z1), (r_in, z1)]))
            else:
                t0 = th0 + j * s.pitch_mm / R
                t1 = t0 + s.width_mm / R
                z0, z1 = _z_span(s.start_mm, s.start_mm + s.length_mm, L)
                tools.append(_extrude_z(_staircase_face(r_in, [r1], [t0, t1]), z0, z1))
    return tools


def calibration_cylinder(cyl: CalibrationCylinder) -> cq.Shape:
    """The calibration cylinder solid (bore frame)."""
    part = _tube(cyl.bore_radius_mm, cyl.outer_diameter_mm / 2.0, 0.0, cyl.length_mm)
    tools = [t for i in range(len(cyl.sections)) for t in section_tools(cyl, i)]
    if tools:
        part = part.cut(*tools)
    return _checked(part, "calibration cylinder")


# --------------------------------------------------------------------------- rifled bore


def rifling_cavity(bore: RifledBore) -> cq.Shape:
    """The helically swept bore cross-section (circle R with n groove notches to R + d)."""
    R, d, n, L = bore.bore_radius_mm, bore.groove_depth_mm, bore.n_grooves, bore.length_mm
    m = TOOL_MARGIN_MM
    rate = abs(analytic.twist_rate_rad_per_mm(bore))
    half = 0.5 * bore.groove_width_mm / R
    pitch = analytic.TAU / n
    # Right-hand profile at z = −m (groove 0 centred at θ = 0 at z = 0); mirrored below for a
    # left-hand twist (y → −y maps θ → −θ and keeps the groove set).
    off = -rate * m
    edges = []
    for j in range(n):
        c = j * pitch + off
        a0, a1, nxt = c - half, c + half, c + pitch - half
        edges += [
            _line(_P(R, a0, -m), _P(R + d, a0, -m)),
            _arc(R + d, a0, a1, -m),
            _line(_P(R + d, a1, -m), _P(R, a1, -m)),
            _arc(R, a1, nxt, -m),
        ]
    wire = cq.Wire.assembleEdges(edges)
    height = L + 2 * m
    if rate == 0.0:
        cav: cq.Shape = cq.Solid.extrudeLinear(cq.Face.makeFromWires(wire), cq.Vector(0, 0, height))
    else:
        angle_deg = math.degrees(rate * height)
        cav = cq.Solid.extrudeLinearWithRotation(
            wire, [], cq.Vector(0, 0, -m), cq.Vector(0, 0, height), angle_deg
        )
    if not bore.right_hand and rate != 0.0:
        cav = cav.mirror("XZ")
    return cav


def wear_cavity(bore: RifledBore) -> cq.Shape | None:
    """Revolved wear profile ``r(z) = R + growth(z)/2`` (conical frusta), or None.

    Where the growth is zero the profile drops to ``R − margin`` (inside the cavity) with a
    radial step, so the wear solid never shares the land cylinder.
    """
    if bore.wear is None or max(bore.wear.diameter_growth_mm) <= 0.0:
        return None
    R, L, m = bore.bore_radius_mm, bore.length_mm, TOOL_MARGIN_MM
    r_lo = R - min(m, 0.25 * R)
    zs = [-m] + [z for z in bore.wear.z_mm if -m < z < L + m] + [L + m]
    gs = [float(bore.wear.growth_at(z)) for z in zs]
    pts: list[tuple[float, float]] = [(r_lo - min(m, 0.25 * R), zs[0])]
    for (za, ga), (zb, gb) in zip(
        zip(zs, gs, strict=True), zip(zs[1:], gs[1:], strict=True), strict=False
    ):
        if ga <= 0.0 and gb <= 0.0:
            seg = [(r_lo, za), (r_lo, zb)]
        else:
            seg = [(R + 0.5 * ga, za), (R + 0.5 * gb, zb)]
        for p in seg:
            if not pts or abs(pts[-1][0] - p[0]) > 1e-12 or abs(pts[-1][1] - p[1]) > 1e-12:
                pts.append(p)
    pts.append((pts[0][0], zs[-1]))
    return _revolve_rz(pts)


def defect_tool(bore: RifledBore, defect: Defect) -> cq.Shape:
    """Cutting tool of one defect: a radial prism (pit: cylinder) clipped by r ≤ r_s + depth."""
    z, th = analytic.defect_frame(defect)
    rs = float(analytic.rifled_surface_radius_mm(bore, z, th))
    rd = rs + defect.depth_mm
    length, width, ang = analytic.defect_footprint(defect)
    umax = 0.5 * math.hypot(length, width)
    r_in = math.sqrt(max(rs * rs - umax * umax, 0.0)) - 0.5 * TOOL_MARGIN_MM
    h = rd + TOOL_MARGIN_MM - r_in
    e_r = cq.Vector(math.cos(th), math.sin(th), 0.0)
    e_t = cq.Vector(-math.sin(th), math.cos(th), 0.0)
    e_z = cq.Vector(0.0, 0.0, 1.0)
    base = cq.Vector(0, 0, z) + e_r * r_in
    if isinstance(defect, Pit):
        prism: cq.Shape = cq.Solid.makeCylinder(0.5 * defect.diameter_mm, h, base, e_r)
    else:
        e_len = e_z * math.cos(ang) + e_t * math.sin(ang)
        e_wid = e_z * (-math.sin(ang)) + e_t * math.cos(ang)
        corners = [
            base + e_len * (sl * 0.5 * length) + e_wid * (sw * 0.5 * width)
            for sl, sw in ((-1, -1), (1, -1), (1, 1), (-1, 1))
        ]
        face = cq.Face.makeFromWires(cq.Wire.makePolygon(corners, close=True))
        prism = cq.Solid.extrudeLinear(face, e_r * h)
    m = TOOL_MARGIN_MM
    clip = cq.Solid.makeCylinder(rd, bore.length_mm + 2 * m, cq.Vector(0, 0, -m))
    return prism.intersect(clip)


def rifled_bore(bore: RifledBore) -> cq.Shape:
    """The rifled bore solid (bore frame): outer cylinder minus rifling, wear and defects."""
    part: cq.Shape = cq.Solid.makeCylinder(bore.outer_diameter_mm / 2.0, bore.length_mm)
    tools = [rifling_cavity(bore)]
    wear = wear_cavity(bore)
    if wear is not None:
        tools.append(wear)
    tools += [defect_tool(bore, d) for d in bore.defects]
    part = part.cut(*tools)
    return _checked(part, "rifled bore")


# --------------------------------------------------------------------------- probe


def _transformed(shape: cq.Shape, T: np.ndarray) -> cq.Shape:
    """``shape`` moved by the rigid 4x4 transform ``T`` (maps local → parent frame)."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_Transform
    from OCP.gp import gp_Trsf

    trsf = gp_Trsf()
    trsf.SetValues(*(float(T[i, j]) for i in range(3) for j in range(4)))
    return cq.Shape.cast(BRepBuilderAPI_Transform(shape.wrapped, trsf, True).Shape())


def mirror_solid(mirror: Any, role: mirrors.MirrorRole) -> cq.Shape:
    """Elliptical disc: reflecting face through the centre, body behind it (probe frame)."""
    wire = cq.Wire.makeEllipse(
        mirror.width_mm / 2.0,
        mirror.height_mm / 2.0,
        cq.Vector(0, 0, 0),
        cq.Vector(0, 0, 1),
        cq.Vector(1, 0, 0),
    )
    disc = cq.Solid.extrudeLinear(
        cq.Face.makeFromWires(wire), cq.Vector(0, 0, -mirror.thickness_mm)
    )
    return _checked(_transformed(disc, mirrors.mirror_frame(mirror, role)), role)


def housing_solid(h: Housing) -> cq.Shape:
    """Probe tube over z ∈ [0, length] with the +x half removed over the window."""
    ro = h.outer_diameter_mm / 2.0
    tube = _tube(ro - h.wall_mm, ro, 0.0, h.length_mm)
    w0, w1 = h.window_start_mm, h.window_start_mm + h.window_length_mm
    window = cq.Solid.makeBox(ro + 1.0, 2 * ro + 2.0, w1 - w0, cq.Vector(0.0, -ro - 1.0, w0))
    return _checked(tube.cut(window), "housing")


def probe_solids(probe: Probe) -> dict[str, cq.Shape]:
    out = {
        "camera_mirror": mirror_solid(probe.camera_mirror, "camera"),
        "laser_mirror": mirror_solid(probe.laser_mirror, "laser"),
    }
    if probe.housing is not None:
        out["housing"] = housing_solid(probe.housing)
    return out


# --------------------------------------------------------------------------- targets


def _split_by_faces(solid: cq.Shape, faces: list[cq.Face]) -> cq.Shape:
    """Imprint ``faces`` (lying on the solid's boundary) into it: the boundary faces are
    partitioned along their outlines, the volume is unchanged."""
    out = solid.split(*faces)
    solids = out.Solids()
    if len(solids) != 1:
        raise RuntimeError(f"splitting the target face gave {len(solids)} solids, expected 1")
    return solids[0]


def checkerboard_solid(board: Checkerboard) -> cq.Shape:
    """The board with its printed face (z = 0) partitioned into the squares and the border."""
    x0, x1, y0, y1 = targets.checkerboard_extent(board)
    box = cq.Solid.makeBox(x1 - x0, y1 - y0, board.thickness_mm, cq.Vector(x0, y0, 0.0))
    s = board.square_mm
    nx, ny = board.squares
    squares = [
        cq.Face.makeFromWires(
            cq.Wire.makePolygon(
                [
                    cq.Vector((i - 1) * s + dx * s, (j - 1) * s + dy * s, 0.0)
                    for dx, dy in ((0, 0), (1, 0), (1, 1), (0, 1))
                ],
                close=True,
            )
        )
        for j in range(ny)
        for i in range(nx)
    ]
    return _checked(_split_by_faces(box, squares), "checkerboard")


def step_target_solid(t: StepTarget) -> cq.Shape:
    """The staircase with its top faces partitioned by the feature-point discs."""
    lay = targets.step_target_layout(t)
    x0, x1 = lay["x"]
    back = lay["back_z"]
    # Profile in the (y, z) plane: top faces and risers, closed along the back.
    prof: list[tuple[float, float]] = [(lay["y"][0][0], back)]
    for k in range(t.n_steps):
        ya, yb = lay["y"][k]
        prof += [(ya, lay["z"][k]), (yb, lay["z"][k])]
    prof.append((lay["y"][-1][1], back))
    wire = cq.Wire.makePolygon([cq.Vector(x0, y, z) for y, z in prof], close=True)
    body = cq.Solid.extrudeLinear(cq.Face.makeFromWires(wire), cq.Vector(x1 - x0, 0, 0))
    discs = [
        cq.Face.makeFromWires(
            cq.Wire.makeCircle(
                0.5 * t.point_diameter_mm, cq.Vector(*map(float, p)), cq.Vector(0, 0, -1)
            )
        )
        for p in targets.step_target_points(t).reshape(-1, 3)
    ]
    return _checked(_split_by_faces(body, discs), "step target")


def target_dark_faces(target: Checkerboard | StepTarget, shape: cq.Shape) -> list[bool]:
    """For each face of ``shape`` (in ``shape.Faces()`` order): is it printed dark?"""
    out = []
    for f in shape.Faces():
        c = f.Center()
        if isinstance(target, Checkerboard):
            s = target.square_mm
            nx, ny = target.squares
            on_print = abs(c.z) < 1e-9 and f.geomType() == "PLANE"
            i, j = math.floor(c.x / s) + 1, math.floor(c.y / s) + 1
            inside = 0 <= i < nx and 0 <= j < ny and abs(f.Area() - s * s) < 1e-6 * s * s
            out.append(bool(on_print and inside and (i + j) % 2 == 0))
        else:
            pts = targets.step_target_points(target).reshape(-1, 3)
            dist = np.linalg.norm(pts - np.array([c.x, c.y, c.z]), axis=1)
            a = math.pi * (0.5 * target.point_diameter_mm) ** 2
            out.append(bool(dist.min() < 1e-6 and abs(f.Area() - a) < 1e-6 * a))
    return out


def target_solid(target: Checkerboard | StepTarget) -> cq.Shape:
    if isinstance(target, Checkerboard):
        return checkerboard_solid(target)
    return step_target_solid(target)


def part_solid(part: CalibrationCylinder | RifledBore) -> cq.Shape:
    if isinstance(part, CalibrationCylinder):
        return calibration_cylinder(part)
    return rifled_bore(part)


def _checked(shape: cq.Shape, what: str) -> cq.Shape:
    solids = shape.Solids()
    if len(solids) != 1 or not shape.isValid():
        raise RuntimeError(
            f"CAD kernel produced an invalid {what} ({len(solids)} solids, valid={shape.isValid()})"
        )
    return solids[0]
