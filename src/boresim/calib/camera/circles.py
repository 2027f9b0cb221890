"""Circle-grid detection (symmetric and asymmetric grids), and the one entry point that
detects any :class:`~boresim.calib.camera.targets.TargetSpec` in an image.

Circles are found by OpenCV's ``findCirclesGrid`` (blob centres, ordered into the grid) on
an 8-bit copy of the image: 8-bit images as they are, others stretched min–max (the blob
detector thresholds in 8-bit steps). Dark circles on a light ground are tried first, then
the inverted image (light circles), then the clustering grid finder. The centres are the
blobs' centroids: the perspective shift of a projected circle's centre is not corrected yet.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from numpy.typing import NDArray

from boresim.calib.camera.detect import CornerDetection, Detection, DetectionFailure, detect_corners
from boresim.calib.camera.targets import TargetSpec


def to_uint8(image: NDArray[Any]) -> NDArray[np.uint8]:
    """An 8-bit copy of an image for the blob detector: 8-bit as it is, else min–max."""
    a = np.asarray(image)
    if a.dtype == np.uint8:
        return a
    f = a.astype(np.float64)
    lo, hi = float(np.min(f)), float(np.max(f))
    if not hi > lo:
        return np.zeros(a.shape, dtype=np.uint8)
    return np.round((f - lo) * (255.0 / (hi - lo))).astype(np.uint8)


def detect_circles(image: NDArray[Any], target: TargetSpec) -> Detection:
    """Centres of a circle grid's circles, in :meth:`TargetSpec.object_points` order."""
    import cv2

    t0 = time.perf_counter()
    if target.kind not in ("circles", "asym-circles"):
        return DetectionFailure(f"{target}: not a circle grid", time_s=0.0)
    grid_flag = (
        cv2.CALIB_CB_ASYMMETRIC_GRID
        if target.kind == "asym-circles"
        else cv2.CALIB_CB_SYMMETRIC_GRID
    )
    u8 = to_uint8(image)
    tries = (
        ("dark", u8, grid_flag),
        ("light", 255 - u8, grid_flag),
        ("dark clustering", u8, grid_flag | cv2.CALIB_CB_CLUSTERING),
    )
    for name, img, flags in tries:
        ok, centres = cv2.findCirclesGrid(img, target.grid, flags=flags)
        if ok and centres is not None and len(centres) == target.n_points:
            return CornerDetection(
                np.asarray(centres, dtype=np.float64).reshape(-1, 2),
                target.grid,
                "circles",
                time.perf_counter() - t0,
                info={"circles": name},
            )
    return DetectionFailure(
        f"{target} not found (tried dark and light circles, and clustering)",
        time_s=time.perf_counter() - t0,
    )


def detect_target(image: NDArray[Any], target: TargetSpec) -> Detection:
    """The target's points in one image: checkerboard corners or circle centres."""
    if target.kind == "chessboard":
        return detect_corners(image, target.grid)
    return detect_circles(image, target)
