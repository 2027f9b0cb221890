"""The ``check`` chain: does every frame's truth agree with its image
(:func:`boresim.check.check_dataset`), with the figures written as JSON when asked."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from boresim.check.report import CheckReport


@dataclass(frozen=True)
class CheckOptions:
    """The dataset folder to check, and the JSON file of its figures (None: none)."""

    dataset: str | Path
    json: str | Path | None = None


def check(options: CheckOptions) -> CheckReport:
    """Check the dataset of ``options`` (a folder that is not a dataset at all is a
    :class:`UsageError`) and write the figures' JSON."""
    from boresim.atomic import atomic_write_json
    from boresim.check import check_dataset
    from boresim.errors import DatasetError, UsageError

    try:
        report = check_dataset(options.dataset)
    except DatasetError as err:
        raise UsageError(str(err)) from err
    if options.json:
        atomic_write_json(Path(options.json), report.to_json())
    return report
