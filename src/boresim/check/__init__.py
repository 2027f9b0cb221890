"""``boresim check``: does every frame's truth agree with its image?

An independent consistency check of a dataset, rendered or imported. It reads only files on
disk (the dataset's images, metadata and truth) and, per frame kind, compares what the image
shows with what the truth says, by methods that share no code with the renderer or with the
calibration modules' detectors:

- files: every image decodes, has the camera's size and no value above its bit depth; every
  truth file loads, its arrays have the documented shapes, masked values are finite;
- ``checkerboard``: a saddle-point fit around each truth corner (:mod:`.corners`);
- ``stripe``: light where the truth centreline is, truth where the light is, and the
  stripe's centroid across the line against the truth (:mod:`.stripe`);
- ``light_plane``: the step target's dots at their truth positions, the sheet lit where the
  truth says it crosses each row (:mod:`.lightplane`);
- ``fringe``: phase decoded from the pattern images against the truth projector
  coordinates, in units of the noise (:mod:`.fringe`).

Each check gives :class:`Figure` values with their thresholds (:mod:`.thresholds`); a
dataset passes when every figure is within its threshold.
"""

from __future__ import annotations

import functools
import logging
import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from boresim.check.thresholds import THRESHOLDS

if TYPE_CHECKING:
    from boresim.dataset import Dataset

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


def check_dataset(root: str | Path, progress: Progress | None = None) -> CheckReport:
    """Check every frame of the dataset in ``root`` (see the module docstring).

    Raises :class:`boresim.dataset.DatasetError` when ``root`` is not a dataset at all; a
    damaged frame (its frames.json entry included) is a problem of that frame, and the
    check goes on with the others. A dataset without ``truth/`` gets the file checks only.
    """
    from boresim.check import files
    from boresim.check.corners import check_checkerboard
    from boresim.check.fringe import check_fringe_sets, set_key
    from boresim.check.lightplane import check_light_plane
    from boresim.check.stripe import check_stripe
    from boresim.evaluate.truth import has_truth, open_truth

    ds = _open(Path(root))
    truth_set = open_truth(root) if has_truth(root) else None
    report = CheckReport(Path(root), has_truth=truth_set is not None)
    # what every command refuses (a damaged rig.json, two entries of one file, recorded
    # fields of the wrong type); the image files are checked per frame below
    report.problems = _dataset_problems(ds)
    if not ds.frames:
        report.problems.append(f"{ds.root / 'frames.json'}: the dataset has no frames")
    per_frame: dict[str, Callable[[files.Loaded, FrameCheck], None]] = {
        "checkerboard": check_checkerboard,
        "stripe": check_stripe,
        "light_plane": check_light_plane,
    }
    # Fringe frames are decoded a pose at a time (frames come in pose order), so only one
    # pose's pattern images are held at once.
    pose: list[tuple[FrameCheck, files.Loaded, tuple[Any, ...]]] = []

    def flush() -> None:
        guarded(lambda: check_fringe_sets(pose), [fc for fc, _, _ in pose])
        pose.clear()

    total = len(ds.frames)
    for n, frame in enumerate(ds.frames, start=1):
        if not isinstance(frame, Mapping):
            fc = FrameCheck(
                f"#{n}", "?", problems=[f"frames.json entry is not an object: {frame!r}"]
            )
            report.frames.append(fc)
            continue
        fc = FrameCheck(str(frame.get("id", f"#{n}")), str(frame.get("kind", "?")))
        report.frames.append(fc)
        loaded = files.load_frame(ds, truth_set, frame, fc)
        if loaded is not None:
            fn = per_frame.get(fc.kind)
            if fc.kind == "fringe" and truth_set is None:
                fc.note = fc.note or "no truth: files only"
            elif fc.kind == "fringe":
                key = set_key(loaded.frame, fc)
                if key is not None:
                    if pose and pose[-1][2][0] != key[0]:
                        flush()
                    pose.append((fc, loaded, key))
            elif fn is None or not loaded.truth:
                fc.note = fc.note or "files only"
            else:
                guarded(functools.partial(fn, loaded, fc), [fc])
        if progress:
            progress(n, total, fc.frame_id)
    if pose:
        flush()
    return report


def _open(root: Path) -> Dataset:
    """The dataset at ``root``. Where only frames.json's entries are malformed (an entry not
    an object, without id or file, a duplicate id), which :func:`~boresim.dataset.open_dataset`
    refuses, the dataset is opened with the entries as they are: the check names each bad
    entry as a problem of its frame and checks the others."""
    import json

    from boresim.dataset import DATASET_SCHEMA_VERSION, Dataset, DatasetError, open_dataset

    try:
        return open_dataset(root)
    except DatasetError as err:
        try:
            data = json.loads((root / "frames.json").read_text())
            header = json.loads((root / "dataset.json").read_text())
            rig = json.loads((root / "rig.json").read_text())
        except (OSError, ValueError):
            raise err from None
        frames = data.get("frames") if isinstance(data, dict) else data
        if not (
            isinstance(frames, list)
            and isinstance(header, dict)
            and isinstance(rig, dict)
            and header.get("schema_version") == DATASET_SCHEMA_VERSION
        ):
            raise
        return Dataset(root, header, rig, frames)


def _dataset_problems(ds: Dataset) -> list[str]:
    """``Dataset.problems`` of a dataset whose entries may be malformed (those are the
    frames' problems, reported per frame)."""
    if not all(isinstance(f, Mapping) and isinstance(f.get("id"), str) for f in ds.frames):
        return []
    ids = [f["id"] for f in ds.frames]
    if len(set(ids)) != len(ids):
        dup = sorted({i for i in ids if ids.count(i) > 1})
        return [f"{ds.root / 'frames.json'}: duplicate frame ids {dup[:5]}"]
    try:
        return ds.problems(files=False)
    except Exception as err:  # a problem the checks did not foresee: reported, not raised
        log.debug("dataset problems", exc_info=True)
        return [f"{ds.root}: could not be checked: {type(err).__name__}: {err}"]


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
