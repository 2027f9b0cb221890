"""The Mitsuba sensor shoots the rays of the exact camera model (docs/conventions.md, §4)."""

from __future__ import annotations

import numpy as np
import pytest
from render_helpers import distorted_camera

from boresim.transforms import apply, euler_xyz_deg, invert, make_T, reflection

PLANE_Z_MM = 500.0


def _render_positions(cam, T_world_cam, plane_T, *, centre_rays, spp=1, refl=None, seed=0):
    import mitsuba as mi

    from boresim.render.sensor import sensor_dict

    # A plane (mm) at z = 500 in the camera frame, mapped by plane_T. The rectangle is kept
    # small (700 mm half-width): Mitsuba intersects in the shape's local frame in float32,
    # so a larger scale costs hit-point precision (5000 mm: 1e-3 px equivalent).
    to_world = mi.ScalarTransform4f(
        np.asarray(plane_T, dtype=np.float64)
    ) @ mi.ScalarTransform4f().translate([0.0, 0.0, PLANE_Z_MM]).scale([700.0, 700.0, 1.0])
    scene = mi.load_dict(
        {
            "type": "scene",
            "integrator": {"type": "aov", "aovs": "pos:position"},
            "sensor": sensor_dict(
                cam,
                T_world_cam,
                spp,
                reflection=refl,
                centre_rays=centre_rays,
                sampler="independent",
                seed=seed,
            ),
            "plane": {"type": "rectangle", "to_world": to_world},
        }
    )
    img = np.array(mi.render(scene, spp=spp), dtype=np.float64)
    assert img.dtype == np.float64 and img.shape[:2] == (cam.image_size[1], cam.image_size[0])
    return img[..., -3:].reshape(-1, 3)


def _pixel_errors(model, p_cam):
    q = model.pixel_grid().reshape(-1, 2)
    err = np.linalg.norm(model.project(p_cam) - q, axis=1)
    # In centre-ray mode the sensor snaps the float32 film position to its pixel; a sample
    # within float32 rounding of a pixel edge lands in the neighbour (measured: 4 of 76800).
    whole = np.abs(err - 1.0) < 0.01
    return err[~whole], whole.mean()


def test_pixel_centre_rays_match_camera_model(variant):
    cam = distorted_camera((320, 240))
    model = cam.model()
    p = _render_positions(cam, np.eye(4), np.eye(4), centre_rays=True)
    err, snapped = _pixel_errors(model, p)
    assert snapped < 1e-3
    assert err.max() < 2e-3, f"max {err.max():.2e} px"
    assert np.median(err) < 5e-4
    # Same check in 3D against the analytic rays of CameraModel.rays.
    d = model.rays(model.pixel_grid().reshape(-1, 2))
    p_true = d * (PLANE_Z_MM / d[:, 2:3])
    dist_px = np.linalg.norm(p - p_true, axis=1) * model.fx / PLANE_Z_MM
    assert np.median(dist_px) < 5e-4


def test_jittered_samples_stay_in_their_pixel(variant):
    """Film position ↔ pixel: (0, 0) is the centre of the top-left pixel (no half-pixel bug)."""
    cam = distorted_camera((320, 240))
    model = cam.model()
    p = _render_positions(cam, np.eye(4), np.eye(4), centre_rays=False, seed=3)
    off = model.project(p) - model.pixel_grid().reshape(-1, 2)
    assert np.abs(off).max() < 0.5 + 1e-3
    # uniform jitter over the pixel: mean 0, variance 1/12
    assert np.all(np.abs(off.mean(axis=0)) < 0.005)
    assert np.allclose(off.var(axis=0), 1.0 / 12.0, rtol=0.02)


def test_reflected_sensor_transform(variant):
    """A to_world with det −1 (method of images) renders the mirror image exactly."""
    cam = distorted_camera((320, 240))
    model = cam.model()
    T = make_T(euler_xyz_deg((10.0, -20.0, 5.0)), (30.0, -10.0, 40.0))
    H = reflection((0.3, 0.1, 1.0), (0.0, 0.0, 200.0))
    assert np.linalg.det(H[:3, :3]) < 0
    p_world = _render_positions(cam, T, H @ T, centre_rays=True, refl=H)
    # The plane, seen through the virtual camera H @ T, is H @ T @ (plane in the camera frame).
    p_cam = apply(invert(H @ T), p_world)
    err, snapped = _pixel_errors(model, p_cam)
    assert snapped < 1e-3
    assert err.max() < 2e-3


def test_thin_lens_focus_plane(variant):
    """With a thin lens, every ray through a pixel meets the focus plane at the pinhole point."""
    cam = distorted_camera((160, 120), aperture_radius_mm=3.0, focus_distance_mm=PLANE_Z_MM)
    model = cam.model()
    p = _render_positions(cam, np.eye(4), np.eye(4), centre_rays=True, seed=5)
    err = np.linalg.norm(model.project(p) - model.pixel_grid().reshape(-1, 2), axis=1)
    err = err[np.abs(err - 1.0) > 0.01]
    assert err.max() < 5e-3
    # Off the focus plane the aperture blurs. At z = 1.5·focus a ray from aperture point a
    # lands 0.5·a/z off the pinhole ray in normalised coordinates: median 0.5·(r/√2)/z
    # for a uniform disc of radius r.
    z = 1.5 * PLANE_Z_MM
    p2 = _render_positions(
        cam, np.eye(4), make_T(np.eye(3), (0, 0, z - PLANE_Z_MM)), centre_rays=True, seed=6
    )
    d = model.rays(model.pixel_grid().reshape(-1, 2))
    spread = np.linalg.norm(p2[:, :2] / p2[:, 2:3] - d[:, :2] / d[:, 2:3], axis=1)
    expected = 0.5 * (3.0 / np.sqrt(2.0)) / z
    assert np.median(spread) == pytest.approx(expected, rel=0.05)


def test_sensor_dict_films_are_float32_box(variant):
    from boresim.render.sensor import sensor_dict

    d = sensor_dict(distorted_camera(), np.eye(4), 4)
    assert d["film"]["component_format"] == "float32"
    assert d["film"]["rfilter"] == {"type": "box"}
    with pytest.raises(ValueError):
        sensor_dict(distorted_camera(), np.diag([2.0, 1.0, 1.0, 1.0]), 4)
