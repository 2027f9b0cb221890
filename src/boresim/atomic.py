"""Durable atomic file writes and the JSON text boresim writes.

Every file boresim writes goes through :func:`atomic_write_bytes`: a temporary file in the
same folder, flushed and fsynced, then renamed into place, so an interrupted run never
leaves a corrupt file.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np


def jsonable(obj: Any) -> Any:
    """``obj`` with numpy arrays and scalars turned into lists and Python numbers, mapping
    keys into strings (through mappings, lists and tuples)."""
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, Mapping):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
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


def dumps_json(obj: Any) -> str:
    """The JSON text boresim writes (indent 2, trailing newline; numpy values as lists)."""
    return json.dumps(jsonable(obj), indent=2) + "\n"


def atomic_write_json(path: Path, obj: Any) -> None:
    """Write ``obj`` as :func:`dumps_json` text to ``path`` atomically."""
    atomic_write_bytes(Path(path), dumps_json(obj).encode())
