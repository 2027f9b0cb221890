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
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from boresim.check.report import (
    CheckReport,
    Figure,
    FigureStats,
    FrameCheck,
    Progress,
    figure_names,
    guarded,
)

__all__ = [
    "CheckReport",
    "Figure",
    "FigureStats",
    "FrameCheck",
    "Progress",
    "check_dataset",
    "figure_names",
    "guarded",
]

if TYPE_CHECKING:
    from boresim.dataset import Dataset

log = logging.getLogger(__name__)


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
