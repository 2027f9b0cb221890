"""Exact geometry of the calibration targets (pure numpy), in the target frame, mm.

Checkerboard (scene docstring): origin at the first inner corner, x along the rows, y down
the columns, printed face at z = 0, board body at z > 0 (the outward face normal is −z, so
a camera looking at the print looks along +z). Square (i, j) — column i along x, row j
along y, both from 0 — spans ``x ∈ [(i−1)s, i·s]``, ``y ∈ [(j−1)s, j·s]`` and is dark when
``i + j`` is even: square (0, 0), whose bottom-right corner is inner corner 0, is dark.
Inner corner (c, r) is at ``(c·s, r·s, 0)``; OpenCV order is row-major, x fastest
(index ``r·(nx−1) + c``). The border ``border_mm`` surrounds the squares and is light.

Step target (Shao 2018 §3.3, Table 2): the same orientation — faces look towards −z, the body
lies behind them. Step k (0-based) has its top face on the plane ``z = −k·h`` (each step
one ``step_height_mm`` nearer the viewer), spanning ``y ∈ [(k − ½)·r, (k + ½)·r]`` (r =
``step_depth_mm``) and the target width along x. Row k of feature points lies on the
centre line ``y = k·r`` of step k at ``x = j·spacing`` (j = 0 … n_points−1), so the origin
is the first point of row 0 and all rows are parallel to x (collinear within a row). The
rows are centred across the width. The body's back face is at ``z = step_height_mm``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from boresim.scene import Checkerboard, StepTarget


def checkerboard_extent(board: Checkerboard) -> tuple[float, float, float, float]:
    """(x0, x1, y0, y1) of the board outline in the target frame (mm)."""
    s, b = board.square_mm, board.border_mm
    nx, ny = board.squares
    return (-s - b, (nx - 1) * s + b, -s - b, (ny - 1) * s + b)


def checkerboard_corners(board: Checkerboard) -> NDArray[np.float64]:
    """(N, 3) float64 inner-corner object points (mm, target frame), OpenCV order."""
    cx, cy = board.inner_corners
    c, r = np.meshgrid(np.arange(cx), np.arange(cy))
    pts = np.zeros((cx * cy, 3))
    pts[:, 0] = c.ravel() * board.square_mm
    pts[:, 1] = r.ravel() * board.square_mm
    return pts


def checkerboard_dark_squares(board: Checkerboard) -> list[tuple[int, int]]:
    """(i, j) of the dark squares (column i along x, row j along y)."""
    nx, ny = board.squares
    return [(i, j) for j in range(ny) for i in range(nx) if (i + j) % 2 == 0]


def checkerboard_truth(board: Checkerboard) -> dict[str, Any]:
    x0, x1, y0, y1 = checkerboard_extent(board)
    return {
        "frame": "target",
        "kind": board.kind,
        "squares": list(board.squares),
        "inner_corners": list(board.inner_corners),
        "square_mm": board.square_mm,
        "border_mm": board.border_mm,
        "thickness_mm": board.thickness_mm,
        "extent_mm": {"x": [x0, x1], "y": [y0, y1], "z": [0.0, board.thickness_mm]},
        "face_plane": {"point_mm": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, -1.0]},
        "first_square_dark": True,
        "object_points_order": "row-major, x fastest (OpenCV)",
        "object_points_mm": checkerboard_corners(board).tolist(),
    }


def step_target_layout(t: StepTarget) -> dict[str, Any]:
    """Extents of the step target: ``x`` (x0, x1), step k's ``y`` range and face ``z``."""
    span = (t.n_points - 1) * t.point_spacing_mm
    x0 = -0.5 * (t.width_mm - span)
    r, h = t.step_depth_mm, t.step_height_mm
    return {
        "x": (x0, x0 + t.width_mm),
        "y": [((k - 0.5) * r, (k + 0.5) * r) for k in range(t.n_steps)],
        "z": [-dz for dz in t.step_offsets_mm()],
        "back_z": h,
    }


def step_target_points(t: StepTarget) -> NDArray[np.float64]:
    """(n_steps, n_points, 3) float64 feature-point centres (mm, target frame)."""
    k, j = np.meshgrid(np.arange(t.n_steps), np.arange(t.n_points), indexing="ij")
    pts = np.zeros((t.n_steps, t.n_points, 3))
    pts[..., 0] = j * t.point_spacing_mm + np.asarray(
        t.point_errors_mm or np.zeros((t.n_steps, t.n_points))
    )
    pts[..., 1] = k * t.step_depth_mm
    pts[..., 2] = -np.asarray(t.step_offsets_mm())[:, None]
    return pts


def step_target_truth(t: StepTarget) -> dict[str, Any]:
    lay = step_target_layout(t)
    pts = step_target_points(t)
    rows = []
    for k in range(t.n_steps):
        rows.append(
            {
                "step": k,
                "points_mm": pts[k].tolist(),
                "direction": [1.0, 0.0, 0.0],
                "plane": {
                    "point_mm": [0.0, k * t.step_depth_mm, lay["z"][k]],
                    "normal": [0.0, 0.0, -1.0],
                },
                "face_x_mm": list(lay["x"]),
                "face_y_mm": list(lay["y"][k]),
            }
        )
    return {
        "frame": "target",
        "kind": t.kind,
        "n_steps": t.n_steps,
        "n_points": t.n_points,
        "point_spacing_mm": t.point_spacing_mm,
        "point_diameter_mm": t.point_diameter_mm,
        "step_height_mm": t.step_height_mm,
        "step_depth_mm": t.step_depth_mm,
        "width_mm": t.width_mm,
        "back_z_mm": lay["back_z"],
        "rows": rows,
        "points_mm": pts.reshape(-1, 3).tolist(),
    }
