"""Calibration targets a real camera's images may show, named by a one-line spec.

``chessboard:9x6:25mm`` (inner corners per row × per column, square side),
``circles:7x7:15mm`` (a symmetric grid of circles: per row × per column, centre spacing)
and ``asym-circles:4x11:20mm`` (OpenCV's asymmetric grid: circles per row × rows, the
spacing of one row's circles being twice the given one, alternate rows shifted by it).
Target points are in the target frame (mm, z = 0) in the order the detector returns them
(OpenCV's: x fastest).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from boresim.calib.camera.observations import board_points

Array = NDArray[np.float64]

TargetKind = Literal["chessboard", "circles", "asym-circles"]
KINDS: tuple[str, ...] = ("chessboard", "circles", "asym-circles")
#: Kinds the spec grammar knows but boresim does not detect yet.
NOT_YET = ("charuco",)

_SPEC = re.compile(
    r"^(?P<kind>[a-z-]+):(?P<cols>\d+)x(?P<rows>\d+):(?P<mm>[0-9.eE+-]+)(mm)?"
    r"(:(?P<dia>[0-9.eE+-]+)(mm)?)?$"
)


class TargetSpecError(ValueError):
    """A target spec that cannot be read (the message says which part and why)."""


@dataclass(frozen=True)
class TargetSpec:
    """A planar calibration target: its kind, grid and spacing (see the module docstring)."""

    kind: TargetKind
    cols: int
    rows: int
    spacing_mm: float
    diameter_mm: float | None = None

    @classmethod
    def parse(cls, text: str) -> TargetSpec:
        """``KIND:COLSxROWS:SPACINGmm[:DIAMETERmm]``, e.g. ``asym-circles:4x11:20mm`` or,
        with the circles' diameter (then their perspective bias is corrected),
        ``asym-circles:4x11:20mm:10mm``."""
        t = text.strip().lower()
        kind = t.split(":", 1)[0]
        if kind in NOT_YET:
            raise TargetSpecError(f"target {text!r}: {kind} targets are not supported yet")
        if kind not in KINDS:
            raise TargetSpecError(f"target {text!r}: kind must be one of {', '.join(KINDS)}")
        m = _SPEC.match(t)
        if m is None:
            raise TargetSpecError(
                f"target {text!r}: expected {kind}:COLSxROWS:SPACINGmm, e.g. {kind}:9x6:25mm"
            )
        cols, rows = int(m["cols"]), int(m["rows"])
        try:
            mm = float(m["mm"])
        except ValueError:
            raise TargetSpecError(f"target {text!r}: spacing {m['mm']!r} is not a number") from None
        least = 2 if kind == "chessboard" else 3
        if cols < least or rows < least:
            raise TargetSpecError(f"target {text!r}: the grid needs at least {least}x{least}")
        if not (np.isfinite(mm) and mm > 0):
            raise TargetSpecError(f"target {text!r}: the spacing must be a positive length")
        dia = None
        if m["dia"] is not None:
            if kind == "chessboard":
                raise TargetSpecError(f"target {text!r}: a chessboard has no circle diameter")
            try:
                dia = float(m["dia"])
            except ValueError:
                raise TargetSpecError(
                    f"target {text!r}: diameter {m['dia']!r} is not a number"
                ) from None
            # neighbouring circles of a row are spacing (symmetric) or 2·spacing apart, but a
            # row's circles are spacing from the next row's: the diameter stays below it
            if not (np.isfinite(dia) and 0 < dia < mm):
                raise TargetSpecError(
                    f"target {text!r}: the diameter must be positive and below the spacing"
                )
        return cls(kind, cols, rows, mm, dia)  # type: ignore[arg-type]

    @classmethod
    def chessboard(cls, inner_corners: tuple[int, int], square_mm: float) -> TargetSpec:
        """The spec of a checkerboard given as ``--board NXxNY --square-mm S``."""
        return cls("chessboard", int(inner_corners[0]), int(inner_corners[1]), float(square_mm))

    @property
    def grid(self) -> tuple[int, int]:
        """(cols, rows): the pattern size OpenCV's detectors take."""
        return (self.cols, self.rows)

    @property
    def n_points(self) -> int:
        return self.cols * self.rows

    def object_points(self) -> Array:
        """(cols·rows, 3) target points, mm, in detection order (x fastest)."""
        jj, ii = np.meshgrid(np.arange(self.cols), np.arange(self.rows))
        j, i = jj.ravel().astype(np.float64), ii.ravel().astype(np.float64)
        s = self.spacing_mm
        if self.kind == "chessboard":
            return board_points(self.grid, s)
        x = (2.0 * j + i % 2) * s if self.kind == "asym-circles" else j * s
        return np.stack([x, i * s, np.zeros_like(x)], axis=1)

    def __str__(self) -> str:
        dia = f":{self.diameter_mm:g}mm" if self.diameter_mm is not None else ""
        return f"{self.kind}:{self.cols}x{self.rows}:{self.spacing_mm:g}mm{dia}"
