"""Input checks and result assembly shared by the calibration methods."""

from __future__ import annotations

import itertools
import logging
from typing import Any

import numpy as np
from numpy.typing import NDArray

from boresim.calib import tolerances as tol
from boresim.calib.model import (
    BundleSolution,
    CalibrationFlags,
    camera_from_vector,
    pose_matrix,
    rms,
)
from boresim.calib.observations import Observations
from boresim.calib.result import CalibrationResult

Array = NDArray[np.float64]
log = logging.getLogger(__name__)


def clean_observations(obs: Observations) -> tuple[Observations, list[str]]:
    """Drop views with non-finite or too few points; return the rest and notes on drops."""
    keep: list[int] = []
    notes: list[str] = []
    for i, (X, q) in enumerate(zip(obs.object_points, obs.image_points, strict=True)):
        ok = np.all(np.isfinite(X), axis=1) & np.all(np.isfinite(q), axis=1)
        if X.shape[0] != q.shape[0]:
            notes.append(f"view {obs.view_ids[i]}: {len(X)} target points but {len(q)} pixels")
            continue
        if ok.sum() < tol.MIN_POINTS_PER_VIEW:
            notes.append(
                f"view {obs.view_ids[i]} dropped: {int(ok.sum())} usable points "
                f"(< {tol.MIN_POINTS_PER_VIEW})"
            )
            continue
        keep.append(i)
    if len(keep) == obs.n_views and all(
        np.all(np.isfinite(q)) and np.all(np.isfinite(X))
        for X, q in zip(obs.object_points, obs.image_points, strict=True)
    ):
        return obs, notes
    objs, imgs = [], []
    for i in keep:
        ok = np.all(np.isfinite(obs.object_points[i]), axis=1) & np.all(
            np.isfinite(obs.image_points[i]), axis=1
        )
        objs.append(obs.object_points[i][ok])
        imgs.append(obs.image_points[i][ok])
    for n in notes:
        log.warning(n)
    return (
        Observations(obs.image_size, objs, imgs, [obs.view_ids[i] for i in keep], obs.source),
        notes,
    )


def assemble(
    method: str,
    obs: Observations,
    sol: BundleSolution,
    flags: CalibrationFlags,
    options: dict[str, Any],
    notes: list[str],
    info: dict[str, Any] | None = None,
) -> CalibrationResult:
    """A :class:`CalibrationResult` from a bundle solution."""
    camera = camera_from_vector(obs.image_size, sol.intrinsics)
    C = sol.intrinsic_covariance()
    res = sol.residuals
    counts = np.cumsum([0] + [len(q) for q in obs.image_points])
    per_view = np.array([rms(res[a:b]) for a, b in itertools.pairwise(counts)])
    return CalibrationResult(
        method=method,
        camera=camera,
        T_cam_target=[pose_matrix(p) for p in sol.poses],
        std=np.sqrt(np.clip(np.diag(C), 0.0, None)),
        covariance=C,
        pose_std=sol.pose_std(),
        rms_px=rms(res),
        rms_per_view_px=per_view,
        sigma_px=sol.sigma_px,
        dof=sol.dof,
        free=sol.free_intr.copy(),
        observations=obs,
        flags=flags,
        options=options,
        notes=notes,
        info={"n_evaluations": sol.n_iterations, "optimizer": sol.message, **(info or {})},
    )
