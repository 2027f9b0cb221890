"""``boresim score RESULT DATASET``: a result file scored against the dataset's truth.

Every calibration and measurement command writes a result that is the same with or
without ``truth/``; when the truth is there the command also calls :func:`score_result_file`,
which writes ``RESULT.score.json`` beside the result (and ``boresim score`` does the same
on its own). The kind of result is its ``kind`` field.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from boresim.atomic import atomic_write_json
from boresim.errors import DatasetError
from boresim.evaluate.truth import Truth, has_truth, open_truth


class ScoreError(ValueError):
    """A result that cannot be scored (unknown kind, unreadable file, no truth)."""


@dataclass
class Scored:
    """What :func:`score_result_file` wrote and computed."""

    path: Path
    section: dict[str, Any]
    evaluations: dict[str, Any] = field(default_factory=dict)
    true_camera: Any = None


def score_path(result: str | Path) -> Path:
    """``RESULT.score.json`` for ``RESULT.json`` (or ``RESULT`` + ``.score.json``)."""
    p = Path(result)
    return p.with_name((p.stem if p.suffix == ".json" else p.name) + ".score.json")


def _camera(payload: dict[str, Any], truths: list[Truth]) -> Scored:
    from boresim.evaluate.camera import result_evaluations, score_camera

    truth = truths[0]
    return Scored(
        Path(),
        score_camera(payload, truth),
        result_evaluations(payload, truth),
        truth.camera_model(),
    )


def _laser(payload: dict[str, Any], truths: list[Truth]) -> Scored:
    from boresim.evaluate.laser import score_laser

    return Scored(Path(), score_laser(payload, truths))


def _measurement(payload: dict[str, Any], truths: list[Truth]) -> Scored:
    from boresim.evaluate.laser import score_measurement

    return Scored(Path(), score_measurement(payload, truths[0]))


def _projector(payload: dict[str, Any], truths: list[Truth]) -> Scored:
    from boresim.evaluate.projector import score_projector

    return Scored(Path(), score_projector(payload, truths[0]))


SCORERS: dict[str, Callable[[dict[str, Any], list[Truth]], Scored]] = {
    "camera_calibration": _camera,
    "laser_calibration": _laser,
    "measurement": _measurement,
    "projector_calibration": _projector,
}


def score_payload(payload: dict[str, Any], *datasets: str | Path) -> Scored:
    """Score a result payload against the truth of the ``datasets`` it was made from (those
    without truth are left out; none with truth is an error). No file is written."""
    kind = payload.get("kind")
    if kind not in SCORERS:
        raise ScoreError(f"result kind {kind!r} cannot be scored (known: {', '.join(SCORERS)})")
    truths = []
    for d in datasets:
        if not has_truth(d):
            continue
        try:
            truths.append(open_truth(d))
        except DatasetError as err:  # truth/ is there but damaged: say so, never skip it
            raise ScoreError(f"cannot score: {err}") from None
    names = ", ".join(str(d) for d in datasets)
    if not truths:
        raise ScoreError(f"{names}: no truth to score against (truth/ missing)")
    try:
        return SCORERS[str(kind)](payload, truths)
    except (DatasetError, OSError, KeyError, ValueError) as err:
        # a damaged truth file (truncated npz, a missing key) or a result file that is not
        # what its kind says: a clear refusal, not a traceback
        raise ScoreError(
            f"cannot score against the truth of {names}: {type(err).__name__}: {err}"
        ) from None


def score_result_file(result: str | Path, *datasets: str | Path) -> Scored:
    """Score the result file ``result`` against the ``datasets``' truth; writes
    :func:`score_path` (atomically) and returns what it wrote."""
    p = Path(result)
    try:
        payload = json.loads(p.read_text())
    except (OSError, json.JSONDecodeError, UnicodeDecodeError) as err:
        raise ScoreError(f"{p}: not a readable result file ({err})") from None
    if not isinstance(payload, dict):
        raise ScoreError(f"{p}: a result file holds a JSON object")
    scored = score_payload(payload, *datasets)
    scored.path = score_path(p)
    names = [Path(d).name for d in datasets]
    atomic_write_json(scored.path, {"result": p.name, "datasets": names, **scored.section})
    return scored
