"""The falsy failures of the stripe and measurement steps share one base, and the rifled-bore
steps in ``calib/measure/bore_*.py`` work on exact synthetic input (the rendered chain is
tests/integration/test_rifled_measure.py)."""

from __future__ import annotations

import math

import numpy as np

from boresim.calib.failure import Failure
from boresim.calib.measure.bore_truth import footprint_distance_mm, truth_radius
from boresim.calib.measure.bore_twist import Helix, fit_helix, model_is_groove
from boresim.calib.stripe import StripeFailure, extract_stripe
from boresim.workflows.measure import MeasureFailure


def test_failures_are_falsy_failures() -> None:
    r = extract_stripe(np.zeros((20, 20)), "hough")
    assert isinstance(r, StripeFailure) and isinstance(r, Failure) and not r
    assert r.method == "hough" and r.options["scan"] == "rows"
    m = MeasureFailure("no stripe frames", usage=True)
    assert isinstance(m, Failure) and not m and m.usage


def test_helix_from_exact_groove_centres() -> None:
    n, k, t0 = 6, 0.0123, 0.2
    z = np.repeat([5.0, 15.0, 25.0], n) + np.tile(np.linspace(-0.5, 0.5, n), 3)
    j = np.tile(np.arange(n), 3)
    th = t0 + 2 * math.pi * j / n + k * z
    h = fit_helix([(a, b, 0.1) for a, b in zip(th, z, strict=True)], n, math.pi / (n * 10.0))
    assert isinstance(h, Helix)
    assert abs(h.rate_rad_per_mm - k) < 1e-9 and abs(h.theta0_rad - t0) < 1e-9
    g, dist = model_is_groove(np.array([t0, t0 + math.pi / n]), np.zeros(2), h, n, 0.2)
    assert g.tolist() == [True, False] and abs(dist[0] - 0.1) < 1e-9


def test_truth_radius_and_pit_footprint() -> None:
    assert math.isnan(truth_radius(None)(1.0, True))
    r = truth_radius({"land_radius_mm": 15.0, "groove_floor_radius_mm": 15.2})
    assert r(3.0, False) == 15.0 and r(3.0, True) == 15.2
    pit = {"kind": "pit", "diameter_mm": 1.0, "surface_radius_mm": 15.0, "azimuth_rad": 0.0}
    pit["z_mm"] = 10.0
    d = footprint_distance_mm(pit, np.array([10.0, 10.0]), np.array([0.0, 1.5 / 15.0]))
    assert d[0] == 0.0 and abs(d[1] - 1.0) < 1e-3
