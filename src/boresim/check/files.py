"""File checks of ``boresim check``: images decode with the camera's size and bit depth,
truth files load with the documented shapes, masked truth values are finite."""

from __future__ import annotations

import zipfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from boresim.dataset import Dataset
from boresim.evaluate.truth import Truth

if TYPE_CHECKING:
    from boresim.check.report import FrameCheck

#: Documented truth arrays per frame kind: name → shape, with letters for sizes that
#: must agree (H, W: the camera image) and ``*`` for any size.
TRUTH_SHAPES: dict[str, dict[str, tuple[str | int, ...]]] = {
    "checkerboard": {"corners_px": ("N", 2), "object_points_mm": ("N", 3), "visible": ("N",)},
    "stripe": {
        "stripe_px": ("S", "W", 2),
        "position_cam_mm": ("S", "W", 3),
        "depth_mm": ("S", "W"),
        "mask": ("H", "W"),
    },
    "light_plane": {
        "points_px": ("R", "P", 2),
        "object_points_mm": ("R", "P", 3),
        "crossing_px": ("R", 2),
        "mask": ("H", "W"),
    },
    "fringe": {"proj_uv": ("H", "W", 2), "mask": ("H", "W")},
}


@dataclass
class Loaded:
    """One frame as the checks see it."""

    frame: Mapping[str, Any]
    image: NDArray[np.float64]  # (H, W) DN
    truth: dict[str, NDArray[Any]]
    camera: Mapping[str, Any]
    bit_depth: int

    @property
    def noise_model(self) -> Mapping[str, Any]:
        return dict(self.camera.get("noise_model") or {})


def _inside(root: Path, rel: object) -> Path | None:
    if not isinstance(rel, str) or not rel:
        return None
    path = (root / rel).resolve()
    return path if path.is_relative_to(root.resolve()) else None


def read_image(path: Path) -> NDArray[Any] | None:
    import cv2

    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    return None if img is None else np.asarray(img)


def _read_truth(path: Path) -> dict[str, NDArray[Any]]:
    with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def _shape_problems(
    kind: str, truth: Mapping[str, NDArray[Any]], size: tuple[int, int]
) -> list[str]:
    spec = TRUTH_SHAPES.get(kind)
    if spec is None:
        return []
    dims: dict[str, int] = {"W": size[0], "H": size[1]}
    out = []
    for name, shape in spec.items():
        a = truth.get(name)
        if a is None:
            out.append(f"truth has no {name!r}")
            continue
        if a.ndim != len(shape):
            out.append(f"truth {name!r} has shape {a.shape}, documented {shape}")
            continue
        for n, want in zip(a.shape, shape, strict=True):
            ok = n == want if isinstance(want, int) else dims.setdefault(want, n) == n
            if not ok:
                out.append(f"truth {name!r} has shape {a.shape}, documented {shape} ({dims})")
                break
    return out


def _finite_problems(kind: str, t: Mapping[str, NDArray[Any]]) -> list[str]:
    """Values the truth marks valid must be finite."""
    out = []
    if kind == "checkerboard":
        bad = t["visible"].astype(bool) & ~np.isfinite(t["corners_px"]).all(-1)
        if bad.any():
            out.append(f"{int(bad.sum())} visible truth corners are not finite")
    elif kind == "stripe":
        lit = np.isfinite(t["stripe_px"][..., 1])
        bad = lit & ~np.isfinite(t["position_cam_mm"]).all(-1)
        if bad.any():
            out.append(f"{int(bad.sum())} stripe truth points have no finite 3D position")
    elif kind == "light_plane":
        if not np.isfinite(t["points_px"]).all():
            out.append("step-target truth points are not finite")
    elif kind == "fringe":
        bad = t["mask"].astype(bool) & ~np.isfinite(t["proj_uv"]).all(-1)
        if bad.any():
            out.append(f"{int(bad.sum())} masked pixels have no finite projector coordinate")
    return out


def load_frame(
    ds: Dataset, truth_set: Truth | None, frame: Mapping[str, Any], fc: FrameCheck
) -> Loaded | None:
    """Run the file checks of one frame; its image and truth, or None (problems noted).
    ``frame`` of the returned :class:`Loaded` is the frames.json entry merged with the
    frame's true metadata (when the dataset has truth)."""
    camera = truth_set.camera if truth_set is not None else ds.rig_camera
    w_, h_ = (int(v) for v in camera.get("image_size", (0, 0)))
    size = (w_, h_)
    bit_depth = int(camera.get("bit_depth") or 16)
    true_meta: dict[str, Any] = {}
    if truth_set is not None:
        true_meta = truth_set.frames.get(str(frame.get("id")), {})
        if not true_meta:
            fc.problems.append("no entry in truth/truth.json")
            return None
    frame = {**frame, **true_meta}
    img_path = _inside(ds.root, frame.get("file"))
    if img_path is None:
        fc.problems.append(f"image path {frame.get('file')!r} is not a file inside the dataset")
        return None
    img = read_image(img_path) if img_path.exists() else None
    if img is None:
        fc.problems.append(f"{frame.get('file')}: missing or does not decode")
        return None
    if img.ndim != 2:
        fc.problems.append(f"{frame.get('file')}: {img.ndim}-D image, the camera is monochrome")
        return None
    if (img.shape[1], img.shape[0]) != size:
        fc.problems.append(
            f"{frame.get('file')}: {img.shape[1]}x{img.shape[0]}, the camera is {size[0]}x{size[1]}"
        )
        return None
    top = int(img.max())
    if top > 2**bit_depth - 1:
        fc.problems.append(f"{frame.get('file')}: value {top} above the {bit_depth}-bit range")
    if img.dtype == np.uint8 and bit_depth > 8:
        fc.problems.append(f"{frame.get('file')}: 8-bit image, the camera gives {bit_depth} bits")
    read_noise = float((camera.get("noise_model") or {}).get("read_noise_e") or 0.0)
    if read_noise > 0 and top == int(img.min()):
        fc.problems.append(
            f"{frame.get('file')}: constant image (every pixel {top}); a sensor with read "
            "noise never gives one"
        )
    truth: dict[str, NDArray[Any]] = {}
    ref = frame.get("arrays")
    if frame.get("kind") == "fringe" and frame.get("truth_frame") not in (None, frame.get("id")):
        ref = None  # pattern frames share the first frame's truth (checked with it)
    if ref is not None:
        t_path = _inside(ds.root, ref)
        if t_path is None or not t_path.exists():
            fc.problems.append(f"truth file {ref!r} is missing")
            return None
        try:
            truth = _read_truth(t_path)
        except (OSError, ValueError, zipfile.BadZipFile) as err:
            fc.problems.append(f"{ref}: does not load ({err})")
            return None
        kind = str(frame.get("kind"))
        fc.problems += _shape_problems(kind, truth, size)
        if not fc.problems:
            fc.problems += _finite_problems(kind, truth)
    elif frame.get("kind") != "fringe":
        fc.note = "no truth: files only"

    if fc.problems:
        return None
    return Loaded(frame, img.astype(np.float64), truth, camera, bit_depth)
