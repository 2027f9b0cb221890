"""``boresim calibrate camera|laser|projector``: calibration from a dataset or real images.

``boresim calibrate camera DATASET [--method zhang|tsai|opencv|all] -o RESULT.json``
detects the checkerboard corners (or takes them from the truth), calibrates, prints a table
(with the truth and errors when the dataset is synthetic), writes RESULT.json atomically and
an OpenCV FileStorage YAML next to it. Nothing heavy is imported at module level.
"""

from __future__ import annotations

import argparse
import importlib
from typing import Any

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
    cam.add_argument("dataset", help="dataset folder, or a folder of images with --board")
    cam.add_argument("--method", choices=("zhang", "tsai", "opencv", "all"), default="zhang")
    cam.add_argument("-o", "--output", required=True, help="RESULT.json (written atomically)")
    cam.add_argument("--yaml", help="OpenCV FileStorage YAML (default: next to RESULT.json)")
    cam.add_argument("--board", type=_board, help="inner corners NXxNY (e.g. 10x7)")
    cam.add_argument("--square-mm", type=float, help="square side in mm")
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
        help="seed 1 protocol: leave view INDEX out (-1: the last) and check on it",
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
    from boresim.cli import UsageError

    target = getattr(args, "_calibrate", None)
    if target is None:
        raise UsageError("say what to calibrate: camera, laser or projector")
    if target != "camera":
        try:
            mod = importlib.import_module(f"boresim.commands.{args._module}")
        except ImportError:
            raise UsageError(f"'calibrate {target}' is not available in this build") from None
        return int(mod.run(args) or 0)
    return _run_camera(args)


def _run_camera(args: argparse.Namespace) -> int:
    from pathlib import Path

    from boresim.calib import CalibrationFlags, calibrate_camera, calibrate_with_holdout
    from boresim.calib.io import InputError, load_observations
    from boresim.calib.result import CalibrationResult, write_opencv_yaml
    from boresim.cli import StageFailure, UsageError
    from boresim.provenance import result_header

    if (args.board is None) != (args.square_mm is None):
        raise UsageError("--board and --square-mm go together")
    if args.square_mm is not None and args.square_mm <= 0:
        raise UsageError("--square-mm must be positive")
    try:
        loaded = load_observations(
            args.dataset,
            board=args.board,
            square_mm=args.square_mm,
            timeout_s=args.timeout_s or None,
        )
    except InputError as err:
        raise UsageError(str(err)) from None
    obs = loaded.observations
    flags = CalibrationFlags(
        fix_skew=not args.estimate_skew,
        fix_k3=not args.estimate_k3,
        fix_tangential=args.fix_tangential,
    )
    methods = ["zhang", "tsai", "opencv"] if args.method == "all" else [args.method]
    results: dict[str, Any] = {}
    held_obs = None
    for m in methods:
        opts = {"principal_point": args.principal_point} if m == "tsai" else {}

        def cal(o: Any, m: str = m, opts: dict[str, Any] = opts) -> Any:
            return calibrate_camera(o, m, flags, **opts)

        if args.holdout is not None and obs.n_views > 1:
            res, held = calibrate_with_holdout(obs, cal, args.holdout)
        else:
            res, held = cal(obs), None
        results[m] = res
        if isinstance(res, CalibrationResult) and held is not None and held.n_views:
            from boresim.calib.holdout import solve_pose
            from boresim.calib.model import rms

            r = solve_pose(res.camera, held.object_points[0], held.image_points[0])[1]
            res.info["holdout_rms_px"] = rms(r)
            res.info["holdout_view"] = held.view_ids[0]
            held_obs = held

    out = Path(args.output)
    primary = next((r for r in results.values() if r), None)
    payload: dict[str, Any] = {
        **result_header("camera_calibration"),
        "input": Path(args.dataset).name,
        "frames": [f.to_dict() for f in loaded.frames],
        "camera": primary.to_dict(include_observations=False) if primary else None,
        "results": {m: r.to_dict() for m, r in results.items()},
    }
    if held_obs is not None:
        payload["holdout"] = held_obs.to_dict()
    from boresim.commands import write_result

    if primary is None:  # every method failed: the previous result (if any) stays
        failed_file = write_result(out, payload, ok=False)
        reasons = "; ".join(f"{m}: {r.reason}" for m, r in results.items())
        raise StageFailure(f"{reasons} (report in {failed_file})")
    write_result(out, payload, ok=True)
    written = [str(out)]
    for m, r in results.items():
        if r:
            y = (
                Path(args.yaml)
                if args.yaml and len(methods) == 1
                else (
                    out.with_suffix(".yaml") if len(methods) == 1 else out.with_suffix(f".{m}.yaml")
                )
            )
            written.append(str(write_opencv_yaml(y, r)))
    # Scoring against the truth, when the dataset has one, goes to a file of its own: the
    # result above is byte for byte the same with or without truth/.
    evals, true_camera = {}, None
    from boresim.commands.score import score_if_truth

    if scored := score_if_truth(out, args.dataset, show=False):  # printed in the table
        evals, true_camera = scored.evaluations, scored.true_camera
        written.append(str(scored.path))
    _print(loaded, results, evals, written, true_camera)
    failed = [f"{m}: {r.reason}" for m, r in results.items() if not r]
    if failed:
        raise StageFailure("; ".join(failed))
    return 0


def _print(
    loaded: Any,
    results: dict[str, Any],
    evals: dict[str, Any],
    written: list[str],
    truth: Any = None,
) -> None:
    from rich.table import Table

    from boresim.commands import console

    con = console()
    frames = loaded.frames
    n_ok = sum(f.ok for f in frames)
    con.print(f"boards found in {n_ok}/{len(frames)} images")
    for f in frames:
        if not f.ok:
            con.print(f"  [yellow]{f.view_id}[/]: {f.reason}")
    ok = {m: r for m, r in results.items() if r}
    if ok:
        t = Table(title="camera calibration (value ± std)")
        t.add_column("param")
        for m in ok:
            t.add_column(m, justify="right")
        if truth is not None:
            t.add_column("truth", justify="right")
            for m in ok:
                t.add_column(f"{m} error", justify="right")
        from boresim.calib.model import intrinsics_vector

        tv = intrinsics_vector(truth) if truth is not None else None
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
            t.add_row(*row)
        row = ["RMS px", *[f"{r.rms_px:.4f}" for r in ok.values()]]
        if tv is not None:
            row += [f"{next(iter(evals.values())).truth_rms_px:.4f}"] + [""] * len(ok)
        t.add_row(*row)
        if any("holdout_rms_px" in r.info for r in ok.values()):
            row = [
                "hold-out RMS px",
                *[
                    f"{r.info['holdout_rms_px']:.4f}" if "holdout_rms_px" in r.info else ""
                    for r in ok.values()
                ],
            ]
            t.add_row(*row, *([""] * (len(ok) + 1)) if tv is not None else ())
        con.print(t)
        for m, r in ok.items():
            for note in r.notes:
                con.print(f"  {m}: {note}")
    for m, r in results.items():
        if not r:
            con.print(f"[red]{m} failed[/]: {r.reason}")
    con.print("wrote " + ", ".join(written))
