"""One frame of a rifled-bore scan unwrapped around the circumference: the stripe's bore
points (r, θ, z) sorted by θ, split into land and groove-floor levels and segments, with
the land edges located between columns (step 2 of :mod:`boresim.calib.measure.bore`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from boresim.calib import laser as G
from boresim.calib.measure.tolerances import (
    DEFECT_END_MARGIN_MM,
    EDGE_WINDOW_COLUMNS,
    GAP_COLUMNS,
    LABEL_SMOOTH_COLUMNS,
    MIN_LEVEL_STEP_MM,
    MIN_SEGMENT_COLUMNS,
)

Array = NDArray[np.float64]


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


def _sigma_r(entry: G.StripeFrame, noise: dict[str, Any], cols: NDArray[np.int64]) -> float:
    """Per-point radius std (mm): σ_v·Z/(f·cot β) — one stripe position (docs/anchors.md)."""
    res, view = entry.result, entry.view
    if not res or len(cols) == 0:
        return math.nan
    sv = G.stripe_sigma_px(res, noise, cols)
    X = view.plane_cam.intersect_rays(
        view.camera.rays(np.stack([cols.astype(float), entry.v[cols]], 1))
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
    entry: G.StripeFrame,
    noise: dict[str, Any],
    z_range: tuple[float, float] = (-math.inf, math.inf),
) -> FrameProfile | None:
    """Unwrap and segment one frame's stripe (step 2 of :mod:`boresim.calib.measure.bore`).

    ``entry`` is one :class:`~boresim.calib.laser.dataset.StripeFrame`; points
    outside ``z_range`` (the part, mm) less :data:`DEFECT_END_MARGIN_MM` are dropped. None
    when fewer than :data:`MIN_SEGMENT_COLUMNS` stripe points remain.
    """
    v = entry.v
    cols = np.nonzero(np.isfinite(v))[0]
    fr = entry.frame
    pose = fr.get("stage") or {}  # the commanded stage position (frames.json)
    if len(cols) < MIN_SEGMENT_COLUMNS:
        return None
    p = G.triangulate_bore(entry.view, np.stack([cols.astype(float), v[cols]], 1))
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
