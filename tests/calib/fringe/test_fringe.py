"""Fringe decoding against exact truth: patterns, trapezoid ratio, N-step CRLB, unwrapping.

Figures pinned here are docs/anchors.md (trapezoid vs blur; N-step phase CRLB).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from boresim.calib import fringe as F
from boresim.geom import Plane
from boresim.synth import fringe as SF
from boresim.synth import projector as SP

REPO = Path(__file__).resolve().parents[3]
T = 32.0
TRAP_BLUR_ANCHOR = {1.0: 0.04, 2.0: 0.16, 3.0: 0.22}  # % of period RMS, docs/anchors.md


def _wrap(e: np.ndarray) -> np.ndarray:
    return (e + 0.5) % 1.0 - 0.5


def test_rendered_textures_are_the_decoders_pattern_stacks() -> None:
    """Every frame the renderer projects is, texel by texel, the entry of the pattern stack
    the decoder reads at that index (one definition in boresim.patterns; this pins the
    renderer's frame list — kind, axis, index, period — to the decoder's stack order)."""
    from boresim.render.fringe import FringeSource, pattern_frames, projector_texture
    from boresim.scene import load_scene

    scene = load_scene(REPO / "scenes" / "trapezoid_projector_camera.toml")
    assert scene.projector is not None
    # a quarter-size DMD with some distortion: the texture grid is then cheap and not trivial
    proj = scene.projector.model_copy(
        update={
            "resolution": (256, 192),
            "fx_px": 500.0,
            "fy_px": 500.0,
            "cx_px": 128.0,
            "cy_px": 175.0,
            "dist": (-0.05, 0.01, 0.0, 0.0, 0.0),
        }
    )
    src = FringeSource(oversample=1)
    tex = projector_texture(proj, 1)
    checked = set()
    for ps in proj.patterns:
        for fr in pattern_frames(ps):
            img = src.texture(proj, fr, ps.n_bits)
            if fr["kind"] in ("white", "black"):
                continue
            x = tex.u_p if fr["axis"] == "x" else tex.v_p
            if fr["kind"] == "trapezoidal":
                stack = F.trapezoid_patterns(x, fr["period_px"])
            elif fr["kind"] == "sinusoidal":
                stack = F.sinusoid_patterns(x, fr["period_px"], fr["count"])
            else:
                stack = F.gray_code_patterns(x, ps.n_bits)
            want = (stack[fr["index"]] * tex.inside).astype(np.float32)
            np.testing.assert_array_equal(img, want)
            checked.add((fr["kind"], fr["axis"]))
    assert len(checked) == 6  # three kinds, two axes


@settings(max_examples=30, deadline=None)
@given(st.floats(1.0, 2000.0), st.floats(6.0, 1100.0))
def test_trapezoid_decodes_exactly(x0: float, period: float) -> None:
    x = x0 + np.linspace(0.0, 3 * period, 301)
    ph = F.decode_trapezoid(F.trapezoid_patterns(x, period)[:, None, :], period)
    assert np.max(np.abs(_wrap(ph.frac[0] - x / period))) < 1e-9


def test_trapezoid_ramp_matches_huang() -> None:
    """Huang et al.'s ramp 2·round((N−1)/2) + (−1)^(N+1)·r (round half up) over regions
    N = 1..6 is 6·frac."""
    x = np.linspace(0.01, T - 0.01, 600)
    stack = F.trapezoid_patterns(x, T)
    ph = F.decode_trapezoid(stack[:, None, :], T)
    region = np.floor(6 * x / T).astype(int) + 1
    Is = np.sort(stack, axis=0)
    r = (Is[1] - Is[0]) / (Is[2] - Is[0])
    ramp = 2 * np.floor(region / 2) + (-1.0) ** (region + 1) * r
    np.testing.assert_allclose(6 * ph.frac[0], ramp, atol=1e-9)


def test_blurred_trapezoid_is_exact_convolution() -> None:
    s, h = 2.0, 0.005
    g = np.arange(-60.0, 160.0, h)
    k = np.arange(-int(6 * s / h), int(6 * s / h) + 1) * h
    ker = np.exp(-0.5 * (k / s) ** 2)
    num = np.convolve(F.trapezoid(g, T, 1), ker / ker.sum(), mode="same")
    x = np.linspace(0.0, 100.0, 333)
    assert np.max(np.abs(np.interp(x, g, num) - F.trapezoid_blurred(x, T, 1, s))) < 1e-6


def trapezoid_blur_error_pct(sigma: float, period: float = T) -> float:
    x = np.linspace(0.0, 4 * period, 8001)[:-1]
    ph = F.decode_trapezoid(F.trapezoid_patterns(x, period, sigma)[:, None, :], period)
    return float(100 * np.sqrt(np.mean(_wrap(ph.frac[0] - x / period) ** 2)))


@pytest.mark.parametrize("sigma", sorted(TRAP_BLUR_ANCHOR))
def test_trapezoid_blur_error_matches_anchor(sigma: float) -> None:
    """Blur σ 1/2/3 px on a 32 px period → 0.04/0.16/0.22 % of period RMS (§8)."""
    e = trapezoid_blur_error_pct(sigma)
    assert e == pytest.approx(TRAP_BLUR_ANCHOR[sigma], rel=0.15)


def test_sinusoid_unbiased_under_blur() -> None:
    x = np.linspace(0.0, 4 * T, 4001)
    for sigma in (1.0, 3.0, 6.0):
        ph = F.decode_sinusoid(F.sinusoid_patterns(x, T, 4, sigma)[:, None, :], T)
        assert np.max(np.abs(_wrap(ph.frac[0] - x / T))) < 1e-12


@pytest.mark.parametrize("n_steps", [3, 4, 8])
def test_sinusoid_attains_crlb(n_steps: int) -> None:
    """Least-squares N-step phase: std within 1.1× of (σ/b)·√(2/N); b and a unbiased."""
    rng = np.random.default_rng(n_steps)
    x = rng.uniform(0.0, 1000.0, 60000)
    b, a, sigma = 400.0, 500.0, 8.0
    stack = (a - b) + 2 * b * F.sinusoid_patterns(x, T, n_steps)
    stack = stack + sigma * rng.standard_normal(stack.shape)
    ph = F.decode_sinusoid(stack[:, None, :], T)
    err = 2 * np.pi * _wrap(ph.frac[0] - x / T)
    ratio = float(np.std(err)) / F.sinusoid_crlb_rad(sigma, b, n_steps)
    assert 0.97 < ratio < 1.1
    assert abs(float(np.mean(err))) < 3 * F.sinusoid_crlb_rad(sigma, b, n_steps) / np.sqrt(x.size)
    assert np.mean(ph.modulation) == pytest.approx(b, rel=2e-3)
    assert np.mean(ph.offset) == pytest.approx(a, rel=1e-3)


# --------------------------------------------------------------------------- 2-D rig

CAM, PROJ, T_CP = SP.trapezoid_rig(4)
SPECS = [
    F.PatternSpec("trapezoidal", "x", T),
    F.PatternSpec("trapezoidal", "y", T),
    F.PatternSpec("gray", "x", n_bits=10),
    F.PatternSpec("gray", "y", n_bits=10),
]
#: the preset's sensor (scenes/trapezoid_projector_camera.toml): 0.1 DN/e−, 7 e− read noise,
#: ~8000 e− at white
SENSOR = {"signal_dn": 800.0, "offset_dn": 20.0, "noise_dn": 0.7, "gain_dn_per_e": 0.1}


@pytest.fixture(scope="module")
def board_fringe() -> SF.SyntheticFringe:
    T_ct = SP.trapezoid_board_pose(0)
    return SF.synthesize_fringe(
        CAM,
        PROJ,
        T_CP,
        Plane.from_pose(T_ct),
        SPECS,
        np.random.default_rng(7),
        albedo=SF.checker_albedo(T_ct, 15.0),
        **SENSOR,
    )


def test_gray_unwrapped_correspondence(board_fringe: SF.SyntheticFringe) -> None:
    syn = board_fringe
    c = F.decode_correspondence(syn.stacks, PROJ.image_size, white=syn.white, black=syn.black)
    assert isinstance(c, F.Correspondence)
    e = c.error_vs(syn.proj_uv, syn.mask)
    assert e["coverage"] > 0.995
    assert e["u_max_px"] < 1.0 and e["v_max_px"] < 1.0  # no order errors
    assert e["u_rms_px"] < 0.15 and e["v_rms_px"] < 0.15
    assert not np.any(c.mask & ~syn.mask)  # unlit background rejected


def test_unwrapping_errors_are_flagged_not_silent(board_fringe: SF.SyntheticFringe) -> None:
    """A patch with a flipped Gray plane and scattered flipped LSB-used bits get flagged."""
    syn = board_fringe
    rng = np.random.default_rng(3)
    g = syn.stacks[2].images.copy()
    flip = syn.white + syn.black
    ys, xs = np.nonzero(syn.mask)
    y0, x0 = int(np.median(ys)), int(np.median(xs))
    g[2, y0 : y0 + 10, x0 : x0 + 10] = (
        flip[y0 : y0 + 10, x0 : x0 + 10] - g[2, y0 : y0 + 10, x0 : x0 + 10]
    )
    pick = rng.choice(len(ys), 40, replace=False)
    g[0, ys[pick], xs[pick]] = flip[ys[pick], xs[pick]] - g[0, ys[pick], xs[pick]]
    stacks = list(syn.stacks)
    stacks[2] = F.FrameStack(stacks[2].spec, g)
    c = F.decode_correspondence(stacks, PROJ.image_size, white=syn.white, black=syn.black)
    assert isinstance(c, F.Correspondence)
    wrong = c.mask & (np.abs(c.u_p - syn.proj_uv[..., 0]) > 1.0)
    assert int(wrong.sum()) == 0
    counts = F.flag_counts(c.flags[syn.mask])
    assert counts["isolated region (order differs from its surroundings)"] > 0
    assert counts["period jump vs neighbours"] + counts["Gray/phase disagreement"] > 0
    assert c.error_vs(syn.proj_uv, syn.mask)["coverage"] > 0.97  # holes lose their rims too


def test_temporal_unwrapping() -> None:
    specs = [F.PatternSpec("sinusoidal", a, p, n_steps=4) for a in "xy" for p in (1100.0, T)]
    syn = SF.synthesize_fringe(
        CAM,
        PROJ,
        T_CP,
        Plane.from_pose(SP.trapezoid_board_pose(1)),
        specs,
        np.random.default_rng(1),
        **SENSOR,
    )
    c = F.decode_correspondence(syn.stacks, PROJ.image_size, phase_kind="sinusoidal")
    assert isinstance(c, F.Correspondence) and c.info["u"]["method"] == "temporal"
    e = c.error_vs(syn.proj_uv, syn.mask)
    assert e["coverage"] > 0.995 and e["u_max_px"] < 1.0 and e["v_max_px"] < 1.0


def test_single_period_six_patterns() -> None:
    """Trapezoid paper's six patterns: one trapezoid period across the DMD needs no unwrapping."""
    specs = [F.PatternSpec("trapezoidal", "x", 1100.0), F.PatternSpec("trapezoidal", "y", 800.0)]
    syn = SF.synthesize_fringe(
        CAM,
        PROJ,
        T_CP,
        Plane.from_pose(SP.trapezoid_board_pose(1)),
        specs,
        np.random.default_rng(2),
        **SENSOR,
    )
    c = F.decode_correspondence(syn.stacks, PROJ.image_size)
    assert isinstance(c, F.Correspondence) and c.info["u"]["method"] == "single-period"
    e = c.error_vs(syn.proj_uv, syn.mask)
    assert e["coverage"] > 0.99
    # the ratio noise scales with the period: ~T/6·σ_r
    assert 0.5 < e["u_rms_px"] < 5.0


def test_ambiguous_period_is_a_failure() -> None:
    syn = SF.synthesize_fringe(
        CAM,
        PROJ,
        T_CP,
        Plane.from_pose(SP.trapezoid_board_pose(1)),
        SPECS[:2],
        np.random.default_rng(2),
        **SENSOR,
    )
    c = F.decode_correspondence(syn.stacks, PROJ.image_size)
    assert not c and "cannot be unwrapped" in c.reason


def test_quality_masks() -> None:
    rng = np.random.default_rng(5)
    x = np.linspace(0, 4 * T, 400)
    stack = 2000.0 * F.trapezoid_patterns(x, T)[:, None, :].repeat(4, axis=1) + 100.0
    stack[:, 0] = np.minimum(stack[:, 0] * 3, 4095.0)  # saturated row
    stack[:, 1] = 30.0 + rng.normal(0, 2, stack[:, 1].shape)  # dark, unmodulated row
    stack[:, 2] = 2000.0 + 20.0 * F.trapezoid_patterns(x, T)  # 1 % contrast row
    ph = F.decode_trapezoid(stack, T, saturation_dn=4095.0, dark_dn=50.0)
    assert np.all(ph.flags[0] & F.FLAG_SATURATED)
    assert np.all(ph.flags[1] & F.FLAG_DARK)
    assert np.all(ph.flags[2] & F.FLAG_LOW_MODULATION)
    assert ph.mask[3].all() and not ph.mask[1].any() and not ph.mask[2].any()
