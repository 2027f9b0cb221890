"""The dataset on disk: what a rig records, with the truth walled off in ``truth/``.

::

    DATASET/
      dataset.json        schema_version, conventions, generator (no scene values)
      rig.json            the nominal rig: what a user knows from drawings and datasheets
      frames.json         one entry per image: id, file, kind, exposure, station (commanded
                          stage position), pattern (design and phase shift), pose index
      images/NNNNNN.png   16-bit PNG of digital numbers
      truth/truth.json    the as-built scene, the true camera, per-frame true metadata
      truth/NNNNNN.npz    float arrays of per-kind truth

Calibration and measurement read the first four only (:class:`Dataset`); the truth is read
by :mod:`boresim.evaluate.truth`, which only scoring code imports. A dataset whose
``truth/`` folder is deleted is a complete dataset of a real rig.

Every file is written to a temporary name and renamed into place, so an interrupted run
never leaves a corrupt file, and a re-run can skip frames that are complete (image, truth
and entry all present). Reading depends on numpy and OpenCV (calibration reads real camera
images through the same reader); :meth:`Dataset.validate` also checks rig.json's drawn
blocks with the scene's models (:func:`boresim.rig.rig_problems`).
"""

from __future__ import annotations

import json
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from boresim.atomic import atomic_write_bytes, atomic_write_json, jsonable
from boresim.camera import CameraModel
from boresim.errors import DatasetError
from boresim.lock import folder_lock as folder_lock  # the lock's import path before it moved
from boresim.lock import lock_folder, unlock_folder

DATASET_SCHEMA_VERSION = 2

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

TRUTH_DIR = "truth"
TRUTH_FILE = "truth/truth.json"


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


def camera_from_json(d: Mapping[str, Any], where: str = "camera") -> CameraModel:
    """A camera model from a camera block; ``where`` names the block in the error."""
    try:
        w, h = d["image_size"]
        K = np.asarray(d["K"], float)
        dist = np.asarray(d.get("dist", [0.0] * 5), float)
    except (KeyError, TypeError, ValueError) as err:
        raise DatasetError(f"{where}: not a camera (image_size, K, dist): {err}") from None
    if K.shape != (3, 3) or not np.all(np.isfinite(K)) or not np.all(np.isfinite(dist)):
        raise DatasetError(f"{where}: K must be a finite 3x3 matrix and dist finite")
    return CameraModel((int(w), int(h)), K, dist)


@dataclass
class DatasetWriter:
    """Writes a dataset frame by frame; safe to interrupt and resume.

    ``frames.json`` and ``truth/truth.json`` are rewritten (atomically) after each frame, so
    the entries on disk are always those whose image and truth files are complete.
    ``header`` goes to dataset.json, ``rig`` to rig.json (nominal values only), ``truth`` to
    truth.json (``scene``: the as-built scene that was rendered, ``camera``: its camera
    block); a resumed dataset must have the same truth ``scene``.
    """

    root: Path
    header: dict[str, Any]
    rig: dict[str, Any]
    truth: dict[str, Any]
    frames: dict[str, dict[str, Any]] = field(default_factory=dict)
    truth_frames: dict[str, dict[str, Any]] = field(default_factory=dict)
    _lock_fd: int | None = field(default=None, repr=False)

    @classmethod
    def create(
        cls,
        root: str | Path,
        header: Mapping[str, Any],
        rig: Mapping[str, Any],
        truth: Mapping[str, Any],
    ) -> DatasetWriter:
        """Open ``root`` for writing, holding its lock (``root/.lock``) until :meth:`close`.

        An existing dataset of the same scene is resumed; one of another scene is an error
        rather than a silent mix, unless it has no frame yet (the skeleton a failed run
        leaves), which is started afresh. A second run on a folder another one is writing
        is refused with the holder's pid.
        """
        root = Path(root)
        header = {
            "schema_version": DATASET_SCHEMA_VERSION,
            "conventions": CONVENTIONS,
            **jsonable(dict(header)),
        }
        w = cls(root, header, jsonable(dict(rig)), jsonable(dict(truth)))
        w._lock()
        try:
            w._open_or_start()
        except BaseException:
            w.close()
            raise
        return w

    def _lock(self) -> None:
        self._lock_fd = lock_folder(self.root)

    def close(self) -> None:
        """Release the folder's lock (the files stay)."""
        if self._lock_fd is not None:
            unlock_folder(self.root)
            self._lock_fd = None

    def __enter__(self) -> DatasetWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _open_or_start(self) -> None:
        root, w, header = self.root, self, self.header
        if (root / "dataset.json").exists() and not _is_skeleton(root):
            old = _read_json(root / "dataset.json")
            if old.get("schema_version") != DATASET_SCHEMA_VERSION:
                raise DatasetError(
                    f"{root} holds a dataset of schema {old.get('schema_version')!r}; "
                    "choose a new output folder"
                )
            old_truth = _read_json(root / TRUTH_FILE) if (root / TRUTH_FILE).exists() else {}
            if old_truth.get("scene") != w.truth.get("scene"):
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
            w.truth_frames = dict(old_truth.get("frames") or {})
        else:
            (root / "images").mkdir(parents=True, exist_ok=True)
            (root / TRUTH_DIR).mkdir(parents=True, exist_ok=True)
            atomic_write_json(root / "rig.json", w.rig)
            atomic_write_json(root / "frames.json", {"frames": []})
            w._write_truth()
            atomic_write_json(root / "dataset.json", header)

    def _write_truth(self) -> None:
        atomic_write_json(self.root / TRUTH_FILE, {**self.truth, "frames": self.truth_frames})

    def has_frame(self, frame_id: str) -> bool:
        f, t = self.frames.get(frame_id), self.truth_frames.get(frame_id)
        return bool(
            f
            and t
            and (self.root / f["file"]).exists()
            and (self.root / str(t.get("arrays", ""))).is_file()
        )

    def write_frame(
        self,
        frame_id: str,
        image: NDArray[Any],
        truth: Mapping[str, NDArray[Any]],
        meta: Mapping[str, Any],
        truth_meta: Mapping[str, Any] | None = None,
    ) -> None:
        """Write one frame: its image (uint16), its frames.json entry ``meta`` (what the rig
        records), its truth arrays and true metadata (into ``truth/``)."""
        import io

        old = self.frames.get(frame_id)
        name = Path(old["file"]).stem if old else f"{len(self.frames):06d}"
        img_rel, truth_rel = f"images/{name}.png", f"{TRUTH_DIR}/{name}.npz"
        atomic_write_bytes(self.root / img_rel, encode_png16(image))
        buf = io.BytesIO()
        arrays: dict[str, Any] = {k: np.asarray(v) for k, v in truth.items()}
        np.savez_compressed(buf, **arrays)
        atomic_write_bytes(self.root / truth_rel, buf.getvalue())
        self.truth_frames[frame_id] = {"arrays": truth_rel, **jsonable(dict(truth_meta or {}))}
        self._write_truth()
        self.frames[frame_id] = {"id": frame_id, "file": img_rel, **jsonable(dict(meta))}
        atomic_write_json(self.root / "frames.json", {"frames": list(self.frames.values())})


def _is_skeleton(root: Path) -> bool:
    """A dataset folder a failed run left with no frame and no image: safe to start over."""
    try:
        frames = json.loads((root / "frames.json").read_text()).get("frames")
    except (OSError, ValueError, AttributeError):
        return False
    images = root / "images"
    return frames == [] and not (images.is_dir() and any(images.iterdir()))


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise DatasetError(f"{path}: not valid JSON ({err})") from None
    except OSError as err:
        raise DatasetError(f"{path}: {err.strerror or err}") from None


def _read_frames(root: Path) -> list[dict[str, Any]]:
    data = _read_json(root / "frames.json")
    frames = data.get("frames") if isinstance(data, dict) else data
    if not isinstance(frames, list) or not all(
        isinstance(f, dict) and isinstance(f.get("id"), str) and isinstance(f.get("file"), str)
        for f in frames
    ):
        raise DatasetError(
            f"{root / 'frames.json'}: 'frames' must be a list of entries with 'id' and 'file'"
        )
    ids = [f["id"] for f in frames]
    if len(set(ids)) != len(ids):
        dup = sorted({i for i in ids if ids.count(i) > 1})
        raise DatasetError(f"{root / 'frames.json'}: duplicate frame ids {dup[:5]}")
    return list(frames)


@dataclass
class Dataset:
    """A dataset opened for reading (see :func:`open_dataset`): images, frames.json and the
    nominal rig. It has no access to ``truth/``."""

    root: Path
    header: dict[str, Any]
    rig: dict[str, Any]
    frames: list[dict[str, Any]]

    @property
    def rig_camera(self) -> dict[str, Any]:
        """The nominal camera block of rig.json (``{}`` when the rig does not say)."""
        cam = self.rig.get("camera")
        return dict(cam) if isinstance(cam, dict) else {}

    @property
    def noise_model(self) -> dict[str, Any]:
        """The sensor's datasheet noise model (EMVA 1288 fields), ``{}`` when unknown."""
        nm = self.rig_camera.get("noise_model")
        return dict(nm) if isinstance(nm, dict) else {}

    def nominal_camera(self) -> CameraModel:
        """The camera as designed (datasheet focal length over pixel pitch, principal point
        at the image centre, no distortion): a starting point, not a calibration."""
        return camera_from_json(self.rig_camera, f"{self.root / 'rig.json'}: camera")

    def rig_section(self, name: str) -> dict[str, Any]:
        """A nominal block of rig.json (``part``, ``probe``, ``laser``, ``target``,
        ``projector``, ``trajectory``), ``{}`` when absent."""
        v = self.rig.get(name)
        return dict(v) if isinstance(v, dict) else {}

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

        path = self.root / str(frame["file"])
        if not path.resolve().is_relative_to(self.root.resolve()):
            raise DatasetError(
                f"{self.root / 'frames.json'}: frame {frame['id']!r} names a file outside the "
                f"dataset ({frame['file']!r})"
            )
        img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED) if path.is_file() else None
        if img is None:
            raise DatasetError(f"{path}: missing or not an image (frame {frame['id']!r})")
        if img.ndim == 3:
            img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        size = self.rig_camera.get("image_size")
        if size and (img.shape[1], img.shape[0]) != (int(size[0]), int(size[1])):
            raise DatasetError(
                f"{path}: image is {img.shape[1]}x{img.shape[0]}, the rig's camera is "
                f"{int(size[0])}x{int(size[1])} (frame {frame['id']!r})"
            )
        return np.asarray(img)

    def problems(self, files: bool = True) -> list[str]:
        """Every problem of the dataset's files, as ``file: problem`` lines (empty: none).

        Checked before any work, so a damaged dataset is refused with all its problems at
        once instead of failing at the first: the rig's camera block (image size, bit
        depth, K and dist finite where given); each frames.json entry's recorded fields
        (kind, exposure, pose index, commanded stage) and that no two entries name one
        file; each image inside the dataset, present, decoding (a colour file is read as
        grey, as :meth:`image` does), of the camera's size and within its bit depth
        (``files=False``: the files are left out).
        """
        from boresim.rig import rig_problems

        rig_file = self.root / "rig.json"
        out = [f"{rig_file}: {p}" for p in camera_block_problems(self.rig_camera)]
        out += [f"{rig_file}: {p}" for p in rig_problems(self.rig)]
        size = _size_of(self.rig_camera)
        bit_depth = self.rig_camera.get("bit_depth")
        bits = bit_depth if isinstance(bit_depth, int) and 8 <= bit_depth <= 16 else None
        frames_file = self.root / "frames.json"
        seen: dict[str, str] = {}
        for f in self.frames:
            fid = f["id"]
            out += [f"{frames_file}: frame {fid!r}: {p}" for p in entry_problems(f)]
            path = self.root / f["file"]
            if files and not path.resolve().is_relative_to(self.root.resolve()):
                out.append(
                    f"{frames_file}: frame {fid!r} names a file outside the dataset ({f['file']!r})"
                )
                continue
            key = str(path.resolve())
            if key in seen:
                out.append(
                    f"{frames_file}: frames {seen[key]!r} and {fid!r} name one file "
                    f"({f['file']!r}): one view counted twice"
                )
                continue
            seen[key] = fid
            if files:
                out += [f"{path}: {p}" for p in image_file_problems(path, size, bits)]
        return out

    def validate(self) -> Dataset:
        """Raise :class:`DatasetError` listing every :meth:`problems` line; else self."""
        problems = self.problems()
        if problems:
            shown = problems[:20]
            more = f"\n  ... and {len(problems) - 20} more" if len(problems) > 20 else ""
            raise DatasetError(
                f"{self.root}: {len(problems)} problem(s) in the dataset\n  "
                + "\n  ".join(shown)
                + more
            )
        return self


def _size_of(camera: Mapping[str, Any]) -> tuple[int, int] | None:
    size = camera.get("image_size")
    if (
        isinstance(size, list | tuple)
        and len(size) == 2
        and all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in size)
    ):
        return int(size[0]), int(size[1])
    return None


def _finite_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and bool(np.isfinite(v))


def camera_block_problems(camera: Mapping[str, Any]) -> list[str]:
    """Problems of a camera block (rig.json's ``camera``): size, bit depth, K, dist."""
    if not camera:
        return ["no camera block"]
    out = []
    if _size_of(camera) is None:
        out.append(
            f"camera.image_size must be [width, height] in pixels, not {camera.get('image_size')!r}"
        )
    bd = camera.get("bit_depth")
    if bd is not None and not (isinstance(bd, int) and not isinstance(bd, bool) and 8 <= bd <= 16):
        out.append(f"camera.bit_depth must be an integer 8..16, not {bd!r}")
    if "K" in camera:
        K = camera["K"]
        ok = (
            isinstance(K, list)
            and len(K) == 3
            and all(isinstance(r, list) and len(r) == 3 and all(map(_finite_number, r)) for r in K)
        )
        if not ok:
            out.append("camera.K must be a 3x3 matrix of finite numbers")
        elif not (K[0][0] > 0 and K[1][1] > 0):
            out.append(f"camera.K: focal lengths must be positive (fx {K[0][0]}, fy {K[1][1]})")
    if "dist" in camera:
        d = camera["dist"]
        if not (
            isinstance(d, list) and len(d) in (4, 5, 8, 12, 14) and all(map(_finite_number, d))
        ):
            out.append("camera.dist must be 4, 5, 8, 12 or 14 finite coefficients")
    return out


def entry_problems(frame: Mapping[str, Any]) -> list[str]:
    """Problems of the recorded fields of one frames.json entry."""
    out = []
    kind = frame.get("kind")
    if not isinstance(kind, str) or not kind:
        out.append(f"kind must be a frame kind (checkerboard, stripe, ...), not {kind!r}")
    if "exposure_s" in frame:
        e = frame["exposure_s"]
        if not (_finite_number(e) and e > 0):
            out.append(f"exposure_s must be a positive number of seconds, not {e!r}")
    for k in ("pose_index", "set_index", "station", "level_index", "repeat"):
        if k in frame:
            v = frame[k]
            if not (isinstance(v, int) and not isinstance(v, bool) and v >= 0):
                out.append(f"{k} must be a non-negative integer, not {v!r}")
    if "stage" in frame:
        st = frame["stage"]
        if not (
            isinstance(st, dict) and all(_finite_number(st.get(k)) for k in ("z_mm", "roll_deg"))
        ):
            out.append(f"stage must hold finite z_mm and roll_deg, not {st!r}")
    if "pattern" in frame and not isinstance(frame["pattern"], dict):
        out.append(f"pattern must be an object, not {frame['pattern']!r}")
    return out


def image_file_problems(
    path: Path, size: tuple[int, int] | None, bit_depth: int | None
) -> list[str]:
    """Problems of one image file: present, decodes, monochrome, of ``size`` (width,
    height) and within ``bit_depth`` (8-bit images for a deeper camera are a problem too)."""
    import cv2

    if not path.is_file():
        return ["missing" if not path.exists() else "not a file"]
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        return ["does not decode as an image (empty, truncated or not an image)"]
    out = []
    if img.ndim == 3:
        # a colour file of a grey camera is read as grey, as Dataset.image() does
        img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY if img.shape[2] == 3 else cv2.COLOR_BGRA2GRAY)
    if size is not None and (img.shape[1], img.shape[0]) != size:
        out.append(
            f"image is {img.shape[1]}x{img.shape[0]}, the rig's camera is {size[0]}x{size[1]}"
        )
    if img.dtype not in (np.uint8, np.uint16):
        out.append(f"pixel type {img.dtype}: a camera image is 8- or 16-bit integers")
    elif bit_depth is not None:
        if img.dtype == np.uint8 and bit_depth > 8:
            out.append(f"8-bit image, the rig's camera gives {bit_depth}-bit values")
        top = int(img.max())
        if top > 2**bit_depth - 1:
            out.append(f"value {top} above the camera's {bit_depth}-bit range")
    return out


def open_dataset(root: str | Path, validate: bool = False) -> Dataset:
    """Open a dataset folder written by :class:`DatasetWriter` (or laid out by hand).
    ``validate``: check every file first (:meth:`Dataset.validate`), as the commands do."""
    root = Path(root)
    for name in ("dataset.json", "rig.json", "frames.json"):
        if not (root / name).exists():
            if name == "rig.json" and (root / "camera.json").exists():
                raise DatasetError(
                    f"{root}: a schema-1 dataset (camera.json, the truth beside the images); "
                    "this boresim reads schema 2: render it again with `boresim render`"
                )
            raise DatasetError(f"{root}: not a boresim dataset (no {name})")
    header = _read_json(root / "dataset.json")
    rig = _read_json(root / "rig.json")
    if not isinstance(header, dict) or not isinstance(rig, dict):
        raise DatasetError(f"{root}: dataset.json and rig.json must hold JSON objects")
    if header.get("schema_version") != DATASET_SCHEMA_VERSION:
        raise DatasetError(
            f"{root}: dataset schema_version {header.get('schema_version')!r}, this boresim "
            f"reads {DATASET_SCHEMA_VERSION}"
        )
    ds = Dataset(root, header, rig, _read_frames(root))
    return ds.validate() if validate else ds
