"""Land and groove-floor radii per probe station, from the segment interiors of all its
frames (step 4 of :mod:`boresim.calib.measure.bore`): groove depth, diameter, wear."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from boresim.calib.laser import tolerances as tol
from boresim.calib.measure.bore_profile import FrameProfile
from boresim.calib.measure.tolerances import MIN_SEGMENT_COLUMNS, SEGMENT_EDGE_COLUMNS

Array = NDArray[np.float64]


@dataclass
class StationLevels:
    """Land / floor radii of one station (all its rolls) against the CAD, mm."""

    station_z_mm: float
    z_mm: float
    n_frames: int
    land_radius_mm: float
    floor_radius_mm: float
    n_land: int
    n_floor: int
    sigma_land_mm: float
    sigma_floor_mm: float
    truth_land_mm: float
    truth_floor_mm: float

    @property
    def depth_mm(self) -> float:
        return self.floor_radius_mm - self.land_radius_mm

    @property
    def truth_depth_mm(self) -> float:
        return self.truth_floor_mm - self.truth_land_mm

    @property
    def sigma_depth_mm(self) -> float:
        return math.hypot(self.sigma_land_mm, self.sigma_floor_mm)

    @property
    def depth_tol_mm(self) -> float:
        return tol.DEPTH_TOL_SIGMAS * self.sigma_depth_mm + tol.DEPTH_MODEL_FLOOR_MM

    @property
    def diameter_tol_mm(self) -> float:
        return 2.0 * (tol.DEPTH_TOL_SIGMAS * self.sigma_land_mm + tol.DEPTH_MODEL_FLOOR_MM)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d.update(
            depth_mm=self.depth_mm,
            truth_depth_mm=self.truth_depth_mm,
            depth_tol_mm=self.depth_tol_mm,
            diameter_mm=2 * self.land_radius_mm,
            truth_diameter_mm=2 * self.truth_land_mm,
            diameter_tol_mm=self.diameter_tol_mm,
        )
        return d


def station_levels(
    profiles: Sequence[FrameProfile],
    truth_radius: Any,
) -> list[StationLevels]:
    """Land / floor radii per station from segment interiors (step 4 of
    :mod:`boresim.calib.measure.bore`).

    ``truth_radius(z, groove: bool) -> r`` gives the CAD radius (NaN without truth).
    """
    by: dict[float, list[FrameProfile]] = {}
    for pr in profiles:
        by.setdefault(round(pr.station_z_mm, 3), []).append(pr)
    out = []
    for zs, prs in sorted(by.items()):
        land: list[Array] = []
        floor: list[Array] = []
        zl: list[Array] = []
        zf: list[Array] = []
        sig = []
        for pr in prs:
            sig.append(pr.sigma_r_mm)
            for a, b, is_g, _ in pr.segments:
                a2, b2 = a + SEGMENT_EDGE_COLUMNS, b - SEGMENT_EDGE_COLUMNS
                if b2 - a2 < MIN_SEGMENT_COLUMNS:
                    continue
                (floor if is_g else land).append(pr.r_mm[a2:b2])
                (zf if is_g else zl).append(pr.z_mm[a2:b2])
        if not land:
            continue
        rl = np.concatenate(land)
        rf = np.concatenate(floor) if floor else np.zeros(0)
        s = float(np.nanmedian(sig)) if sig else math.nan
        zland = float(np.mean(np.concatenate(zl)))
        zfl = float(np.mean(np.concatenate(zf))) if zf else zland
        out.append(
            StationLevels(
                station_z_mm=zs,
                z_mm=zland,
                n_frames=len(prs),
                land_radius_mm=_robust_mean(rl),
                floor_radius_mm=_robust_mean(rf) if len(rf) else math.nan,
                n_land=len(rl),
                n_floor=len(rf),
                sigma_land_mm=s / math.sqrt(len(rl)),
                sigma_floor_mm=s / math.sqrt(len(rf)) if len(rf) else math.nan,
                truth_land_mm=float(truth_radius(zland, False)),
                truth_floor_mm=float(truth_radius(zfl, True)),
            )
        )
    return out


def _robust_mean(x: Array) -> float:
    """Mean after dropping points > 5 MAD-σ from the median (defects on a land)."""
    med = float(np.median(x))
    mad = 1.4826 * float(np.median(np.abs(x - med)))
    keep = np.abs(x - med) <= max(5 * mad, 1e-4)
    return float(np.mean(x[keep]))
