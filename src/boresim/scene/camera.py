"""The camera and its sensor (pinhole + Brown optics, EMVA 1288 noise)."""

from __future__ import annotations

from typing import Annotated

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
    PosFloat,
    field_error,
    five_coefficients,
)

# --------------------------------------------------------------------------- camera


class Sensor(Model):
    """EMVA 1288 linear sensor model (docs/rendering.md)."""

    quantum_efficiency: Annotated[float, Field(gt=0, le=1)] = 0.35
    gain_dn_per_e: PosFloat = 0.064
    read_noise_e: NonNegFloat = 10.0
    dark_current_e_per_s: NonNegFloat = 5.0
    full_well_e: PosFloat = 16000.0
    bit_depth: Annotated[int, Field(ge=8, le=16)] = 10
    black_level_dn: NonNegFloat = 0.0
    pixel_pitch_um: Annotated[float, Field(ge=0.1, le=100)] = 4.65


class Camera(Model):
    """Pinhole + Brown camera (docs/conventions.md). Defaults: JAI CM-140 near Shao 2018 Table 1."""

    name: str = "JAI CM-140"
    image_size: tuple[ImageSide, ImageSide] = (1392, 1040)
    fx_px: PosFloat = 1970.478
    fy_px: PosFloat = 1973.910
    cx_px: float = 666.158
    cy_px: float = 543.303
    skew_px: float = 0.0
    dist: tuple[float, float, float, float, float] = (-0.091, 0.168, 0.0, 0.0, 0.0)
    exposure_s: Annotated[float, Field(gt=0, le=3600)] = 0.01
    aperture_radius_mm: NonNegFloat = 0.0
    focus_distance_mm: PosFloat | None = None
    #: f-number of the radiometric pupil of a pinhole render (``aperture_radius_mm = 0``):
    #: sets the photon budget only; the image stays sharp. Ignored with a thin lens.
    f_number: Annotated[float, Field(ge=0.5, le=256)] = 8.0
    #: The lens's datasheet focal length (mm): the rig's nominal camera is
    #: ``fx = fy = f / pixel pitch`` with the principal point at the image centre and no
    #: distortion. None: the as-built ``fx_px · pitch`` rounded to 0.1 mm, as a datasheet
    #: states it. The ``fx_px`` ... ``dist`` fields are the as-built (true) camera.
    lens_focal_length_mm: PosFloat | None = None
    sensor: Sensor = Field(default_factory=Sensor)

    _dist = field_validator("dist", mode="before")(five_coefficients)

    @model_validator(mode="after")
    def _principal_point(self) -> Camera:
        w, h = self.image_size
        if not 0.0 <= self.cx_px < w:
            raise field_error("cx_px", self.cx_px, f"principal point outside the image (0..{w})")
        if not 0.0 <= self.cy_px < h:
            raise field_error("cy_px", self.cy_px, f"principal point outside the image (0..{h})")
        if self.aperture_radius_mm > 0 and self.focus_distance_mm is None:
            raise field_error(
                "focus_distance_mm", None, "a thin lens (aperture_radius_mm > 0) needs a focus"
            )
        return self

    def model(self) -> CameraModel:
        return CameraModel.from_params(
            self.image_size,
            self.fx_px,
            self.fy_px,
            self.cx_px,
            self.cy_px,
            self.skew_px,
            self.dist,
        )
