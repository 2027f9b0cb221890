"""The rifled bore's features.json next to a measurement: the CAD radius r(z, in groove)
with wear, the true defects' footprints, and the matching of defect candidates to them.
:func:`boresim.calib.measure.bore.measure_rifled_bore` reports against them when it is
given the features; :mod:`boresim.evaluate.bore` scores a measure.json with them."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from boresim.calib.measure.bore_defects import DefectCandidate
from boresim.calib.measure.bore_profile import FrameProfile
from boresim.calib.measure.tolerances import DEFECT_MERGE_MM

Array = NDArray[np.float64]


def footprint_distance_mm(d: dict[str, Any], z_mm: Array, theta_rad: Array) -> Array:
    """Distance (mm, on the surface) of bore points (z, θ) outside a true defect's
    footprint (0 inside): a disc for pits, a rectangle (``length_mm`` along ``angle_rad``
    from +z towards +θ, ``width_mm`` across) for scratches and cracks."""
    ang = float(d.get("angle_rad", 0.0))
    L = float(d.get("length_mm") or d.get("diameter_mm") or 0.0)
    W = float(d.get("width_mm") or d.get("diameter_mm") or 0.0)
    R = float(d["surface_radius_mm"])
    darc = np.angle(np.exp(1j * (np.asarray(theta_rad) - d["azimuth_rad"]))) * R
    dz = np.asarray(z_mm) - d["z_mm"]
    if d.get("kind") == "pit":
        return np.asarray(np.maximum(np.hypot(darc, dz) - 0.5 * L, 0.0))
    a = np.abs(dz * math.cos(ang) + darc * math.sin(ang)) - 0.5 * L
    b = np.abs(-dz * math.sin(ang) + darc * math.cos(ang)) - 0.5 * W
    return np.asarray(np.hypot(np.maximum(a, 0.0), np.maximum(b, 0.0)))


def _covered(d: dict[str, Any], profiles: Sequence[FrameProfile]) -> int:
    """Stripe points inside a true defect's footprint."""
    return sum(
        int(np.sum(footprint_distance_mm(d, pr.z_mm, pr.theta_rad) <= 0.0)) for pr in profiles
    )


@dataclass(frozen=True)
class MatchedCandidate:
    """The defect candidate matched to a true defect, against that defect.

    Attributes
    ----------
    z_mm, azimuth_deg, depth_mm : the candidate's position (bore frame; deg) and depth.
    dz_mm, darc_mm : its offset from the true defect along z and along the wall (arc on
        the defect's surface radius), mm.
    outside_footprint_mm : its distance outside the true footprint (0 inside;
        :func:`footprint_distance_mm`).
    n_points : stripe points in the candidate.
    """

    z_mm: float
    azimuth_deg: float
    depth_mm: float
    dz_mm: float
    darc_mm: float
    outside_footprint_mm: float
    n_points: int


@dataclass(frozen=True)
class DefectMatch:
    """One true defect of features.json next to the candidate matched to it.

    Attributes
    ----------
    id, kind : the defect's features.json id and kind (pit, scratch, crack).
    z_mm, azimuth_deg, depth_mm : its true position (bore frame; deg) and depth.
    on : the surface it is on (features.json ``on``; None when not given).
    covered_points : stripe points inside its footprint (0 when scored without profiles).
    candidate : the matched candidate, None when the defect was not found.
    """

    id: str
    kind: str
    z_mm: float
    azimuth_deg: float
    depth_mm: float
    on: str | None
    covered_points: int
    candidate: MatchedCandidate | None = None

    @property
    def found(self) -> bool:
        """Whether a candidate was matched to the defect."""
        return self.candidate is not None

    def to_dict(self) -> dict[str, Any]:
        """The row of measure.json's and the score's ``defects``: the defect, ``found``, and
        the candidate's ``measured_*`` values and offsets when found."""
        row: dict[str, Any] = {
            "id": self.id,
            "kind": self.kind,
            "z_mm": self.z_mm,
            "azimuth_deg": self.azimuth_deg,
            "depth_mm": self.depth_mm,
            "on": self.on,
            "covered_points": self.covered_points,
            "found": self.found,
        }
        c = self.candidate
        if c is not None:
            row.update(
                measured_z_mm=c.z_mm,
                measured_azimuth_deg=c.azimuth_deg,
                measured_depth_mm=c.depth_mm,
                dz_mm=c.dz_mm,
                darc_mm=c.darc_mm,
                outside_footprint_mm=c.outside_footprint_mm,
                n_points=c.n_points,
            )
        return row


def match_defects(
    cands: list[DefectCandidate],
    truth: Sequence[dict[str, Any]],
    profiles: Sequence[FrameProfile],
) -> list[DefectMatch]:
    """Match candidates to features.json defects; one :class:`DefectMatch` per true defect
    (found or not). A matched candidate gets the defect's id (``match``) and its offsets."""
    out = []
    for d in truth:
        R = float(d["surface_radius_mm"])
        ext = 0.5 * max(float(d.get("length_mm") or 0), float(d.get("diameter_mm") or 0))
        best, bd = None, math.inf
        for c in cands:
            darc = float(np.angle(np.exp(1j * (c.theta_rad - d["azimuth_rad"])))) * R
            dist = math.hypot(c.z_mm - d["z_mm"], darc)
            if dist < ext + DEFECT_MERGE_MM and dist < bd and c.match is None:
                best, bd = c, dist
        matched: MatchedCandidate | None = None
        if best is not None:
            best.match = str(d["id"])
            best.dz_mm = best.z_mm - d["z_mm"]
            best.darc_mm = float(np.angle(np.exp(1j * (best.theta_rad - d["azimuth_rad"])))) * R
            matched = MatchedCandidate(
                z_mm=best.z_mm,
                azimuth_deg=math.degrees(best.theta_rad),
                depth_mm=best.depth_mm,
                dz_mm=best.dz_mm,
                darc_mm=best.darc_mm,
                outside_footprint_mm=float(
                    footprint_distance_mm(d, np.array([best.z_mm]), np.array([best.theta_rad]))[0]
                ),
                n_points=best.n_points,
            )
        out.append(
            DefectMatch(
                id=d["id"],
                kind=d["kind"],
                z_mm=d["z_mm"],
                azimuth_deg=math.degrees(d["azimuth_rad"]),
                depth_mm=d["depth_mm"],
                on=d.get("on"),
                covered_points=_covered(d, profiles),
                candidate=matched,
            )
        )
    return out


def truth_radius(features: dict[str, Any] | None) -> Any:
    """CAD radius r(z, in groove) from features.json (NaN without): max(level, wear)."""
    if features is None:
        return lambda z, g: math.nan
    R = float(features["land_radius_mm"])
    floor = float(features["groove_floor_radius_mm"])
    wear = features.get("wear")

    def f(z: float, groove: bool) -> float:
        rw = float(np.interp(z, wear["z_mm"], wear["radius_mm"])) if wear else R
        return max(floor if groove else R, rw)

    return f
