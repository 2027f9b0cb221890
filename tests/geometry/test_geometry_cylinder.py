"""Calibration cylinder: the exported mesh shows every step and groove where the feature
table says, with the depth, width and edges it says (docs/geometry.md, Shao 2018 §3.1)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from geom_helpers import bisect, exported, radial_radius, sag_on_cylinder

from boresim.geometry import build
from boresim.scene import CalibrationCylinder, GrooveArray, MeshSettings, Scene, SteppedGroove

DEPTH_TOL_MM = 0.01  # the brief's figure; the tessellation sag (≤ 0.002 mm) is well inside
# Edges of steps and grooves are planar walls (z = const planes or radial half-planes through
# the axis): the tessellation reproduces them exactly, so only float32 PLY storage
# (≤ 3e-5 mm at 300 mm) and the bisection step (1e-5) limit the measured edge.
EDGE_TOL_MM = 1e-3

SCENES = {
    # Shao 2018 default: sections 1-2 axial stepped (4 and 5 steps), 3-4 ring arrays
    "default": CalibrationCylinder(),
    # the other orientations, and sections touching the end faces (z = 0 and z = L)
    "variants": CalibrationCylinder(
        bore_diameter_mm=60.0,
        outer_diameter_mm=80.0,
        length_mm=120.0,
        sections=[
            SteppedGroove(
                start_mm=0.0,
                length_mm=30.0,
                n_steps=3,
                orientation="ring",
                step_width_mm=6.0,
                step_depth_mm=1.5,
            ),
            GrooveArray(
                start_mm=40.0,
                length_mm=30.0,
                count=4,
                orientation="axial",
                width_mm=3.0,
                pitch_mm=8.0,
                depth_mm=2.0,
                azimuth_deg=200.0,
            ),
            SteppedGroove(
                start_mm=80.0,
                length_mm=40.0,
                n_steps=2,
                orientation="axial",
                azimuth_deg=-30.0,
                step_width_mm=5.0,
            ),
        ],
    ),
}


@pytest.fixture(scope="module", params=sorted(SCENES))
def built(request, tmp_path_factory):
    cyl = SCENES[request.param]
    scene = Scene(name=request.param, part=cyl, mesh=MeshSettings(tolerance_mm=0.002))
    out = tmp_path_factory.mktemp(f"cyl_{request.param}")
    geo = build(scene, use_cache=False)
    meshes = exported(geo, out)
    feats = json.loads((out / "features.json").read_text())
    # the part is built as built: its depths carry the drawn machining errors
    from boresim.rig import as_built

    return as_built(scene).part, meshes["part"], feats


def _steps_and_grooves(feats):
    return [f for f in feats["part"]["features"] if f["kind"] in ("step", "groove")]


def test_depths_recovered_by_radial_rays(built):
    cyl, mesh, feats = built
    R = cyl.bore_radius_mm
    errs = []
    for f in feats["part"]["features"]:
        z0, z1 = f["z_mm"]
        t0, t1 = f["theta_rad"]
        # 3 x 3 rays inside the feature, clear of its edges
        zz, tt = np.meshgrid(np.linspace(z0, z1, 5)[1:-1], np.linspace(t0, t1, 5)[1:-1])
        depth = radial_radius(mesh, zz, tt) - R
        errs.append(np.abs(depth - f["depth_mm"]).max())
    assert max(errs) <= DEPTH_TOL_MM, f"worst depth error {max(errs):.5f} mm"
    # the untouched bore between sections reads depth 0
    assert abs(radial_radius(mesh, [cyl.length_mm - 1e-3 - 0.5], [1.0])[0] - R) < DEPTH_TOL_MM


def test_edges_and_widths(built):
    cyl, mesh, feats = built
    R = cyl.bore_radius_mm
    for f in _steps_and_grooves(feats):
        (z0, z1), (t0, t1) = f["z_mm"], f["theta_rad"]
        zm, tm = 0.5 * (z0 + z1), 0.5 * (t0 + t1)
        d = f["depth_mm"]
        if f["orientation"] == "ring":
            # bisect on the floor of this feature vs anything else
            def on_floor(z, tm=tm, d=d):
                return abs(radial_radius(mesh, [z], [tm])[0] - R - d) < 0.25

            lo = bisect(on_floor, zm, z0 - 1.0) if z0 > 0.5 else 0.0
            hi = bisect(on_floor, zm, z1 + 1.0) if z1 < cyl.length_mm - 0.5 else cyl.length_mm
            if z0 > 0.5:
                assert abs(lo - z0) < EDGE_TOL_MM, f["id"]
            if z1 < cyl.length_mm - 0.5:
                assert abs(hi - z1) < EDGE_TOL_MM, f["id"]
            if z0 > 0.5 and z1 < cyl.length_mm - 0.5:
                assert abs((hi - lo) - f["width_mm"]) < 2 * EDGE_TOL_MM, f["id"]
        else:

            def on_floor(t, zm=zm, d=d):
                return abs(radial_radius(mesh, [zm], [t])[0] - R - d) < 0.25

            dt = 1.0 / R
            lo = bisect(on_floor, tm, t0 - dt)
            hi = bisect(on_floor, tm, t1 + dt)
            assert abs(lo - t0) * R < EDGE_TOL_MM, f["id"]
            assert abs(hi - t1) * R < EDGE_TOL_MM, f["id"]
            assert abs((hi - lo) * R - f["width_mm"]) < 2 * EDGE_TOL_MM, f["id"]
            # and the axial ends of the groove
            on_floor_z = lambda z, tm=tm, d=d: abs(radial_radius(mesh, [z], [tm])[0] - R - d) < 0.25  # noqa: E731
            if z0 > 0.5:
                assert abs(bisect(on_floor_z, zm, z0 - 1.0) - z0) < EDGE_TOL_MM, f["id"]


def test_feature_table_is_complete(built):
    cyl, _, feats = built
    part = feats["part"]
    assert feats["units"] == "mm" and feats["frame"] == "bore"
    assert part["kind"] == "calibration_cylinder"
    ids = [f["id"] for f in part["features"]]
    assert len(ids) == len(set(ids))
    for i, s in enumerate(cyl.sections):
        mine = [f for f in part["features"] if f["section"] == i + 1 and f["kind"] != "land"]
        n = s.n_steps if isinstance(s, SteppedGroove) else s.count
        assert len(mine) == n
        if isinstance(s, SteppedGroove):
            assert [f["depth_mm"] for f in mine] == pytest.approx(s.step_depths_mm())
            # within the machining tolerance of the drawing
            nominal = [k * s.step_depth_mm for k in range(1, n + 1)]
            assert np.allclose([f["depth_mm"] for f in mine], nominal, atol=0.005, rtol=0)
    for f in part["features"]:
        assert f["floor_radius_mm"] == pytest.approx(cyl.bore_radius_mm + f["depth_mm"])
        assert f["arc_mm"] == pytest.approx(np.array(f["theta_rad"]) * cyl.bore_radius_mm)


def test_watertight_volume_and_chord_error(built):
    cyl, mesh, feats = built
    tol = feats["tessellation"]["tolerance_mm"]
    assert mesh.is_watertight and mesh.is_winding_consistent
    # Every point of the mesh lies within tol of the exact surface, so the enclosed volume
    # can differ from the exact one by at most tol x surface area.
    v_exact = feats["part"]["volume_mm3"]
    assert abs(mesh.volume - v_exact) <= tol * mesh.area
    # analytic volume, independently: tube minus annular-sector prisms
    R, Ro, L = cyl.bore_radius_mm, cyl.outer_diameter_mm / 2, cyl.length_mm
    cut = sum(
        0.5
        * (f["theta_rad"][1] - f["theta_rad"][0])
        * ((R + f["depth_mm"]) ** 2 - R**2)
        * (f["z_mm"][1] - f["z_mm"][0])
        for f in _steps_and_grooves(feats)
    )
    assert v_exact == pytest.approx(math.pi * (Ro**2 - R**2) * L - cut, rel=1e-12)
    radii = {R, Ro} | {R + f["depth_mm"] for f in _steps_and_grooves(feats)}
    for r in sorted(radii):
        n, sag = sag_on_cylinder(mesh, r)
        assert n > 0
        assert sag <= tol * 1.001 + 1e-5, f"chord error {sag:.5f} mm on r = {r}"
