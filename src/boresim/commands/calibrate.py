"""``boresim calibrate camera|laser|projector``: calibration from a dataset or real images.

``boresim calibrate camera DATASET [--method zhang|tsai|opencv|all] -o RESULT.json``
detects the checkerboard corners, calibrates (:func:`boresim.workflows.camera.
calibrate_camera_dataset`), writes RESULT.json atomically and an OpenCV FileStorage YAML next
to it, scores the result when the dataset has a truth and prints a table (with the truth and
errors when it does). Nothing heavy is imported at module level.
"""

from __future__ import annotations

import argparse
import importlib
from pathlib import Path
from typing import TYPE_CHECKING, Any

from boresim.commands import target_spec

if TYPE_CHECKING:
    from boresim.calib.camera.result import CalibrationResult
    from boresim.camera import CameraModel
    from boresim.evaluate.camera import Evaluation
    from boresim.evaluate.score import Scored
    from boresim.workflows.camera import (
        CameraCalibrationOptions,
        CameraCalibrationReport,
        HoldoutCheck,
    )

_INTR_ROWS = ("fx", "fy", "cx", "cy", "skew", "k1", "k2", "p1", "p2", "k3")


def _board(text: str) -> tuple[int, int]:
    try:
        nx, ny = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"board must be NXxNY inner corners, not {text!r}"
        ) from None
    if nx < 2 or ny < 2:
        raise argparse.ArgumentTypeError("a board needs at least 2x2 inner corners")
    return nx, ny


def _point(text: str) -> tuple[float, float]:
    try:
        cx, cy = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected CX,CY in pixels, not {text!r}") from None
    return cx, cy


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="target", metavar="TARGET")
    cam = sub.add_parser(
        "camera",
        help="camera intrinsics from checkerboard views",
        description="Camera intrinsics from checkerboard views.",
    )
    cam.add_argument(
        "dataset", help="dataset folder, or a folder of images with --target (or --board)"
    )
    cam.add_argument("--method", choices=("zhang", "tsai", "opencv", "all"), default="zhang")
    cam.add_argument("-o", "--output", required=True, help="RESULT.json (written atomically)")
    cam.add_argument("--yaml", help="OpenCV FileStorage YAML (default: next to RESULT.json)")
    cam.add_argument(
        "--target",
        dest="target_spec",
        type=target_spec,
        metavar="SPEC",
        help="target of a folder of images: chessboard:9x6:25mm (inner corners), "
        "circles:7x7:15mm or asym-circles:4x11:20mm (docs/calibration.md)",
    )
    cam.add_argument("--board", type=_board, help="inner corners NXxNY (e.g. 10x7)")
    cam.add_argument("--square-mm", type=float, help="square side in mm")
    cam.add_argument(
        "--export",
        action="append",
        choices=("mrcal", "colmap"),
        help="also write the camera as RESULT.cameramodel (mrcal) or RESULT.cameras.txt "
        "(COLMAP); repeatable",
    )
    cam.add_argument("--estimate-k3", action="store_true", help="estimate k3 (default fixed 0)")
    cam.add_argument("--fix-tangential", action="store_true", help="fix p1 = p2 = 0")
    cam.add_argument("--estimate-skew", action="store_true", help="estimate skew (Zhang only)")
    cam.add_argument(
        "--principal-point", type=_point, help="CX,CY given to Tsai (default: the image centre)"
    )
    cam.add_argument(
        "--holdout",
        type=int,
        default=None,
        metavar="INDEX",
        help="Shao 2018 protocol: leave view INDEX out (-1: the last) and check on it",
    )
    cam.add_argument(
        "--timeout-s",
        type=float,
        default=20.0,
        help="per-image guard of the corner detector (0: no guard)",
    )
    cam.set_defaults(_calibrate="camera")
    for name, module, what in (
        ("laser", "calibrate_laser", "laser: the depth-displacement relation and light plane"),
        ("projector", "calibrate_projector", "projector intrinsics and camera-projector pose"),
    ):
        sp = sub.add_parser(name, help=what, description=what)
        try:
            mod = importlib.import_module(f"boresim.commands.{module}")
        except ImportError:
            sp.add_argument("args", nargs="*")
        else:
            mod.add_arguments(sp)
        sp.set_defaults(_calibrate=name, _module=module)


def run(args: argparse.Namespace) -> int:
    from boresim.errors import StageFailure, UsageError

    target = getattr(args, "_calibrate", None)
    if target is None:
        raise UsageError("say what to calibrate: camera, laser or projector")
    if target != "camera":
        return _run_module(target, args)
    from boresim.calib.camera.io import InputError
    from boresim.commands import write_result
    from boresim.commands.score import score_if_truth
    from boresim.workflows.camera import calibrate_camera_dataset

    options = _camera_options(args)
    try:
        report = calibrate_camera_dataset(options)
    except InputError as err:
        raise UsageError(str(err)) from None
    out = Path(args.output)
    if report.primary is None:  # every method failed: the previous result (if any) stays
        failed_file = write_result(out, report.payload(), ok=False)
        raise StageFailure(f"{'; '.join(report.failures)} (report in {failed_file})")
    write_result(out, report.payload(), ok=True)
    written = [str(out), *_write_yaml(report, out, args.yaml), *_export(report, out, args)]
    # Scoring against the truth, when the dataset has one, goes to a file of its own: the
    # result above is byte for byte the same with or without truth/.
    if scored := score_if_truth(out, args.dataset, show=False):  # printed in the table
        written.append(str(scored.path))
    _print(report, written, scored)
    if report.failures:
        raise StageFailure("; ".join(report.failures))
    return 0


def _run_module(target: str, args: argparse.Namespace) -> int:
    """``calibrate laser`` / ``calibrate projector``: the command module of that target."""
    from boresim.errors import UsageError

    try:
        mod = importlib.import_module(f"boresim.commands.{args._module}")
    except ImportError:
        raise UsageError(f"'calibrate {target}' is not available in this build") from None
    return int(mod.run(args) or 0)


def _camera_options(args: argparse.Namespace) -> CameraCalibrationOptions:
    """The workflow's options from the arguments (UsageError for a half-given board)."""
    from boresim.calib.camera import CalibrationFlags
    from boresim.errors import UsageError
    from boresim.workflows.camera import CameraCalibrationOptions

    if (args.board is None) != (args.square_mm is None):
        raise UsageError("--board and --square-mm go together")
    if args.target_spec is not None and args.board is not None:
        raise UsageError("give --target or --board/--square-mm, not both")
    if args.square_mm is not None and args.square_mm <= 0:
        raise UsageError("--square-mm must be positive")
    flags = CalibrationFlags(
        fix_skew=not args.estimate_skew,
        fix_k3=not args.estimate_k3,
        fix_tangential=args.fix_tangential,
    )
    return CameraCalibrationOptions(
        dataset=Path(args.dataset),
        method=args.method,
        board=args.board,
        square_mm=args.square_mm,
        target=args.target_spec,
        flags=flags,
        principal_point=args.principal_point,
        holdout=args.holdout,
        timeout_s=args.timeout_s or None,
    )


def _write_yaml(report: CameraCalibrationReport, out: Path, yaml: str | None) -> list[str]:
    """An OpenCV YAML per successful method: ``--yaml`` or RESULT.yaml for one method,
    RESULT.<method>.yaml for several. Returns the paths written."""
    from boresim.calib.camera.result import CalibrationResult, write_opencv_yaml

    single = len(report.results) == 1
    written = []
    for m, r in report.results.items():
        if isinstance(r, CalibrationResult):
            y = (
                Path(yaml)
                if yaml and single
                else (out.with_suffix(".yaml") if single else out.with_suffix(f".{m}.yaml"))
            )
            written.append(str(write_opencv_yaml(y, r)))
    return written


def _export(report: CameraCalibrationReport, out: Path, args: argparse.Namespace) -> list[str]:
    """The primary camera in the ``--export`` formats: RESULT.cameramodel (mrcal),
    RESULT.cameras.txt (COLMAP). Returns the paths written."""
    from boresim.calib.camera.exports import (
        ExportError,
        write_colmap_cameras,
        write_mrcal_cameramodel,
    )
    from boresim.errors import UsageError

    primary = report.primary
    if primary is None:
        return []
    written = []
    for fmt in dict.fromkeys(args.export or []):
        try:
            if fmt == "mrcal":
                note = f"boresim calibrate camera ({primary.method}), RMS {primary.rms_px:.4f} px"
                path = write_mrcal_cameramodel(
                    out.with_suffix(".cameramodel"), primary.camera, note
                )
            else:
                path = write_colmap_cameras(out.with_suffix(".cameras.txt"), primary.camera)
        except ExportError as err:  # the result is written; only this export is refused
            raise UsageError(f"{out} written, not exported for {fmt}: {err}") from None
        written.append(str(path))
    return written


def _print(report: CameraCalibrationReport, written: list[str], scored: Scored | None) -> None:
    """The per-image report, the table of every successful method, failures, files."""
    from boresim.calib.camera.result import CalibrationFailure, CalibrationResult
    from boresim.commands import console

    con = console()
    frames = report.loaded.frames
    con.print(f"boards found in {sum(f.ok for f in frames)}/{len(frames)} images")
    for f in frames:
        if not f.ok:
            con.print(f"  [yellow]{f.view_id}[/]: {f.reason}")
    ok = {m: r for m, r in report.results.items() if isinstance(r, CalibrationResult)}
    if ok:
        evals, truth = (scored.evaluations, scored.true_camera) if scored else ({}, None)
        con.print(_table(ok, report.holdout_checks, evals, truth))
        for m, cv in report.split_half.items():
            a, b = cv.rms_px
            con.print(
                f"  {m}: split-half cross-validation, held-out RMS {a:.4f} / {b:.4f} px "
                f"(calibrated on {cv.n_views[0]} / {cv.n_views[1]} views: "
                f"{cv.fit_rms_px[0]:.4f} / {cv.fit_rms_px[1]:.4f} px)"
            )
        for m, r in ok.items():
            for note in r.notes:
                con.print(f"  {m}: {note}")
    for m, res in report.results.items():
        if isinstance(res, CalibrationFailure):
            con.print(f"[red]{m} failed[/]: {res.reason}")
    con.print("wrote " + ", ".join(written))


def _table(
    ok: dict[str, CalibrationResult],
    holdout: dict[str, HoldoutCheck],
    evals: dict[str, Evaluation],
    truth: CameraModel | None,
) -> Any:
    """The rich table: value ± std per method (and the truth and each method's error)."""
    from rich.table import Table

    from boresim.calib.camera.model import intrinsics_vector

    t = Table(title="camera calibration (value ± std)")
    t.add_column("param")
    for m in ok:
        t.add_column(m, justify="right")
    if truth is not None:
        t.add_column("truth", justify="right")
        for m in ok:
            t.add_column(f"{m} error", justify="right")
    tv = intrinsics_vector(truth) if truth is not None else None
    for row in _intrinsic_rows(ok, evals, tv):
        t.add_row(*row)
    row = ["RMS px", *[f"{r.rms_px:.4f}" for r in ok.values()]]
    if tv is not None:
        row += [f"{next(iter(evals.values())).truth_rms_px:.4f}"] + [""] * len(ok)
    t.add_row(*row)
    if any(m in holdout for m in ok):
        row = ["hold-out RMS px", *[f"{holdout[m].rms_px:.4f}" if m in holdout else "" for m in ok]]
        t.add_row(*row, *([""] * (len(ok) + 1)) if tv is not None else ())
    return t


def _intrinsic_rows(
    ok: dict[str, CalibrationResult], evals: dict[str, Evaluation], tv: Any
) -> list[list[str]]:
    """One row per intrinsic estimated by any method (or non-zero in the truth ``tv``)."""
    from boresim.calib.camera.model import intrinsics_vector

    rows = []
    for i, n in enumerate(_INTR_ROWS):
        if not any(r.free[i] for r in ok.values()) and (tv is None or tv[i] == 0):
            continue
        prec = 3 if i < 5 else 5
        row = [n]
        for r in ok.values():
            v = intrinsics_vector(r.camera)[i]
            row.append(f"{v:.{prec}f} ± {r.std[i]:.{prec}f}" if r.free[i] else f"{v:.{prec}f}")
        if tv is not None:
            row.append(f"{tv[i]:.{prec}f}")
            for m in ok:
                e = evals[m].params[n]
                rel = f" ({100 * e.rel_error:.3f}%)" if i < 4 else ""
                row.append(f"{e.abs_error:+.{prec}f}{rel}")
        rows.append(row)
    return rows
