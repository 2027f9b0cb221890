"""The reader of a dataset's ``truth/`` folder: the only code that opens it.

Scoring (:mod:`boresim.evaluate`), the render check (:mod:`boresim.check`) and the
benchmarks import this module; calibration and measurement (:mod:`boresim.calib`) never do
(a test walks the import graph). ``truth/truth.json`` holds the as-built scene that was
rendered (``scene``), the true camera (``camera``) and per-frame true metadata
(``frames[id]``: true poses, planes, render settings, and ``arrays``, the frame's npz).
"""

from __future__ import annotations

import json
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from boresim.camera import CameraModel
from boresim.dataset import TRUTH_FILE, DatasetError, camera_from_json


class TruthError(DatasetError):
    """A dataset has no truth (a real rig's, or one whose ``truth/`` was deleted)."""


@dataclass
class Truth:
    """A dataset's truth (see the module docstring)."""

    root: Path
    scene: dict[str, Any]
    camera: dict[str, Any]
    frames: dict[str, dict[str, Any]]

    def camera_model(self) -> CameraModel:
        """The true (as-built) camera."""
        return camera_from_json(self.camera, f"{self.root / TRUTH_FILE}: camera")

    def frame(self, frame: str | Mapping[str, Any]) -> dict[str, Any]:
        """The true metadata of a frame (by id or frames.json entry)."""
        fid = frame if isinstance(frame, str) else str(frame["id"])
        try:
            return self.frames[fid]
        except KeyError:
            raise TruthError(f"{self.root}: no truth for frame {fid!r}") from None

    def arrays(self, frame: str | Mapping[str, Any]) -> dict[str, NDArray[Any]]:
        """The truth arrays of a frame (its npz)."""
        meta = self.frame(frame)
        path = self.root / str(meta.get("arrays", ""))
        if not path.is_file():
            raise TruthError(f"{path}: no truth arrays for frame {meta!r}")
        try:
            with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as z:  # no handle
                return {k: z[k] for k in z.files}  # left open when a damaged file fails
        except (OSError, EOFError, ValueError, KeyError, zipfile.BadZipFile) as err:
            raise TruthError(
                f"{path}: damaged truth arrays ({type(err).__name__}: {err})"
            ) from None

    @property
    def part(self) -> dict[str, Any] | None:
        p = self.scene.get("part")
        return dict(p) if isinstance(p, dict) else None


def has_truth(root: str | Path) -> bool:
    """True when ``root`` is a dataset with a ``truth/truth.json``."""
    return (Path(root) / TRUTH_FILE).is_file()


def open_truth(root: str | Path) -> Truth:
    """The truth of the dataset at ``root``; :class:`TruthError` when it has none."""
    root = Path(root)
    path = root / TRUTH_FILE
    if not path.is_file():
        raise TruthError(f"{root}: no truth (a real rig's dataset, or truth/ was deleted)")
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise TruthError(f"{path}: not valid JSON ({err})") from None
    if not isinstance(data, dict):
        raise TruthError(f"{path}: not a JSON object")
    return Truth(
        root,
        dict(data.get("scene") or {}),
        dict(data.get("camera") or {}),
        {str(k): dict(v) for k, v in (data.get("frames") or {}).items()},
    )
