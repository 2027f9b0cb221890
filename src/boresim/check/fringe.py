"""Fringe frames: the projector coordinate decoded from each pattern set against the truth.

A set is the frames of one pose (``truth_frame``) with the same pattern kind, axis and
period. The decoders here are written from the pattern definitions (seed 2's trapezoid, the
N-step sinusoid), not taken from the calibration modules:

- trapezoidal (3 frames shifted by T/3): in each sixth of the period one pattern ramps while
  the others sit at 0 and 1; which frame is brightest and which darkest names the sixth,
  the ratio ``(I_mid − I_min) / (I_max − I_min)`` the place in it;
- sinusoidal (N frames ``½ + ½ cos(2πx/T − 2πk/N)``): the phase ``atan2(Σ I_k sin δ_k,
  Σ I_k cos δ_k)``.

The decoded coordinate is compared with the truth modulo the period (no unwrapping), in DMD
pixels, and in units of the noise propagated from each pixel's EMVA noise (shot, read, dark
and quantisation, from the camera's recorded noise model): ``phase_rms_z`` near 1 means the
decoding error is the sensor noise and nothing else.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from boresim.check import FrameCheck
    from boresim.check.files import Loaded

#: Pixels whose modulation is below this many noise std are not decoded.
MIN_MODULATION_Z = 10.0
#: An error beyond this many predicted std is an outlier.
OUTLIER_Z = 6.0


def _trap(f: NDArray[np.float64]) -> NDArray[np.float64]:
    """Seed 2's trapezoid at phase f ∈ [0, 1): 1 on [0, 1/6] and [5/6, 1], 0 on [1/3, 2/3]."""
    return np.clip(np.maximum(2.0 - 6.0 * f, 6.0 * f - 4.0), 0.0, 1.0)


def _sixths() -> dict[tuple[int, int], tuple[int, int, bool]]:
    """(argmax, argmin) → (sixth j, ramping frame, rising) for the three shifted trapezoids."""
    table = {}
    for j in range(6):
        f = (j + 0.5) / 6.0
        vals = [float(_trap(np.array((f - k / 3.0) % 1.0))) for k in range(3)]
        later = [float(_trap(np.array((f + 0.01 - k / 3.0) % 1.0))) for k in range(3)]
        ramp = int(np.argmin([abs(v - 0.5) for v in vals]))
        hi = int(np.argmax(vals))
        lo = int(np.argmin(vals))
        table[(hi, lo)] = (j, ramp, later[ramp] > vals[ramp])
    return table


def decode_trapezoid(imgs: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(3, H, W) images → (phase f ∈ [0, 1), ratio t) per pixel (NaN where undecidable)."""
    hi, lo = np.argmax(imgs, axis=0), np.argmin(imgs, axis=0)
    Imax, Imin = np.max(imgs, axis=0), np.min(imgs, axis=0)
    Imid = imgs.sum(0) - Imax - Imin
    with np.errstate(invalid="ignore", divide="ignore"):
        t = (Imid - Imin) / (Imax - Imin)
    f = np.full(imgs.shape[1:], np.nan)
    for (a, b), (j, _ramp, rising) in _sixths().items():
        sel = (hi == a) & (lo == b)
        f[sel] = (j + (t[sel] if rising else 1.0 - t[sel])) / 6.0
    return np.mod(f, 1.0), t


def decode_sinusoid(imgs: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(N, H, W) images → (phase f ∈ [0, 1), modulation B) per pixel."""
    n = imgs.shape[0]
    d = 2 * math.pi * np.arange(n) / n
    s = np.tensordot(np.sin(d), imgs, axes=1)
    c = np.tensordot(np.cos(d), imgs, axes=1)
    return np.mod(np.arctan2(s, c) / (2 * math.pi), 1.0), 2.0 * np.hypot(s, c) / n


def dn_variance(
    img: NDArray[np.float64], noise: Mapping[str, Any], exposure_s: float
) -> NDArray[np.float64]:
    """Per-pixel variance (DN²) of the EMVA 1288 linear model at the observed level."""
    g = float(noise.get("gain_dn_per_e", 1.0))
    black = float(noise.get("black_level_dn", 0.0))
    read = float(noise.get("read_noise_e", 0.0))
    dark = float(noise.get("dark_current_e_per_s", 0.0)) * exposure_s
    signal_e = np.clip(img - black, 0.0, None) / g
    return g * g * (signal_e + dark + read * read) + 1.0 / 12.0


def _set_key(fr: Mapping[str, Any]) -> tuple[Any, ...] | None:
    p = fr.get("pattern") or {}
    if p.get("kind") not in ("trapezoidal", "sinusoidal"):
        return None
    return (
        fr.get("truth_frame") or fr.get("id"),
        p["kind"],
        p.get("axis"),
        p.get("period_px"),
        p.get("count"),
    )


def check_fringe_sets(frames: list[tuple[FrameCheck, Loaded]]) -> None:
    """Decode every complete pattern set; figures go to the set's truth frame."""
    by_id = {fc.frame_id: (fc, ld) for fc, ld in frames}
    sets: dict[tuple[Any, ...], dict[int, Loaded]] = defaultdict(dict)
    for fc, ld in frames:
        key = _set_key(ld.frame)
        if key is None:
            fc.note = "files only (pattern not decoded)"
            continue
        sets[key][int((ld.frame.get("pattern") or {}).get("shift_index", 0))] = ld
        if fc.frame_id != key[0]:
            fc.note = f"decoded with {key[0]}"
    for key, members in sets.items():
        truth_id, kind, axis, period, count = key
        owner = by_id.get(truth_id)
        if owner is None or "proj_uv" not in owner[1].truth:
            continue
        fc, tl = owner
        if sorted(members) != list(range(int(count))):
            fc.problems.append(f"{kind} set ({axis}) has frames {sorted(members)} of {count}")
            continue
        imgs = np.stack([members[k].image for k in range(int(count))])
        var = np.stack(
            [
                dn_variance(
                    members[k].image,
                    members[k].noise_model,
                    float(members[k].frame.get("exposure_s", 0.0)),
                )
                for k in range(int(count))
            ]
        )
        T = float(period)
        x_true = tl.truth["proj_uv"][..., 0 if axis == "x" else 1]
        if kind == "trapezoidal":
            f, t = decode_trapezoid(imgs)
            Imax, Imin = imgs.max(0), imgs.min(0)
            order = np.argsort(imgs, axis=0)
            v_sorted = np.take_along_axis(var, order, axis=0)  # min, mid, max
            with np.errstate(invalid="ignore", divide="ignore"):
                var_t = (v_sorted[1] + (1 - t) ** 2 * v_sorted[0] + t**2 * v_sorted[2]) / (
                    Imax - Imin
                ) ** 2
            sd = T / 6.0 * np.sqrt(var_t)
            modulation = Imax - Imin
            mod_sd = np.sqrt(v_sorted[0] + v_sorted[2])
        else:
            f, B = decode_sinusoid(imgs)
            sd = T / (2 * math.pi) * np.sqrt(2.0 * var.mean(0) / count) / np.maximum(B, 1e-12)
            modulation, mod_sd = B, np.sqrt(2.0 * var.mean(0) / count)
        use = tl.truth["mask"].astype(bool) & np.isfinite(f) & np.isfinite(x_true)
        use &= modulation > MIN_MODULATION_Z * mod_sd
        if not use.any():
            fc.problems.append(f"{kind} set ({axis}): no pixel with modulation to decode")
            continue
        err = (f[use] - np.mod(x_true[use] / T, 1.0) + 0.5) % 1.0 - 0.5
        err_px = err * T
        z = err_px / sd[use]
        inl = np.abs(z) <= OUTLIER_Z
        tag = f" ({kind[:4]} {axis})"
        fc.add("phase_bias_dmd_px", float(err_px[inl].mean()), " DMD px", f"phase_bias{tag}")
        fc.add("phase_rms_z", float(np.sqrt(np.mean(z[inl] ** 2))), "", f"phase_rms_z{tag}")
        fc.add("phase_outliers", float(np.mean(~inl)), "", f"phase_outliers{tag}")
        fc.note = (fc.note + "; " if fc.note else "") + (
            f"{kind} {axis}: {int(use.sum())} px, RMS {np.sqrt(np.mean(err_px[inl] ** 2)):.3f}"
            " DMD px"
        )
