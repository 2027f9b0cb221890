"""The falsy failure object of calibration and measurement steps: an estimator that cannot
do its job returns one instead of raising (docs/decisions.md), so sweeps count failures and
callers test ``if not result``."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass
class Failure:
    """A step that could not be done. Falsy; ``reason`` says why in one line, ``info`` holds
    what a caller may want to inspect."""

    reason: str
    info: dict[str, Any] = field(default_factory=dict)

    def __bool__(self) -> bool:
        return False
