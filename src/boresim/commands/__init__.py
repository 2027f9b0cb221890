"""CLI subcommands. Each module defines ``add_arguments(parser)`` and ``run(args) -> int``
and imports nothing heavy at module level (``boresim --help`` must stay fast)."""

from __future__ import annotations

import argparse
from typing import Any


def add_scene_arguments(p: argparse.ArgumentParser) -> None:
    """The scene argument and ``--set`` overrides shared by every scene-driven command."""
    p.add_argument("scene", help="scene file (.toml or .json), e.g. scenes/shao2018_cylinder.toml")
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="PATH=VALUE",
        help="override a scene field, e.g. --set camera.fx_px=1960 (repeatable)",
    )


def target_spec(text: str) -> Any:
    """argparse type of ``--target``: a :class:`~boresim.calib.camera.targets.TargetSpec`
    (a bad spec is argparse's usage error, naming the part that is wrong)."""
    from boresim.calib.camera.targets import TargetSpec, TargetSpecError

    try:
        return TargetSpec.parse(text)
    except TargetSpecError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def console() -> Any:
    """A rich console on stdout; off a terminal (pipes, CI logs) it is 160 columns wide so
    tables of figures are not truncated to 80."""
    import sys

    from rich.console import Console

    return Console(file=sys.stdout, width=None if sys.stdout.isatty() else 160)


def write_result(path: Any, payload: Any, ok: bool) -> Any:
    """Write a result file atomically. A failed run never replaces a result: its payload
    goes to ``NAME.failed.json`` beside it (returned), and an earlier ``NAME.json`` stays."""
    from pathlib import Path

    from boresim.calib.camera.result import write_json_atomic

    p = Path(path)
    if not ok:
        p = p.with_name((p.stem if p.suffix == ".json" else p.name) + ".failed.json")
    return write_json_atomic(p, payload)


def save_figure(fig: Any, path: Any, dpi: int = 120) -> None:
    """Save a matplotlib figure as PNG atomically (never through an existing symlink)."""
    import io
    from pathlib import Path

    from boresim.atomic import atomic_write_bytes

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    atomic_write_bytes(Path(path), buf.getvalue())


def check_camera_fits(camera: Any, camera_file: Any, datasets: Any) -> None:
    """A calibrated camera must be of the datasets' image size (UsageError naming both)."""
    from boresim.errors import UsageError

    for ds in datasets:
        size = tuple(ds.rig_camera.get("image_size") or ())
        if size and size != tuple(camera.image_size):
            w, h = camera.image_size
            raise UsageError(
                f"{camera_file}: the camera is {w}x{h}, {ds.root} was taken at {size[0]}x{size[1]}"
            )


def _blocking_file(path: Any) -> Any:
    """The first existing ancestor of ``path`` that is not a folder (None: none)."""
    from pathlib import Path

    for parent in Path(path).absolute().parents:
        if parent.exists():
            return None if parent.is_dir() else parent
    return None


def output_file(path: Any, option: str = "-o") -> Any:
    """Check an output file path before any work (UsageError naming the option): not an
    existing folder, and no file where a folder of its path must be."""
    from pathlib import Path

    from boresim.errors import UsageError

    p = Path(path)
    if p.is_dir():
        raise UsageError(f"{option} {p}: is a folder; give a file name")
    if (blocker := _blocking_file(p)) is not None:
        raise UsageError(f"{option} {p}: {blocker} is a file, not a folder")
    return p


def output_dir(path: Any, option: str = "-o") -> Any:
    """Check an output folder path before any work: not an existing file, and no file where
    a folder of its path must be."""
    from pathlib import Path

    from boresim.errors import UsageError

    p = Path(path)
    if p.exists() and not p.is_dir():
        raise UsageError(f"{option} {p}: is a file; give a folder")
    if (blocker := _blocking_file(p)) is not None:
        raise UsageError(f"{option} {p}: {blocker} is a file, not a folder")
    return p
