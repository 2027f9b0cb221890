"""Rifled bore: groove depth, land/groove widths, twist, wear and defects measured on the
exported mesh agree with the scene (docs/geometry.md)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from geom_helpers import bisect, exported, radial_radius, sag_on_cylinder

from boresim.geometry import build
from boresim.scene import Crack, MeshSettings, Pit, RifledBore, Scene, Scratch, WearProfile

TOL = 0.002  # tessellation tolerance of the test bore (the scene default)
DEPTH_TOL_MM = 0.01
# Groove walls are helicoids: their tessellation is within TOL of the exact wall, which moves
# each measured edge by at most ~TOL along the arc, so a width (two edges) by 2·TOL.
WIDTH_TOL_MM = 2 * TOL + 1e-3

R, N, L = 15.0, 16, 50.0
# growth 1.4 mm at z = 0 falling to 0 at z = 20: wear radius R + 0.7 > groove floor (R + 0.5)
# for z < 5.71 mm, between land and floor up to z = 20, none beyond.
WEAR = WearProfile(z_mm=[0.0, 20.0], diameter_growth_mm=[1.4, 0.0])


def land_centre(bore: RifledBore, z: float, j: int) -> float:
    """Land j's centre at z from the scene's helix angle (independent of the code under test)."""
    s = 1.0 if bore.right_hand else -1.0
    return (
        2 * math.pi * j / bore.n_grooves
        + math.pi / bore.n_grooves
        + s * z * math.tan(bore.helix_angle_rad) / bore.caliber_mm * 2
    )


def make_bore() -> RifledBore:
    base = RifledBore(caliber_mm=2 * R, outer_diameter_mm=40.0, length_mm=L, n_grooves=N, wear=WEAR)
    defects = [
        Pit(
            id="pit1",
            z_mm=30.0,
            azimuth_deg=math.degrees(land_centre(base, 30.0, 1)),
            diameter_mm=1.0,
            depth_mm=0.2,
        ),
        Scratch(
            id="scratch1",
            z_mm=37.0,
            azimuth_deg=math.degrees(land_centre(base, 37.0, 5)),
            length_mm=2.0,
            width_mm=0.3,
            depth_mm=0.05,
            angle_deg=30.0,
        ),
        Crack(
            id="crack1",
            z_mm=44.0,
            azimuth_deg=math.degrees(land_centre(base, 44.0, 9)),
            length_mm=1.5,
            width_mm=0.08,
            depth_mm=0.3,
            angle_deg=90.0,
        ),
    ]
    return base.model_copy(update={"defects": defects})


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    bore = make_bore()
    scene = Scene(name="rifled", part=bore, mesh=MeshSettings(tolerance_mm=TOL))
    out = tmp_path_factory.mktemp("rifled")
    meshes = exported(build(scene, use_cache=False), out)
    feats = json.loads((out / "features.json").read_text())
    return bore, meshes["part"], feats


def groove_edges(mesh, z, bore):
    """Groove edge angles at z from a radial ray sweep: (starts, ends) in rad, sorted."""
    d = bore.groove_depth_mm
    th = np.linspace(0, 2 * np.pi, 1441)[:-1]
    deep = radial_radius(mesh, np.full_like(th, z), th) > R + 0.5 * d

    def is_deep(t):
        return bool(radial_radius(mesh, [z], [t])[0] > R + 0.5 * d)

    starts, ends = [], []
    for i in range(len(th)):
        a, b = th[i], th[(i + 1) % len(th)] + (2 * np.pi if i + 1 == len(th) else 0)
        if deep[i] != deep[(i + 1) % len(th)]:
            e = bisect(is_deep, a, b, 1e-7) % (2 * np.pi)
            (starts if not deep[i] else ends).append(e)
    return np.sort(starts), np.sort(ends)


def test_depth_widths_and_twist(built):
    bore, mesh, feats = built
    part = feats["part"]
    z1, z2 = 25.0, 48.0
    centres = {}
    for z in (z1, z2):
        starts, ends = groove_edges(mesh, z, bore)
        assert len(starts) == len(ends) == N
        # pair each start with the next end (a groove), then with the previous end (a land)
        ends_after = np.array([ends[np.argmin(np.mod(ends - s, 2 * np.pi))] for s in starts])
        gw = np.mod(ends_after - starts, 2 * np.pi) * R
        lw = 2 * np.pi * R / N - gw
        assert np.abs(gw - bore.groove_width_mm).max() < WIDTH_TOL_MM, gw
        assert np.abs(lw - bore.land_width_resolved_mm).max() < WIDTH_TOL_MM + 1e-9
        c = starts + 0.5 * np.mod(ends_after - starts, 2 * np.pi)
        centres[z] = np.sort(np.mod(c, 2 * np.pi))
        # depth: groove centre vs land centre
        lands = c + np.pi / N
        r_g = radial_radius(mesh, np.full(N, z), c)
        r_l = radial_radius(mesh, np.full(N, z), lands)
        assert np.abs(r_l - R).max() < DEPTH_TOL_MM
        assert np.abs(r_g - r_l - bore.groove_depth_mm).max() < DEPTH_TOL_MM
    # groove 0 at z: the feature table's centre angle advanced by the twist
    g0 = part["groove_centres_rad_at_z0"][0]
    rate = part["twist_rate_rad_per_mm"]
    expect = np.mod(g0 + rate * z1, 2 * np.pi)
    assert np.min(np.abs(np.angle(np.exp(1j * (centres[z1] - expect))))) * R < 0.005
    dth = np.angle(np.exp(1j * (centres[z2] - centres[z1])))
    assert np.ptp(dth) < 2e-4
    helix = math.atan(R * dth.mean() / (z2 - z1))
    assert helix > 0  # right hand: θ grows with z
    assert abs(helix - bore.helix_angle_rad) < math.radians(0.01), math.degrees(helix)
    assert part["helix_angle_rad"] == pytest.approx(bore.helix_angle_rad)
    assert part["twist_length_mm"] == pytest.approx(math.pi * 2 * R / math.tan(helix), rel=1e-3)


def test_wear_profile(built):
    bore, mesh, feats = built
    d = bore.groove_depth_mm
    for z in (1.0, 4.0, 8.0, 14.0, 19.0, 33.0):
        g = float(np.interp(z, WEAR.z_mm, WEAR.diameter_growth_mm))
        lands = np.array([land_centre(bore, z, j) for j in range(N)])
        grooves = lands - np.pi / N
        r_l = radial_radius(mesh, np.full(N, z), lands)
        r_g = radial_radius(mesh, np.full(N, z), grooves)
        assert np.abs(r_l - (R + g / 2)).max() < DEPTH_TOL_MM, (z, r_l.min(), r_l.max())
        assert np.abs(r_g - max(R + d, R + g / 2)).max() < DEPTH_TOL_MM, z
    assert feats["part"]["wear"]["z_mm"] == WEAR.z_mm


def test_defects_found_at_their_truth(built):
    bore, mesh, feats = built
    truth = {d["id"]: d for d in feats["part"]["defects"]}
    assert set(truth) == {d.id for d in bore.defects}
    for d in bore.defects:
        t = truth[d.id]
        th = math.radians(d.azimuth_deg)
        assert t["z_mm"] == d.z_mm and t["azimuth_rad"] == pytest.approx(th)
        assert t["on"] == "land" and t["surface_radius_mm"] == pytest.approx(R)
        r = radial_radius(mesh, [d.z_mm], [th])[0]
        assert abs(r - (R + d.depth_mm)) < 0.005, (d.id, r - R)
        # just outside the footprint the wall is the plain land
        width = d.diameter_mm if isinstance(d, Pit) else d.width_mm
        ang = 0.0 if isinstance(d, Pit) else math.radians(d.angle_deg)
        off = 0.5 * width + 0.05  # across the defect: direction (−sin a, cos a) in (z, arc)
        r_out = radial_radius(mesh, [d.z_mm - off * math.sin(ang)], [th + off * math.cos(ang) / R])[
            0
        ]
        assert abs(r_out - R) < DEPTH_TOL_MM, d.id


def test_watertight_volume_and_chord_error(built):
    bore, mesh, feats = built
    assert mesh.is_watertight and mesh.is_winding_consistent
    v = feats["part"]["volume_mm3"]
    assert abs(mesh.volume - v) <= TOL * mesh.area
    # independent check of the analytic volume without wear and defects: area x length
    phi = bore.groove_width_mm / R
    a = math.pi * R**2 + N * 0.5 * phi * ((R + bore.groove_depth_mm) ** 2 - R**2)
    cav = feats["part"]["cavity_volume_mm3"]
    assert cav > a * L  # wear only adds cavity
    n, sag = sag_on_cylinder(mesh, 20.0)  # the outer cylinder
    assert n > 0 and sag <= TOL * 1.001 + 1e-5


def test_left_hand_twist(tmp_path):
    bore = RifledBore(
        caliber_mm=20.0,
        outer_diameter_mm=30.0,
        length_mm=12.0,
        n_grooves=6,
        groove_width_mm=4.0,
        right_hand=False,
        twist_calibers=None,
        twist_angle_deg=20.0,
    )
    scene = Scene(name="lh", part=bore, mesh=MeshSettings(tolerance_mm=0.01))
    mesh = exported(build(scene, use_cache=False), tmp_path)["part"]
    r = 10.0
    for z in (2.0, 10.0):
        c = -z * math.tan(math.radians(20.0)) / r  # groove 0 centre, θ falling with z
        assert radial_radius(mesh, [z], [c])[0] == pytest.approx(r + 0.5, abs=0.02)
        assert radial_radius(mesh, [z], [c + math.pi / 6])[0] == pytest.approx(r, abs=0.02)
    assert mesh.is_watertight


def test_defect_footprint_matches_the_cad_cut(built):
    """``in_defect_footprint`` (the stripe truth's defect test) against the exported mesh:
    inside the footprint the radial ray meets the defect's floor, outside the plain wall."""
    from boresim.geometry.analytic import (
        defect_floor_radius_mm,
        in_defect_footprint,
        rifled_surface_radius_mm,
    )

    bore, mesh, _ = built
    rng = np.random.default_rng(3)
    for d in bore.defects:
        th0 = math.radians(d.azimuth_deg)
        size = d.diameter_mm if isinstance(d, Pit) else max(d.length_mm, d.width_mm)
        dz = rng.uniform(-0.8 * size, 0.8 * size, 4000)
        da = rng.uniform(-0.8 * size, 0.8 * size, 4000)
        z, th = d.z_mm + dz, th0 + da / R
        p = np.stack([R * np.cos(th), R * np.sin(th), z], 1)
        inside = in_defect_footprint(d, p)
        # points within 0.03 mm of the footprint's edge are left out (tessellation, and the
        # radial ray leaving the prism's wall at a slant)
        shifted = [
            in_defect_footprint(d, p + e) for e in 0.03 * np.array([[0, 0, 1], [0, 0, -1]])
        ] + [
            in_defect_footprint(d, np.stack([R * np.cos(th + s), R * np.sin(th + s), z], 1))
            for s in (0.03 / R, -0.03 / R)
        ]
        clear = np.all([x == inside for x in shifted], axis=0)
        plain0 = rifled_surface_radius_mm(bore, z, th)
        for s in (0.03 / R, -0.03 / R):  # and away from the grooves' edges
            clear &= np.abs(rifled_surface_radius_mm(bore, z, th + s) - plain0) < 1e-9
        assert inside[clear].sum() > 5 and (~inside[clear]).sum() > 100, d.id
        r = radial_radius(mesh, z[clear], th[clear])
        floor = defect_floor_radius_mm(bore, d)
        assert floor == pytest.approx(R + d.depth_mm)
        plain = rifled_surface_radius_mm(bore, z[clear], th[clear])
        want = np.where(inside[clear], np.maximum(plain, floor), plain)
        assert np.abs(r - want).max() < DEPTH_TOL_MM, d.id
