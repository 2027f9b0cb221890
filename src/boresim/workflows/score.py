"""The ``score`` chain: a result file (camera, laser, projector calibration, measurement)
against the truth of the dataset(s) it was made from, into ``RESULT.score.json``."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from boresim.evaluate.score import Scored


@dataclass(frozen=True)
class ScoreOptions:
    """The result file and the datasets (with ``truth/``) it was made from."""

    result: str | Path
    datasets: Sequence[str | Path]


def score(options: ScoreOptions) -> Scored:
    """Score the result of ``options`` and write ``RESULT.score.json`` (a result that
    cannot be scored is a :class:`UsageError`)."""
    from boresim.errors import UsageError
    from boresim.evaluate.score import ScoreError, score_result_file

    try:
        return score_result_file(options.result, *options.datasets)
    except ScoreError as err:
        raise UsageError(str(err)) from None
