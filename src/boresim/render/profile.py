"""Where a frame's render time goes: named stages, timed only while a profile is recorded.

::

    with profile.recording() as t:
        render_dataset(...)
    t  # {"truth": 0.41, "load_dict": 0.12, ...} seconds summed over the frames

Sources and the pipeline mark their stages with ``with profile.stage("name"):``; outside
:func:`recording` a stage costs one branch.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager

_active: list[dict[str, float]] = []


@contextmanager
def stage(name: str) -> Iterator[None]:
    if not _active:
        yield
        return
    t0 = time.perf_counter()
    try:
        yield
    finally:
        dt = time.perf_counter() - t0
        for rec in _active:
            rec[name] = rec.get(name, 0.0) + dt


@contextmanager
def recording() -> Iterator[dict[str, float]]:
    """Record the stages run inside the block (seconds summed per stage name)."""
    rec: dict[str, float] = {}
    _active.append(rec)
    try:
        yield rec
    finally:
        _active.remove(rec)
