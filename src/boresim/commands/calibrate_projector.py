"""``boresim calibrate projector DATASET -o RESULT.json``: projector + stereo calibration.

Decodes the fringe frames of every board pose (trapezoid or sinusoid + Gray/temporal
unwrapping), carries the checkerboard corners into the projector (Moreno–Taubin local
homographies and seed 2's bilinear interpolation), calibrates camera and projector (own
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


def format_report(
    rep: Any, score: dict[str, Any] | None = None, decode: dict[int, Any] | None = None
) -> str:
    """Text report of a :class:`~boresim.calib.projector.DatasetCalibration`, with the
    score against the truth (:func:`boresim.evaluate.projector.score_projector`) and the
    decode errors when the dataset has truth."""
    from boresim.calib.model import intrinsics_vector

    lines: list[str] = []
    ev = (score or {}).get("methods", {})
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
    for i, why in sorted(rep.decode_failures.items()):
        lines.append(f"  pose {i}: decode failed: {why}")
    names = ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2")
    idx = {"fx": 0, "fy": 1, "cx": 2, "cy": 3, "k1": 5, "k2": 6, "p1": 7, "p2": 8}
    for tm, r in rep.results.items():
        lines.append("")
        lines.append(f"== corner transfer: {tm} ==")
        head = f"  {'':<22}" + "".join(f"{n:>10}" for n in names) + f"{'RMS px':>10}"
        lines.append(head)
        if score and score.get("true_projector") is not None:
            tv = intrinsics_vector(score["true_projector"])
            lines.append(
                f"  {'projector truth':<22}" + "".join(f"{tv[idx[n]]:>10.4g}" for n in names)
            )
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
                f"  {key:<22}"
                + "".join(f"{v[idx[n]]:>10.4g}" for n in names)
                + f"{cal.rms_px:>10.4f}"
            )
            e = ev.get(tm, {}).get(key.split(" ")[0] if "OpenCV" not in key else "projector_opencv")
            if e:
                lines.append(f"  {'  error':<22}" + "".join(f"{e[n]:>10.3g}" for n in names))
        lines.append(
            f"  {'stereo':<22}{'rot err °':>10}{'t err mm':>10}{'baseline':>10}"
            f"{'cam RMS':>10}{'proj RMS':>10}"
        )
        for key, st in (
            ("pose only (fixed K)", r.stereo),
            ("joint (free K)", r.stereo_joint),
            ("cv2.stereoCalibrate", r.stereo_opencv),
        ):
            if not st:
                lines.append(f"  {key:<22} failed: {st.reason}")
                continue
            e = ev.get(tm, {}).get(
                {"pose only (fixed K)": "stereo", "joint (free K)": "stereo_joint"}.get(
                    key, "stereo_opencv"
                ),
                {},
            )
            lines.append(
                f"  {key:<22}{_f(e.get('rotation_deg'), '{:.4f}'):>10}"
                f"{_f(e.get('translation_mm'), '{:.3f}'):>10}"
                f"{_f(e.get('baseline_mm'), '{:.3f}'):>10}"
                f"{st.rms_camera_px:>10.4f}{st.rms_projector_px:>10.4f}"
            )
    lines.append("")
    lines.append(
        f"projector RMS vs camera RMS: the projector's corners are the camera's corners seen "
        f"through the correspondence, so camera corner error arrives multiplied by the "
        f"magnification, here {rep.magnification:.2f} DMD px per camera px (plus the decode "
        f"noise left after the local fit)."
    )
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from boresim.calib.io import InputError
    from boresim.calib.projector import TRANSFER_METHODS, calibrate_projector_dataset
    from boresim.commands import write_result
    from boresim.dataset import DatasetError, open_dataset
    from boresim.errors import StageFailure, UsageError
    from boresim.provenance import result_header

    try:
        open_dataset(args.dataset, validate=True)  # every file checked before any work
    except DatasetError as err:
        raise UsageError(str(err)) from None
    transfers = TRANSFER_METHODS if args.transfer == "both" else (args.transfer,)
    try:
        rep = calibrate_projector_dataset(
            args.dataset,
            transfers=transfers,
            phase=args.phase,
            timeout_s=args.timeout_s or None,
        )
    except (InputError, DatasetError, ValueError) as err:
        raise UsageError(str(err)) from None
    payload = {
        **result_header("projector_calibration"),
        "input": Path(args.dataset).name,
        **rep.to_dict(),
    }
    ok = any(bool(r) for r in rep.results.values())
    result = write_result(args.output, payload, ok)  # a failure never replaces a result
    written = [str(result)]
    score = decode = None
    from boresim.commands.score import score_if_truth

    if ok and (scored := score_if_truth(result, args.dataset, show=False)):  # in the report
        from boresim.evaluate.projector import decode_errors, true_projector
        from boresim.evaluate.truth import open_truth

        truth = open_truth(args.dataset)
        score = {**scored.section, "true_projector": true_projector(truth)[0]}
        decode = decode_errors(rep.corrs, truth)
        written.append(str(scored.path))
    print(format_report(rep, score, decode))
    print(f"\nwrote {', '.join(written)}")
    if not ok:
        reasons = "; ".join(
            f"{k}: {getattr(r.projector, 'reason', '') or getattr(r.stereo, 'reason', '')}"
            for k, r in rep.results.items()
        )
        raise StageFailure(f"projector calibration failed ({reasons})")
    return 0
