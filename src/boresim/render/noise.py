"""EMVA 1288 linear sensor model, applied after rendering (docs/rendering.md).

The renderer gives the noise-free mean number of photons per pixel during the exposure,
``μ_p``. The sensor then does, per pixel::

    μ_e   = QE · μ_p + dark_current_e_per_s · exposure_s        (mean electrons)
    n_e   = min(Poisson(μ_e), full_well_e)                       (shot + dark-shot noise)
    n_e  += Normal(0, read_noise_e)                              (read noise, e⁻)
    y     = K · n_e + black_level_dn                             (gain K in DN/e⁻)
    DN    = clip(round(y), 0, 2**bit_depth − 1)                  (ADC: quantisation, clip)

so the temporal variance in DN is ``K²·(σ_read² + μ_e) + 1/12`` (EMVA 1288 Eq. 9, with the
quantisation term) below saturation. With ``black_level_dn = 0`` half of the dark noise is
clipped away at 0 DN, which biases photon-transfer fits; give the sensor an offset when the
dark level matters.

All randomness comes from the ``numpy.random.Generator`` passed in: the same photons, sensor
and generator state give the same image bit for bit. A noise sweep reuses one render.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from boresim.scene import Sensor


def mean_electrons(photons: ArrayLike, sensor: Sensor, exposure_s: float) -> NDArray[np.float64]:
    """Mean collected electrons ``QE·μ_p + dark·t`` (before full-well clipping).

    Parameters
    ----------
    photons : (H, W) float — mean photons per pixel during the exposure.
    sensor : the EMVA sensor parameters.
    exposure_s : exposure time in seconds.
    """
    p = np.asarray(photons, dtype=np.float64)
    if np.any(p < 0) or not np.all(np.isfinite(p)):
        raise ValueError("photon counts must be finite and non-negative")
    return sensor.quantum_efficiency * p + sensor.dark_current_e_per_s * exposure_s


def max_dn(sensor: Sensor) -> int:
    """Largest digital number of the ADC, ``2**bit_depth − 1``."""
    return int(2**sensor.bit_depth - 1)


def expected_dn(photons: ArrayLike, sensor: Sensor, exposure_s: float) -> NDArray[np.float64]:
    """Noise-free mean response in DN (float64), with full-well and ADC clipping applied to
    the mean: ``min(K·min(μ_e, full_well) + black, 2**bits − 1)``."""
    e = np.minimum(mean_electrons(photons, sensor, exposure_s), sensor.full_well_e)
    y = sensor.gain_dn_per_e * e + sensor.black_level_dn
    return np.clip(y, 0.0, float(max_dn(sensor)))


def noise_free_dn(photons: ArrayLike, sensor: Sensor, exposure_s: float) -> NDArray[np.uint16]:
    """:func:`expected_dn` rounded to uint16 (``render.sensor_noise = false``)."""
    return np.rint(expected_dn(photons, sensor, exposure_s)).astype(np.uint16)


def apply_sensor_noise(
    photons: ArrayLike, sensor: Sensor, exposure_s: float, rng: np.random.Generator
) -> NDArray[np.uint16]:
    """The image the sensor gives for a noise-free photon image (EMVA 1288 linear model).

    Parameters
    ----------
    photons : (H, W) float — mean photons per pixel (before quantum efficiency).
    sensor : the EMVA sensor parameters (``scene.camera.sensor``).
    exposure_s : exposure time, s (dark current integrates over it).
    rng : the generator all noise is drawn from.

    Returns
    -------
    (H, W) uint16 — digital numbers in ``[0, 2**bit_depth − 1]``.
    """
    mu_e = mean_electrons(photons, sensor, exposure_s)
    n_e = rng.poisson(mu_e).astype(np.float64)
    np.minimum(n_e, sensor.full_well_e, out=n_e)
    if sensor.read_noise_e > 0:
        n_e += rng.normal(0.0, sensor.read_noise_e, size=n_e.shape)
    y = sensor.gain_dn_per_e * n_e + sensor.black_level_dn
    return np.clip(np.rint(y), 0.0, float(max_dn(sensor))).astype(np.uint16)


def temporal_noise_dn(photons: ArrayLike, sensor: Sensor, exposure_s: float) -> NDArray[np.float64]:
    """Predicted temporal noise std (DN) below saturation: ``√(K²(σ_r² + μ_e) + 1/12)``."""
    mu_e = mean_electrons(photons, sensor, exposure_s)
    K = sensor.gain_dn_per_e
    return np.sqrt(K * K * (sensor.read_noise_e**2 + mu_e) + 1.0 / 12.0)
