"""Checkerboard corner detection on camera images (16-bit or 8-bit), sub-pixel.

Robustness measures, each against a measured failure:

- **Contrast stretch.** A weakly lit 16-bit image (a few hundred DN of a 4095 range) is
  mapped by its 0.5–99.5 percentiles to 0..1 before anything else; OpenCV's detector works on
  8 bits and sees a black image otherwise.
- **Fast rejection first.** ``findChessboardCorners`` with ``CALIB_CB_FAST_CHECK`` returns
  in milliseconds when no board is present; without it the detector can search dark noisy
  images for minutes. The full search then runs only when the fast check passes;
  a large image is searched again at half size (large squares defeat the classic detector's
  morphology), and ``findChessboardCornersSB`` is the last candidate.
- **Grid consistency.** Each refined corner is checked against the position its grid
  neighbours predict (local homography); outliers are re-refined from there, and a set that
  stays inconsistent is rejected, so the next candidate detector gets its turn. A
  silently misplaced corner (seen: 9 px off on a steeply tilted rendered board) never
  reaches a calibration.
- **Wall-clock guard.** :func:`detect_corners_guarded` runs the search in a worker process
  and abandons it (terminating the worker) after ``timeout_s``: a frame is then reported as
  not found, never hangs a calibration.
- **Sub-pixel on the float image.** ``cornerSubPix`` refines on the stretched float32 image,
  not the 8-bit copy, with a window scaled to the corner spacing.
- **Orientation.** OpenCV may list the corners from either end (180° apart). The target frame
  convention (docs/decisions.md §2: square (−1, −1) before inner corner 0 is dark) fixes it
  whenever ``nx + ny`` is odd; for even ``nx + ny`` the board is symmetric and the result says
  ``orientation_ambiguous``.
"""

from __future__ import annotations

import contextlib
import logging
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from boresim.calib.camera import tolerances as tol
from boresim.calib.failure import Failure

Array = NDArray[np.float64]
log = logging.getLogger(__name__)


@dataclass
class CornerDetection:
    """Corners found in one image.

    Attributes
    ----------
    corners_px : (nx*ny, 2) float64 — sub-pixel corners, OpenCV order (x fastest), (0, 0) =
        centre of the top-left pixel.
    inner_corners : (nx, ny).
    detector : "classic" | "sb". time_s : wall time of detection + refinement.
    orientation_ambiguous : the board is 180° symmetric (nx + ny even).
    """

    corners_px: Array
    inner_corners: tuple[int, int]
    detector: str
    time_s: float
    orientation_ambiguous: bool = False
    info: dict[str, Any] = field(default_factory=dict)

    def __bool__(self) -> bool:
        return True


@dataclass
class DetectionFailure(Failure):
    """No board found (or the search timed out). Falsy (a
    :class:`~boresim.calib.failure.Failure`); ``reason`` in one line, ``time_s`` the time
    spent searching."""

    time_s: float = 0.0


Detection = CornerDetection | DetectionFailure


def stretch(image: NDArray[Any]) -> NDArray[np.float32]:
    """(H, W) image of any integer or float dtype → float32 in [0, 1] by percentile stretch."""
    img = np.asarray(image, dtype=np.float32)
    if img.ndim == 3:
        img = img.mean(axis=2)
    lo, hi = np.percentile(img, tol.STRETCH_PERCENTILES)
    if not hi > lo:
        return np.zeros(img.shape, dtype=np.float32)
    out: NDArray[np.float32] = np.clip((img - lo) / (hi - lo), 0.0, 1.0).astype(np.float32)
    return out


def _fix_orientation(f: NDArray[np.float32], c: Array, nx: int, ny: int) -> tuple[Array, bool]:
    """Reverse the corner list when the square before corner 0 is bright (see module doc)."""
    if (nx + ny) % 2 == 0:
        return c, True
    g = c.reshape(ny, nx, 2)
    ex = g[0, 1] - g[0, 0]
    ey = g[1, 0] - g[0, 0]

    def sample(p: Array) -> float:
        x = round(float(np.clip(p[0], 0, f.shape[1] - 1)))
        y = round(float(np.clip(p[1], 0, f.shape[0] - 1)))
        return float(f[y, x])

    dark = sample(g[0, 0] - 0.5 * ex - 0.5 * ey)  # square (-1, -1): dark by convention
    light = sample(g[0, 0] + 0.5 * ex - 0.5 * ey)  # square (0, -1): light
    if dark > light:
        return c[::-1].copy(), False
    return c, False


def detect_corners(
    image: NDArray[Any],
    inner_corners: tuple[int, int],
    *,
    try_sb: bool = True,
) -> Detection:
    """Find the inner corners of a checkerboard in one image.

    Parameters
    ----------
    image : (H, W) uint16/uint8/float — digital numbers as the sensor gives them.
    inner_corners : (nx, ny) inner corners per row and per column.
    try_sb : fall back to ``findChessboardCornersSB`` when the classic detector fails.
    """

    t0 = time.perf_counter()
    nx, ny = int(inner_corners[0]), int(inner_corners[1])
    f = stretch(image)
    u8 = np.round(f * 255.0).astype(np.uint8)
    reasons: list[str] = []
    for detector, corners in _candidates(u8, (nx, ny), try_sb):
        refined = _refine_checked(f, corners, nx, ny)
        if isinstance(refined, str):
            reasons.append(f"{detector}: {refined}")
            continue
        out, info = refined
        out, ambiguous = _fix_orientation(f, out, nx, ny)
        return CornerDetection(out, (nx, ny), detector, time.perf_counter() - t0, ambiguous, info)
    why = "; ".join(reasons) if reasons else "not found"
    return DetectionFailure(f"board {nx}x{ny} {why}", time_s=time.perf_counter() - t0)


def _candidates(
    u8: NDArray[Any], pattern: tuple[int, int], try_sb: bool
) -> Iterator[tuple[str, Any]]:
    """Initial corner sets, most trusted first, each tried only if the previous one failed
    (not found, or found but inconsistent after refinement)."""
    import cv2

    nx, ny = pattern
    found, corners = _find_classic(u8, pattern)
    if found:
        yield "classic", corners
    elif min(u8.shape) >= tol.DETECT_DOWNSCALE_MIN_PX:
        # Large images with large squares defeat the classic detector's fixed-size
        # morphology (measured on rendered 1392x1040 boards); half size finds them, and the
        # corners are refined at full size. Pixel centres: full = 2·half + 0.5.
        small = cv2.resize(u8, (u8.shape[1] // 2, u8.shape[0] // 2), interpolation=cv2.INTER_AREA)
        found, corners = _find_classic(small, pattern)
        if found:
            yield "classic/2", np.asarray(corners, np.float32) * 2.0 + 0.5
    if try_sb:
        # The SB detector is slower but places corners better on steeply tilted boards,
        # where the classic detector's initial corners can be many pixels off (measured: a
        # cluster of 9 corners 9 px off on a 348x260 render).
        found, corners = cv2.findChessboardCornersSB(
            u8, pattern, flags=cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_EXHAUSTIVE
        )
        if found and corners is not None and len(corners) == nx * ny:
            yield "sb", corners


def _find_classic(u8: NDArray[Any], pattern: tuple[int, int]) -> tuple[bool, Any]:
    """OpenCV's classic detector, with the fast check first (it rejects empty images in ms)."""
    import cv2

    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    found, corners = cv2.findChessboardCorners(u8, pattern, flags=flags | cv2.CALIB_CB_FAST_CHECK)
    if found:
        found, corners = cv2.findChessboardCorners(u8, pattern, flags=flags)
    ok = bool(found) and corners is not None and len(corners) == pattern[0] * pattern[1]
    return ok, corners


def _refine_checked(
    f: NDArray[np.float32], corners: Any, nx: int, ny: int
) -> tuple[Array, dict[str, Any]] | str:
    """cornerSubPix with a window scaled to the corner spacing, then a grid-consistency check:
    each corner against the position its neighbours predict. A corner the detector placed far
    off can be refined onto the wrong feature (seen: one corner 11.7 px off on a rendered
    board); outliers are re-refined from the prediction, and if any stay off the set is
    rejected (a reason string is returned)."""
    import cv2

    c = np.asarray(corners, dtype=np.float32).reshape(-1, 1, 2)
    g = c.reshape(ny, nx, 2).astype(np.float64)
    spacing = min(
        float(np.min(np.linalg.norm(np.diff(g, axis=1), axis=2))) if nx > 1 else np.inf,
        float(np.min(np.linalg.norm(np.diff(g, axis=0), axis=2))) if ny > 1 else np.inf,
    )
    half = int(np.clip(tol.SUBPIX_WIN_FRACTION * spacing, tol.SUBPIX_WIN_MIN, tol.SUBPIX_WIN_MAX))
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, tol.SUBPIX_MAX_ITER, tol.SUBPIX_EPS_PX)
    out = np.asarray(cv2.cornerSubPix(f, c, (half, half), (-1, -1), crit), np.float64)
    out = out.reshape(-1, 2)
    limit = max(tol.GRID_OUTLIER_MIN_PX, tol.GRID_OUTLIER_FRACTION * spacing)
    bad = _grid_outliers(out, nx, ny, limit)
    n_rerefined = int(bad.sum())

    def restart(c: Array, which: NDArray[np.bool_], start: Array) -> Array:
        s0 = start[which].astype(np.float32).reshape(-1, 1, 2)
        again = cv2.cornerSubPix(f, s0, (half, half), (-1, -1), crit)
        c = c.copy()
        c[which] = np.asarray(again, np.float64).reshape(-1, 2)
        return c

    if n_rerefined:
        # First from one homography of the whole grid fitted robustly to the consistent
        # corners: a cluster of misplaced corners (seen: the 10 corners of a board's corner,
        # 5-17 px off on a full-size render) predicts its own members wrong. Corners far
        # from that prediction are restarted too; a right one converges back (the window
        # is ≥ 0.4 spacing).
        done = False
        start = _global_prediction(out, ~bad, nx, ny)
        if start is not None:
            off = bad | (np.linalg.norm(out - start, axis=1) > limit)
            cand = restart(out, off, start)
            if not _grid_outliers(cand, nx, ny, limit).any():
                out, n_rerefined, done = cand, int(off.sum()), True
        if not done:  # else from the local prediction of each outlier's neighbours
            out = restart(out, bad, _grid_prediction(out, nx, ny))
            still = _grid_outliers(out, nx, ny, limit)
            if still.any():
                return f"{int(still.sum())} corner(s) inconsistent with the grid"
    info = {
        "subpix_half_window_px": half,
        "corner_spacing_px": spacing,
        "corners_rerefined": n_rerefined,
    }
    return out, info


def _global_prediction(c: Array, good: NDArray[np.bool_], nx: int, ny: int) -> Array | None:
    """Every corner predicted by one homography grid → pixels fitted (RANSAC) to the
    ``good`` corners; (N, 2), or None when too few are good."""
    import cv2

    if int(good.sum()) < max(8, (nx * ny) // 3):
        return None
    jj, ii = np.mgrid[0:ny, 0:nx]
    src = np.column_stack([ii.ravel(), jj.ravel()]).astype(np.float64)
    H, _ = cv2.findHomography(src[good], c[good], cv2.RANSAC, 3.0)
    if H is None:
        return None
    p = np.column_stack([src, np.ones(len(src))]) @ H.T
    return np.asarray(p[:, :2] / p[:, 2:3], np.float64)


def _grid_prediction(c: Array, nx: int, ny: int, reach: int = 2) -> Array:
    """Each corner predicted from its grid neighbours (within ``reach``, itself excluded) by
    a local least-squares homography grid → pixels (an affine map leaves up to 3 px of
    perspective on tilted boards); (N, 2)."""
    import cv2

    g = c.reshape(ny, nx, 2)
    pred = np.empty_like(g)
    for j in range(ny):
        for i in range(nx):
            jj, ii = np.mgrid[max(0, j - reach) : j + reach + 1, max(0, i - reach) : i + reach + 1]
            keep = (jj < ny) & (ii < nx) & ~((jj == j) & (ii == i))
            jj, ii = jj[keep], ii[keep]
            src = np.column_stack([ii, jj]).astype(np.float64)
            H, _ = cv2.findHomography(src, g[jj, ii], 0)
            if H is None:
                pred[j, i] = g[j, i]
                continue
            p = H @ np.array([i, j, 1.0])
            pred[j, i] = p[:2] / p[2]
    return pred.reshape(-1, 2)


def _grid_outliers(c: Array, nx: int, ny: int, limit_px: float) -> NDArray[np.bool_]:
    if nx < 3 or ny < 3:
        return np.zeros(len(c), dtype=bool)
    res = np.linalg.norm(c - _grid_prediction(c, nx, ny), axis=1)
    return np.asarray(res > limit_px)


def _detect_worker(conn: Any) -> None:
    """The worker loop of :class:`GuardedDetector`: ``(detector, image, target)`` in, the
    detector's :data:`Detection` out (or the exception it raised); ``None`` or a closed pipe
    ends it."""
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        fn, image, target = job
        try:
            conn.send(("ok", fn(image, target)))
        except Exception as err:  # raised again in the caller
            conn.send(("error", err))


def _send_quietly(conn: Any, job: Any) -> None:
    """Send a job to the worker; a worker killed meanwhile is not an error here."""
    with contextlib.suppress(EOFError, OSError, TypeError, ValueError):  # a closed pipe
        conn.send(job)


class GuardedDetector:
    """Runs :func:`detect_corners` in a worker process, abandoned after ``timeout_s``.

    Use as a context manager; the worker is started on first use and killed after a
    timeout (the next call starts a fresh one). One process and one pipe, no pool: a pool's
    ``terminate`` can hang when it is called while its worker is still starting.
    """

    def __init__(self, timeout_s: float = tol.DETECT_TIMEOUT_S) -> None:
        self.timeout_s = float(timeout_s)
        self._proc: Any = None
        self._conn: Any = None
        self._sender: Any = None

    def _ensure(self) -> Any:
        if self._proc is None:
            import multiprocessing as mp

            ctx = mp.get_context("spawn")
            parent, child = ctx.Pipe()
            proc = ctx.Process(target=_detect_worker, args=(child,), daemon=True)
            proc.start()
            child.close()
            self._proc, self._conn = proc, parent
        return self._conn

    def __call__(
        self,
        image: NDArray[Any],
        target: Any,
        detector: Callable[[NDArray[Any], Any], Detection] | None = None,
    ) -> Detection:
        """``detector(image, target)`` in the worker (default :func:`detect_corners` with
        ``target`` the inner corners); a module-level function, as it is sent by name."""
        import threading

        conn = self._ensure()
        t0 = time.perf_counter()
        # the image may not fit in the pipe's buffer: sending blocks until the worker reads,
        # so it runs beside the wait, not before it
        job = (detector or detect_corners, np.asarray(image), target)
        self._sender = threading.Thread(target=_send_quietly, args=(conn, job), daemon=True)
        self._sender.start()
        if conn.poll(self.timeout_s):
            try:
                status, value = conn.recv()
            except (EOFError, OSError):
                self.close(kill=True)
                return DetectionFailure(
                    "the detection worker ended unexpectedly", time_s=time.perf_counter() - t0
                )
            if status == "error":
                raise value
            det: Detection = value
            return det
        log.warning("corner detection timed out after %.1f s", self.timeout_s)
        self.close(kill=True)
        return DetectionFailure(
            f"detection timed out after {self.timeout_s:g} s", time_s=time.perf_counter() - t0
        )

    def close(self, kill: bool = False) -> None:
        """End the worker: asked to stop (or killed when ``kill`` or when it does not)."""
        if self._proc is None:
            return
        if not kill:
            _send_quietly(self._conn, None)
            self._proc.join(timeout=5.0)
        if self._proc.is_alive():
            self._proc.kill()
            self._proc.join()
        if self._sender is not None:  # its send fails on the dead worker's pipe and returns
            self._sender.join(timeout=5.0)
        self._conn.close()
        self._proc = self._conn = self._sender = None

    def __enter__(self) -> GuardedDetector:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def detect_corners_guarded(
    image: NDArray[Any], inner_corners: tuple[int, int], timeout_s: float = tol.DETECT_TIMEOUT_S
) -> Detection:
    """:func:`detect_corners` with a wall-clock guard (one-off worker process)."""
    with GuardedDetector(timeout_s) as det:
        return det(image, inner_corners)
