"""Fringe frames: the projector coordinate decoded from each pattern set against the truth.

A set is the frames of one pose (``truth_frame``) with the same pattern kind, axis and
period. The decoders here are written from the pattern definitions (trapezoid paper's trapezoid, the
N-step sinusoid), not taken from the calibration modules:

- trapezoidal (3 frames shifted by T/3): in each sixth of the period one pattern ramps while
  the others sit at 0 and 1; which frame is brightest and which darkest names the sixth,
  the ratio ``(I_mid − I_min) / (I_max − I_min)`` the place in it;
- sinusoidal (N frames ``½ + ½ cos(2πx/T − 2πk/N)``): the phase ``atan2(Σ I_k sin δ_k,
  Σ I_k cos δ_k)``.

The decoded coordinate is compared with the truth modulo the period (no unwrapping), in DMD
pixels, and in units of the noise propagated from each pixel's EMVA noise (shot, read, dark
and quantisation, from the camera's recorded noise model; without one only the DMD-pixel
figures are given): ``phase_rms_z`` near 1 means the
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
    from boresim.check.files import Loaded
    from boresim.check.report import FrameCheck

#: Pixels whose modulation is below this many noise std are not decoded.
MIN_MODULATION_Z = 10.0
#: Without a noise model: pixels below this fraction of the set's largest modulation are
#: not decoded.
MIN_MODULATION_FRACTION = 0.1
#: An error beyond this many predicted std is an outlier.
OUTLIER_Z = 6.0


def _trap(f: NDArray[np.float64]) -> NDArray[np.float64]:
    """The trapezoid paper's trapezoid at phase f ∈ [0, 1): 1 on [0, 1/6] and [5/6, 1], 0 on
    [1/3, 2/3]."""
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


def dn_variance(img: NDArray[np.float64], noise: Mapping[str, Any]) -> NDArray[np.float64]:
    """Per-pixel variance (DN²) of the EMVA 1288 linear model at the observed level: shot
    noise of the electrons the level holds (signal and dark), read noise, quantisation."""
    g = float(noise["gain_dn_per_e"])
    black = float(noise.get("black_level_dn", 0.0))
    read = float(noise.get("read_noise_e", 0.0))
    electrons = np.clip(img - black, 0.0, None) / g
    return g * g * (electrons + read * read) + 1.0 / 12.0


def pose_of(frame: Mapping[str, Any]) -> str:
    """The id of the frame holding a fringe frame's truth (its pose's first frame)."""
    return str(frame.get("truth_frame") or frame.get("id"))


def set_key(frame: Mapping[str, Any], fc: FrameCheck) -> tuple[Any, ...] | None:
    """(pose, kind, axis, period, count) of a decodable pattern frame, else None (with a
    note, or a problem when the recorded pattern is malformed)."""
    p = frame.get("pattern") or {}
    if not isinstance(p, Mapping) or p.get("kind") not in ("trapezoidal", "sinusoidal"):
        fc.note = "files only (pattern not decoded)"
        return None
    count, period, shift = p.get("count"), p.get("period_px"), p.get("shift_index", 0)
    bad = []
    if not isinstance(count, int) or count < 3:
        bad.append(f"count {count!r}")
    if not isinstance(period, int | float) or not period > 0:
        bad.append(f"period_px {period!r}")
    if not isinstance(shift, int) or not (isinstance(count, int) and 0 <= shift < count):
        bad.append(f"shift_index {shift!r}")
    if p.get("axis") not in ("x", "y"):
        bad.append(f"axis {p.get('axis')!r}")
    if p.get("kind") == "trapezoidal" and count != 3:
        bad.append("a trapezoidal set has 3 frames")
    if bad:
        fc.problems.append("pattern: " + ", ".join(bad))
        return None
    assert isinstance(period, int | float) and isinstance(count, int)
    return (pose_of(frame), p["kind"], p["axis"], float(period), count)


def check_fringe_sets(frames: list[tuple[FrameCheck, Loaded, tuple[Any, ...]]]) -> None:
    """Decode every pattern set among ``frames`` (decodable frames of one or more poses,
    each with its :func:`set_key`); the figures go to the set's truth frame."""
    by_id = {fc.frame_id: (fc, ld) for fc, ld, _ in frames}
    sets: dict[tuple[Any, ...], dict[int, tuple[FrameCheck, Loaded]]] = defaultdict(dict)
    for fc, ld, key in frames:
        sets[key][int((ld.frame.get("pattern") or {}).get("shift_index", 0))] = (fc, ld)
        if fc.frame_id != key[0]:
            fc.note = f"decoded with {key[0]}"
    for key, members in sets.items():
        truth_id, kind, axis, T, count = key
        owner = by_id.get(truth_id)
        if owner is None or "proj_uv" not in owner[1].truth:
            for fc, _ in members.values():
                fc.problems.append(f"the truth frame {truth_id!r} of this {kind} set is missing")
            continue
        fc, tl = owner
        if sorted(members) != list(range(count)):
            fc.problems.append(f"{kind} set ({axis}) has frames {sorted(members)} of {count}")
            continue
        imgs = np.stack([members[k][1].image for k in range(count)])
        x_true = tl.truth["proj_uv"][..., 0 if axis == "x" else 1]
        if kind == "trapezoidal":
            f, t = decode_trapezoid(imgs)
            modulation = imgs.max(0) - imgs.min(0)
        else:
            f, modulation = decode_sinusoid(imgs)
        use = tl.truth["mask"].astype(bool) & np.isfinite(f) & np.isfinite(x_true)
        tag = f" ({kind[:4]} {axis})"
        noise = tl.noise_model
        sd = None
        if noise.get("gain_dn_per_e"):
            var = np.stack([dn_variance(members[k][1].image, noise) for k in range(count)])
            if kind == "trapezoidal":
                order = np.argsort(imgs, axis=0)
                v_sorted = np.take_along_axis(var, order, axis=0)  # min, mid, max
                with np.errstate(invalid="ignore", divide="ignore"):
                    var_t = (v_sorted[1] + (1 - t) ** 2 * v_sorted[0] + t**2 * v_sorted[2]) / (
                        modulation**2
                    )
                sd = T / 6.0 * np.sqrt(var_t)
                mod_sd = np.sqrt(v_sorted[0] + v_sorted[2])
            else:
                mod_sd = np.sqrt(2.0 * var.mean(0) / count)
                sd = T / (2 * math.pi) * mod_sd / np.maximum(modulation, 1e-12)
            use &= modulation > MIN_MODULATION_Z * mod_sd
        else:
            use &= modulation > MIN_MODULATION_FRACTION * np.nanmax(np.where(use, modulation, 0))
        if not use.any():
            fc.problems.append(f"{kind} set ({axis}): no pixel with modulation to decode")
            continue
        err = (f[use] - np.mod(x_true[use] / T, 1.0) + 0.5) % 1.0 - 0.5
        err_px = err * T
        if sd is None:
            inl = np.ones(len(err_px), dtype=bool)
            fc.note = (fc.note + "; " if fc.note else "") + "no noise model: phase in px only"
        else:
            z = err_px / sd[use]
            inl = np.abs(z) <= OUTLIER_Z
            fc.add("phase_rms_z", float(np.sqrt(np.mean(z[inl] ** 2))), "", f"phase_rms_z{tag}")
            fc.add("phase_outliers", float(np.mean(~inl)), "", f"phase_outliers{tag}")
        fc.add("phase_bias_dmd_px", float(err_px[inl].mean()), " DMD px", f"phase_bias{tag}")
        fc.note = (fc.note + "; " if fc.note else "") + (
            f"{kind} {axis}: {int(use.sum())} px, RMS {np.sqrt(np.mean(err_px[inl] ** 2)):.3f}"
            " DMD px"
        )
