"""Camera calibration from observations (docs/calibration.md). Never imports ``render``
or mitsuba.

- :func:`calibrate_zhang` — Zhang's planar method (closed form + LM, 5-parameter Brown).
- :func:`calibrate_tsai` — Tsai's two-step RAC method (Shao 2018 Eqs. 1–4).
- :func:`calibrate_opencv` — ``cv2.calibrateCamera``, the peer reference.
- :func:`calibrate_with_holdout` — the Shao 2018 hold-out protocol; :func:`solve_pose` — a
  view's pose with the intrinsics held fixed.

Scoring against the true camera is in :mod:`boresim.evaluate.camera`; synthetic
observations and the papers' rigs are in :mod:`boresim.synth.camera`.

Each method returns a :class:`CalibrationResult` or a falsy :class:`CalibrationFailure`.
"""

from __future__ import annotations

from typing import Any

from boresim.calib.camera.holdout import calibrate_with_holdout, solve_pose
from boresim.calib.camera.model import INTRINSIC_NAMES, CalibrationFlags, crlb
from boresim.calib.camera.observations import Observations, board_points
from boresim.calib.camera.opencv_ref import calibrate_opencv
from boresim.calib.camera.result import Calibration, CalibrationFailure, CalibrationResult
from boresim.calib.camera.tsai import calibrate_tsai
from boresim.calib.camera.zhang import calibrate_zhang

METHODS = ("zhang", "tsai", "opencv")


def calibrate_camera(
    obs: Observations,
    method: str = "zhang",
    flags: CalibrationFlags | None = None,
    **options: Any,
) -> Calibration:
    """Dispatch to one method by name; ``options`` go to Tsai (``principal_point``, ...)."""
    if method == "zhang":
        return calibrate_zhang(obs, flags)
    if method == "opencv":
        return calibrate_opencv(obs, flags)
    if method == "tsai":
        return calibrate_tsai(obs, **options)
    return CalibrationFailure(method, f"unknown method {method!r} (one of {', '.join(METHODS)})")


__all__ = [
    "INTRINSIC_NAMES",
    "METHODS",
    "Calibration",
    "CalibrationFailure",
    "CalibrationFlags",
    "CalibrationResult",
    "Observations",
    "board_points",
    "calibrate_camera",
    "calibrate_opencv",
    "calibrate_tsai",
    "calibrate_with_holdout",
    "calibrate_zhang",
    "crlb",
    "solve_pose",
]
