"""Observations from a dataset folder (docs/chain.md) or from a folder of real images.

A dataset gives the board design of every checkerboard frame (``pattern``: inner corners
and the nominal square size) and the image size (rig.json); a folder of PNG/JPG images from
a real camera needs the board on the command line. Corners are always detected in the
images: the truth of a synthetic dataset is read by :mod:`boresim.evaluate` only.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from boresim.calib.camera import tolerances as tol
from boresim.calib.camera.circles import detect_target
from boresim.calib.camera.detect import CornerDetection, Detection, GuardedDetector
from boresim.calib.camera.observations import Observations
from boresim.calib.camera.targets import TargetSpec

Array = NDArray[np.float64]
log = logging.getLogger(__name__)

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp")


class InputError(ValueError):
    """The input cannot be calibrated from (missing folder, no board, mixed sizes, ...)."""


@dataclass
class FrameReport:
    """What happened to one image: corners found (how many, how well) or why not."""

    view_id: str
    file: str
    ok: bool
    reason: str = ""
    n_corners: int = 0
    detector: str = ""
    time_s: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """The result file's entry (no timing: a result is the same on every run)."""
        return {k: v for k, v in self.__dict__.items() if k != "time_s"}


@dataclass
class LoadedObservations:
    """Observations plus the per-frame report, and where they were read from: a dataset
    (its folder name) or a folder of images (its path)."""

    observations: Observations
    frames: list[FrameReport]
    dataset: str | None = None
    images: str | None = None
    imported: bool = False

    @property
    def real(self) -> bool:
        """Images of a real camera: a folder of images or a dataset ``boresim import`` made."""
        return self.images is not None or self.imported


def read_image(path: Path) -> NDArray[Any]:
    """One image file as a grey array of its own dtype (colour is converted to grey)."""
    import cv2

    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise InputError(f"{path}: not a readable image")
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY if img.shape[2] == 3 else cv2.COLOR_BGRA2GRAY)
    return np.asarray(img)


def _detect(image: NDArray[Any], target: TargetSpec, guard: GuardedDetector | None) -> Detection:
    """The target in one image, in the guard's worker when there is one."""
    return (
        guard(image, target, detect_target) if guard is not None else detect_target(image, target)
    )


def load_observations(
    path: str | Path,
    *,
    board: tuple[int, int] | None = None,
    square_mm: float | None = None,
    timeout_s: float | None = tol.DETECT_TIMEOUT_S,
    target: TargetSpec | None = None,
) -> LoadedObservations:
    """Observations of the target frames in ``path``, detected in the images.

    Parameters
    ----------
    path : a dataset folder (with ``dataset.json``) or a folder of images.
    board : (nx, ny) inner corners; overrides the dataset's ``pattern`` (required for a
        folder of images). square_mm : square side, mm (required with ``board`` for images).
    timeout_s : per-image guard of the detector (None runs it in-process, unguarded).
    target : the target of a folder of images (instead of ``board`` and ``square_mm``:
        a checkerboard or a circle grid); for a dataset only a checkerboard, which then
        overrides the dataset's pattern.

    Raises
    ------
    InputError
        Bad input: missing folder, not a dataset and no board given, no images.
    """
    root = Path(path)
    if not root.exists():
        raise InputError(f"{root}: no such file or folder")
    if target is not None and (board is not None or square_mm is not None):
        raise InputError("give the target or the board and square size, not both")
    if (root / "dataset.json").exists():
        if target is not None:
            if target.kind != "chessboard":
                raise InputError(
                    f"{root}: a dataset's frames are checkerboards; the target {target} is "
                    "for a folder of images"
                )
            board, square_mm = target.grid, target.spacing_mm
        return _from_dataset(root, board, square_mm, timeout_s)
    if target is None:
        if not board or not square_mm:
            raise InputError(
                f"{root}: not a dataset; give the target (--target SPEC, e.g. "
                "chessboard:9x6:25mm) or the board (--board NXxNY --square-mm S)"
            )
        target = TargetSpec.chessboard(board, square_mm)
    return _from_images(root, target, timeout_s)


def _frame_target(
    root: Path,
    frame: dict[str, Any],
    pattern: dict[str, Any],
    board: tuple[int, int] | None,
    square_mm: float | None,
) -> TargetSpec:
    """The target of one dataset frame: ``board``/``square_mm`` when given (a checkerboard),
    else the frame's ``pattern`` (``target`` spec, or inner corners and square size)."""
    from boresim.calib.camera.targets import TargetSpecError

    if board and square_mm:
        return TargetSpec.chessboard(board, square_mm)
    if "target" in pattern:
        try:
            return TargetSpec.parse(str(pattern["target"]))
        except TargetSpecError as err:
            raise InputError(f"{root}: frame {frame['id']!r}: {err}") from None
    inner = tuple(board) if board else tuple(pattern.get("inner_corners", ()))
    sq = square_mm if square_mm else pattern.get("square_mm")
    if len(inner) != 2 or not sq:
        raise InputError(
            f"{root}: frame {frame['id']!r} has no pattern; give --board and --square-mm"
        )
    return TargetSpec.chessboard((int(inner[0]), int(inner[1])), float(sq))


def _from_dataset(
    root: Path,
    board: tuple[int, int] | None,
    square_mm: float | None,
    timeout_s: float | None,
) -> LoadedObservations:
    from boresim.dataset import DatasetError, open_dataset

    try:
        ds = open_dataset(root, validate=True)
    except DatasetError as err:
        raise InputError(str(err)) from None
    frames = [f for f in ds.frames if f.get("kind") in ("checkerboard", "circle_grid")]
    if not frames:
        raise InputError(f"{root}: the dataset has no checkerboard or circle-grid frames")
    size = ds.rig_camera.get("image_size")
    objs: list[Array] = []
    imgs: list[Array] = []
    ids: list[str] = []
    reports: list[FrameReport] = []
    guard = GuardedDetector(timeout_s) if timeout_s else None
    try:
        for fr in frames:
            pat = fr.get("pattern") or {}
            target = _frame_target(root, fr, pat, board, square_mm)
            X = target.object_points()
            rep = FrameReport(str(fr["id"]), str(fr.get("file", "")), False)
            try:
                image = ds.image(fr)
            except DatasetError as err:
                raise InputError(str(err)) from None
            det = _detect(image, target, guard)
            rep.time_s = det.time_s
            if not isinstance(det, CornerDetection):
                rep.reason = det.reason
                reports.append(rep)
                log.info("frame %s: %s", fr["id"], det.reason)
                continue
            rep.ok, rep.n_corners, rep.detector = True, len(det.corners_px), det.detector
            objs.append(X)
            imgs.append(det.corners_px)
            ids.append(str(fr["id"]))
            reports.append(rep)
    finally:
        if guard is not None:
            guard.close()
    if not size:
        raise InputError(f"{root}: rig.json gives no camera image_size")
    obs = Observations(
        (int(size[0]), int(size[1])), objs, imgs, ids, {"dataset": root.name, "corners": "detect"}
    )
    imported = (ds.header.get("generator") or {}).get("name") == "boresim import"
    return LoadedObservations(obs, reports, dataset=root.name, imported=imported)


def check_image_files(files: list[Path]) -> None:
    """Every image decodes and all have one size, else an InputError listing every problem
    (``file: problem``) before any detection runs."""
    import cv2

    problems: list[str] = []
    size: tuple[int, int] | None = None
    for p in files:
        img = cv2.imread(str(p), cv2.IMREAD_UNCHANGED) if p.is_file() else None
        if img is None:
            problems.append(f"{p}: not a readable image (empty, truncated or not an image)")
            continue
        s = (int(img.shape[1]), int(img.shape[0]))
        if size is None:
            size = s
        elif s != size:
            problems.append(f"{p}: image is {s[0]}x{s[1]}, the first image is {size[0]}x{size[1]}")
    if problems:
        raise InputError(
            f"{len(problems)} problem(s) in the images\n  " + "\n  ".join(problems[:20])
        )


def _from_images(root: Path, target: TargetSpec, timeout_s: float | None) -> LoadedObservations:
    files = (
        sorted(p for p in root.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if root.is_dir()
        else [root]
    )
    if not files:
        raise InputError(f"{root}: no images ({', '.join(IMAGE_SUFFIXES)})")
    check_image_files(files)
    X = target.object_points()
    objs: list[Array] = []
    imgs: list[Array] = []
    ids: list[str] = []
    reports: list[FrameReport] = []
    size: tuple[int, int] | None = None
    guard = GuardedDetector(timeout_s) if timeout_s else None
    try:
        for p in files:
            img = read_image(p)
            s = (int(img.shape[1]), int(img.shape[0]))
            if size is None:
                size = s
            elif s != size:
                raise InputError(f"{p}: image size {s} differs from {size}")
            det = _detect(img, target, guard)
            rep = FrameReport(p.stem, p.name, bool(det), time_s=det.time_s)
            if isinstance(det, CornerDetection):
                objs.append(X)
                imgs.append(det.corners_px)
                ids.append(p.stem)
                rep.n_corners, rep.detector = len(det.corners_px), det.detector
            else:
                rep.reason = det.reason
            reports.append(rep)
    finally:
        if guard is not None:
            guard.close()
    assert size is not None
    info = {"images": str(root), "corners": "detect", "target": str(target)}
    obs = Observations(size, objs, imgs, ids, info)
    return LoadedObservations(obs, reports, images=str(root))
