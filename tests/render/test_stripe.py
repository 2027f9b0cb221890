"""Rendered laser stripes vs the analytic centreline (docs/rendering.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from boresim.render.common import RenderError
from boresim.render.frames import RenderedFrame
from boresim.render.stripe import StripeSource
from boresim.scene import (
    CalibrationCylinder,
    Camera,
    Laser,
    Mirror,
    Probe,
    ProbePose,
    Scene,
    SteppedGroove,
    Trajectory,
)

SPP = 16


def stripe_scene(
    stations: list[ProbePose],
    sections: list[SteppedGroove] | None = None,
    probe: Probe | None = None,
) -> Scene:
    # 1/4-scale JAI CM-140 (348×260); a 0.8 mm sheet gives a stripe σ ≈ 1.5 px here
    return Scene(
        name="test-stripe",
        part=CalibrationCylinder(sections=sections or []),
        probe=probe or Probe(),
        laser=Laser(thickness_mm=0.8, power_mw=5.0),
        camera=Camera(
            image_size=(348, 260),
            fx_px=492.6,
            fy_px=493.5,
            cx_px=166.5,
            cy_px=135.8,
            dist=(-0.09, 0.17, 0.0, 0.0, 0.0),
        ),
        trajectory=Trajectory(probe_poses=stations),
    )


def render_all(scene: Scene, variant: str) -> list[RenderedFrame]:
    src = StripeSource(max_depth=2)
    out = []
    for spec in src.specs(scene):
        spec.params["spp"] = SPP
        out.append(src.render(scene, spec, variant))
    return out


def centroid_per_column(img: np.ndarray, v_truth: np.ndarray, half: int = 8) -> np.ndarray:
    """Plain grey centroid in a ±half window around the truth row (noise-free image)."""
    h = img.shape[0]
    out = np.full(len(v_truth), np.nan)
    for u, v0 in enumerate(v_truth):
        if not np.isfinite(v0) or v0 < half or v0 > h - 1 - half:
            continue
        rows = np.arange(round(v0) - half, round(v0) + half + 1)
        col = img[rows, u].astype(np.float64)
        out[u] = (rows * col).sum() / col.sum()
    return out


def interior(v: np.ndarray, margin: int = 6) -> np.ndarray:
    """Columns with truth, away from the stripe's ends (the laser-mirror aperture edge)."""
    ok = np.isfinite(v)
    idx = np.nonzero(ok)[0]
    keep = np.zeros_like(ok)
    keep[idx.min() + margin : idx.max() - margin] = True
    return ok & keep


def test_stripe_centre_matches_centreline_on_smooth_wall(variant: str) -> None:
    fr = render_all(stripe_scene([ProbePose(z_mm=50.0, roll_deg=10.0)]), variant)[0]
    v = fr.truth["stripe_px"][0, :, 1]
    c = centroid_per_column(fr.photons, v)
    ok = interior(v) & np.isfinite(c)
    assert ok.sum() > 150
    err = c[ok] - v[ok]
    assert abs(err.mean()) <= 0.05, err.mean()
    assert np.sqrt(np.mean(err**2)) <= 0.05
    # truth is on the sheet plane and on the wall
    p = fr.truth["position_cam_mm"][0][ok]
    n, d = fr.truth["planes_cam"][0, :3], fr.truth["planes_cam"][0, 3]
    assert np.abs(p @ n - d).max() < 1e-9
    pb = fr.truth["position_bore_mm"][0][ok]
    assert np.abs(np.hypot(pb[:, 0], pb[:, 1]) - 50.0).max() < 1e-9
    assert fr.meta["kind"] == "stripe" and len(fr.meta["laser"]["planes_cam"]) == 1


def test_ring_step_moves_stripe_by_its_depth(variant: str) -> None:
    step = SteppedGroove(
        orientation="ring",
        start_mm=100.0,
        length_mm=30.0,
        n_steps=1,
        step_width_mm=30.0,
        step_depth_mm=1.0,
    )
    # stripe on the nominal wall (z ≈ 70) and on the 1 mm deep ring floor (z ≈ 115)
    a, b = render_all(stripe_scene([ProbePose(z_mm=40.0), ProbePose(z_mm=85.0)], [step]), variant)
    va, vb = a.truth["stripe_px"][0, :, 1], b.truth["stripe_px"][0, :, 1]
    assert np.nanmax(b.truth["depth_mm"]) == 1.0 and np.nanmin(b.truth["depth_mm"]) == 1.0
    # the analytic move: d·tan 45° = 1 mm along the axis, relative to the probe (centre column)
    u0 = int(np.nanargmin(np.abs(a.truth["position_bore_mm"][0, :, 1])))
    dz = (b.truth["position_bore_mm"][0, u0, 2] - 85.0) - (
        a.truth["position_bore_mm"][0, u0, 2] - 40.0
    )
    assert dz == pytest.approx(-1.0, abs=2e-3)
    ca, cb = centroid_per_column(a.photons, va), centroid_per_column(b.photons, vb)
    ok = interior(va) & interior(vb) & np.isfinite(ca) & np.isfinite(cb)
    moved, truth_moved = cb[ok] - ca[ok], vb[ok] - va[ok]
    assert np.abs(truth_moved).min() > 3.0  # a real move, several pixels
    ratio = moved.mean() / truth_moved.mean()
    assert ratio == pytest.approx(1.0, abs=0.02), ratio


def test_mirror_tilt_moves_sheet_and_stripe(variant: str) -> None:
    delta = 0.3
    tilted = Probe(
        laser_mirror=Mirror(
            z_mm=80.0, angle_deg=22.5, width_mm=15.0, height_mm=20.0, tilt_error_deg=(delta, 0.0)
        )
    )
    st = [ProbePose(z_mm=50.0)]
    (a,) = render_all(stripe_scene(st), variant)
    (b,) = render_all(stripe_scene(st, probe=tilted), variant)
    na, nb = a.truth["planes_bore"][0, :3], b.truth["planes_bore"][0, :3]
    angle = math.atan2(np.linalg.norm(np.cross(na, nb)), na @ nb)
    assert angle == pytest.approx(2 * math.radians(delta), rel=1e-9)
    va, vb = a.truth["stripe_px"][0, :, 1], b.truth["stripe_px"][0, :, 1]
    ca, cb = centroid_per_column(a.photons, va), centroid_per_column(b.photons, vb)
    ok = interior(va) & interior(vb) & np.isfinite(ca) & np.isfinite(cb)
    assert abs(np.mean(cb[ok] - vb[ok])) <= 0.05
    truth_moved = vb[ok] - va[ok]
    assert np.abs(truth_moved).min() > 1.0
    assert (cb[ok] - ca[ok]).mean() / truth_moved.mean() == pytest.approx(1.0, abs=0.02)


def test_unimageable_scenes_raise_clear_errors(variant: str) -> None:
    with pytest.raises(RenderError, match="not inside the bore"):
        StripeSource().specs(stripe_scene([ProbePose(z_mm=50.0, offset_mm=(55.0, 0.0))]))
    away = Probe(
        laser_mirror=Mirror(
            z_mm=80.0, angle_deg=22.5, width_mm=15.0, height_mm=20.0, tilt_error_deg=(25.0, 0.0)
        )
    )
    scene = stripe_scene([ProbePose(z_mm=50.0)], probe=away)
    spec = StripeSource().specs(scene)[0]
    with pytest.raises(RenderError, match="meets the wall nowhere"):
        StripeSource().render(scene, spec, variant)
    with pytest.raises(RenderError, match=r"scene\.laser"):
        StripeSource().specs(
            stripe_scene([ProbePose(z_mm=50.0)]).model_copy(update={"laser": None})
        )
