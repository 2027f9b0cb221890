"""Method of images vs a ray trace through the real mirrors; sheet deflection by 2δ."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from boresim import optics as P
from boresim.camera import CameraModel
from boresim.scene import Laser, Mirror, Probe, ProbePose
from boresim.transforms import apply, apply_dir

R_BORE = 50.0


def small_camera() -> CameraModel:
    # JAI CM-140 intrinsics scaled by 1/4 (348×260), with distortion to exercise rays()
    return CameraModel.from_params(
        (348, 260), 492.6, 493.5, 166.5, 135.8, 0.0, (-0.09, 0.17, 0.001, -0.0005, 0.0)
    )


def tilted_probe() -> Probe:
    return Probe(
        camera_mirror=Mirror(z_mm=30.0, angle_deg=45.0, tilt_error_deg=(0.3, -0.2)),
        laser_mirror=Mirror(
            z_mm=80.0, angle_deg=22.5, width_mm=15.0, height_mm=20.0, tilt_error_deg=(-0.1, 0.25)
        ),
        laser_z_mm=120.0,
    )


STATION = ProbePose(z_mm=60.0, roll_deg=33.0, offset_mm=(0.7, -0.4), tilt_deg=(0.5, -0.3))


def test_unfolding_matches_ray_trace_on_cylinder() -> None:
    probe, model = tilted_probe(), small_camera()
    Tb = P.T_bore_probe(STATION)
    q = model.pixel_grid().reshape(-1, 2)
    hit_t, ok_t = P.wall_hits_traced(probe, model, q, Tb, R_BORE)
    hit_u, ok_u = P.wall_hits_unfolded(probe, model, q, Tb, R_BORE)
    assert ok_t.sum() > 0.5 * len(q)
    np.testing.assert_array_equal(ok_t, ok_u)
    err = np.linalg.norm(hit_t[ok_t] - hit_u[ok_t], axis=1)
    assert err.max() <= 1e-6, err.max()
    # and the wall point projects back to its pixel through the virtual camera
    px, _ = P.project_bore_points(model, Tb @ P.T_probe_cam_virtual(probe), hit_u[ok_u])
    assert np.abs(px - q[ok_u]).max() < 1e-6


def tube_with_step() -> trimesh.Trimesh:
    """A bore mesh (bore frame): r = 50 for z < 90, a 1 mm ring step (r = 51) beyond."""
    a = trimesh.creation.annulus(r_min=50.0, r_max=60.0, height=90.0, sections=256)
    a.apply_translation((0, 0, 45.0))
    b = trimesh.creation.annulus(r_min=51.0, r_max=60.0, height=110.0, sections=256)
    b.apply_translation((0, 0, 145.0))
    return trimesh.util.concatenate([a, b])


def test_unfolding_matches_ray_trace_on_mesh() -> None:
    probe, model = tilted_probe(), small_camera()
    Tb = P.T_bore_probe(ProbePose(z_mm=60.0, roll_deg=-20.0))
    mesh = tube_with_step()
    rng = np.random.default_rng(3)
    q = rng.uniform([0, 0], [347, 259], size=(400, 2))
    # real trace: camera → mirror → reflect → first mesh hit
    p_m, d_out, inside = P.trace_camera_via_mirror(probe, model, q)
    o1 = apply(Tb, np.nan_to_num(p_m[inside]))
    d1 = apply_dir(Tb, d_out[inside])
    # unfolded: virtual camera ray, started where it crosses the mirror plane
    Tv = Tb @ P.T_probe_cam_virtual(probe)
    d2 = apply_dir(Tv, model.rays(q[inside]))
    m = P.camera_mirror(probe)
    n_b, c_b = Tb[:3, :3] @ m.normal, apply(Tb, m.point[None])[0]
    t0 = ((c_b - Tv[:3, 3]) @ n_b) / (d2 @ n_b)
    o2 = Tv[:3, 3] + t0[:, None] * d2
    hits = []
    for o, d in ((o1, d1), (o2, d2)):
        _, ray, loc = mesh.ray.intersects_id(o, d, multiple_hits=False, return_locations=True)
        out = np.full((len(o), 3), np.nan)
        out[ray] = loc
        hits.append(out)
    ok = np.isfinite(hits[0]).all(1)
    assert ok.sum() > 300
    np.testing.assert_array_equal(ok, np.isfinite(hits[1]).all(1))
    err = np.linalg.norm(hits[0][ok] - hits[1][ok], axis=1)
    assert err.max() <= 1e-6, err.max()


@pytest.mark.parametrize("delta_deg", [0.1, 0.5, 2.0])
def test_laser_mirror_tilt_turns_sheet_by_two_delta(delta_deg: float) -> None:
    laser = Laser()
    base = P.sheet_planes_probe(Probe(), laser, 100.0)[0]
    tilted_probe_ = Probe(
        laser_mirror=Mirror(
            z_mm=80.0,
            angle_deg=22.5,
            width_mm=15.0,
            height_mm=20.0,
            tilt_error_deg=(delta_deg, 0.0),
        )
    )
    tilted = P.sheet_planes_probe(tilted_probe_, laser, 100.0)[0]
    angle = math.atan2(np.linalg.norm(np.cross(base.n, tilted.n)), abs(base.n @ tilted.n))
    assert angle == pytest.approx(2.0 * math.radians(delta_deg), rel=1e-9)
    # nominal sheet: leaves at 45° to the axis, contains the fan direction (probe y)
    assert abs(base.n @ [0.0, 1.0, 0.0]) < 1e-12
    assert np.allclose(np.abs(base.n), [math.sqrt(0.5), 0.0, math.sqrt(0.5)])


def test_camera_mirror_tilt_turns_view_by_two_delta() -> None:
    d = math.radians(0.4)
    a = P.T_probe_cam_virtual(Probe())[:3, 2]
    p2 = Probe(camera_mirror=Mirror(z_mm=30.0, angle_deg=45.0, tilt_error_deg=(0.4, 0.0)))
    b = P.T_probe_cam_virtual(p2)[:3, 2]
    assert math.acos(np.clip(a @ b, -1, 1)) == pytest.approx(2 * d, rel=1e-6)
    assert np.allclose(a, [1.0, 0.0, 0.0])  # the view leaves radially (+x)


def test_groove_moves_stripe_by_depth_along_axis() -> None:
    # Shao 2018 §2: a groove of depth d moves the stripe along the axis by d·tan 45° = d
    pl = P.sheet_planes_probe(Probe(), Laser(), 100.0)[0]
    z = [(pl.d - pl.n[0] * r) / pl.n[2] for r in (R_BORE, R_BORE + 1.0)]
    assert z[0] - z[1] == pytest.approx(1.0, abs=1e-12)


def test_camera_aperture_mask_is_the_mirror_ellipse() -> None:
    model = small_camera()
    small = Probe(camera_mirror=Mirror(z_mm=30.0, angle_deg=45.0, width_mm=10.0, height_mm=8.0))
    mask = P.camera_aperture_mask(small, model)
    assert 0 < mask.sum() < mask.size
    cov = P.camera_aperture_coverage(small, model, supersample=4)
    assert np.all((cov >= 0) & (cov <= 1))
    assert np.all(cov[mask] > 0)
    # hits of masked pixels lie on the ellipse; |a|²+|b|² ≤ 1 (and > 1 just outside)
    p, _, inside = P.trace_camera_via_mirror(small, model, model.pixel_grid().reshape(-1, 2))
    m = P.camera_mirror(small)
    rel = p - m.point
    e = (rel @ m.axis_w / m.half_w_mm) ** 2 + (rel @ m.axis_h / m.half_h_mm) ** 2
    assert np.all(e[inside] <= 1.0) and np.all(e[~inside & np.isfinite(e)] > 1.0)
