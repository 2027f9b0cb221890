"""Point observations of a calibration target.

An :class:`Observations` holds, per view, the target points in the target frame (mm) and
where they were seen in the image (px, (0, 0) = centre of the top-left pixel). It is what
every calibration method consumes, whether the points came from a corner detector, from a
dataset's truth, or from :func:`boresim.synth.camera.synthesize` (points projected through
a true camera plus Gaussian noise, the setup of Zhang 2000 §5.1).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from boresim.transforms import make_T, rodrigues

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Observations:
    """Target points and their images, one entry per view.

    Attributes
    ----------
    image_size : (width, height) in pixels.
    object_points : list of (N_i, 3) float64 — target points in the ``target`` frame, mm.
        Planar targets have z = 0.
    image_points : list of (N_i, 2) float64 — observed pixels, (0, 0) = centre of the
        top-left pixel.
    view_ids : list of str — one id per view (frame id of the dataset, or file name).
    source : dict — provenance (dataset path, detector, noise σ and seed of a synthesis, ...).
    """

    image_size: tuple[int, int]
    object_points: list[Array]
    image_points: list[Array]
    view_ids: list[str] = field(default_factory=list)
    source: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if len(self.object_points) != len(self.image_points):
            raise ValueError("object_points and image_points must have one entry per view")
        if not self.view_ids:
            object.__setattr__(self, "view_ids", [f"{i:06d}" for i in range(self.n_views)])
        if len(self.view_ids) != self.n_views:
            raise ValueError("view_ids must have one entry per view")

    @property
    def n_views(self) -> int:
        return len(self.object_points)

    @property
    def n_points(self) -> int:
        return int(sum(len(p) for p in self.image_points))

    @property
    def is_planar(self) -> bool:
        """True when every view's target points lie in the z = 0 plane of the target."""
        return all(np.allclose(p[:, 2], 0.0) for p in self.object_points)

    def subset(self, indices: Sequence[int]) -> Observations:
        """The views ``indices`` (in that order)."""
        idx = list(indices)
        return Observations(
            self.image_size,
            [self.object_points[i] for i in idx],
            [self.image_points[i] for i in idx],
            [self.view_ids[i] for i in idx],
            {**self.source, "subset_of_views": [self.view_ids[i] for i in idx]},
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (lists of floats), for auditable results."""
        return {
            "image_size": list(self.image_size),
            "view_ids": list(self.view_ids),
            "object_points_mm": [p.tolist() for p in self.object_points],
            "image_points_px": [q.tolist() for q in self.image_points],
            "source": self.source,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Observations:
        return cls(
            (int(d["image_size"][0]), int(d["image_size"][1])),
            [np.asarray(p, dtype=np.float64).reshape(-1, 3) for p in d["object_points_mm"]],
            [np.asarray(q, dtype=np.float64).reshape(-1, 2) for q in d["image_points_px"]],
            list(d["view_ids"]),
            dict(d.get("source", {})),
        )


def board_points(inner_corners: tuple[int, int], square_mm: float) -> Array:
    """Inner corners of a checkerboard in the ``target`` frame, OpenCV order.

    Parameters
    ----------
    inner_corners : (nx, ny) — inner corners along x (per row) and along y.
    square_mm : side of one square, mm.

    Returns
    -------
    (nx*ny, 3) float64 — ``(i*s, j*s, 0)`` for row j = 0..ny-1, column i = 0..nx-1 (x
    fastest), as ``cv2.findChessboardCorners`` lists them.
    """
    nx, ny = int(inner_corners[0]), int(inner_corners[1])
    i, j = np.meshgrid(np.arange(nx, dtype=np.float64), np.arange(ny, dtype=np.float64))
    return np.stack([i.ravel() * square_mm, j.ravel() * square_mm, np.zeros(nx * ny)], axis=1)


def pose_from_rvec(rvec: ArrayLike, t_mm: ArrayLike) -> Array:
    """``T_cam_target`` from an axis-angle vector (rad) and a translation (mm)."""
    return make_T(rodrigues(rvec), t_mm)
