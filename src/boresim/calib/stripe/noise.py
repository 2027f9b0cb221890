"""The image noise the stripe detector thresholds against: a robust estimate from the image,
floored at the sensor's dark noise when the camera's noise model is known."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from boresim.calib.laser import tolerances as tol


def estimate_noise(image: NDArray[Any], row_stride: int = tol.NOISE_ROW_STRIDE) -> float:
    """Robust white-noise std (DN) of an image: MAD of horizontal pixel differences / √2.

    The stripe occupies few pixels per row, so it barely moves the median.
    """
    a = np.asarray(image[::row_stride], dtype=np.float32)
    d = np.diff(a, axis=1).ravel()
    if d.size == 0:
        return 0.0
    med = np.median(d)
    return float(1.4826 * np.median(np.abs(d - med)) / math.sqrt(2.0))


def noise_floor_dn(
    img: NDArray[Any], noise_model: dict[str, Any], exposure_s: float = 0.01
) -> float:
    """Image noise std (DN) for the stripe detector: the robust estimate from the image,
    floored at the sensor's dark noise ``K·√(σ_read² + dark·t)`` when the camera's noise
    model is known. With a black level of 0 the dark background clips at 0 DN and the
    image estimate collapses to 0, which would make every noise speck a stripe."""
    est = estimate_noise(img)
    if noise_model:
        K = float(noise_model.get("gain_dn_per_e", 0.0))
        dark = float(noise_model.get("dark_current_e_per_s", 0.0)) * float(exposure_s)
        est = max(est, K * math.sqrt(float(noise_model.get("read_noise_e", 0.0)) ** 2 + dark))
    return est
