"""An exclusive, re-entrant lock on an output folder (``FOLDER/.lock`` holding the pid).

A dataset writer, ``measure`` and a sweep hold it while they write a folder, so a second
run on the same folder is refused with the holder's pid instead of mixing files.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from boresim.errors import DatasetError

#: the dataset folders this process holds the lock of: resolved path → (fd, holders)
_HELD: dict[str, tuple[int, int]] = {}


def lock_folder(root: str | Path, wait: bool = False) -> int:
    """Hold an exclusive lock on the folder ``root`` (``root/.lock``, created with the
    folder; the holder's pid written in it) until :func:`unlock_folder`. Re-entrant within
    a process; another process holding it is waited for (``wait``) or refused with a
    :class:`DatasetError` naming the holder."""
    import fcntl

    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    key = str(root.resolve())
    if key in _HELD:  # this process holds it already (a resumed writer, tests)
        fd, n = _HELD[key]
        _HELD[key] = (fd, n + 1)
        return fd
    fd = os.open(root / ".lock", os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX if wait else fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = os.read(fd, 64).decode(errors="replace").strip() or "?"
        os.close(fd)
        raise DatasetError(
            f"{root} is being written by another run (pid {holder}); wait for it or choose "
            "another output folder"
        ) from None
    os.ftruncate(fd, 0)
    os.write(fd, str(os.getpid()).encode())
    _HELD[key] = (fd, 1)
    return fd


def unlock_folder(root: str | Path) -> None:
    """Release one hold of :func:`lock_folder` on ``root`` (the lock file stays)."""
    import fcntl

    key = str(Path(root).resolve())
    if key not in _HELD:
        return
    fd, n = _HELD.pop(key)
    if n > 1:
        _HELD[key] = (fd, n - 1)
    else:
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)


@contextmanager
def folder_lock(root: str | Path, wait: bool = False) -> Iterator[Path]:
    """:func:`lock_folder` for the duration of a ``with`` block."""
    lock_folder(root, wait)
    try:
        yield Path(root)
    finally:
        unlock_folder(root)
