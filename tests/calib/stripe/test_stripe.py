"""Stripe centre extraction against exact synthetic stripes (bounds: docs/calibration.md).

Images are pixel-integrated Gaussian profiles with known sub-pixel centrelines
(:func:`synthetic_stripe_image`), plus white Gaussian noise from a seeded generator. How
errors are counted: the per-row standard deviation is compared with the per-row CRLB of the
pixel-integrated profile (0.0153 px at w = 2, A/σ = 100). Steger's filters smooth along the
stripe, so its per-row errors are correlated over ~2σ_f rows and its per-row std falls
*below* the per-row bound; the honest efficiency of Steger is the std of the mean over L rows
against bound/√L (the bound for L rows of data), reported as ``mean_ratio``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from boresim.calib import stripe as S
from boresim.calib.laser import tolerances as tol
from boresim.evaluate.stripe import centre_errors
from boresim.synth.stripe import synthetic_stripe_image

W_PX = 2.0
SLANT = 0.0137  # px per row: the sub-pixel phase sweeps through a pixel over 73 rows


def _straight(v: np.ndarray) -> np.ndarray:
    return 80.3 + SLANT * v


def _noisy_errors(
    method: str, a_over_sigma: float, n_frames: int, rng: np.random.Generator, shape=(400, 160)
) -> np.ndarray:
    """(n_frames, H) errors along the rows of a slanted stripe, border rows NaN."""
    img0, truth = synthetic_stripe_image(
        shape, _straight, width_px=W_PX, amplitude=a_over_sigma, background=20.0
    )
    out = []
    for _ in range(n_frames):
        img = img0 + rng.standard_normal(img0.shape)
        r = S.extract_stripe(img, method, noise_dn=1.0)
        assert r, r
        e = centre_errors(r, truth)[:, 0]
        out.append(np.where(r.good[:, 0], e, np.nan))
    return np.array(out)


# --------------------------------------------------------------------------- CRLB


def test_crlb_constant_from_fisher_information() -> None:
    # C = sqrt(2/sqrt(pi)) from I(μ) = A²√π/(2wσ²) (continuous Gaussian, module docstring).
    assert pytest.approx(1.0623, abs=5e-5) == tol.CRLB_CONSTANT
    # The exact Fisher information of the point-sampled profile agrees with the formula
    # (sampling at w = 2 px is fine enough that the sum equals the integral) ...
    f = S.crlb_centre_formula(W_PX, 100.0, 1.0)
    assert S.crlb_centre_sampled(W_PX, 100.0, 1.0, pixel_integrated=False, nuisance=False) == (
        pytest.approx(f, rel=1e-4)
    )
    # ... and unknown amplitude, width and background do not raise it (they are even in x−μ).
    assert S.crlb_centre_sampled(W_PX, 100.0, 1.0, pixel_integrated=False) == pytest.approx(
        f, rel=1e-3
    )
    # The pixel-integrated profile (what a sensor records): the docs/anchors.md 0.0153,
    # which is the formula at the widened profile w' = √(w² + 1/12) with peak A·w/w'.
    b = S.crlb_centre_sampled(W_PX, 100.0, 1.0)
    assert b == pytest.approx(0.0153, abs=1e-4)
    w_eff = math.sqrt(W_PX**2 + 1.0 / 12.0)
    assert b == pytest.approx(S.crlb_centre_formula(w_eff, 100.0 * W_PX / w_eff, 1.0), rel=5e-3)


def test_crlb_scales_as_sqrt_width_over_snr() -> None:
    b1 = S.crlb_centre_sampled(3.0, 50.0, 1.0, pixel_integrated=False)
    b2 = S.crlb_centre_sampled(1.5, 100.0, 1.0, pixel_integrated=False)
    assert b1 / b2 == pytest.approx(2.0 * math.sqrt(2.0), rel=2e-3)


# --------------------------------------------------------------------------- noise-free


@pytest.mark.parametrize(
    ("method", "max_err"),
    [("steger", 1e-3), ("gauss_fit", 1e-5), ("gauss3", 1e-4), ("centroid", 5e-3)],
)
def test_noise_free_slanted_stripe(method: str, max_err: float) -> None:
    img, truth = synthetic_stripe_image(
        (300, 160), _straight, width_px=W_PX, amplitude=100.0, background=20.0
    )
    r = S.extract_stripe(img, method)
    assert r
    e = centre_errors(r, truth)[:, 0]
    good = r.good[:, 0]
    assert good.sum() > 250
    assert np.max(np.abs(e[good])) < max_err


def test_taylor_step_bias_and_hermite_fix() -> None:
    # Steger's second-order Taylor step misplaces the zero of n·∇I by about −x³/s² at offset
    # x from the pixel (s² = w² + 1/12 + σ_f²): up to 0.015 px at x = 0.5; the cubic
    # Hermite zero crossing removes it.
    img, truth = synthetic_stripe_image(
        (300, 160), _straight, width_px=W_PX, amplitude=100.0, background=0.0
    )
    e_t = centre_errors(S.extract_stripe(img, "steger", refine="taylor"), truth)[20:-20, 0]
    e_h = centre_errors(S.extract_stripe(img, "steger"), truth)[20:-20, 0]
    s2 = W_PX**2 + 1.0 / 12.0 + W_PX**2
    assert 0.5 * 0.125 / s2 < np.max(np.abs(e_t)) < 1.5 * 0.125 / s2
    assert np.max(np.abs(e_h)) < 1e-3


def test_curved_stripe_normal_and_width() -> None:
    def fn(v: np.ndarray) -> np.ndarray:
        return 100.0 + 40.0 * np.sin(v / 400.0)  # radius of curvature ≥ 4000 px

    img, truth = synthetic_stripe_image((300, 200), fn, width_px=W_PX, amplitude=100.0)
    r = S.extract_stripe(img, "steger")
    good = r.good[:, 0]
    e = centre_errors(r, truth)[:, 0]
    assert np.max(np.abs(e[good])) < 2e-3
    v = r.line_px[good]
    slope = 0.1 * np.cos(v / 400.0)
    n_true = np.stack([1.0 / np.hypot(1, slope), -slope / np.hypot(1, slope)], axis=1)
    ang = np.arccos(np.clip(np.sum(r.normal[good, 0] * n_true, axis=1), -1, 1))
    assert np.max(ang) < 1e-3  # rad
    assert np.median(r.width_px[good, 0]) == pytest.approx(W_PX, rel=0.02)


def test_band_equals_full_frame() -> None:
    rng = np.random.default_rng(3)
    img, _ = synthetic_stripe_image(
        (200, 160), _straight, width_px=W_PX, amplitude=30.0, noise_sigma=1.0, rng=rng
    )
    a = S.extract_stripe(img, "steger", noise_dn=1.0)
    b = S.extract_stripe(img, "steger_full", noise_dn=1.0)
    assert a and b
    g = a.good[:, 0] & b.good[:, 0]
    assert g.sum() > 150
    # float32 filtering in a different order: agreement to float precision.
    assert np.max(np.abs(a.position_px[g, 0] - b.position_px[g, 0])) < 1e-4


# --------------------------------------------------------------------------- statistics


def _stats(e: np.ndarray, crlb: float, block: int = 25) -> tuple[float, float, float]:
    """bias, per-row std / CRLB, std of the block mean / (CRLB/√block)."""
    v = e[np.isfinite(e)]
    means = []
    for row in e:
        ok = row[np.isfinite(row)]
        n = ok.size // block
        means.append(ok[: n * block].reshape(n, block).mean(axis=1))
    m = np.concatenate(means)
    return float(v.mean()), float(v.std() / crlb), float(m.std() / (crlb / math.sqrt(block)))


def test_methods_against_crlb_at_snr_100() -> None:
    """docs/anchors.md: Steger ≈ at the bound, centroid 1.7x, 3-point Gauss 2.9x (w = 2 px)."""
    crlb = S.crlb_centre_sampled(W_PX, 100.0, 1.0)
    rng = np.random.default_rng(20240501)
    res = {m: _stats(_noisy_errors(m, 100.0, 8, rng), crlb) for m in ("steger", "gauss_fit")}
    res.update({m: _stats(_noisy_errors(m, 100.0, 4, rng), crlb) for m in ("centroid", "gauss3")})
    bias, per_row, mean_ratio = res["steger"]
    # Requirement: within 1.3x of the per-row bound, bias <= 0.01 px.
    assert abs(bias) <= 0.01
    assert per_row <= 1.3
    assert per_row < 0.6  # rows are correlated: below the per-row bound ...
    assert mean_ratio <= 1.3  # ... but not below the bound for the mean over L rows
    # Least squares is the ML estimator: it attains the bound.
    bias, per_row, _ = res["gauss_fit"]
    assert abs(bias) <= 0.003
    assert 0.9 <= per_row <= 1.1
    assert 1.5 <= res["centroid"][1] <= 2.4
    assert 2.5 <= res["gauss3"][1] <= 3.3
    assert abs(res["centroid"][0]) <= 0.01 and abs(res["gauss3"][0]) <= 0.01


@pytest.mark.parametrize("a_over_sigma", [30.0, 10.0])
def test_low_snr(a_over_sigma: float) -> None:
    crlb = S.crlb_centre_sampled(W_PX, a_over_sigma, 1.0)
    rng = np.random.default_rng(int(a_over_sigma))
    e = _noisy_errors("steger", a_over_sigma, 6, rng)
    assert np.mean(np.isfinite(e[:, 20:-20])) > 0.99  # no row lost at A/σ = 10
    bias, per_row, mean_ratio = _stats(e, crlb)
    assert abs(bias) <= 0.25 * crlb
    assert per_row <= 1.3 and mean_ratio <= 1.3
    e = _noisy_errors("gauss_fit", a_over_sigma, 4, rng)
    assert _stats(e, crlb)[1] <= 1.15


# --------------------------------------------------------------------------- robustness


def test_gaps_and_shadows_give_nan_with_reason() -> None:
    rng = np.random.default_rng(5)
    img, truth = synthetic_stripe_image(
        (300, 160),
        _straight,
        width_px=W_PX,
        amplitude=50.0,
        noise_sigma=1.0,
        rng=rng,
        gaps=[(100, 139), (200, 204)],
    )
    for method in ("steger", "centroid", "gauss3", "gauss_fit"):
        r = S.extract_stripe(img, method)
        assert r
        gap = np.isnan(truth[:, 0])
        assert np.all(np.isnan(r.position_px[gap, 0])), method
        assert np.all(r.flags[gap, 0] & S.NO_STRIPE), method
        # Rows well away from the gap edges keep an accurate centre.
        away = np.ones(300, dtype=bool)
        for a, b in [(100, 139), (200, 204)]:
            away[max(a - 8, 0) : b + 9] = False
        away[:10] = away[-10:] = False
        e = centre_errors(r, truth)[away, 0]
        assert np.all(np.isfinite(e)) and np.max(np.abs(e)) < 0.4, method
    assert r.flag_counts()["no stripe"] == 45


def test_no_stripe_is_a_falsy_failure() -> None:
    rng = np.random.default_rng(6)
    img = 10.0 + rng.standard_normal((100, 120))
    r = S.extract_stripe(img)
    assert not r
    assert isinstance(r, S.StripeFailure) and "no stripe" in r.reason
    assert not S.extract_stripe(np.zeros(5))
    assert "unknown method" in S.extract_stripe(img, "hough").reason  # type: ignore[union-attr]


def test_grating_lines_ordered_and_linked_through_a_shadow() -> None:
    rng = np.random.default_rng(7)
    lines = [lambda v, c=c: c + 0.02 * v for c in (40.2, 80.7, 121.1)]
    img, truth = synthetic_stripe_image(
        (240, 170), lines, width_px=1.5, amplitude=80.0, noise_sigma=1.0, rng=rng
    )
    # A shadow hides the middle line on rows 100..139.
    img_s = img.copy()
    hidden, _ = synthetic_stripe_image((240, 170), lines[1], width_px=1.5, amplitude=80.0)
    img_s[100:140] -= hidden[100:140]
    r = S.extract_stripe(img_s, "steger", n_lines=3)
    assert r and r.n_lines == 3
    e = centre_errors(r, truth)
    assert np.all(np.isnan(r.position_px[100:140, 1]))
    assert np.all(r.flags[100:140, 1] & S.NO_STRIPE)
    inner = np.r_[10:95, 145:230]
    assert np.max(np.abs(e[inner])) < 0.05  # every line in its own slot
    assert np.max(np.abs(e[100:140][:, [0, 2]])) < 0.05


def test_columns_scan_is_the_transpose() -> None:
    rng = np.random.default_rng(8)
    img, truth = synthetic_stripe_image(
        (200, 150), _straight, width_px=W_PX, amplitude=40.0, noise_sigma=1.0, rng=rng
    )
    a = S.extract_stripe(img, "steger")
    b = S.extract_stripe(img.T.copy(), "steger", scan="cols")
    assert a and b and b.image_size == (200, 150)
    np.testing.assert_allclose(a.position_px, b.position_px, atol=1e-9, equal_nan=True)
    pa, pb = a.points_px(), b.points_px()
    np.testing.assert_allclose(pa, pb[:, ::-1], atol=1e-9)
    np.testing.assert_allclose(a.normal, b.normal[..., ::-1], atol=1e-9, equal_nan=True)
    # Truth as a (u, v) polyline, the dataset's stripe_px layout.
    poly = np.stack([truth[:, 0], np.arange(200.0)], axis=1)
    e = centre_errors(a, poly)
    np.testing.assert_allclose(e, centre_errors(a, truth), atol=1e-9, equal_nan=True)


def test_border_flag_and_bias() -> None:
    img, truth = synthetic_stripe_image(
        (200, 120), lambda v: 3.2 + 0.0 * v, width_px=W_PX, amplitude=100.0
    )
    r = S.extract_stripe(img, "steger")
    assert r and np.all(r.flags[:, 0] & S.NEAR_BORDER) and not np.any(r.good)
    e = np.abs(centre_errors(r, truth)[:, 0])
    assert 0.01 < np.max(e) < 0.12  # biased (docs/anchors.md: up to 0.08 px), and flagged


def test_saturation_flag() -> None:
    img, _ = synthetic_stripe_image((100, 100), lambda v: 50.3 + 0 * v, width_px=2, amplitude=500)
    img = np.minimum(img, 300.0)
    r = S.extract_stripe(img, "steger", saturation_dn=300.0)
    assert r and np.all(r.flags[10:-10, 0] & S.SATURATED)
    assert np.all(np.isfinite(r.position_px[:, 0]))
