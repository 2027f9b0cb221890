"""The dataset on disk: the interface between ``render`` and ``calib`` (DESIGN.md §6).

::

    DATASET/
      dataset.json        schema_version, units, conventions, generator, resolved scene, seed
      camera.json         true camera: image_size, K, dist, pixel pitch, bit depth, noise model
      frames.json         one entry per image (id, file, kind, true poses, emitter state, ...)
      images/NNNNNN.png   16-bit PNG of digital numbers
      truth/NNNNNN.npz    float arrays of per-kind truth

Every file is written to a temporary name and renamed into place, so an interrupted run
never leaves a corrupt file, and a re-run can skip frames that are complete (image, truth
and entry all present). This module depends on numpy and OpenCV only: calibration reads real
camera images through the same reader.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from boresim.camera import CameraModel

DATASET_SCHEMA_VERSION = 1

CONVENTIONS = {
    "units": {"length": "mm", "angle": "rad", "image": "px"},
    "pixel_origin": "centre of the top-left pixel is (0, 0)",
    "camera_frame": "OpenCV: x right, y down, z forward",
    "transforms": "T_a_b maps points from frame b into frame a (4x4, row-major)",
    "camera_model": "OpenCV/Bouguet pinhole, K=[[fx,skew,cx],[0,fy,cy],[0,0,1]], "
    "dist=(k1,k2,p1,p2,k3)",
    "image_size": "(width, height)",
}


#: generator fields that must match for a dataset to be resumed (not the git SHA: code that
#: changed without changing the scene or the renderer may resume).
RESUME_GENERATOR_KEYS = ("variant", "mitsuba", "drjit")


class DatasetError(ValueError):
    """A dataset is missing, incomplete or not of this layout (the message says which)."""


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, Mapping):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    return obj


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder, then rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())  # a rename of an unsynced file can survive a crash empty
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_json(path: Path, obj: Any) -> None:
    atomic_write_bytes(path, (json.dumps(_jsonable(obj), indent=2) + "\n").encode())


def encode_png16(image: NDArray[Any]) -> bytes:
    """Encode a ``(H, W)`` uint16 image as 16-bit PNG bytes."""
    import cv2

    img = np.asarray(image)
    if img.dtype != np.uint16 or img.ndim != 2:
        raise ValueError(f"need a (H, W) uint16 image, got {img.dtype} {img.shape}")
    ok, buf = cv2.imencode(".png", img)
    if not ok:
        raise OSError("PNG encoding failed")
    return bytes(buf.tobytes())


def camera_json(model: CameraModel, sensor: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The camera.json content for a camera model and its sensor (noise model) settings."""
    sensor = dict(sensor or {})
    return {
        "image_size": list(model.image_size),
        "K": model.K.tolist(),
        "dist": model.dist.tolist(),
        "pixel_pitch_um": sensor.get("pixel_pitch_um"),
        "bit_depth": sensor.get("bit_depth", 16),
        "noise_model": {"kind": "emva1288", **sensor},
    }


def camera_from_json(d: Mapping[str, Any]) -> CameraModel:
    w, h = d["image_size"]
    return CameraModel((int(w), int(h)), np.asarray(d["K"], float), np.asarray(d["dist"], float))


@dataclass
class DatasetWriter:
    """Writes a dataset frame by frame; safe to interrupt and resume.

    ``frames.json`` is rewritten (atomically) after each frame, so the entries on disk are
    always those whose image and truth files are complete.
    """

    root: Path
    header: dict[str, Any]
    camera: dict[str, Any]
    frames: dict[str, dict[str, Any]] = field(default_factory=dict)

    @classmethod
    def create(
        cls, root: str | Path, header: Mapping[str, Any], camera: Mapping[str, Any]
    ) -> DatasetWriter:
        """Open ``root`` for writing. An existing dataset with the same header is resumed;
        one with a different header (another scene) is an error rather than a silent mix."""
        root = Path(root)
        header = {
            "schema_version": DATASET_SCHEMA_VERSION,
            "conventions": CONVENTIONS,
            **_jsonable(dict(header)),
        }
        w = cls(root, header, _jsonable(dict(camera)))
        if (root / "dataset.json").exists():
            old = json.loads((root / "dataset.json").read_text())
            if old.get("scene") != header.get("scene"):
                raise DatasetError(
                    f"{root} holds a dataset of another scene; choose a new output folder"
                )
            # Frames of one dataset come from one renderer: resuming with another variant
            # or Mitsuba/Dr.Jit version would mix images that are not bit-for-bit alike.
            for key in RESUME_GENERATOR_KEYS:
                was = (old.get("generator") or {}).get(key)
                now = (header.get("generator") or {}).get(key)
                if was is not None and now is not None and was != now:
                    raise DatasetError(
                        f"{root} was rendered with {key} {was!r}, this run has {now!r}; "
                        "choose a new output folder"
                    )
            w.frames = {f["id"]: f for f in _read_frames(root)}
        else:
            (root / "images").mkdir(parents=True, exist_ok=True)
            (root / "truth").mkdir(parents=True, exist_ok=True)
            atomic_write_json(root / "camera.json", w.camera)
            atomic_write_json(root / "frames.json", {"frames": []})
            atomic_write_json(root / "dataset.json", header)
        return w

    def has_frame(self, frame_id: str) -> bool:
        f = self.frames.get(frame_id)
        return bool(f and (self.root / f["file"]).exists() and (self.root / f["truth"]).exists())

    def write_frame(
        self,
        frame_id: str,
        image: NDArray[Any],
        truth: Mapping[str, NDArray[Any]],
        meta: Mapping[str, Any],
    ) -> None:
        """Write one frame: its image (uint16), its truth arrays and its frames.json entry."""
        import io

        old = self.frames.get(frame_id)
        name = Path(old["file"]).stem if old else f"{len(self.frames):06d}"
        img_rel, truth_rel = f"images/{name}.png", f"truth/{name}.npz"
        atomic_write_bytes(self.root / img_rel, encode_png16(image))
        buf = io.BytesIO()
        arrays: dict[str, Any] = {k: np.asarray(v) for k, v in truth.items()}
        np.savez_compressed(buf, **arrays)
        atomic_write_bytes(self.root / truth_rel, buf.getvalue())
        entry = {"id": frame_id, "file": img_rel, "truth": truth_rel, **_jsonable(dict(meta))}
        self.frames[frame_id] = entry
        atomic_write_json(self.root / "frames.json", {"frames": list(self.frames.values())})


def _read_frames(root: Path) -> list[dict[str, Any]]:
    data = json.loads((root / "frames.json").read_text())
    frames = data["frames"] if isinstance(data, dict) else data
    return list(frames)


@dataclass
class Dataset:
    """A dataset opened for reading (see :func:`open_dataset`)."""

    root: Path
    header: dict[str, Any]
    camera: dict[str, Any]
    frames: list[dict[str, Any]]

    def camera_model(self) -> CameraModel:
        """The true camera of a synthetic dataset (what calibrations are scored against)."""
        return camera_from_json(self.camera)

    def frame(self, frame_id: str) -> dict[str, Any]:
        for f in self.frames:
            if f["id"] == frame_id:
                return f
        raise DatasetError(f"{self.root}: no frame {frame_id!r}")

    def of_kind(self, kind: str) -> Iterator[dict[str, Any]]:
        return (f for f in self.frames if f.get("kind") == kind)

    def image(self, frame: Mapping[str, Any]) -> NDArray[Any]:
        """The frame's image as the sensor gave it: uint16 (or uint8) digital numbers."""
        import cv2

        path = self.root / frame["file"]
        img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if img is None:
            raise DatasetError(f"{path}: missing or not an image")
        if img.ndim == 3:
            img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        return np.asarray(img)

    def truth(self, frame: Mapping[str, Any]) -> dict[str, NDArray[Any]]:
        path = self.root / frame["truth"]
        if not path.exists():
            raise DatasetError(f"{path}: no truth for frame {frame['id']!r}")
        with np.load(path) as z:
            return {k: z[k] for k in z.files}

    @property
    def scene(self) -> dict[str, Any] | None:
        scene = self.header.get("scene")
        return dict(scene) if isinstance(scene, dict) else None


def open_dataset(root: str | Path) -> Dataset:
    """Open a dataset folder written by :class:`DatasetWriter` (or laid out by hand)."""
    root = Path(root)
    for name in ("dataset.json", "camera.json", "frames.json"):
        if not (root / name).exists():
            raise DatasetError(f"{root}: not a boresim dataset (no {name})")
    try:
        header = json.loads((root / "dataset.json").read_text())
        camera = json.loads((root / "camera.json").read_text())
        frames = _read_frames(root)
    except (json.JSONDecodeError, KeyError, TypeError) as err:
        raise DatasetError(f"{root}: unreadable dataset metadata ({err})") from None
    if header.get("schema_version") != DATASET_SCHEMA_VERSION:
        raise DatasetError(
            f"{root}: dataset schema_version {header.get('schema_version')!r}, this boresim "
            f"reads {DATASET_SCHEMA_VERSION}"
        )
    return Dataset(root, header, camera, frames)
