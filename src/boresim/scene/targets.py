"""The calibration targets: the checkerboard and Shao 2018's 3D step target."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import (
    Field,
    model_validator,
)

from boresim.scene.base import (
    Model,
    NonNegFloat,
    PosFloat,
    Vec2,
    field_error,
    per_item,
)

# --------------------------------------------------------------------------- targets


class Checkerboard(Model):
    """A planar checkerboard of ``squares`` = (nx, ny) squares; inner corners (nx-1)×(ny-1).

    Target frame: origin at the first inner corner, x along the rows, y down the columns,
    z into the board (the printed face is z = 0).
    """

    kind: Literal["checkerboard"] = "checkerboard"
    squares: tuple[Annotated[int, Field(ge=3, le=200)], Annotated[int, Field(ge=3, le=200)]] = (
        11,
        8,
    )
    square_mm: PosFloat = 4.0
    border_mm: NonNegFloat = 4.0
    thickness_mm: PosFloat = 2.0
    #: as-built print scale along the board's x and y (1 = exact; None: drawn from
    #: ``tolerances.board_scale_rel``). The nominal board has square_mm in both.
    print_scale: Vec2 | None = None

    @property
    def inner_corners(self) -> tuple[int, int]:
        return (self.squares[0] - 1, self.squares[1] - 1)


class StepTarget(Model):
    """Shao 2018's 3D step target: ``n_steps`` steps, each face carrying a row of
    ``n_points`` collinear feature points at ``point_spacing_mm`` (4 mm in Table 2)."""

    kind: Literal["step_target"] = "step_target"
    n_steps: Annotated[int, Field(ge=1, le=20)] = 3
    step_height_mm: PosFloat = 5.0
    step_depth_mm: PosFloat = 10.0
    width_mm: PosFloat = 30.0
    n_points: Annotated[int, Field(ge=3, le=50)] = 4
    point_spacing_mm: PosFloat = 4.0
    point_diameter_mm: PosFloat = 1.0
    #: as-built error of each step's height (mm, one per step; None: drawn from
    #: ``tolerances.step_height_mm``). Step k's face is at ``−k·step_height_mm − e_k``.
    step_height_errors_mm: list[float] | None = None
    #: as-built error of each dot's position along its row (mm, n_steps lists of n_points;
    #: None: drawn from ``tolerances.dot_position_mm``).
    point_errors_mm: list[list[float]] | None = None

    def step_offsets_mm(self) -> list[float]:
        """Height of each step's face above the first (mm, as built; step 0 is 0)."""
        e = self.step_height_errors_mm or [0.0] * self.n_steps
        return [k * self.step_height_mm + e[k] - e[0] for k in range(self.n_steps)]

    @model_validator(mode="after")
    def _fits(self) -> StepTarget:
        per_item("step_height_errors_mm", self.step_height_errors_mm, self.n_steps, "step")
        per_item("point_errors_mm", self.point_errors_mm, self.n_steps, "step")
        for k, row in enumerate(self.point_errors_mm or []):
            per_item(f"point_errors_mm.{k}", row, self.n_points, "point")
        span = (self.n_points - 1) * self.point_spacing_mm + self.point_diameter_mm
        if span > self.width_mm:
            raise field_error(
                "n_points",
                self.n_points,
                f"a row spans {span} mm, wider than the target ({self.width_mm} mm)",
            )
        return self


Target = Annotated[Checkerboard | StepTarget, Field(discriminator="kind")]
