"""``boresim calibrate projector DATASET -o RESULT.json``: projector + stereo calibration.

Decodes the fringe frames of every board pose (trapezoid or sinusoid + Gray/temporal
unwrapping), carries the checkerboard corners into the projector (Moreno–Taubin local
homographies and trapezoid paper's bilinear interpolation), calibrates camera and projector (own
Zhang, OpenCV as peer) and their pose (own bundle adjustment with intrinsics fixed and
free, cv2.stereoCalibrate), and prints the errors against the truth of a synthetic dataset.
Nothing heavy is imported at module level.
"""

from __future__ import annotations

import argparse
import math
from typing import Any


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("dataset", help="dataset folder with checkerboard and fringe frames")
    p.add_argument("-o", "--output", required=True, help="RESULT.json (written atomically)")
    p.add_argument(
        "--transfer",
        choices=("homography", "bilinear", "both"),
        default="both",
        help="corner transfer into the projector (default: both, side by side)",
    )
    p.add_argument(
        "--phase",
        choices=("trapezoidal", "sinusoidal"),
        default="trapezoidal",
        help="phase patterns giving the fine coordinate",
    )
    p.add_argument(
        "--timeout-s",
        type=float,
        default=20.0,
        help="per-image guard of the corner detector (0: no guard)",
    )


def _f(v: Any, fmt: str = "{:.4g}") -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else fmt.format(v)


def format_report(rep: Any, score: Any = None) -> str:
    """Text report of a :class:`~boresim.workflows.projector.DatasetCalibration`, with the
    comparison against the truth (:class:`~boresim.evaluate.projector.ProjectorScoreReport`)
    when the dataset has truth."""
    lines = _decode_lines(score.decode if score is not None else None)
    for i, why in sorted(rep.decode_failures.items()):
        lines.append(f"  pose {i}: decode failed: {why}")
    ev = score.methods if score is not None else {}
    for tm, r in rep.results.items():
        lines.append("")
        lines.append(f"== corner transfer: {tm} ==")
        lines += _intrinsics_lines(r, ev.get(tm, {}), score)
        lines += _stereo_lines(r, ev.get(tm, {}))
    lines.append("")
    lines.append(
        f"projector RMS vs camera RMS: the projector's corners are the camera's corners seen "
        f"through the correspondence, so camera corner error arrives multiplied by the "
        f"magnification, here {rep.magnification:.2f} DMD px per camera px (plus the decode "
        f"noise left after the local fit)."
    )
    return "\n".join(lines)


def _decode_lines(decode: dict[int, Any] | None) -> list[str]:
    """The decoded coordinates against the truth, one line per board pose."""
    lines: list[str] = []
    if decode:
        lines.append("decode vs true projector coordinates (DMD px):")
        lines.append(
            f"  {'pose':>4} {'coverage':>8} {'u RMS':>7} {'v RMS':>7} {'u max':>7} {'v max':>7}"
        )
        for i, e in sorted(decode.items()):
            lines.append(
                f"  {i:>4} {e['coverage']:>8.3f} {_f(e.get('u_rms_px')):>7} "
                f"{_f(e.get('v_rms_px')):>7} {_f(e.get('u_max_px')):>7} "
                f"{_f(e.get('v_max_px')):>7}"
            )
    return lines


_NAMES = ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2")
_INDEX = {"fx": 0, "fy": 1, "cx": 2, "cy": 3, "k1": 5, "k2": 6, "p1": 7, "p2": 8}


def _intrinsics_lines(r: Any, ev: dict[str, Any], score: Any) -> list[str]:
    """Intrinsics of projector (both solvers) and camera, with their errors."""
    from boresim.calib.camera.model import intrinsics_vector

    names, idx = _NAMES, _INDEX
    lines = [f"  {'':<22}" + "".join(f"{n:>10}" for n in names) + f"{'RMS px':>10}"]
    if score is not None and score.true_projector is not None:
        tv = intrinsics_vector(score.true_projector)
        lines.append(f"  {'projector truth':<22}" + "".join(f"{tv[idx[n]]:>10.4g}" for n in names))
    for key, cal in (
        ("projector (own Zhang)", r.projector),
        ("projector (OpenCV)", r.projector_opencv),
        ("camera (own Zhang)", r.camera),
    ):
        if not cal:
            lines.append(f"  {key:<22} failed: {cal.reason}")
            continue
        v = intrinsics_vector(cal.camera)
        lines.append(
            f"  {key:<22}" + "".join(f"{v[idx[n]]:>10.4g}" for n in names) + f"{cal.rms_px:>10.4f}"
        )
        e = ev.get(key.split(" ")[0] if "OpenCV" not in key else "projector_opencv")
        if e:
            lines.append(f"  {'  error':<22}" + "".join(f"{e[n]:>10.3g}" for n in names))
    return lines


def _stereo_lines(r: Any, ev: dict[str, Any]) -> list[str]:
    """The three stereo poses with their errors and per-device RMS."""
    lines = [
        f"  {'stereo':<22}{'rot err °':>10}{'t err mm':>10}{'baseline':>10}"
        f"{'cam RMS':>10}{'proj RMS':>10}"
    ]
    for key, name, st in (
        ("pose only (fixed K)", "stereo", r.stereo),
        ("joint (free K)", "stereo_joint", r.stereo_joint),
        ("cv2.stereoCalibrate", "stereo_opencv", r.stereo_opencv),
    ):
        if not st:
            lines.append(f"  {key:<22} failed: {st.reason}")
            continue
        e = ev.get(name, {})
        lines.append(
            f"  {key:<22}{_f(e.get('rotation_deg'), '{:.4f}'):>10}"
            f"{_f(e.get('translation_mm'), '{:.3f}'):>10}"
            f"{_f(e.get('baseline_mm'), '{:.3f}'):>10}"
            f"{st.rms_camera_px:>10.4f}{st.rms_projector_px:>10.4f}"
        )
    return lines


def _score(rep: Any, result: Any, dataset: str) -> tuple[Any, Any]:
    """Score the written result when the dataset has truth: the comparison the report shows
    and the score file written (both None without truth or for a failed calibration)."""
    from boresim.commands.score import score_if_truth

    if not (rep.ok and (scored := score_if_truth(result, dataset, show=False))):
        return None, None
    from boresim.errors import DatasetError, UsageError
    from boresim.evaluate.projector import compare_calibration
    from boresim.evaluate.truth import open_truth

    try:
        truth = open_truth(dataset)
        comparison = compare_calibration(scored.section, rep.calibration.corrs, truth)
    except DatasetError as err:  # a damaged truth file: the result stays, its score is refused
        raise UsageError(f"{result} written, not scored in full: {err}") from None
    return comparison, scored.path


def run(args: argparse.Namespace) -> int:
    from boresim.calib.camera.io import InputError
    from boresim.commands import write_result
    from boresim.dataset import DatasetError
    from boresim.errors import StageFailure, UsageError
    from boresim.workflows.projector import CalibrateProjectorOptions, run_calibrate_projector

    options = CalibrateProjectorOptions(
        args.dataset, args.transfer, args.phase, args.timeout_s or None
    )
    try:
        rep = run_calibrate_projector(options)
    except (InputError, DatasetError, ValueError) as err:
        raise UsageError(str(err)) from None
    result = write_result(args.output, rep.payload, rep.ok)  # a failure never replaces a result
    score, score_path = _score(rep, result, args.dataset)
    written = [str(result)] + ([str(score_path)] if score_path is not None else [])
    print(format_report(rep.calibration, score))
    print(f"\nwrote {', '.join(written)}")
    if not rep.ok:
        raise StageFailure(f"projector calibration failed ({rep.failure_reasons})")
    return 0
