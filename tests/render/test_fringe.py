"""Projector patterns decode to the analytic projector coordinates (trapezoid paper)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from boresim.patterns import gray_bit, trapezoid
from boresim.render.common import RenderError
from boresim.render.fringe import FringeSource, pattern_frames
from boresim.scene import Camera, PatternSet, Pose, Projector, Scene, Trajectory

PERIOD = 32.0


def fringe_scene(target: Pose, patterns: list[PatternSet]) -> Scene:
    proj = Projector(
        resolution=(128, 96),
        fx_px=150.0,
        fy_px=160.0,
        cx_px=60.0,
        cy_px=50.0,
        dist=(0.02, 0.0, 0.0, 0.0, 0.0),
        power_mw=20.0,
        T_cam_proj=Pose(rotation_deg=(0.0, -10.0, 0.0), translation_mm=(50.0, 0.0, 0.0)),
        patterns=patterns,
    )
    return Scene(
        name="test-fringe",
        camera=Camera(
            image_size=(160, 120),
            fx_px=200.0,
            fy_px=204.0,
            cx_px=79.5,
            cy_px=59.5,
            dist=(-0.05, 0.0, 0.0, 0.0, 0.0),
        ),
        projector=proj,
        trajectory=Trajectory(target_poses=[target]),
    )


def trapezoid_decode(imgs: np.ndarray, period: float) -> np.ndarray:
    """Trapezoid paper / Huang 2005 intensity-ratio decoding of three T/3-shifted trapezoids."""
    imax, imin = imgs.max(0), imgs.min(0)
    r = (imgs.sum(0) - imax - imin - imin) / np.maximum(imax - imin, 1e-30)
    # region N (1..6) from which pattern is brightest / darkest, learnt from the patterns
    xs = (np.arange(6) + 0.5) * period / 6
    ref = np.array([trapezoid(xs, period, k) for k in range(3)])
    lut = {
        int(a) * 3 + int(b): n + 1
        for n, (a, b) in enumerate(zip(ref.argmax(0), ref.argmin(0), strict=True))
    }
    N = np.vectorize(lambda k: lut.get(int(k), 0))(imgs.argmax(0) * 3 + imgs.argmin(0))
    return period / 6 * (2 * (N // 2) + np.where(N % 2 == 1, r, -r))


def wrapped(e: np.ndarray, period: float) -> np.ndarray:
    return np.mod(e + period / 2, period) - period / 2


def test_trapezoidal_and_sinusoidal_patterns_decode(variant: str) -> None:
    scene = fringe_scene(
        Pose(rotation_deg=(10.0, 5.0, 0.0), translation_mm=(0.0, 0.0, 300.0)),
        [
            PatternSet(kind="trapezoidal", period_px=PERIOD),
            PatternSet(kind="sinusoidal", n_steps=4, period_px=PERIOD),
        ],
    )
    src = FringeSource()
    specs = src.specs(scene)
    assert len(specs) == 6 + 8  # trapezoid paper: three trapezoids per axis
    frames = {}
    for s in specs:
        s.params["spp"] = 16
        frames[s.id] = src.render(scene, s, variant)
    truth = next(iter(frames.values())).truth
    mask = ndimage.binary_erosion(truth["mask"], iterations=2)  # no pixel straddles an edge
    assert mask.sum() > 5000
    for axis, ci in (("x", 0), ("y", 1)):
        t = truth["proj_uv"][..., ci]
        trap = np.array(
            [f.photons for k, f in sorted(frames.items()) if f"-trapezoidal-{axis}-" in k],
            dtype=np.float64,
        )
        e_t = wrapped(trapezoid_decode(trap, PERIOD) - t, PERIOD)[mask]
        sin = np.array(
            [f.photons for k, f in sorted(frames.items()) if f"-sinusoidal-{axis}-" in k],
            dtype=np.float64,
        )
        dk = 2 * np.pi * np.arange(len(sin)) / len(sin)
        phi = np.arctan2(np.tensordot(np.sin(dk), sin, 1), np.tensordot(np.cos(dk), sin, 1))
        e_s = wrapped(phi / (2 * np.pi) * PERIOD - t, PERIOD)[mask]
        for e in (e_t, e_s):
            assert np.sqrt(np.mean(e**2)) < 0.05, (axis, np.sqrt(np.mean(e**2)))
            assert np.abs(e).max() < 0.2
    meta = frames[specs[1].id].meta
    assert meta["pattern"]["kind"] == "trapezoidal" and meta["pattern"]["shift_index"] == 1


def test_gray_code_and_pattern_sets() -> None:
    x = np.arange(1024, dtype=np.float64)
    bits = np.array([gray_bit(x, b, 10) for b in range(10)]).astype(np.int64)
    g = np.zeros(1024, dtype=np.int64)
    for b in bits:
        g = (g << 1) | b
    c = g.copy()
    shift = g >> 1
    while shift.any():
        c ^= shift
        shift >>= 1
    np.testing.assert_array_equal(c, x.astype(np.int64))
    assert len(pattern_frames(PatternSet(kind="trapezoidal"))) == 6
    assert len(pattern_frames(PatternSet(kind="sinusoidal", n_steps=5, axis="x"))) == 5
    assert len(pattern_frames(PatternSet(kind="white"))) == 1
    # the three trapezoids: one at 1, one at 0, one on a ramp, everywhere
    t = np.sort(np.array([trapezoid(x / 7.3, PERIOD, k) for k in range(3)]), axis=0)
    assert np.allclose(t[0], 0.0) and np.allclose(t[2], 1.0)


def test_target_out_of_view_raises() -> None:
    scene = fringe_scene(Pose(translation_mm=(0.0, 0.0, -300.0)), [PatternSet(kind="white")])
    with pytest.raises(RenderError, match=r"target_poses\.0"):
        FringeSource().specs(scene)
    with pytest.raises(RenderError, match="projector"):
        FringeSource().specs(scene.model_copy(update={"projector": None}))
