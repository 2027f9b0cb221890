"""Groove depth, wear and mirror tilt from stripe displacement (Shao 2018 §4.3; docs/anchors.md).

Synthetic probe (render's conventions): the Shao 2018 camera sees a 100 mm bore radially through
the 45° mirror (unfolded distance Z = 80 mm); the sheet leaves the laser mirror at 45°. Stripe
positions come from the exact intersection of the sheet with the wall ``r = R + depth(z, θ)``
(:func:`synthetic_probe_stripe`), plus per-column noise σ_v = 0.05 px (Steger at A/σ ≈ 30).

Tolerance (justified from the noise): a plateau of L columns has σ_h = √2·σ_v·Z/(f·cot β)/√L
(0.1–0.2 µm here); tests allow ``DEPTH_TOL_SIGMAS``·σ_h plus ``DEPTH_MODEL_FLOOR_MM`` (5 µm),
the measured residual of the depth–displacement polynomial (2 µm RMS) with margin.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from boresim.calib import laser as G
from boresim.calib.laser import tolerances as tol
from boresim.camera import CameraModel
from boresim.optics import ProbeView, probe_view_nominal
from boresim.synth.laser import synthetic_probe_stripe

CAM = CameraModel.from_params(
    (1392, 1040), 1970.478, 1973.91, 666.158, 543.303, 0.0, (-0.091, 0.168, 0.0, 0.0, 0.0)
)
R = 50.0
SIG = 0.05


def stepped(t0: float, n: int = 4):
    def f(z, th):
        a = (th - t0) * R
        d = np.zeros_like(th)
        for k in range(1, n + 1):
            d = np.where((a >= -8 + 4 * (k - 1)) & (a < -8 + 4 * k), float(k), d)
        return d

    return f


def flat(z, th):
    return np.zeros_like(th)


def ring(depth: float, z0: float, z1: float):
    return lambda z, th: np.where((z >= z0) & (z < z1), depth, 0.0)


def _calibrate(view: ProbeView, rng: np.random.Generator, u_degree: int = 2):
    vref = np.nanmean(
        [synthetic_probe_stripe(view, flat, [0.0], sigma_px=SIG, rng=rng) for _ in range(4)],
        axis=0,
    )
    prof = [
        synthetic_probe_stripe(view, stepped(t0), [0, 1, 2, 3, 4], sigma_px=SIG, rng=rng) - vref
        for t0 in (-0.3, -0.15, 0.0, 0.15, 0.3)  # five probe rolls
    ]
    rel = G.calibrate_depth_relation(prof, 1.0, 4, u_degree=u_degree)
    assert rel, rel
    return vref, rel


def test_depth_sigma_formula() -> None:
    # √2·σ·Z/(f·tanθ)/√L with θ = 45°: 0.05 px at Z = 80 mm, f = 1974 px, L = 100.
    s = G.depth_sigma_mm(0.05, 80.0, 1974.0, math.pi / 4, 100)
    assert s == pytest.approx(math.sqrt(2) * 0.05 * 80 / 1974 / 10, rel=1e-12)
    assert G.tilt_depth_ratio(math.pi / 4, math.pi / 4) == 1.0


def test_relation_and_triangulation_noise_free() -> None:
    view = probe_view_nominal(CAM, R)
    vref = synthetic_probe_stripe(view, flat, [0.0])
    v = synthetic_probe_stripe(view, stepped(0.0), [0, 1, 2, 3, 4])
    rel = G.calibrate_depth_relation([v - vref], 1.0, 4)
    assert isinstance(rel, G.DepthRelation) and rel.residual_mm < tol.DEPTH_MODEL_FLOOR_MM
    pds = G.plateau_depths(v, vref, rel, view)
    got = sorted(round(p.triangulated_mm, 6) for p in pds)
    assert got == [0.0, 0.0, 1.0, 2.0, 3.0, 4.0]
    for p in pds:
        assert abs(p.relative_mm - round(p.triangulated_mm)) < 2 * tol.DEPTH_MODEL_FLOOR_MM
        if p.triangulated_mm > 0.5:  # the 4 mm steps, as arcs (edges trimmed)
            assert 3.4 < p.arc_mm < 4.0
    assert not G.calibrate_depth_relation([np.full(100, np.nan)], 1.0, 4)
    # Without a laser calibration (no reference stripe) the steps are still separated, on
    # the triangulated depth profile, not merged into one plateau.
    pds = G.plateau_depths(v, None, None, view)
    assert sorted(round(p.triangulated_mm, 6) for p in pds) == got
    assert all(math.isnan(p.relative_mm) for p in pds)


def test_groove_arrays_1_and_2_mm() -> None:
    rng = np.random.default_rng(11)
    view = probe_view_nominal(CAM, R)
    vref, rel = _calibrate(view, rng)
    for depth in (1.0, 2.0):
        v = synthetic_probe_stripe(view, ring(depth, 29.0, 32.0), [0, depth], sigma_px=SIG, rng=rng)
        deep = [p for p in G.plateau_depths(v, vref, rel, view) if p.relative_mm > 0.5 * depth]
        assert deep
        for p in deep:
            s_h = G.depth_sigma_mm(SIG, 80.0, CAM.fy, math.pi / 4, p.n)
            tol_mm = tol.DEPTH_TOL_SIGMAS * s_h + tol.DEPTH_MODEL_FLOOR_MM
            assert abs(p.relative_mm - depth) < tol_mm
            assert abs(p.triangulated_mm - depth) < tol.DEPTH_TOL_SIGMAS * s_h * 1.5


def test_one_relation_for_the_field_is_biased_at_the_edges() -> None:
    # The paper's single relation (u_degree = 0) misreads grooves seen off the image
    # centre by several % (here 2 mm read ~1.5 % long): the wall is further and oblique.
    rng = np.random.default_rng(12)
    view = probe_view_nominal(CAM, R)
    vref, rel0 = _calibrate(view, rng, u_degree=0)
    v = synthetic_probe_stripe(view, ring(2.0, 29.0, 32.0), [0, 2.0])
    deep = [p for p in G.plateau_depths(v, vref, rel0, view) if p.relative_mm > 1.0]
    assert max(abs(p.relative_mm - 2.0) for p in deep) > 0.01


def test_wear_profile_recovered() -> None:
    rng = np.random.default_rng(13)

    def growth(z):
        return np.interp(z, [0.0, 30.0, 80.0, 150.0], [0.6, 0.4, 0.1, 0.0])

    v0 = probe_view_nominal(CAM, R)
    vref, rel = _calibrate(v0, rng)
    for z_st in (0.0, 20.0, 60.0, 110.0):
        view = probe_view_nominal(CAM, R, z_st)
        v = synthetic_probe_stripe(view, lambda z, th: growth(z) / 2, None, sigma_px=SIG, rng=rng)
        (p,) = G.plateau_depths(v, vref, rel, view, jump_px=5.0)
        truth = float(growth(p.z_mm))
        assert 2 * p.triangulated_mm == pytest.approx(truth, abs=2e-3)
        # relative method: growth varies along the stripe's z, the median reads near truth
        assert 2 * p.relative_mm == pytest.approx(truth, abs=0.02)


def test_mirror_tilt_depth_bias() -> None:
    """A laser-mirror tilt δ turns the sheet by 2δ; the nominal relation then reads
    d·cot(45° + 2δ)/cot 45°; the relation calibrated with the tilted probe does not."""
    from boresim.optics import mirror_plane, reflect
    from boresim.scene import Mirror

    delta = math.radians(0.5)
    m0 = Mirror(z_mm=80.0, angle_deg=22.5)
    m1 = Mirror(z_mm=80.0, angle_deg=22.5, tilt_error_deg=(math.degrees(delta), 0.0))
    d0 = reflect(np.array([0.0, 0.0, -1.0]), mirror_plane(m0, "laser")[1])
    d1 = reflect(np.array([0.0, 0.0, -1.0]), mirror_plane(m1, "laser")[1])
    beta0 = math.atan2(d0[0], -d0[2])
    beta1 = math.atan2(d1[0], -d1[2])
    assert beta0 == pytest.approx(math.pi / 4, abs=1e-12)
    assert abs(beta1 - beta0) == pytest.approx(2 * delta, rel=1e-9)  # tilt δ → 2δ
    rng = np.random.default_rng(14)
    nominal = probe_view_nominal(CAM, R)
    tilted = probe_view_nominal(CAM, R, sheet_rotation_rad=beta1 - beta0)
    _, rel_n = _calibrate(nominal, rng)
    vref_t, rel_t = _calibrate(tilted, rng)
    cot_only = G.tilt_depth_ratio(beta0, beta1)
    # d cot β/dβ = −2 at 45°, and β turns by ∓2δ: cot β′/cot β ≈ 1 ± 4δ
    assert cot_only - 1 == pytest.approx(-2 * (beta1 - beta0), rel=0.02)
    # The trace on the wall moves by L·Δcot (L = R = 50 mm from the laser mirror) off the
    # camera's axis point (Z = 80 mm): perspective takes back the share L/Z of the bias.
    ratio = G.tilt_depth_ratio(beta0, beta1, laser_to_wall_mm=R, camera_to_wall_mm=80.0)
    for depth in (1.0, 2.0):
        v = synthetic_probe_stripe(tilted, ring(depth, 29.0, 32.0), [0, depth])
        biased = [p for p in G.plateau_depths(v, vref_t, rel_n) if p.relative_mm > 0.5 * depth]
        fair = [p for p in G.plateau_depths(v, vref_t, rel_t) if p.relative_mm > 0.5 * depth]
        bias_pred = depth * (ratio - 1.0)
        assert biased
        for p in biased:  # within 15 % of the predicted bias (+13 µm per mm at δ = 0.5°)
            assert p.relative_mm - depth == pytest.approx(bias_pred, rel=0.15)
        for p in fair:
            assert abs(p.relative_mm - depth) < tol.DEPTH_MODEL_FLOOR_MM


def test_segments_and_failures() -> None:
    x = np.r_[np.zeros(20), np.full(20, -10.0), np.full(3, np.nan), np.full(20, -20.0)]
    segs = G.segment_profile(x)
    assert [round(s.value) for s in segs] == [0, -10, -20]
    assert not G.fit_depth_relation([1.0, 2.0], [0.0, 0.0])
    both = [np.r_[np.zeros(30), np.full(30, 10.0), np.full(30, -10.0)]]
    r = G.calibrate_depth_relation(both, 1.0, 4)
    assert not r and "both sides" in r.reason  # type: ignore[union-attr]
