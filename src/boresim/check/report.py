"""What ``boresim check`` finds: figures against thresholds, per frame and per dataset.

:class:`Figure` is one measured value with its threshold (:mod:`.thresholds`),
:class:`FrameCheck` the figures and problems of one frame, :class:`CheckReport` those of a
dataset (:func:`boresim.check.check_dataset`). The per-kind checks fill a
:class:`FrameCheck` through :meth:`FrameCheck.add`.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from boresim.check.thresholds import THRESHOLDS

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Figure:
    """One measured figure of one frame against its threshold.

    ``value`` is compared as ``abs(value) <= threshold`` (``ok``); NaN (nothing to measure)
    passes, and the frame's ``note`` says why.
    """

    name: str
    value: float
    threshold: float
    unit: str = ""
    label: str = ""  # what a table shows when a frame has the figure more than once

    @property
    def title(self) -> str:
        return self.label or self.name

    @property
    def ok(self) -> bool:
        return not abs(self.value) > self.threshold  # NaN passes (nothing measured)


@dataclass
class FrameCheck:
    """The figures of one frame (or one file problem)."""

    frame_id: str
    kind: str
    figures: list[Figure] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)
    note: str = ""

    @property
    def ok(self) -> bool:
        return not self.problems and all(f.ok for f in self.figures)

    def add(
        self,
        name: str,
        value: float,
        unit: str = "",
        label: str = "",
        threshold: float | None = None,
    ) -> None:
        """Add a figure; ``threshold`` (noise-scaled) may only widen the table's value."""
        limit = THRESHOLDS[name] if threshold is None else max(THRESHOLDS[name], threshold)
        self.figures.append(Figure(name, float(value), limit, unit, label))


@dataclass(frozen=True)
class FigureStats:
    """One figure over the frames of a kind (see :meth:`CheckReport.figure_stats`)."""

    title: str
    worst: float  # largest |value|
    worst_frame: str
    median: float  # median |value|
    figure: Figure  # the worst frame's figure (unit, threshold)
    ok: bool  # every frame within its threshold


@dataclass
class CheckReport:
    """Everything :func:`check_dataset` found."""

    root: Path
    frames: list[FrameCheck] = field(default_factory=list)
    #: False when the dataset has no ``truth/`` (a real rig's, or deleted): files only
    has_truth: bool = True
    #: problems of the dataset as a whole (``Dataset.problems``: rig.json, frames.json)
    problems: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems and all(f.ok for f in self.frames)

    @property
    def failures(self) -> list[str]:
        """One line per figure past its threshold or file problem, naming the frame."""
        out = list(self.problems)
        for fc in self.frames:
            out += [f"{fc.frame_id}: {p}" for p in fc.problems]
            out += [
                f"{fc.frame_id}: {f.title} = {f.value:.4g}{f.unit} (threshold {f.threshold:g})"
                for f in fc.figures
                if not f.ok
            ]
        return out

    def kinds(self) -> list[str]:
        return sorted({f.kind for f in self.frames})

    def of_kind(self, kind: str) -> list[FrameCheck]:
        return [f for f in self.frames if f.kind == kind]

    def figure_stats(self, kind: str) -> list[FigureStats]:
        """Per figure title (first-seen order) over the frames of ``kind``: the worst frame,
        the median |value| and whether every frame passes; figures never measured are left
        out."""
        frames = self.of_kind(kind)
        out = []
        for title in figure_names(frames):
            vals = [
                (abs(g.value), g, f.frame_id)
                for f in frames
                for g in f.figures
                if g.title == title and not math.isnan(g.value)
            ]
            if not vals:
                continue
            worst = max(vals, key=lambda x: x[0])
            median = sorted(v for v, _, _ in vals)[len(vals) // 2]
            ok = all(g.ok for _, g, _ in vals)
            out.append(FigureStats(title, worst[0], worst[2], median, worst[1], ok))
        return out

    def worst(self, kind: str, name: str) -> float:
        """The largest |value| of figure ``name`` over the frames of ``kind`` (NaN if none)."""
        hit = [st.worst for st in self.figure_stats(kind) if st.title == name]
        return hit[0] if hit else math.nan

    def summary(self) -> str:
        """One line: frames checked per kind, the verdict and the first failure."""
        n = {k: len(self.of_kind(k)) for k in self.kinds()}
        parts = ", ".join(f"{v} {k}" for k, v in n.items())
        if not self.has_truth:
            parts += "; no truth/: files only"
        fails = self.failures
        if not fails:
            return f"check: ok ({parts})"
        more = f" (+{len(fails) - 1} more)" if len(fails) > 1 else ""
        return f"check: FAILED ({parts}): {fails[0]}{more}"

    def to_json(self) -> dict[str, Any]:
        return {
            "dataset": str(self.root),
            "ok": self.ok,
            "truth": self.has_truth,
            "problems": self.problems,
            "frames": [
                {
                    "id": f.frame_id,
                    "kind": f.kind,
                    "ok": f.ok,
                    "problems": f.problems,
                    "note": f.note,
                    "figures": {
                        g.title: {
                            "value": None if math.isnan(g.value) else g.value,
                            "threshold": g.threshold,
                            "unit": g.unit,
                            "ok": g.ok,
                        }
                        for g in f.figures
                    },
                }
                for f in self.frames
            ],
        }


#: ``progress(done, total, frame_id)``.
Progress = Callable[[int, int, str], None]


def guarded(check: Callable[[], None], frames: list[FrameCheck]) -> None:
    """Run one check; an error in it (a damaged file the file checks let through) becomes a
    problem of the frames it concerns instead of a traceback."""
    try:
        check()
    except Exception as err:  # reported per frame; the check goes on with the others
        log.debug("check failed", exc_info=True)
        for fc in frames:
            fc.problems.append(f"could not be checked: {type(err).__name__}: {err}")


def figure_names(frames: Iterable[FrameCheck]) -> list[str]:
    """Figure titles in first-seen order."""
    seen: dict[str, None] = {}
    for f in frames:
        for g in f.figures:
            seen.setdefault(g.title, None)
    return list(seen)
