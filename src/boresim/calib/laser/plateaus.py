"""Triangulation of stripe pixels through the light plane, and the plateaus of one stripe
with their depths by both methods (relative, :mod:`boresim.calib.laser.depth`; triangulated).

- **Triangulation.** The pixel's ray in the (mirror-unfolded) camera frame meets the light
  plane; the point goes to the bore frame through ``T_bore_cam`` (improper: it contains the
  camera-mirror reflection); depth = r − R (:func:`triangulate_bore`; the view is a
  :class:`boresim.optics.ProbeView`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from boresim.calib.laser import tolerances as tol
from boresim.calib.laser.depth import DepthRelation, segment_profile
from boresim.optics import ProbeView
from boresim.transforms import apply

Array = NDArray[np.float64]


def triangulate_bore(view: ProbeView, q_px: ArrayLike) -> Array:
    """(N, 3) bore-frame points (mm) of stripe pixels ``q_px`` (N, 2): ray ∩ plane, unfolded."""
    q = np.asarray(q_px, dtype=np.float64).reshape(-1, 2)
    X = view.plane_cam.intersect_rays(view.camera.rays(q))
    return apply(view.T_bore_cam, X)


def cylindrical(p_bore: ArrayLike) -> tuple[Array, Array, Array]:
    """(r, θ, z) of bore-frame points: radius (mm), azimuth from +x towards +y (rad), z."""
    p = np.asarray(p_bore, dtype=np.float64)
    return np.hypot(p[:, 0], p[:, 1]), np.arctan2(p[:, 1], p[:, 0]), p[:, 2].copy()


@dataclass
class PlateauDepth:
    """Depth of one plateau along a stripe, by both methods.

    ``columns`` [start, stop); ``relative_mm`` from the depth relation, ``triangulated_mm``
    from ray ∩ plane (NaN when no plane is given); ``z_mm``/``theta_rad`` where it lies
    (bore frame, from triangulation); ``n`` columns; ``sigma_mm`` robust spread per column.
    """

    start: int
    stop: int
    relative_mm: float
    triangulated_mm: float
    z_mm: float
    theta_rad: float
    arc_mm: float
    n: int
    sigma_mm: float


def plateau_depths(
    v_px: ArrayLike,
    v_ref_px: ArrayLike | None,
    relation: DepthRelation | None,
    view: ProbeView | None = None,
    *,
    jump_px: float = tol.SEGMENT_JUMP_PX,
) -> list[PlateauDepth]:
    """Plateaus of one stripe (v per column u) and their depths by both methods.

    Without a reference stripe (``v_ref_px`` None: no laser calibration) the plateaus are
    found on the triangulated depth profile instead (``view`` required), with a jump of
    ``SEGMENT_JUMP_MM``: a displacement against the stripe itself would be zero everywhere
    and merge every step into one plateau.
    """
    v = np.asarray(v_px, dtype=np.float64)
    u = np.arange(len(v), dtype=np.float64)
    if v_ref_px is None:
        if view is None:
            raise ValueError("plateau_depths needs v_ref_px or a view")
        dv = np.full(len(v), np.nan)
        ok = np.isfinite(v)
        r_all, _, _ = cylindrical(triangulate_bore(view, np.stack([u[ok], v[ok]], axis=1)))
        dv[ok] = r_all - view.radius_mm
        segments = segment_profile(dv, jump=tol.SEGMENT_JUMP_MM)
        relation = None
    else:
        dv = v - np.asarray(v_ref_px, dtype=np.float64)
        segments = segment_profile(dv, jump=jump_px)
    out = []
    for s in segments:
        sl = slice(s.start, s.stop)
        if relation is not None:
            d_col = relation.depth(dv[sl], u[sl])
            rel, sig = float(np.median(d_col)), float(np.std(d_col))
        else:
            rel = sig = math.nan
        tri = z = th = arc = math.nan
        if view is not None:
            q = np.stack([u[sl], v[sl]], axis=1)
            r, theta, zz = cylindrical(triangulate_bore(view, q))
            tri = float(np.median(r - view.radius_mm))
            z, th = float(np.median(zz)), float(np.median(theta))
            arc = float(abs(theta[-1] - theta[0]) * view.radius_mm)
        out.append(PlateauDepth(s.start, s.stop, rel, tri, z, th, arc, s.n, sig))
    return out
