"""Score a camera calibration result file against the dataset's true camera.

The result file (``boresim calibrate camera … -o RESULT.json``) holds each method's camera,
its standard deviations and its observations; the truth gives the as-built camera and the
board poses. :func:`score_camera` returns, per method, the seed 1 Table 1 figures: the
error of every intrinsic (absolute, relative, in reported standard deviations), the
reprojection RMS and the RMS the true camera itself reaches on the same observations.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from boresim.calib.evaluate import Evaluation, evaluate
from boresim.calib.observations import Observations
from boresim.calib.result import CalibrationResult
from boresim.evaluate.truth import Truth


def result_evaluations(payload: dict[str, Any], truth: Truth) -> dict[str, Evaluation]:
    """:class:`~boresim.calib.evaluate.Evaluation` of every successful method in a camera
    result payload (true poses from the truth where it has them)."""
    cam = truth.camera_model()
    out: dict[str, Evaluation] = {}
    held = payload.get("holdout")
    holdout = Observations.from_dict(held) if isinstance(held, dict) else None
    for m, d in (payload.get("results") or {}).items():
        if not d.get("ok") or "observations" not in d:
            continue
        res = CalibrationResult.from_dict(d)
        metas = [truth.frames.get(v, {}) for v in res.observations.view_ids]
        poses = (
            [np.asarray(meta["T_cam_target"], np.float64) for meta in metas]
            if all("T_cam_target" in meta for meta in metas)
            else None
        )
        out[m] = evaluate(cam, res, holdout=holdout, truth_poses=poses)
    return out


def score_camera(payload: dict[str, Any], truth: Truth) -> dict[str, Any]:
    """The ``score`` section of a camera result: per method, :meth:`Evaluation.to_dict`."""
    evals = result_evaluations(payload, truth)
    return {
        "kind": "camera",
        "true_camera": {
            "K": truth.camera_model().K.tolist(),
            "dist": truth.camera_model().dist.tolist(),
        },
        "methods": {m: e.to_dict() for m, e in evals.items()},
    }
