"""Small sweeps shared by the bench tests (seconds each on 2 cores)."""

from __future__ import annotations

from typing import Any

from boresim.bench.spec import SweepSpec
from boresim.bench.sweepfile import spec_from_dict


def calib_sweep(**kw: Any) -> SweepSpec:
    d: dict[str, Any] = {
        "name": "t-calib",
        "kind": "calib_points",
        "seed": 3,
        "seeds": 2,
        "algorithms": ["zhang", "tsai"],
        "base": {
            "preset": "zhang2000",
            "trials": 2,
            "camera.skew_px": 0.0,
            "flags": {"fix_skew": True, "fix_distortion": True},
        },
        "grid": {"noise.sigma_px": [0.2, 1.0]},
    }
    d.update(kw)
    return spec_from_dict(d)


def stripe_sweep(**kw: Any) -> SweepSpec:
    d: dict[str, Any] = {
        "name": "t-stripe",
        "kind": "stripe_synthetic",
        "seed": 9,
        "seeds": 2,
        "algorithms": ["steger", "centroid"],
        "base": {"image.rows": 64, "image.cols": 32},
        "grid": {"stripe.snr": {"start": 10, "stop": 100, "num": 3, "scale": "log"}},
    }
    d.update(kw)
    return spec_from_dict(d)
