"""The root model: :class:`Scene`, everything a rig has."""

from __future__ import annotations

from typing import Annotated

from pydantic import (
    Field,
    field_validator,
    model_validator,
)

from boresim.scene.base import (
    SCHEMA_VERSION,
    Model,
    field_error,
)
from boresim.scene.camera import Camera
from boresim.scene.emitters import Laser, Lighting, Projector
from boresim.scene.parts import CalibrationCylinder, Part
from boresim.scene.probe import Probe, Trajectory
from boresim.scene.settings import MeshSettings, RenderSettings, Tolerances
from boresim.scene.targets import Target

# --------------------------------------------------------------------------- scene


class Scene(Model):
    """Everything a rig has. See docs/conventions.md."""

    schema_version: int = SCHEMA_VERSION
    name: Annotated[str, Field(min_length=1, max_length=200)]
    description: str = ""
    seed: Annotated[int, Field(ge=0)] = 0
    part: Part | None = None
    probe: Probe | None = None
    camera: Camera = Field(default_factory=Camera)
    laser: Laser | None = None
    projector: Projector | None = None
    target: Target | None = None
    lighting: Lighting | None = None
    trajectory: Trajectory = Field(default_factory=Trajectory)
    render: RenderSettings = Field(default_factory=RenderSettings)
    mesh: MeshSettings = Field(default_factory=MeshSettings)
    tolerances: Tolerances = Field(default_factory=Tolerances)

    @field_validator("schema_version")
    @classmethod
    def _version(cls, v: int) -> int:
        if v != SCHEMA_VERSION:
            raise ValueError(f"this boresim reads schema_version {SCHEMA_VERSION}")
        return v

    @model_validator(mode="after")
    def _fits_in_bore(self) -> Scene:
        if self.probe and self.probe.housing and self.part:
            bore_d = (
                self.part.bore_diameter_mm
                if isinstance(self.part, CalibrationCylinder)
                else self.part.caliber_mm
            )
            if self.probe.housing.outer_diameter_mm >= bore_d:
                raise field_error(
                    "probe.housing.outer_diameter_mm",
                    self.probe.housing.outer_diameter_mm,
                    f"the probe does not fit in the bore ({bore_d} mm)",
                )
        if self.part is not None:
            n_explicit = len(self.trajectory.probe_poses)
            for i, p in enumerate(self.trajectory.probe_stations()):
                if not 0.0 <= p.z_mm <= self.part.length_mm:
                    where = (
                        f"trajectory.probe_poses.{i}.z_mm"
                        if i < n_explicit
                        else "trajectory.probe_scan"
                    )
                    raise field_error(
                        where,
                        p.z_mm,
                        f"probe station at z = {p.z_mm} mm is outside the part "
                        f"(0 to {self.part.length_mm} mm)",
                    )
        return self
