"""Rifled-bore measurement from a laser-stripe scan: the inner surface as a point cloud, the
rifling profile (groove depth, land and groove widths, twist), the inner (land) diameter and
its wear profile along the axis, and defect candidates (pits, scratches, cracks).

Chain (each frame is one probe station × roll; docs/calibration.md, docs/calibration.md):

1. **Cloud.** Every stripe column is triangulated through the light plane into the bore frame
   (:func:`boresim.calib.groove.triangulate_bore`) → (r, θ, z).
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
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from boresim.calib import laser as G
from boresim.calib.laser import tolerances as tol

Array = NDArray[np.float64]
log = logging.getLogger(__name__)
TAU = 2.0 * math.pi

#: Fewest millimetres between the two radius levels of a frame for it to count as lands and
#: grooves (below it the frame has one surface: wear has reached the groove floors).
MIN_LEVEL_STEP_MM = 0.03
#: Columns dropped at each end of a segment before its radius is averaged (the 2D Gaussian
#: derivatives of Steger's method mix the two levels within ≈ 2σ_f of a wall).
SEGMENT_EDGE_COLUMNS = 3
#: Fewest interior columns of a segment for its radius to count.
MIN_SEGMENT_COLUMNS = 4
#: A gap in θ larger than this many median column spacings splits a segment (missing stripe).
GAP_COLUMNS = 3.0
#: Level labels are smoothed by a running majority over this many columns (a column
#: straddling a wall can read the other level).
LABEL_SMOOTH_COLUMNS = 5
#: Half width (columns) of the window of the area edge estimate.
EDGE_WINDOW_COLUMNS = 4
#: Twist-rate search range (rad/mm) and grid size of the resultant search.
TWIST_SEARCH_RAD_PER_MM = 0.05
TWIST_SEARCH_STEPS = 4001
#: Groove centres further than this (rad) from the fitted helix are outliers.
HELIX_OUTLIER_RAD = 0.02
#: Defects: residual threshold = max(DEFECT_SIGMAS·σ_r, DEFECT_MIN_DEPTH_MM).
DEFECT_SIGMAS = 8.0
DEFECT_MIN_DEPTH_MM = 0.015
#: Points within this many column spacings of a model edge are not tested for defects.
DEFECT_EDGE_COLUMNS = 3.0
#: A point further than this (mm) from the model is stray light (inter-reflections at the
#: frame ends), not wall: it is no defect candidate.
DEFECT_MAX_DEPTH_MM = 2.0
#: Points this close (mm) to the part's end faces are not searched (the sheet runs off the
#: bore there).
DEFECT_END_MARGIN_MM = 1.0
#: Points this close (columns) to either end of a frame's stripe are not searched: the
#: stripe ends where the mirrors' field does, and stray light reads as wall there.
DEFECT_STRIPE_END_COLUMNS = 6
#: Fewest flagged points in a defect candidate.
DEFECT_MIN_POINTS = 2
#: Candidates closer than this on the surface (mm, arc and z) are one defect; a candidate
#: matches a true defect within half its extent plus this.
DEFECT_MERGE_MM = 1.5


@dataclass
class FrameProfile:
    """One frame's stripe unwrapped around the circumference.

    Attributes
    ----------
    frame_id, station_z_mm, roll_deg : frame and probe pose.
    r_mm, theta_rad, z_mm : (N,) bore-frame cylindrical coordinates of the stripe points,
        sorted by θ (θ unwrapped about the frame centre, rad).
    is_groove : (N,) bool — level of each point (floor level = True).
    levels_mm : (land, floor) radii of the two-means split (NaN floor: one level).
    edges : list of (θ_rad, z_mm, kind) — kind "lg" (land → groove in +θ) or "gl".
    sigma_r_mm : per-point radius std σ_r (docs/anchors.md). col_mm : column spacing on the wall.
    """

    frame_id: str
    station_z_mm: float
    roll_deg: float
    r_mm: Array
    theta_rad: Array
    z_mm: Array
    is_groove: NDArray[np.bool_]
    levels_mm: tuple[float, float]
    edges: list[tuple[float, float, str]]
    segments: list[tuple[int, int, bool, bool]]
    sigma_r_mm: float
    col_mm: float

    @property
    def two_level(self) -> bool:
        return bool(np.isfinite(self.levels_mm[1]))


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


@dataclass
class Helix:
    """Fitted twist: θ_c(z) = θ_0 + 2πj/n + k·z (rad, mm)."""

    rate_rad_per_mm: float
    theta0_rad: float
    sigma_rate: float
    n_used: int
    n_rejected: int
    rms_rad: float

    def helix_angle_rad(self, radius_mm: float) -> float:
        """Helix angle α with tan α = |k|·R (R = land radius)."""
        return math.atan(abs(self.rate_rad_per_mm) * radius_mm)


@dataclass
class Widths:
    """Groove and land arc widths (mm on the nominal land radius)."""

    groove_mm: Array
    land_mm: Array
    col_mm: float
    sigma_edge_mm: float

    @property
    def tol_mm(self) -> float:
        return (
            self.col_mm
            + tol.DEPTH_TOL_SIGMAS * math.sqrt(2.0) * self.sigma_edge_mm
            + 2 * tol.DEPTH_MODEL_FLOOR_MM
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


@dataclass
class BoreMeasurement:
    """Everything :func:`measure_rifled_bore` finds; ``to_dict`` for measure.json."""

    profiles: list[FrameProfile]
    helix: Helix | G.GrooveFailure
    widths: Widths
    stations: list[StationLevels]
    candidates: list[DefectCandidate]
    defects: list[dict[str, Any]]
    truth: dict[str, Any]
    points_bore_mm: Array
    info: dict[str, Any] = field(default_factory=dict)

    def __bool__(self) -> bool:
        return True

    def to_dict(self) -> dict[str, Any]:
        h = self.helix
        R = float(self.truth.get("R", math.nan))
        return {
            "helix": (
                {
                    **asdict(h),
                    "helix_angle_deg": math.degrees(h.helix_angle_rad(R)),
                    "truth_rate_rad_per_mm": self.truth.get("rate"),
                    "truth_helix_angle_deg": self.truth.get("helix_angle_deg"),
                }
                if isinstance(h, Helix)
                else {"failure": h.reason}
            ),
            "widths": {
                "groove_median_mm": _median(self.widths.groove_mm),
                "land_median_mm": _median(self.widths.land_mm),
                "groove_mm": self.widths.groove_mm.tolist(),
                "land_mm": self.widths.land_mm.tolist(),
                "truth_groove_mm": self.truth.get("groove_width_mm"),
                "truth_land_mm": self.truth.get("land_width_mm"),
                "col_mm": self.widths.col_mm,
                "tol_mm": self.widths.tol_mm,
            },
            "stations": [s.to_dict() for s in self.stations],
            "candidates": [asdict(c) for c in self.candidates],
            "defects": self.defects,
            "n_points": len(self.points_bore_mm),
            **self.info,
        }


def _median(a: Array) -> float:
    return float(np.median(a)) if len(a) else math.nan


# --------------------------------------------------------------------------- per frame


def _sigma_r(entry: dict[str, Any], noise: dict[str, Any], cols: NDArray[np.int64]) -> float:
    """Per-point radius std (mm): σ_v·Z/(f·cot β) — one stripe position (docs/anchors.md)."""
    res, view = entry["result"], entry["view"]
    if not res or len(cols) == 0:
        return math.nan
    sv = G.stripe_sigma_px(res, noise, cols)
    X = view.plane_cam.intersect_rays(
        view.camera.rays(np.stack([cols.astype(float), entry["v"][cols]], 1))
    )
    Z = float(np.nanmedian(X[:, 2]))
    pl_b = view.plane_cam.transformed(view.T_bore_cam, "bore")
    beta = math.asin(min(1.0, abs(float(pl_b.n[2]))))
    f_px = float(view.camera.K[1, 1])
    return G.depth_sigma_mm(sv, Z, f_px, beta, 1) / math.sqrt(2.0)


def _two_means(r: Array) -> tuple[float, float, NDArray[np.bool_]]:
    lo, hi = np.percentile(r, [10, 90])
    lab = np.zeros(len(r), dtype=bool)
    for _ in range(20):
        lab = np.abs(r - hi) < np.abs(r - lo)
        if lab.all() or not lab.any():
            break
        lo2, hi2 = float(np.median(r[~lab])), float(np.median(r[lab]))
        if lo2 == lo and hi2 == hi:
            break
        lo, hi = lo2, hi2
    return float(lo), float(hi), lab


def _majority(lab: NDArray[np.bool_], width: int) -> NDArray[np.bool_]:
    """Running majority of booleans over ``width`` (odd) neighbours; ends keep their labels."""
    if len(lab) < width:
        return lab
    c = np.convolve(lab.astype(float), np.ones(width), mode="same")
    out = c > 0.5 * width
    h = width // 2
    out[:h], out[-h:] = lab[:h], lab[-h:]
    return np.asarray(out)


def _edge(
    r: Array,
    th: Array,
    z: Array,
    cols: NDArray[np.int64],
    lab: NDArray[np.bool_],
    j: int,
    mid: float,
) -> tuple[float, float, str]:
    """The land edge at the level change between points j−1 and j: (θ, z, kind).

    Located in image columns u (sampled uniformly; θ is not: beside a wall the floor is
    hidden by the land edge or the wall is seen unlit, since the virtual camera is off the
    axis): where r crosses the mid level between adjacent columns, or half a column past
    the last land column when columns are missing between them. θ and z of the edge are
    the land's, extrapolated linearly in u from its last :data:`EDGE_WINDOW_COLUMNS` points
    (the wall is helical; the stripe leaves the land where the land edge is at the land's z).
    """
    i = j - 1
    kind = "lg" if lab[j] else "gl"
    li = i if not lab[i] else j  # the land-side point
    step = float(cols[j] - cols[i])
    if abs(step) <= 1.0 + 1e-9 and r[j] != r[i]:
        t = min(max((mid - r[i]) / (r[j] - r[i]), 0.0), 1.0)
        u_e = float(cols[i]) + t * step
    else:
        u_e = float(cols[li]) + 0.5 * math.copysign(1.0, step) * (1 if li == i else -1)
    w = EDGE_WINDOW_COLUMNS
    side = np.arange(max(0, i - w + 1), i + 1) if li == i else np.arange(j, min(len(r), j + w))
    side = side[~lab[side]]
    if len(side) >= 2 and np.ptp(cols[side]) > 0:
        pt = np.polyfit(cols[side].astype(float), th[side], 1)
        pz = np.polyfit(cols[side].astype(float), z[side], 1)
        return float(np.polyval(pt, u_e)), float(np.polyval(pz, u_e)), kind
    return float(th[li]), float(z[li]), kind


def frame_profile(
    entry: dict[str, Any],
    noise: dict[str, Any],
    z_range: tuple[float, float] = (-math.inf, math.inf),
) -> FrameProfile | None:
    """Unwrap and segment one frame's stripe (see the module docstring, step 2).

    ``entry`` is one item of :func:`boresim.calib.groove.stripe_frames_profiles`; points
    outside ``z_range`` (the part, mm) less :data:`DEFECT_END_MARGIN_MM` are dropped. None
    when fewer than :data:`MIN_SEGMENT_COLUMNS` stripe points remain.
    """
    v = entry["v"]
    cols = np.nonzero(np.isfinite(v))[0]
    fr = entry["frame"]
    pose = fr.get("stage") or {}  # the commanded stage position (frames.json)
    if len(cols) < MIN_SEGMENT_COLUMNS:
        return None
    p = G.triangulate_bore(entry["view"], np.stack([cols.astype(float), v[cols]], 1))
    r, th, z = G.cylindrical(p)
    # the sheet runs off the part's end faces: keep the wall only
    inside = (z >= z_range[0] + DEFECT_END_MARGIN_MM) & (z <= z_range[1] - DEFECT_END_MARGIN_MM)
    if inside.sum() < MIN_SEGMENT_COLUMNS:
        return None
    r, th, z, cols = r[inside], th[inside], z[inside], cols[inside]
    c = math.atan2(float(np.mean(np.sin(th))), float(np.mean(np.cos(th))))
    th = c + np.angle(np.exp(1j * (th - c)))
    order = np.argsort(th)
    r, th, z, cols = r[order], th[order], z[order], np.asarray(cols[order], dtype=np.int64)
    sig = _sigma_r(entry, noise, cols)
    dth = float(np.median(np.diff(th))) if len(th) > 1 else math.nan
    R = float(np.median(r))
    lo, hi, lab = _two_means(r)
    thr = max(MIN_LEVEL_STEP_MM, 10 * sig if np.isfinite(sig) else 0.0)
    if not (lab.any() and (~lab).any()) or hi - lo < thr:
        lab = np.zeros(len(r), dtype=bool)
        lo, hi = float(np.median(r)), math.nan
    lab = _majority(lab, LABEL_SMOOTH_COLUMNS)
    # segments: runs of one level, split at gaps
    gap = np.diff(th) > GAP_COLUMNS * dth
    change = (lab[1:] != lab[:-1]) | gap
    starts = np.r_[0, np.nonzero(change)[0] + 1]
    stops = np.r_[starts[1:], len(r)]
    edges: list[tuple[float, float, str]] = []
    segments: list[tuple[int, int, bool, bool]] = []
    for k, (a, b) in enumerate(zip(starts, stops, strict=True)):
        left_edge = a > 0 and not gap[a - 1]
        right_edge = b < len(r) and not gap[b - 1]
        segments.append((int(a), int(b), bool(lab[a]), bool(left_edge and right_edge)))
        if k > 0 and left_edge:
            edges.append(_edge(r, th, z, cols, lab, a, 0.5 * (lo + hi)))
    return FrameProfile(
        frame_id=str(fr["id"]),
        station_z_mm=float(pose.get("z_mm", math.nan)),
        roll_deg=float(pose.get("roll_deg", math.nan)),
        r_mm=r,
        theta_rad=th,
        z_mm=z,
        is_groove=lab,
        levels_mm=(lo, hi),
        edges=edges,
        segments=segments,
        sigma_r_mm=sig,
        col_mm=abs(dth) * R,
    )


# --------------------------------------------------------------------------- twist, widths


def _complete_grooves(profiles: Sequence[FrameProfile]) -> list[tuple[float, float, float]]:
    """(θ_centre, z_centre, angular width) of every groove bounded by two edges."""
    out = []
    for pr in profiles:
        if not pr.two_level:
            continue
        for a, b, is_g, complete in pr.segments:
            if not (is_g and complete):
                continue
            e1 = _edge_near(pr, a, "lg")
            e2 = _edge_near(pr, b, "gl")
            if e1 is None or e2 is None:
                continue
            out.append((0.5 * (e1[0] + e2[0]), 0.5 * (e1[1] + e2[1]), e2[0] - e1[0]))
    return out


def _edge_near(pr: FrameProfile, index: int, kind: str) -> tuple[float, float] | None:
    """The edge of ``kind`` at the transition before point ``index``."""
    if index <= 0 or index >= len(pr.theta_rad):
        return None
    t0 = 0.5 * (pr.theta_rad[index - 1] + pr.theta_rad[index])
    best = None
    for t, z, k in pr.edges:
        near = abs(t - t0) <= (EDGE_WINDOW_COLUMNS + 1) * pr.col_mm / pr.r_mm[index]
        if k == kind and near and (best is None or abs(t - t0) < abs(best[0] - t0)):
            best = (t, z)
    return best


def fit_helix(
    centres: Sequence[tuple[float, float, float]], n_grooves: int, k_max: float = math.inf
) -> Helix | G.GrooveFailure:
    """Twist rate k and phase θ_0 from groove centres (θ_c, z_c, ·) (rad, mm).

    θ_c − k·z_c ≡ θ_0 (mod 2π/n): maximise the resultant |Σ exp(i·n(θ_c − k·z_c))| over k on
    the grid |k| ≤ ``k_max``, then least squares on the unwrapped residuals, with outliers
    dropped. Stations every Δz alias k with k ± 2π/(n·Δz) (the centres agree at every
    station; only the ≈ 1 mm z spread of a stripe tells them apart, too weakly), so
    :func:`measure_rifled_bore` passes the Nyquist bound ``k_max = π/(n·Δz)``.
    """
    if len(centres) < 3:
        return G.GrooveFailure("fewer than 3 complete grooves: no twist fit")
    c = np.asarray(centres, dtype=np.float64)
    th, z = c[:, 0], c[:, 1]
    if np.ptp(z) < 1.0:
        return G.GrooveFailure("groove centres span < 1 mm along the axis: no twist fit")
    n = n_grooves
    km = min(TWIST_SEARCH_RAD_PER_MM, k_max)
    ks = np.linspace(-km, km, TWIST_SEARCH_STEPS)
    res = np.abs(np.exp(1j * n * (th[None, :] - ks[:, None] * z[None, :])).sum(1))
    k = float(ks[int(np.argmax(res))])
    keep = np.ones(len(th), dtype=bool)
    pitch = TAU / n
    t0 = 0.0
    for _ in range(5):
        ph = np.angle(np.exp(1j * n * (th[keep] - k * z[keep])).sum()) / n
        j = np.round((th - k * z - ph) / pitch)
        y = th - j * pitch
        A = np.stack([np.ones_like(z), z], 1)
        sol, *_ = np.linalg.lstsq(A[keep], y[keep], rcond=None)
        t0, k = float(sol[0]), float(sol[1])
        resid = y - A @ sol
        new = np.abs(resid) < HELIX_OUTLIER_RAD
        if new.sum() < 3 or (new == keep).all():
            keep = new if new.sum() >= 3 else keep
            break
        keep = new
    A = np.stack([np.ones_like(z), z], 1)[keep]
    resid = (th - np.round((th - k * z - t0) / pitch) * pitch - t0 - k * z)[keep]
    dof = max(1, int(keep.sum()) - 2)
    s2 = float(resid @ resid) / dof
    cov = s2 * np.linalg.inv(A.T @ A)
    return Helix(
        rate_rad_per_mm=k,
        theta0_rad=float(np.mod(t0, pitch)),
        sigma_rate=float(math.sqrt(cov[1, 1])),
        n_used=int(keep.sum()),
        n_rejected=int((~keep).sum()),
        rms_rad=float(math.sqrt(float(resid @ resid) / max(1, int(keep.sum())))),
    )


def measure_widths(profiles: Sequence[FrameProfile], rate: float, R_mm: float) -> Widths:
    """Arc widths (mm on R) of every complete groove and land, in ψ = θ − k·z."""
    gw: list[float] = []
    lw: list[float] = []
    cols, sig = [], []
    for pr in profiles:
        if not pr.two_level:
            continue
        cols.append(pr.col_mm)
        if np.isfinite(pr.sigma_r_mm):
            # edge noise: σ_r over the level step, in column spacings
            sig.append(pr.sigma_r_mm / (pr.levels_mm[1] - pr.levels_mm[0]) * pr.col_mm)
        for a, b, is_g, complete in pr.segments:
            if not complete:
                continue
            e1 = _edge_near(pr, a, "lg" if is_g else "gl")
            e2 = _edge_near(pr, b, "gl" if is_g else "lg")
            if e1 is None or e2 is None:
                continue
            w = ((e2[0] - rate * e2[1]) - (e1[0] - rate * e1[1])) * R_mm
            (gw if is_g else lw).append(w)
    return Widths(
        np.asarray(gw, dtype=np.float64),
        np.asarray(lw, dtype=np.float64),
        float(np.median(cols)) if cols else math.nan,
        float(np.median(sig)) if sig else 0.0,
    )


# --------------------------------------------------------------------------- model, levels


def model_is_groove(
    theta_rad: Array, z_mm: Array, helix: Helix, n: int, groove_angle_rad: float
) -> tuple[NDArray[np.bool_], Array]:
    """(in groove, angular distance to the nearest model edge, rad) at bore points."""
    pitch = TAU / n
    rel = np.mod(theta_rad - helix.rate_rad_per_mm * z_mm - helix.theta0_rad + 0.5 * pitch, pitch)
    rel -= 0.5 * pitch
    half = 0.5 * groove_angle_rad
    return np.abs(rel) < half, np.abs(np.abs(rel) - half)


def station_levels(
    profiles: Sequence[FrameProfile],
    truth_radius: Any,
) -> list[StationLevels]:
    """Land / floor radii per station from segment interiors (step 4 of the module doc).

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


# --------------------------------------------------------------------------- defects


def find_defects(
    profiles: Sequence[FrameProfile],
    helix: Helix,
    n: int,
    groove_angle_rad: float,
    stations: Sequence[StationLevels],
    z_range: tuple[float, float] = (-math.inf, math.inf),
) -> list[DefectCandidate]:
    """Clusters of points deeper than the land/groove model (step 5 of the module doc).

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


def match_defects(
    cands: list[DefectCandidate],
    truth: Sequence[dict[str, Any]],
    profiles: Sequence[FrameProfile],
) -> list[dict[str, Any]]:
    """Match candidates to features.json defects; one dict per true defect (found or not)."""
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
        row = {
            "id": d["id"],
            "kind": d["kind"],
            "z_mm": d["z_mm"],
            "azimuth_deg": math.degrees(d["azimuth_rad"]),
            "depth_mm": d["depth_mm"],
            "on": d.get("on"),
            "covered_points": _covered(d, profiles),
            "found": best is not None,
        }
        if best is not None:
            best.match = str(d["id"])
            best.dz_mm = best.z_mm - d["z_mm"]
            best.darc_mm = float(np.angle(np.exp(1j * (best.theta_rad - d["azimuth_rad"])))) * R
            row.update(
                measured_z_mm=best.z_mm,
                measured_azimuth_deg=math.degrees(best.theta_rad),
                measured_depth_mm=best.depth_mm,
                dz_mm=best.dz_mm,
                darc_mm=best.darc_mm,
                outside_footprint_mm=float(
                    footprint_distance_mm(d, np.array([best.z_mm]), np.array([best.theta_rad]))[0]
                ),
                n_points=best.n_points,
            )
        out.append(row)
    return out


# --------------------------------------------------------------------------- the chain


def measure_rifled_bore(
    frames: Sequence[dict[str, Any]],
    design: dict[str, Any],
    noise: dict[str, Any],
    features: dict[str, Any] | None = None,
) -> BoreMeasurement | G.GrooveFailure:
    """Rifled-bore measurement of stripe frames (module docstring).

    Parameters
    ----------
    frames : items of :func:`boresim.calib.groove.stripe_frames_profiles`.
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
    centres = _complete_grooves(profiles)
    zs = np.unique(np.round([p.station_z_mm for p in profiles], 3))
    dz = float(np.min(np.diff(zs))) if len(zs) > 1 else math.inf
    k_max = math.pi / (n * dz)
    helix = fit_helix(centres, n, k_max)
    rate = helix.rate_rad_per_mm if isinstance(helix, Helix) else 0.0
    widths = measure_widths(profiles, rate, R)
    truth: dict[str, Any] = {"R": R}
    truth_radius = _truth_radius(features)
    if features is not None:
        truth.update(
            rate=features.get("twist_rate_rad_per_mm"),
            helix_angle_deg=features.get("helix_angle_deg"),
            groove_width_mm=features.get("groove_width_mm"),
            land_width_mm=features.get("land_width_mm"),
        )
    stations = station_levels(profiles, truth_radius)
    cands: list[DefectCandidate] = []
    defects: list[dict[str, Any]] = []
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
    info = {"twist_search_rad_per_mm": min(TWIST_SEARCH_RAD_PER_MM, k_max)}
    return BoreMeasurement(profiles, helix, widths, stations, cands, defects, truth, cloud, info)


def _truth_radius(features: dict[str, Any] | None) -> Any:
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
