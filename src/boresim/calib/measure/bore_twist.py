"""The rifling's twist and widths (step 3 of :mod:`boresim.calib.measure.bore`): complete
grooves' centres, the helix θ_c = θ_0 + 2πj/n + k·z fitted to them, groove and land arc
widths in the untwisted angle, and the land/groove model of the fitted helix."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from boresim.calib import laser as G
from boresim.calib.laser import tolerances as tol
from boresim.calib.measure.bore_profile import FrameProfile
from boresim.calib.measure.tolerances import (
    EDGE_WINDOW_COLUMNS,
    HELIX_OUTLIER_RAD,
    TWIST_SEARCH_RAD_PER_MM,
    TWIST_SEARCH_STEPS,
)

Array = NDArray[np.float64]
TAU = 2.0 * math.pi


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


def complete_grooves(profiles: Sequence[FrameProfile]) -> list[tuple[float, float, float]]:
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


def model_is_groove(
    theta_rad: Array, z_mm: Array, helix: Helix, n: int, groove_angle_rad: float
) -> tuple[NDArray[np.bool_], Array]:
    """(in groove, angular distance to the nearest model edge, rad) at bore points."""
    pitch = TAU / n
    rel = np.mod(theta_rad - helix.rate_rad_per_mm * z_mm - helix.theta0_rad + 0.5 * pitch, pitch)
    rel -= 0.5 * pitch
    half = 0.5 * groove_angle_rad
    return np.abs(rel) < half, np.abs(np.abs(rel) - half)
