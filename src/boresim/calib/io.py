"""Observations from a dataset folder (DESIGN.md §6) or from a folder of real images.

A dataset gives the board of every checkerboard frame (``pattern``) and, being synthetic,
its truth (``corners_px``, ``object_points_mm``, the true camera and poses); a folder of
PNG/JPG images from a real camera needs the board on the command line. Corners are
detected in the images (default) or, for dataset checks, taken from the truth.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from boresim.calib import tolerances as tol
from boresim.calib.detect import GuardedDetector, detect_corners
from boresim.calib.observations import Observations, board_points
from boresim.camera import CameraModel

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
    truth_rms_px: float | None = None  # detected vs true corners (synthetic datasets)


@dataclass
class LoadedObservations:
    """Observations plus the per-frame report and, for synthetic datasets, the truth."""

    observations: Observations
    frames: list[FrameReport]
    truth_camera: CameraModel | None = None
    truth_poses: list[Array] | None = None
    info: dict[str, Any] = field(default_factory=dict)


def _read_image(path: Path) -> NDArray[Any]:
    import cv2

    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise InputError(f"{path}: not a readable image")
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY if img.shape[2] == 3 else cv2.COLOR_BGRA2GRAY)
    return np.asarray(img)


def _detect(image: NDArray[Any], inner: tuple[int, int], guard: GuardedDetector | None) -> Any:
    return guard(image, inner) if guard is not None else detect_corners(image, inner)


def load_observations(
    path: str | Path,
    *,
    board: tuple[int, int] | None = None,
    square_mm: float | None = None,
    corners: str = "detect",
    timeout_s: float | None = tol.DETECT_TIMEOUT_S,
) -> LoadedObservations:
    """Observations of the checkerboard frames in ``path``.

    Parameters
    ----------
    path : a dataset folder (with ``dataset.json``) or a folder of images.
    board : (nx, ny) inner corners; overrides the dataset's ``pattern`` (required for a
        folder of images). square_mm : square side, mm (required with ``board`` for images).
    corners : "detect" (find them in the images) or "truth" (the dataset's corners_px).
    timeout_s : per-image guard of the detector (None runs it in-process, unguarded).

    Raises
    ------
    InputError
        Bad input: missing folder, not a dataset and no board given, no images.
    """
    root = Path(path)
    if not root.exists():
        raise InputError(f"{root}: no such file or folder")
    if corners not in ("detect", "truth"):
        raise InputError(f"corners must be 'detect' or 'truth', not {corners!r}")
    if (root / "dataset.json").exists():
        return _from_dataset(root, board, square_mm, corners, timeout_s)
    if corners == "truth":
        raise InputError(f"{root}: not a dataset, so there is no truth to take corners from")
    return _from_images(root, board, square_mm, timeout_s)


def _from_dataset(
    root: Path,
    board: tuple[int, int] | None,
    square_mm: float | None,
    corners: str,
    timeout_s: float | None,
) -> LoadedObservations:
    from boresim.dataset import DatasetError, open_dataset

    try:
        ds = open_dataset(root)
    except DatasetError as err:
        raise InputError(str(err)) from None
    frames = [f for f in ds.frames if f.get("kind") == "checkerboard"]
    if not frames:
        raise InputError(f"{root}: the dataset has no checkerboard frames")
    truth_camera = ds.camera_model()
    objs: list[Array] = []
    imgs: list[Array] = []
    ids: list[str] = []
    poses: list[Array] = []
    reports: list[FrameReport] = []
    guard = GuardedDetector(timeout_s) if (timeout_s and corners == "detect") else None
    try:
        for fr in frames:
            pat = fr.get("pattern", {})
            inner = tuple(board) if board else tuple(pat.get("inner_corners", ()))
            sq = square_mm if square_mm else pat.get("square_mm")
            if len(inner) != 2 or not sq:
                raise InputError(
                    f"{root}: frame {fr['id']!r} has no pattern; give --board and --square-mm"
                )
            nx, ny = int(inner[0]), int(inner[1])
            truth: dict[str, Any] = {}
            try:
                truth = ds.truth(fr)
            except DatasetError:
                truth = {}
            X = np.asarray(
                truth.get("object_points_mm", board_points((nx, ny), float(sq))), dtype=np.float64
            )
            if board or len(X) != nx * ny:
                X = board_points((nx, ny), float(sq))
            q_true = truth.get("corners_px")
            rep = FrameReport(str(fr["id"]), str(fr.get("file", "")), False)
            if corners == "truth":
                if q_true is None:
                    rep.reason = "no corners_px in truth"
                    reports.append(rep)
                    continue
                vis = np.asarray(truth.get("visible", np.ones(len(q_true), bool)), bool)
                q = np.asarray(q_true, dtype=np.float64)[vis]
                Xv = X[vis]
                rep.ok, rep.n_corners, rep.detector = True, int(vis.sum()), "truth"
            else:
                det = _detect(ds.image(fr), (nx, ny), guard)
                rep.time_s = det.time_s
                if not det:
                    rep.reason = det.reason
                    reports.append(rep)
                    log.info("frame %s: %s", fr["id"], det.reason)
                    continue
                q, Xv = det.corners_px, X
                if q_true is not None and len(q_true) == len(q) and np.all(np.isfinite(q_true)):
                    qt = np.asarray(q_true, dtype=np.float64)
                    if det.orientation_ambiguous and np.linalg.norm(q[::-1] - qt) < np.linalg.norm(
                        q - qt
                    ):
                        q = q[::-1].copy()  # symmetric board: take the truth's orientation
                    rep.truth_rms_px = float(np.sqrt(np.mean(np.sum((q - qt) ** 2, axis=1))))
                rep.ok, rep.n_corners, rep.detector = True, len(q), det.detector
            objs.append(Xv)
            imgs.append(q)
            ids.append(str(fr["id"]))
            if "T_cam_target" in fr:
                poses.append(np.asarray(fr["T_cam_target"], dtype=np.float64))
            reports.append(rep)
    finally:
        if guard is not None:
            guard.close()
    obs = Observations(
        truth_camera.image_size,
        objs,
        imgs,
        ids,
        {"dataset": str(root), "corners": corners},
    )
    return LoadedObservations(
        obs,
        reports,
        truth_camera,
        poses if len(poses) == len(ids) else None,
        {"dataset": str(root)},
    )


def _from_images(
    root: Path, board: tuple[int, int] | None, square_mm: float | None, timeout_s: float | None
) -> LoadedObservations:
    if not board or not square_mm:
        raise InputError(f"{root}: not a dataset; give the board (--board NXxNY --square-mm S)")
    files = (
        sorted(p for p in root.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if root.is_dir()
        else [root]
    )
    if not files:
        raise InputError(f"{root}: no images ({', '.join(IMAGE_SUFFIXES)})")
    X = board_points(board, float(square_mm))
    objs: list[Array] = []
    imgs: list[Array] = []
    ids: list[str] = []
    reports: list[FrameReport] = []
    size: tuple[int, int] | None = None
    guard = GuardedDetector(timeout_s) if timeout_s else None
    try:
        for p in files:
            img = _read_image(p)
            s = (int(img.shape[1]), int(img.shape[0]))
            if size is None:
                size = s
            elif s != size:
                raise InputError(f"{p}: image size {s} differs from {size}")
            det = _detect(img, board, guard)
            rep = FrameReport(p.stem, p.name, bool(det), time_s=det.time_s)
            if det:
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
    obs = Observations(size, objs, imgs, ids, {"images": str(root), "corners": "detect"})
    return LoadedObservations(obs, reports, info={"images": str(root)})
