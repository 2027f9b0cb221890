"""The seed cameras calibrated from synthetic points (σ = 0.1–0.3 px), Shao 2018 protocol:
calibrate on 14 poses, check on the 15th. Run with ``-s`` to see the Table-1 layout."""

from __future__ import annotations

import numpy as np
import pytest

from boresim.calib.camera import calibrate_with_holdout, calibrate_zhang
from boresim.evaluate.camera import evaluate, format_table1
from boresim.synth.camera import SHAO2018_TABLE1, shao2018_setup, synthesize, trapezoid_setup


@pytest.mark.parametrize("preset,sigma", [("shao2018", 0.1), ("shao2018", 0.3), ("trapezoid", 0.2)])
def test_seed_cameras(preset: str, sigma: float) -> None:
    rng = np.random.default_rng(1000 + int(10 * sigma))
    s = shao2018_setup(rng) if preset == "shao2018" else trapezoid_setup(rng, n_views=15)
    obs = synthesize(s.camera, s.object_points, s.T_cam_target, sigma, rng)
    res, held = calibrate_with_holdout(obs, calibrate_zhang)
    assert res, getattr(res, "reason", "")
    ev = evaluate(s.camera, res, holdout=held, truth_poses=s.T_cam_target[:14])
    print("\n" + format_table1(ev, SHAO2018_TABLE1 if preset == "shao2018" else None))
    for n in ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2"):
        assert abs(ev.params[n].z) < 4.0, (n, ev.params[n])
    # far better than the paper's real-data errors (0.50 % / 0.57 % on fx / fy)
    assert ev.params["fx"].rel_error < 0.005 and ev.params["fy"].rel_error < 0.005
    # the held-out view reprojects at the noise level: RMS ≈ √2·σ
    assert ev.holdout_rms_px is not None
    assert 0.7 * np.sqrt(2) * sigma < ev.holdout_rms_px < 1.4 * np.sqrt(2) * sigma
