"""EMVA 1288 sensor model: photon transfer recovers gain and read noise; determinism."""

from __future__ import annotations

import numpy as np
import pytest

from boresim.dataset import open_dataset
from boresim.render.flatfield import FlatFieldSource
from boresim.render.noise import apply_sensor_noise, expected_dn, max_dn, temporal_noise_dn
from boresim.render.pipeline import render_dataset
from boresim.scene import Camera, Scene, Sensor


def photon_transfer(ds):
    """EMVA 1288 §6: mean and temporal variance per level from two frames each."""
    levels: dict[int, list[np.ndarray]] = {}
    for f in ds.of_kind("flatfield"):
        levels.setdefault(f["level_index"], []).append(ds.image(f).astype(np.float64))
    mu, var = [], []
    for k in sorted(levels):
        a, b = levels[k]
        mu.append(0.5 * (a.mean() + b.mean()))
        var.append(0.5 * np.var(a - b))
    return np.array(mu), np.array(var)


@pytest.mark.parametrize(
    "sensor",
    [
        Sensor(
            gain_dn_per_e=0.25,
            read_noise_e=8.0,
            full_well_e=14000,
            bit_depth=12,
            black_level_dn=32,
            dark_current_e_per_s=50.0,
        ),
        Sensor(black_level_dn=16),  # the default JAI-like sensor, 10 bit, K = 0.064
    ],
    ids=["12bit", "default10bit"],
)
def test_photon_transfer_recovers_gain_and_read_noise(tmp_path, sensor):
    cam = Camera(image_size=(320, 240), cx_px=160, cy_px=120, exposure_s=0.02, sensor=sensor)
    scene = Scene(name="ptc", seed=3, camera=cam)
    full = sensor.full_well_e / sensor.quantum_efficiency
    src = FlatFieldSource(photon_levels=[0.0, *(full * np.linspace(0.05, 0.7, 7))])
    report = render_dataset(scene, tmp_path / "ds", sources=[src], variant="none")
    assert len(report.rendered) == 16
    mu, var = photon_transfer(open_dataset(tmp_path / "ds"))
    K, _ = np.polyfit(mu[1:] - mu[0], var[1:] - var[0], 1)
    assert pytest.approx(sensor.gain_dn_per_e, rel=0.02) == K
    # Temporal dark noise (EMVA σ_d): read noise and the shot noise of the dark charge.
    sigma_d_true = np.sqrt(sensor.read_noise_e**2 + sensor.dark_current_e_per_s * 0.02)
    sigma_d = np.sqrt(var[0] - 1.0 / 12.0) / K
    assert sigma_d == pytest.approx(sigma_d_true, rel=0.05)
    assert mu[0] == pytest.approx(
        sensor.black_level_dn + sensor.gain_dn_per_e * sensor.dark_current_e_per_s * 0.02, abs=0.05
    )


def test_noise_model_moments_and_clipping():
    s = Sensor(
        gain_dn_per_e=0.25, read_noise_e=5.0, full_well_e=10000, bit_depth=12, black_level_dn=10
    )
    rng = np.random.default_rng(0)
    photons = np.full((200, 200), 8000.0)
    img = apply_sensor_noise(photons, s, 0.01, rng)
    assert img.dtype == np.uint16
    # mean of 40000 pixels with σ ≈ 13 DN: standard error 0.07 DN
    assert img.mean() == pytest.approx(expected_dn(photons, s, 0.01).mean(), abs=0.3)
    assert img.std() == pytest.approx(temporal_noise_dn(photons, s, 0.01).mean(), rel=0.02)
    # full well: 0.35·1e6 e⁻ ≫ 10000 e⁻ clips to K·FW + black; the ADC clips at 2^bits − 1
    sat = apply_sensor_noise(np.full((50, 50), 1e6), s, 0.01, rng)
    assert abs(sat.mean() - (0.25 * 10000 + 10)) < 1.0
    s8 = Sensor(gain_dn_per_e=1.0, bit_depth=8)
    assert apply_sensor_noise(np.full((10, 10), 1e5), s8, 0.01, rng).max() == max_dn(s8) == 255


def test_noise_is_deterministic_for_a_seed():
    s = Sensor()
    photons = np.random.default_rng(1).uniform(0, 30000, (64, 80))
    a = apply_sensor_noise(photons, s, 0.01, np.random.default_rng(42))
    b = apply_sensor_noise(photons, s, 0.01, np.random.default_rng(42))
    c = apply_sensor_noise(photons, s, 0.01, np.random.default_rng(43))
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_weak_light_is_fewer_photons_not_a_dimmer_image():
    """Halving the photon budget lowers the SNR by √2 (shot-noise limit), unlike scaling DN."""
    s = Sensor(
        read_noise_e=0.0, dark_current_e_per_s=0.0, gain_dn_per_e=1.0, bit_depth=16, full_well_e=1e6
    )
    rng = np.random.default_rng(5)
    hi = apply_sensor_noise(np.full((300, 300), 4000.0), s, 0.01, rng).astype(float)
    lo = apply_sensor_noise(np.full((300, 300), 2000.0), s, 0.01, rng).astype(float)
    snr_ratio = (hi.mean() / hi.std()) / (lo.mean() / lo.std())
    assert snr_ratio == pytest.approx(np.sqrt(2.0), rel=0.02)


def test_negative_photons_rejected():
    with pytest.raises(ValueError):
        apply_sensor_noise(np.array([[-1.0]]), Sensor(), 0.01, np.random.default_rng(0))
