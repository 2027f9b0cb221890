"""``boresim import``: a real camera's images into an observation-only dataset.

The dataset has the layout a rendered one has (docs/chain.md) and no ``truth/``: images
(grey, their bit depth kept: 8-bit as 8, 16-bit files at the depth their largest value
needs), ``frames.json`` (one frame per image, its target in ``pattern``), ``rig.json`` (the
nominal rig: the image size and bit depth only, or a focal length when given) and
``dataset.json``. Every input is checked before anything is written, and the dataset is
written in a temporary sibling folder moved into place when complete: a failed import leaves
nothing. ``calibrate camera DATASET`` then reads the target from the frames.
"""

from __future__ import annotations

import math
import os
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from boresim.atomic import atomic_write_json
from boresim.calib.camera.io import IMAGE_SUFFIXES, InputError, check_image_files, read_image
from boresim.calib.camera.targets import TargetSpec
from boresim.dataset import CONVENTIONS, DATASET_SCHEMA_VERSION

#: frames.json kind of each target kind.
FRAME_KINDS = {
    "chessboard": "checkerboard",
    "circles": "circle_grid",
    "asym-circles": "circle_grid",
}


@dataclass(frozen=True)
class ImportOptions:
    """What to import: image files or folders of them, the target they show, the output
    dataset folder (must not exist, or be empty), and optionally the nominal focal length."""

    images: tuple[Path, ...]
    target: TargetSpec
    output: Path
    focal_px: float | None = None
    name: str = ""


@dataclass(frozen=True)
class ImportReport:
    """The dataset written: where, how many frames, the image size and bit depth."""

    root: Path
    n_frames: int
    image_size: tuple[int, int]
    bit_depth: int
    sources: tuple[str, ...]


def _files(inputs: tuple[Path, ...]) -> list[Path]:
    out: list[Path] = []
    for p in inputs:
        if p.is_dir():
            found = sorted(q for q in p.iterdir() if q.suffix.lower() in IMAGE_SUFFIXES)
            if not found:
                raise InputError(f"{p}: no images ({', '.join(IMAGE_SUFFIXES)})")
            out += found
        elif p.is_file():
            out.append(p)
        else:
            raise InputError(f"{p}: no such file or folder")
    if not out:
        raise InputError("no images given")
    return out


def _bit_depth(images: list[np.ndarray]) -> int:
    if all(im.dtype == np.uint8 for im in images):
        return 8
    top = max(int(np.max(im)) for im in images)
    return int(min(16, max(8, math.ceil(math.log2(top + 1)))))


def import_images(opts: ImportOptions) -> ImportReport:
    """Write the observation-only dataset (module docstring); InputError for bad input."""
    import cv2

    out = opts.output
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise InputError(f"{out}: exists and is not an empty folder; choose a new output folder")
    if opts.focal_px is not None and not (math.isfinite(opts.focal_px) and opts.focal_px > 0):
        raise InputError(
            f"the focal length must be a positive number of pixels, not {opts.focal_px}"
        )
    files = _files(opts.images)
    check_image_files(files)
    images = [read_image(f) for f in files]
    h, w = images[0].shape[:2]
    depth = _bit_depth(images)
    tmp = out.with_name(f".{out.name}.importing-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        (tmp / "images").mkdir(parents=True)
        kind = FRAME_KINDS[opts.target.kind]
        pattern: dict[str, Any] = {"target": str(opts.target)}
        if opts.target.kind == "chessboard":
            pattern |= {
                "inner_corners": list(opts.target.grid),
                "square_mm": opts.target.spacing_mm,
            }
        frames = []
        for i, (src, im) in enumerate(zip(files, images, strict=True)):
            name = f"images/{i:06d}.png"
            if not cv2.imwrite(str(tmp / name), im if depth == 8 else im.astype(np.uint16)):
                raise InputError(f"{src}: could not be written as {name}")
            frames.append(
                {
                    "id": f"{kind}-{i:04d}",
                    "file": name,
                    "kind": kind,
                    "source_file": src.name,
                    "pattern": pattern,
                }
            )
        camera: dict[str, Any] = {
            "name": "imported camera",
            "image_size": [int(w), int(h)],
            "bit_depth": depth,
            "nominal": "imported images: image size and bit depth"
            + (
                ", focal length as given, principal point at the image centre"
                if opts.focal_px
                else ""
            ),
        }
        if opts.focal_px:
            f = float(opts.focal_px)
            camera["K"] = [[f, 0.0, (w - 1) / 2.0], [0.0, f, (h - 1) / 2.0], [0.0, 0.0, 1.0]]
            camera["dist"] = [0.0] * 5
        name = opts.name or out.name
        atomic_write_json(tmp / "rig.json", {"name": name, "camera": camera})
        atomic_write_json(tmp / "frames.json", {"frames": frames})
        from boresim import __version__
        from boresim.provenance import git_sha

        header = {
            "schema_version": DATASET_SCHEMA_VERSION,
            "conventions": CONVENTIONS,
            "name": name,
            "description": f"{len(frames)} images of a real camera imported with target "
            f"{opts.target}; no truth",
            "generator": {"name": "boresim import", "version": __version__, "git_sha": git_sha()},
        }
        atomic_write_json(tmp / "dataset.json", header)
        if out.exists():
            out.rmdir()
        os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return ImportReport(out, len(frames), (int(w), int(h)), depth, tuple(f.name for f in files))
