"""Defect candidates of a rifled bore (step 5 of :mod:`boresim.calib.measure.bore`): points
deeper than the land/groove model, clustered along the stripe and merged across frames."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from boresim.calib.measure.bore_levels import StationLevels
from boresim.calib.measure.bore_profile import FrameProfile
from boresim.calib.measure.bore_twist import Helix, model_is_groove
from boresim.calib.measure.tolerances import (
    DEFECT_EDGE_COLUMNS,
    DEFECT_END_MARGIN_MM,
    DEFECT_MAX_DEPTH_MM,
    DEFECT_MERGE_MM,
    DEFECT_MIN_DEPTH_MM,
    DEFECT_MIN_POINTS,
    DEFECT_SIGMAS,
    DEFECT_STRIPE_END_COLUMNS,
)


@dataclass
class DefectCandidate:
    """A cluster of points deeper than the model (bore frame; depth = max residual, mm)."""

    z_mm: float
    theta_rad: float
    depth_mm: float
    n_points: int
    frames: list[str]
    match: str | None = None
    dz_mm: float = math.nan
    darc_mm: float = math.nan


def find_defects(
    profiles: Sequence[FrameProfile],
    helix: Helix,
    n: int,
    groove_angle_rad: float,
    stations: Sequence[StationLevels],
    z_range: tuple[float, float] = (-math.inf, math.inf),
) -> list[DefectCandidate]:
    """Clusters of points deeper than the land/groove model (step 5 of
    :mod:`boresim.calib.measure.bore`).

    Points off the model by more than :data:`DEFECT_MAX_DEPTH_MM` (stray light, not wall)
    and within :data:`DEFECT_END_MARGIN_MM` of the part's ends ``z_range`` (mm) are skipped.
    """
    lev = {round(s.station_z_mm, 3): s for s in stations}
    cands: list[DefectCandidate] = []
    for pr in profiles:
        s = lev.get(round(pr.station_z_mm, 3))
        if s is None:
            continue
        g, dedge = model_is_groove(pr.theta_rad, pr.z_mm, helix, n, groove_angle_rad)
        floor = s.floor_radius_mm if np.isfinite(s.floor_radius_mm) else s.land_radius_mm
        resid = pr.r_mm - np.where(g, floor, s.land_radius_mm)
        thr = max(
            DEFECT_SIGMAS * (pr.sigma_r_mm if np.isfinite(pr.sigma_r_mm) else 0.0),
            DEFECT_MIN_DEPTH_MM,
        )
        R = float(np.median(pr.r_mm))
        ok = (dedge * R > DEFECT_EDGE_COLUMNS * pr.col_mm) & (np.abs(resid) < DEFECT_MAX_DEPTH_MM)
        ok &= (pr.z_mm > z_range[0] + DEFECT_END_MARGIN_MM) & (
            pr.z_mm < z_range[1] - DEFECT_END_MARGIN_MM
        )
        ok[:DEFECT_STRIPE_END_COLUMNS] = False
        ok[len(ok) - DEFECT_STRIPE_END_COLUMNS :] = False
        flag = ok & (resid > thr)
        idx = np.nonzero(flag)[0]
        if len(idx) == 0:
            continue
        groups = np.split(idx, np.nonzero(np.diff(idx) > 2)[0] + 1)
        for gi in groups:
            if len(gi) < DEFECT_MIN_POINTS:
                continue
            w = resid[gi]
            cands.append(
                DefectCandidate(
                    z_mm=float(np.average(pr.z_mm[gi], weights=w)),
                    theta_rad=float(np.average(pr.theta_rad[gi], weights=w)),
                    depth_mm=float(np.max(w)),
                    n_points=len(gi),
                    frames=[pr.frame_id],
                )
            )
    # merge across frames
    merged: list[DefectCandidate] = []
    for c in sorted(cands, key=lambda c: -c.depth_mm):
        for m in merged:
            R0 = 15.0 if not stations else stations[0].land_radius_mm
            darc = float(np.angle(np.exp(1j * (c.theta_rad - m.theta_rad)))) * R0
            if math.hypot(c.z_mm - m.z_mm, darc) < DEFECT_MERGE_MM:
                m.n_points += c.n_points
                m.frames += c.frames
                break
        else:
            merged.append(c)
    return merged
