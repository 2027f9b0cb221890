"""``boresim score RESULT DATASET [DATASET ...]``: a result against the datasets' truth.

RESULT is a file a calibration or measurement command wrote (camera, laser, measurement,
projector; its ``kind`` field says which); DATASET the rendered dataset(s) it was made from.
Writes ``RESULT.score.json`` beside RESULT and prints the figures. Scoring is the only step
of the chain that reads ``truth/``; the commands call it themselves when the truth is there.
"""

from __future__ import annotations

import argparse
import math
from typing import Any


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "result", help="a result file (camera/laser/projector calibration, measure.json)"
    )
    p.add_argument("datasets", nargs="+", metavar="DATASET", help="the dataset(s) with truth/")


def run(args: argparse.Namespace) -> int:
    from boresim.workflows.score import ScoreOptions, score

    scored = score(ScoreOptions(args.result, args.datasets))
    print_score(scored.section)
    from boresim.commands import console

    console().print(f"wrote {scored.path}")
    return 0


def score_if_truth(result: Any, *datasets: Any, show: bool = True) -> Any:
    """Score ``result`` into ``RESULT.score.json`` when any of ``datasets`` has truth (and
    print the score with ``show``); the :class:`~boresim.evaluate.score.Scored`, or None."""
    from boresim.evaluate.truth import has_truth

    if not any(has_truth(d) for d in datasets):
        return None
    from boresim.errors import UsageError
    from boresim.evaluate.score import ScoreError, score_result_file

    try:
        scored = score_result_file(result, *datasets)
    except ScoreError as err:  # the result is written; only its score is refused
        raise UsageError(f"{result} written, not scored: {err}") from None
    if show:
        print_score(scored.section)
    return scored


def _f(x: Any, fmt: str) -> str:
    return "—" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, fmt)


def print_score(section: dict[str, Any]) -> None:
    """Print a score section as tables (camera sections are printed by their command)."""
    from rich.table import Table

    from boresim.commands import console

    con = console()
    kind = section.get("kind")
    if kind == "camera":
        t = Table(title="camera calibration vs truth")
        for c in ("method", "param", "calibrated", "true", "error", "error / σ"):
            t.add_column(c)
        for m, ev in section.get("methods", {}).items():
            for n, e in ev["params"].items():
                if e["std"] == 0 and e["true"] == 0:
                    continue
                t.add_row(
                    m,
                    n,
                    _f(e["calibrated"], ".5g"),
                    _f(e["true"], ".5g"),
                    _f(e["abs_error"], "+.4g"),
                    _f(e["z"], "+.2f"),
                )
        con.print(t)
    if kind == "laser_calibration":
        lp = section.get("light_plane")
        if lp:
            t = Table(title="light plane vs truth")
            t.add_column("figure")
            t.add_column("calibrated camera", justify="right")
            t.add_column("true camera (evaluate only)", justify="right")
            t.add_row(
                "angle error mrad",
                _f(lp.get("angle_error_mrad"), ".3f"),
                _f(lp.get("true_camera_angle_error_mrad"), ".3f"),
            )
            t.add_row(
                "offset error µm",
                _f(lp.get("offset_error_um"), "+.1f"),
                _f(lp.get("true_camera_offset_error_um"), "+.1f"),
            )
            t.add_row(
                "angle / offset error in σ",
                f"{_f(lp.get('angle_bound_ratio'), '.2f')} / "
                f"{_f(lp.get('offset_bound_ratio'), '.2f')}",
                "",
            )
            t.add_row("dots vs true pixels RMS px", _f(lp.get("dot_rms_px"), ".3f"), "")
            for k, e in (lp.get("table2") or {}).items():
                tc = (lp.get("table2_true_camera") or {}).get(k)
                t.add_row(
                    f"Table 2 {k} error µm",
                    _f(1e3 * e, "+.1f"),
                    _f(1e3 * tc if tc is not None else None, "+.1f"),
                )
            con.print(t)
        st = section.get("stripes")
        if st and st.get("frames"):
            t = Table(title="stripe centres vs analytic truth (per column)")
            for c in ("frame", "points", "bias px", "std px", "max |e| px"):
                t.add_column(c)
            for fid, r in st["frames"].items():
                t.add_row(
                    fid,
                    str(r["points"]),
                    _f(r["bias_px"], "+.4f"),
                    _f(r["std_px"], ".4f"),
                    _f(r["max_abs_px"], ".3f"),
                )
            con.print(t)
    if kind == "measurement" and section.get("part") == "calibration_cylinder":
        t = Table(title="groove depths vs the as-built part (truth)")
        for c in ("frame", "feature", "true mm", "nominal mm", "err rel µm", "err tri µm"):
            t.add_column(c)
        for r in section.get("plateaus", []):
            er = r["err_relative_mm"]
            t.add_row(
                r["frame"],
                r["feature"],
                _f(r["true_mm"], ".4f"),
                _f(r["nominal_mm"], ".3f"),
                _f(1e3 * er if er is not None else None, "+.1f"),
                _f(1e3 * r["err_triangulated_mm"], "+.1f"),
            )
        con.print(t)
        s = section.get("summary", {})
        for k, v in s.items():
            if isinstance(v, dict):
                con.print(
                    f"  {k}: n = {v['n']}, RMS {_f(v['rms_um'], '.1f')} µm, "
                    f"max {_f(v['max_abs_um'], '.1f')} µm"
                )
    if (
        kind in ("measurement", "projector_calibration")
        and section.get("part") != "calibration_cylinder"
    ):
        for k, v in section.items():
            if isinstance(v, (int, float, str)):
                con.print(f"  {k}: {v}")
