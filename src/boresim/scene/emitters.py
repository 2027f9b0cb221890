"""The light sources: the laser line generator, the DMD projector and its patterns, the
lighting of checkerboard and flat-field frames."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import (
    Field,
    field_validator,
    model_validator,
)

from boresim.camera import CameraModel
from boresim.scene.base import (
    ImageSide,
    Model,
    NonNegFloat,
    Pose,
    PosFloat,
    field_error,
    five_coefficients,
)
from boresim.transforms import Array

# --------------------------------------------------------------------------- emitters


class Laser(Model):
    """Laser line generator: one light sheet or a grating of ``n_sheets`` parallel sheets."""

    power_mw: PosFloat = 250.0
    wavelength_nm: Annotated[float, Field(gt=200, lt=2000)] = 650.0
    thickness_mm: PosFloat = 0.1
    fan_angle_deg: Annotated[float, Field(gt=0, lt=180)] = 90.0
    n_sheets: Annotated[int, Field(ge=1, le=64)] = 1
    sheet_spacing_mm: NonNegFloat = 0.0

    @model_validator(mode="after")
    def _grating(self) -> Laser:
        if self.n_sheets > 1 and self.sheet_spacing_mm <= 0:
            raise field_error(
                "sheet_spacing_mm", self.sheet_spacing_mm, "a grating of sheets needs a spacing"
            )
        return self


class PatternSet(Model):
    """One family of projected patterns (trapezoid paper and docs/calibration.md)."""

    kind: Literal["trapezoidal", "sinusoidal", "gray", "white", "black"]
    axis: Literal["x", "y", "both"] = "both"
    period_px: PosFloat = 32.0
    n_steps: Annotated[int, Field(ge=3, le=64)] = 3
    n_bits: Annotated[int, Field(ge=1, le=16)] = 10


class Projector(Model):
    """A DMD projector; its pose is given in the camera frame (``T_cam_proj``)."""

    name: str = "DMD"
    resolution: tuple[ImageSide, ImageSide] = (1024, 768)
    fx_px: PosFloat = 2000.0
    fy_px: PosFloat = 2000.0
    cx_px: float = 512.0
    cy_px: float = 700.0
    dist: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)
    power_mw: PosFloat = 100.0
    _dist = field_validator("dist", mode="before")(five_coefficients)
    T_cam_proj: Pose = Field(
        default_factory=lambda: Pose(rotation_deg=(0.0, -15.0, 0.0), translation_mm=(150, 0, 0))
    )
    #: as-built error of the mount, applied in the projector frame
    #: (``T = T_cam_proj · pose_error``); None: drawn from ``tolerances.projector_pose_*``.
    #: ``T_cam_proj`` is the pose as drawn; ``fx_px`` ... ``dist`` are the as-built optics.
    pose_error: Pose | None = None
    patterns: list[PatternSet] = Field(
        default_factory=lambda: [PatternSet(kind="trapezoidal"), PatternSet(kind="sinusoidal")]
    )

    def model(self) -> CameraModel:
        return CameraModel.from_params(
            self.resolution, self.fx_px, self.fy_px, self.cx_px, self.cy_px, 0.0, self.dist
        )

    def pose_matrix(self) -> Array:
        """``T_cam_proj`` as built (4x4): the drawn pose times the mount error."""
        T = self.T_cam_proj.matrix()
        return T @ self.pose_error.matrix() if self.pose_error is not None else T


class Lighting(Model):
    """Illumination of checkerboard and flat-field frames: a uniform environment of
    ``radiance_w_m2_sr`` (W·m⁻²·sr⁻¹) at ``wavelength_nm`` (the photon energy of white
    light). A diffuse face of reflectance ρ then has radiance ρ·L (docs/rendering.md)."""

    radiance_w_m2_sr: PosFloat = 5.0
    wavelength_nm: Annotated[float, Field(gt=200, lt=2000)] = 550.0
