"""Point clouds as binary little-endian PLY files (camera frame, mm)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from boresim.dataset import atomic_write_bytes

Array = NDArray[np.float64]


def write_ply(path: str | Path, points: ArrayLike, values: ArrayLike | None = None) -> Path:
    """Write a binary little-endian PLY (float32 x y z [+ float32 value]) atomically."""

    P = np.asarray(points, dtype=np.float32).reshape(-1, 3)
    cols = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
    if values is not None:
        cols.append(("value", "<f4"))
    rec = np.empty(len(P), dtype=cols)
    rec["x"], rec["y"], rec["z"] = P[:, 0], P[:, 1], P[:, 2]
    if values is not None:
        rec["value"] = np.asarray(values, dtype=np.float32).reshape(-1)
    head = [
        "ply",
        "format binary_little_endian 1.0",
        "comment boresim point cloud, camera frame, mm",
        f"element vertex {len(P)}",
    ]
    head += [f"property float {n}" for n, _ in cols]
    head.append("end_header")
    path = Path(path)
    atomic_write_bytes(path, ("\n".join(head) + "\n").encode("ascii") + rec.tobytes())
    return path


def read_ply(path: str | Path) -> Array:
    """Read the points (N, 3) of a PLY written by :func:`write_ply`."""
    data = Path(path).read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    head = data[:end].decode("ascii").splitlines()
    n = int(next(h for h in head if h.startswith("element vertex")).split()[-1])
    props = [h.split()[-1] for h in head if h.startswith("property")]
    rec = np.frombuffer(data[end:], dtype=[(p, "<f4") for p in props], count=n)
    return np.stack([rec["x"], rec["y"], rec["z"]], axis=1).astype(np.float64)
