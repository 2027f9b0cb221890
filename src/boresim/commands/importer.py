"""`boresim import IMAGES... --target SPEC -o DATASET`: a real camera's images into an
observation-only dataset (no truth) that the calibrate commands read as they read a rendered
one (the chain is :func:`boresim.workflows.importer.import_images`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from boresim.commands import target_spec


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("images", nargs="+", help="image files (PNG, JPEG, TIFF) or folders of them")
    p.add_argument(
        "--target",
        required=True,
        type=target_spec,
        metavar="SPEC",
        help="chessboard:9x6:25mm (inner corners), circles:7x7:15mm or asym-circles:4x11:20mm",
    )
    p.add_argument("-o", "--out", required=True, help="the dataset folder (new or empty)")
    p.add_argument("--focal-px", type=float, help="nominal focal length, px (default: none)")
    p.add_argument("--name", default="", help="dataset name (default: the folder's)")


def run(args: argparse.Namespace) -> int:
    from boresim.calib.camera.io import InputError
    from boresim.errors import UsageError
    from boresim.workflows.importer import ImportOptions, import_images

    opts = ImportOptions(
        tuple(Path(p) for p in args.images),
        args.target,
        Path(args.out),
        args.focal_px,
        args.name,
    )
    try:
        rep = import_images(opts)
    except InputError as err:
        raise UsageError(str(err)) from None
    w, h = rep.image_size
    print(
        f"imported {rep.n_frames} images ({w}x{h}, {rep.bit_depth}-bit, target {args.target}) "
        f"→ {rep.root}; no truth: calibrate with `boresim calibrate camera {rep.root}`"
    )
    return 0
