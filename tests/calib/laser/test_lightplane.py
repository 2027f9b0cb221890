"""Light-plane calibration by cross ratio on the step target (Shao 2018 §3.3 Eq. 5, Table 2).

Synthetic: the Shao 2018 camera (JAI CM-140 intrinsics of Table 1, with distortion) sees the
3-step target (4 points at 4 mm per row, :mod:`boresim.geometry.targets` layout) at about
200 mm in 14 poses; a light plane at 30° to the optical axis crosses every row near its
middle. Feature points and stripe centres get iid Gaussian noise from a seeded generator;
the chain (undistort, row and stripe lines, Eq. 5, pose by PnP with the intrinsics, SVD
plane) runs and is scored against the true plane as angles (mrad) and offsets (µm).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from boresim.calib import laser as LP
from boresim.camera import CameraModel
from boresim.geom import Plane
from boresim.synth.laser import step_target_rows, synthesize_step_views
from boresim.transforms import apply, euler_xyz_deg, make_T

CAM = CameraModel.from_params(
    (1392, 1040), 1970.478, 1973.91, 666.158, 543.303, 0.0, (-0.091, 0.168, 0.0, 0.0, 0.0)
)
PHI = math.radians(30.0)
PLANE = Plane(np.array([math.cos(PHI), 0.0, math.sin(PHI)]), math.sin(PHI) * 200.0)
ROWS = step_target_rows(3, 4, 4.0, 10.0, 5.0)
FACES = [((k - 0.5) * 10.0, (k + 0.5) * 10.0) for k in range(3)]


def target_poses(rng: np.random.Generator, n: int) -> list[np.ndarray]:
    out = []
    centre = np.array([6.0, 10.0, -5.0])
    for _ in range(n):
        R = euler_xyz_deg(rng.uniform([-10, -4, -4], [10, 4, 4]))
        t = np.array([rng.uniform(-2, 2), rng.uniform(-10, 10), 200 + rng.uniform(-6, 6)])
        out.append(make_T(R, t - R @ centre))
    return out


POSES = target_poses(np.random.default_rng(0), 14)


# --------------------------------------------------------------------------- cross ratio


@settings(max_examples=50, deadline=None)
@given(
    st.lists(st.floats(-50, 50), min_size=4, max_size=4, unique=True),
    st.floats(0.2, 5.0),
    st.floats(-0.01, 0.01),
    st.floats(-20, 20),
)
def test_cross_ratio_is_projective_invariant(
    pts: list[float], a: float, c: float, b: float
) -> None:
    x = np.array(pts)
    y = (a * x + b) / (c * x + 1.0)
    if (
        np.any(np.abs(c * x + 1.0) < 0.2)
        or np.min(np.abs(np.subtract.outer(x, x)) + np.eye(4)) < 1e-2
    ):
        return
    assert LP.cross_ratio(*y) == pytest.approx(LP.cross_ratio(*x), rel=1e-6, abs=1e-9)


def test_eq5_equals_line_homography_for_three_points() -> None:
    rng = np.random.default_rng(1)
    for _ in range(20):
        s = np.array([0.0, 4.0, 12.0])
        h = np.array([rng.uniform(20, 40), rng.uniform(-5, 5), rng.uniform(-0.02, 0.02)])
        t = (s - h[1]) / (h[0] - h[2] * s)  # inverse map: image coordinates of the points
        t_c = rng.uniform(t.min(), t.max())
        s_c = LP.position_from_cross_ratio(t, s, t_c)
        hh = LP.line_homography(t, s)
        assert LP.apply_line_homography(hh, t_c) == pytest.approx(s_c, abs=1e-9)
        assert (h[0] * t_c + h[1]) / (h[2] * t_c + 1) == pytest.approx(s_c, abs=1e-9)
    # More than three points: least squares recovers an exact map.
    t4 = np.array([-3.0, -1.0, 1.5, 3.0])
    s4 = LP.apply_line_homography([2.0, 5.0, 0.05], t4)
    np.testing.assert_allclose(LP.line_homography(t4, s4), [2.0, 5.0, 0.05], atol=1e-9)


# --------------------------------------------------------------------------- chain


def test_noise_free_chain_recovers_the_plane() -> None:
    rng = np.random.default_rng(2)
    views, truth = synthesize_step_views(
        CAM, PLANE, ROWS, POSES, face_y_mm=FACES, sigma_feature_px=0, sigma_stripe_px=0, rng=rng
    )
    res = LP.calibrate_light_plane(views, CAM)
    assert res, res
    assert isinstance(res, LP.LightPlaneResult)
    np.testing.assert_allclose(res.control.target_mm, np.concatenate(truth), atol=1e-9)
    assert LP.plane_angle_rad(res.plane, PLANE) < 1e-10
    assert abs(LP.plane_offset_error_mm(res.plane, PLANE)) < 1e-8
    assert len(res.control.cam_mm) == 42
    assert res.to_dict()["ok"] is True


def test_one_view_is_degenerate_collinear() -> None:
    rng = np.random.default_rng(3)
    views, _ = synthesize_step_views(
        CAM,
        PLANE,
        ROWS,
        POSES[:2],
        face_y_mm=FACES,
        sigma_feature_px=0.1,
        sigma_stripe_px=0.1,
        rng=rng,
    )
    # The rows of a step target are parallel lines in one plane: one view's control
    # points are collinear whatever the pose.
    res = LP.calibrate_light_plane(views[:1], CAM)
    assert not res and "collinear" in res.reason  # type: ignore[union-attr]
    assert LP.calibrate_light_plane(views, CAM)
    empty = LP.StepTargetView(views[0].rows_object_mm, views[0].rows_image_px, np.zeros((0, 2)))
    r = LP.calibrate_light_plane([empty], CAM)
    assert not r and "no control point" in r.reason  # type: ignore[union-attr]
    assert not LP.fit_plane(np.zeros((2, 3)))


def _monte_carlo(sig_f: float, sig_s: float, n: int, seed: int) -> dict[str, float]:
    rng = np.random.default_rng(seed)
    cam_true = np.concatenate(
        [
            apply(T, X)
            for T, X in zip(
                POSES,
                synthesize_step_views(
                    CAM,
                    PLANE,
                    ROWS,
                    POSES,
                    face_y_mm=FACES,
                    sigma_feature_px=0,
                    sigma_stripe_px=0,
                    rng=rng,
                )[1],
                strict=True,
            )
        ]
    )
    ang, off, cp, reported = [], [], [], []
    for _ in range(n):
        views, _ = synthesize_step_views(
            CAM,
            PLANE,
            ROWS,
            POSES,
            face_y_mm=FACES,
            sigma_feature_px=sig_f,
            sigma_stripe_px=sig_s,
            rng=rng,
        )
        res = LP.calibrate_light_plane(views, CAM)
        assert isinstance(res, LP.LightPlaneResult)
        ang.append(LP.plane_angle_rad(res.plane, PLANE))
        off.append(LP.plane_offset_error_mm(res.plane, PLANE))
        cp.append(PLANE.distance(res.control.cam_mm))
        reported.append(res.fit.angle_std_rad)
    sigma_cp = float(np.std(np.concatenate(cp)))
    cov = LP.plane_covariance(cam_true, PLANE, sigma_cp)
    return {
        "angle_rms": float(np.sqrt(np.mean(np.square(ang)))),
        "angle_bound": math.sqrt(cov[0, 0] + cov[1, 1]),
        "offset_rms": float(np.sqrt(np.mean(np.square(off)))),
        "offset_bound": math.sqrt(cov[2, 2]),
        "reported": float(np.mean(reported)),
        "sigma_cp": sigma_cp,
    }


def test_plane_error_vs_fit_bound_stripe_noise_only() -> None:
    # Exact feature points: control-point errors come from independent face-line fits and
    # the plane fit attains σ²(JᵀJ)⁻¹.
    m = _monte_carlo(0.0, 0.1, 40, 4)
    assert 0.7 <= m["angle_rms"] / m["angle_bound"] <= 1.35
    assert 0.7 <= m["offset_rms"] / m["offset_bound"] <= 1.35
    assert 0.6 <= m["reported"] / m["angle_bound"] <= 1.5


def test_plane_error_with_feature_noise() -> None:
    # With noisy feature points the pose of each view (12 points on a 12 × 20 mm target at
    # 200 mm) is uncertain mostly in depth: the errors of a view's control points are shared,
    # so the iid bound is beaten by a known factor (~1.6, docs/calibration.md) — not more.
    m = _monte_carlo(0.1, 0.1, 25, 5)
    r = m["angle_rms"] / m["angle_bound"]
    assert 1.0 <= r <= 2.5
    assert m["angle_rms"] < 8e-3  # rad: 4 mrad measured
    assert m["sigma_cp"] < 0.15  # mm along the normal


def test_table2_distances() -> None:
    """Shao 2018 Table 2 in shape: 4 feature points of a row lying in the light plane."""
    rng = np.random.default_rng(6)
    views, _ = synthesize_step_views(
        CAM,
        PLANE,
        ROWS,
        POSES,
        face_y_mm=FACES,
        sigma_feature_px=0.1,
        sigma_stripe_px=0.1,
        rng=rng,
    )
    res = LP.calibrate_light_plane(views, CAM)
    assert isinstance(res, LP.LightPlaneResult)
    # Check pose: target x along the camera y axis, in the plane (which contains it).
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    row = ROWS[1]
    T = make_T(R, np.array([0.0, -6.0, 200.0]) - R @ row[0])
    X = apply(T, row)
    assert np.max(np.abs(PLANE.distance(X))) < 1e-9
    q = CAM.project(X) + 0.1 * rng.standard_normal((4, 2))
    d = LP.table2_distances(CAM, res.plane, q)
    assert list(d) == list(LP.SHAO2018_TABLE2_MM)
    for name, (standard, paper) in LP.SHAO2018_TABLE2_MM.items():
        assert abs(d[name] - standard) < 0.06, name  # paper: 0.037–0.125 mm
        assert abs(paper - standard) < 0.13


def test_plane_transform_and_triangulation() -> None:
    from boresim.transforms import reflection

    H = reflection([0.7071, 0.0, -0.7071], [0.0, 0.0, 30.0])  # a mirror image (det −1)
    pl = PLANE.transformed(H, "virtual")
    back = pl.transformed(H)
    assert LP.plane_angle_rad(back, PLANE) < 1e-12 and back.d == pytest.approx(PLANE.d)
    q = np.array([[600.0, 500.0], [700.0, 300.0]])
    X = LP.triangulate(CAM, PLANE, q)
    assert np.max(np.abs(PLANE.distance(X))) < 1e-9
    np.testing.assert_allclose(CAM.project(X), q, atol=1e-7)
