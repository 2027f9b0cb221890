"""``boresim calibrate camera`` as a workflow: observations read from a dataset or a folder
of images (corners detected), calibrated by one method or all three, optionally with the
Shao 2018 §4.1 hold-out check, and laid out as the result file's payload.

:func:`calibrate_camera_dataset` takes :class:`CameraCalibrationOptions` and returns a
:class:`CameraCalibrationReport`; it raises :class:`~boresim.calib.camera.io.InputError` for input
that cannot be calibrated from. Writing the result files and scoring them against the truth
are the command's (:mod:`boresim.commands.calibrate`): the result is the same with or
without ``truth/``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from boresim.calib.camera import METHODS, CalibrationFlags, calibrate_camera, calibrate_with_holdout
from boresim.calib.camera import tolerances as tol
from boresim.calib.camera.circle_centres import calibrate_correcting_centres
from boresim.calib.camera.holdout import SplitHalf, solve_pose, split_half
from boresim.calib.camera.io import LoadedObservations, load_observations
from boresim.calib.camera.model import rms
from boresim.calib.camera.observations import Observations
from boresim.calib.camera.result import Calibration, CalibrationFailure, CalibrationResult
from boresim.calib.camera.targets import TargetSpec
from boresim.provenance import result_header


@dataclass(frozen=True)
class CameraCalibrationOptions:
    """What to calibrate and how.

    Attributes
    ----------
    dataset : a dataset folder, or a folder of images (then ``board`` and ``square_mm``).
    method : "zhang" | "tsai" | "opencv" | "all".
    board : (nx, ny) inner corners; overrides the dataset's pattern. square_mm : square side.
    flags : which intrinsics are estimated.
    principal_point : (cx, cy) px given to Tsai (None: the image centre).
    holdout : index of the view left out and checked on (None: all views calibrate).
    timeout_s : per-image guard of the corner detector (None: unguarded, in-process).
    """

    dataset: Path
    method: str = "zhang"
    board: tuple[int, int] | None = None
    square_mm: float | None = None
    target: TargetSpec | None = None
    flags: CalibrationFlags = field(default_factory=CalibrationFlags)
    principal_point: tuple[float, float] | None = None
    holdout: int | None = None
    timeout_s: float | None = tol.DETECT_TIMEOUT_S

    @property
    def methods(self) -> list[str]:
        """The methods run, in order."""
        return list(METHODS) if self.method == "all" else [self.method]


@dataclass(frozen=True)
class HoldoutCheck:
    """The hold-out check of one method: the reprojection RMS of the held-out view, its pose
    solved with the calibrated intrinsics held fixed."""

    view: str
    rms_px: float


@dataclass
class CameraCalibrationReport:
    """What :func:`calibrate_camera_dataset` did.

    Attributes
    ----------
    dataset : the input folder. loaded : the observations and the per-image report.
    results : per method, a :class:`~boresim.calib.camera.result.CalibrationResult` or a falsy
        :class:`~boresim.calib.camera.result.CalibrationFailure`.
    holdout_checks : per successful method, its :class:`HoldoutCheck` (hold-out runs only).
    holdout : the held-out view (None when no check was made).
    split_half : per successful method, its split-half cross-validation (real images: a
        folder or an imported dataset, which have no truth to be scored against; six views
        or more).
    """

    dataset: Path
    loaded: LoadedObservations
    results: dict[str, Calibration]
    holdout_checks: dict[str, HoldoutCheck] = field(default_factory=dict)
    holdout: Observations | None = None
    split_half: dict[str, SplitHalf] = field(default_factory=dict)

    @property
    def primary(self) -> CalibrationResult | None:
        """The first successful result (the result file's ``camera``), or None."""
        return next((r for r in self.results.values() if isinstance(r, CalibrationResult)), None)

    @property
    def failures(self) -> list[str]:
        """``method: reason`` of every method that failed."""
        return [
            f"{m}: {r.reason}" for m, r in self.results.items() if isinstance(r, CalibrationFailure)
        ]

    def payload(self) -> dict[str, Any]:
        """The result file: header, input, per-frame report, the primary camera, every
        method's result (with its observations) and the held-out view."""
        primary = self.primary
        payload: dict[str, Any] = {
            **result_header("camera_calibration"),
            "input": self.dataset.name,
            "frames": [f.to_dict() for f in self.loaded.frames],
            "camera": primary.to_dict(include_observations=False) if primary else None,
            "results": {m: r.to_dict() for m, r in self.results.items()},
        }
        if self.holdout is not None:
            payload["holdout"] = self.holdout.to_dict()
        return payload


def _calibrator(
    method: str, options: CameraCalibrationOptions
) -> Callable[[Observations], Calibration]:
    """One method with its flags (and Tsai's principal point), as a function of the views;
    for a circle grid of known diameter, with the circles' perspective bias corrected."""
    opts: dict[str, Any] = {"principal_point": options.principal_point} if method == "tsai" else {}

    def cal(obs: Observations) -> Calibration:
        return calibrate_camera(obs, method, options.flags, **opts)

    target = options.target
    if target is not None and target.diameter_mm is not None:
        radius = 0.5 * target.diameter_mm

        def corrected(obs: Observations) -> Calibration:
            return calibrate_correcting_centres(obs, cal, radius)

        return corrected
    return cal


def calibrate_camera_dataset(options: CameraCalibrationOptions) -> CameraCalibrationReport:
    """Detect the board in every image of ``options.dataset`` and calibrate with each method.

    With ``options.holdout`` (and more than one view) every method calibrates on all views
    but that one, and the held-out view's reprojection RMS with the calibrated intrinsics is
    recorded (in the report and in the result's ``info``: ``holdout_rms_px``,
    ``holdout_view``).

    Raises
    ------
    boresim.calib.camera.io.InputError
        The input cannot be calibrated from (missing folder, no board, unreadable images).
    """
    loaded = load_observations(
        options.dataset,
        board=options.board,
        square_mm=options.square_mm,
        timeout_s=options.timeout_s,
        target=options.target,
    )
    obs = loaded.observations
    report = CameraCalibrationReport(options.dataset, loaded, {})
    for m in options.methods:
        cal = _calibrator(m, options)
        held: Observations | None
        if options.holdout is not None and obs.n_views > 1:
            res, held = calibrate_with_holdout(obs, cal, options.holdout)
        else:
            res, held = cal(obs), None
        report.results[m] = res
        if isinstance(res, CalibrationResult) and held is not None and held.n_views:
            r = solve_pose(res.camera, held.object_points[0], held.image_points[0])[1]
            check = HoldoutCheck(held.view_ids[0], rms(r))
            res.info["holdout_rms_px"] = check.rms_px
            res.info["holdout_view"] = check.view
            report.holdout_checks[m] = check
            report.holdout = held
        if isinstance(res, CalibrationResult) and loaded.real:
            cv = split_half(obs, cal)
            if isinstance(cv, SplitHalf):
                res.info["split_half"] = cv.to_dict()
                report.split_half[m] = cv
    return report
