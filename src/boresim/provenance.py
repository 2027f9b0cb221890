"""Provenance of datasets, sweep rows and benchmarks: boresim version, git SHA, package
versions."""

from __future__ import annotations

import functools
import json
import subprocess
from importlib import metadata
from pathlib import Path

import boresim

PACKAGES = (
    "numpy",
    "scipy",
    "opencv-python-headless",
    "mitsuba",
    "drjit",
    "pyarrow",
    "dask",
    "distributed",
)


@functools.cache
def git_sha() -> str:
    """The commit of the boresim checkout ("" when it is not one), with "+dirty" when the
    working tree has changes."""
    here = Path(boresim.__file__).resolve().parent
    try:
        r = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
        if r.returncode != 0:
            return ""
        d = subprocess.run(
            ["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
    except (OSError, subprocess.TimeoutExpired):
        return ""
    return r.stdout.strip() + ("+dirty" if d.stdout.strip() else "")


@functools.cache
def package_versions() -> str:
    """JSON object of the installed versions of :data:`PACKAGES` (absent ones left out)."""
    out: dict[str, str] = {"boresim": boresim.__version__}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return json.dumps(out, sort_keys=True)


def result_header(kind: str) -> dict[str, str]:
    """The head of every calibration / measurement result file: its ``kind``, the command
    line as typed, the boresim version and the git SHA of the code that wrote it."""
    import shlex
    import sys

    import boresim

    return {
        "kind": kind,
        "command": shlex.join(["boresim", *sys.argv[1:]]),
        "boresim": boresim.__version__,
        "git_sha": git_sha() or "",
    }
