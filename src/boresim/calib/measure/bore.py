"""Rifled-bore measurement from a laser-stripe scan: the inner surface as a point cloud, the
rifling profile (groove depth, land and groove widths, twist), the inner (land) diameter and
its wear profile along the axis, and defect candidates (pits, scratches, cracks).

Chain (each frame is one probe station × roll; docs/calibration.md, docs/calibration.md):

1. **Cloud.** Every stripe column is triangulated through the light plane into the bore frame
   (:func:`boresim.calib.laser.plateaus.triangulate_bore`) → (r, θ, z).
2. **Profile per frame.** The stripe is unwrapped around the circumference (r vs θ, θ
   unwrapped about the frame's centre). Its radii fall on two levels (lands, groove floors):
   two-means on r; a frame whose levels are closer than :data:`MIN_LEVEL_STEP_MM` has one
   surface only (wear deeper than the grooves). Runs of one level are segments; an edge is
   where r crosses the mid level between two neighbouring columns (linear interpolation), so
   its error is bounded by the column spacing on the wall.
3. **Twist.** The virtual camera and the laser sheet both sit on the axis, so groove walls
   (radial) cast no shadows and every segment bounded by two edges is complete. The centres
   θ_c of complete grooves at their axial positions z_c obey θ_c = θ_0 + 2πj/n + k·z: k (the
   twist rate) and θ_0 are found by maximising the resultant of exp(i·n·(θ_c − k·z_c)) over k
   and refined by least squares (robust: centres more than :data:`HELIX_OUTLIER_RAD` off are
   dropped, e.g. a groove widened by a defect). Widths are measured in the untwisted angle
   ψ = θ − k·z, as arcs on the nominal land radius (features.json convention).
4. **Levels per station.** Land and floor radii are means over the segment interiors
   (:data:`SEGMENT_EDGE_COLUMNS` dropped at each end) of every frame (roll) of a station;
   groove depth = floor − land; diameter = 2 × land radius; wear = diameter − caliber.
5. **Defects.** The residual of every point against the fitted model (the helix, the median
   widths and the station's levels), points near a model edge excluded; points deeper than
   the threshold are clustered along the stripe and across frames; candidates are matched to
   the features.json defects.

Noise (docs/anchors.md): a point's radius has std ``σ_r = σ_v·Z/(f·cot β)`` (one stripe position,
σ_v the stripe centre's CRLB per column from its own image); a level averaged over L columns
``σ_r/√L``; a depth is a difference of two levels. Tolerances are
``DEPTH_TOL_SIGMAS·σ + DEPTH_MODEL_FLOOR_MM`` (the floor covers the mesh chord error, 2 µm,
and Steger's bias near the walls). A width's two edges are each located within half a column
spacing Δ: tolerance Δ + 4·√2·σ_edge + 2·mesh tolerance.

Modules: steps 2–5 are :mod:`~boresim.calib.measure.bore_profile`,
:mod:`~boresim.calib.measure.bore_twist`, :mod:`~boresim.calib.measure.bore_levels` and
:mod:`~boresim.calib.measure.bore_defects`; their thresholds are in
:mod:`~boresim.calib.measure.tolerances`; :mod:`~boresim.calib.measure.bore_truth` reads
the features.json truth (CAD radius, defect footprints, matching).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from boresim.calib import laser as G
from boresim.calib.measure.bore_defects import DefectCandidate, find_defects
from boresim.calib.measure.bore_levels import StationLevels, station_levels
from boresim.calib.measure.bore_profile import FrameProfile, frame_profile
from boresim.calib.measure.bore_truth import DefectMatch, match_defects, truth_radius
from boresim.calib.measure.bore_twist import (
    Helix,
    Widths,
    complete_grooves,
    fit_helix,
    measure_widths,
)
from boresim.calib.measure.tolerances import TWIST_SEARCH_RAD_PER_MM

Array = NDArray[np.float64]
log = logging.getLogger(__name__)


@dataclass(frozen=True)
class BoreReference:
    """What a rifled-bore measurement is reported against: the nominal land radius of the
    design and, when features.json was given, the true twist rate, helix angle and widths
    (None without, or where features.json has none)."""

    radius_mm: float
    rate_rad_per_mm: float | None = None
    helix_angle_deg: float | None = None
    groove_width_mm: float | None = None
    land_width_mm: float | None = None


@dataclass
class BoreMeasurement:
    """Everything :func:`measure_rifled_bore` finds; ``to_dict`` for measure.json."""

    profiles: list[FrameProfile]
    helix: Helix | G.GrooveFailure
    widths: Widths
    stations: list[StationLevels]
    candidates: list[DefectCandidate]
    defects: list[DefectMatch]
    truth: BoreReference
    points_bore_mm: Array
    twist_search_rad_per_mm: float = math.nan

    def __bool__(self) -> bool:
        return True

    def to_dict(self) -> dict[str, Any]:
        h = self.helix
        R = float(self.truth.radius_mm)
        return {
            "helix": (
                {
                    **asdict(h),
                    "helix_angle_deg": math.degrees(h.helix_angle_rad(R)),
                    "truth_rate_rad_per_mm": self.truth.rate_rad_per_mm,
                    "truth_helix_angle_deg": self.truth.helix_angle_deg,
                }
                if isinstance(h, Helix)
                else {"failure": h.reason}
            ),
            "widths": {
                "groove_median_mm": _median(self.widths.groove_mm),
                "land_median_mm": _median(self.widths.land_mm),
                "groove_mm": self.widths.groove_mm.tolist(),
                "land_mm": self.widths.land_mm.tolist(),
                "truth_groove_mm": self.truth.groove_width_mm,
                "truth_land_mm": self.truth.land_width_mm,
                "col_mm": self.widths.col_mm,
                "tol_mm": self.widths.tol_mm,
            },
            "stations": [s.to_dict() for s in self.stations],
            "candidates": [asdict(c) for c in self.candidates],
            "defects": [d.to_dict() for d in self.defects],
            "n_points": len(self.points_bore_mm),
            "twist_search_rad_per_mm": self.twist_search_rad_per_mm,
        }


def _median(a: Array) -> float:
    return float(np.median(a)) if len(a) else math.nan


def measure_rifled_bore(
    frames: Sequence[G.StripeFrame],
    design: dict[str, Any],
    noise: dict[str, Any],
    features: dict[str, Any] | None = None,
) -> BoreMeasurement | G.GrooveFailure:
    """Rifled-bore measurement of stripe frames (module docstring).

    Parameters
    ----------
    frames : the stripe frames (:func:`boresim.calib.laser.dataset.stripe_frames_profiles`).
    design : the design values the measurement may use: ``n_grooves``, ``caliber_mm``
        (nominal land diameter; widths are arcs on its radius) — the scene's ``part``.
    noise : camera.json ``noise_model`` (stripe CRLB per column).
    features : the features.json ``part`` block (truth, for scoring only) or None.
    """
    n = int(design["n_grooves"])
    R = float(design["caliber_mm"]) / 2.0
    L = float(design.get("length_mm", math.inf))
    profiles = [p for p in (frame_profile(f, noise, (0.0, L)) for f in frames) if p is not None]
    if not profiles:
        return G.GrooveFailure("no stripe points in any frame")
    pts = []
    for p in profiles:
        pts.append(
            np.stack([p.r_mm * np.cos(p.theta_rad), p.r_mm * np.sin(p.theta_rad), p.z_mm], 1)
        )
    cloud = np.concatenate(pts)
    centres = complete_grooves(profiles)
    zs = np.unique(np.round([p.station_z_mm for p in profiles], 3))
    dz = float(np.min(np.diff(zs))) if len(zs) > 1 else math.inf
    k_max = math.pi / (n * dz)
    helix = fit_helix(centres, n, k_max)
    rate = helix.rate_rad_per_mm if isinstance(helix, Helix) else 0.0
    widths = measure_widths(profiles, rate, R)
    truth = BoreReference(R)
    radius_of = truth_radius(features)
    if features is not None:
        truth = BoreReference(
            R,
            rate_rad_per_mm=features.get("twist_rate_rad_per_mm"),
            helix_angle_deg=features.get("helix_angle_deg"),
            groove_width_mm=features.get("groove_width_mm"),
            land_width_mm=features.get("land_width_mm"),
        )
    stations = station_levels(profiles, radius_of)
    cands: list[DefectCandidate] = []
    defects: list[DefectMatch] = []
    if isinstance(helix, Helix) and len(widths.groove_mm):
        gang = _median(widths.groove_mm) / R
        cands = find_defects(profiles, helix, n, gang, stations, (0.0, L))
        if features is not None:
            defects = match_defects(cands, features.get("defects", []), profiles)
    else:
        log.warning("no twist model: defects not searched (%s)", getattr(helix, "reason", ""))
    log.info(
        "rifled bore: %d frames, %d points, %d complete grooves, %d candidates",
        len(profiles),
        len(cloud),
        len(centres),
        len(cands),
    )
    search = min(TWIST_SEARCH_RAD_PER_MM, k_max)
    return BoreMeasurement(profiles, helix, widths, stations, cands, defects, truth, cloud, search)
