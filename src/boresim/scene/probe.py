"""The probe (mirrors, housing, laser mount) and its trajectory: stations in the bore
and target poses."""

from __future__ import annotations

from typing import Annotated

from pydantic import (
    Field,
    field_validator,
    model_validator,
)

from boresim.scene.base import (
    MAX_STATIONS,
    Model,
    NonNegFloat,
    Pose,
    PosFloat,
    Vec2,
    field_error,
    per_item,
)

# --------------------------------------------------------------------------- probe


class Mirror(Model):
    """A flat elliptical mirror centred on the probe axis at ``z_mm`` from the camera centre.

    ``angle_deg`` is the angle between the mirror plane and the axis (Shao 2018 Fig. 1: 45° for
    the camera mirror, 22.5° for the laser mirror). The mirror faces +x of the probe frame.
    ``tilt_error_deg`` = (about the probe y axis, about the probe x axis): the as-built
    tilt; a tilt δ of a mirror deflects the reflected ray by 2δ. None: drawn from
    ``tolerances.mirror_tilt_deg``; the nominal rig has none.
    """

    z_mm: float
    angle_deg: float
    width_mm: PosFloat = 30.0
    height_mm: PosFloat = 40.0
    thickness_mm: PosFloat = 3.0
    reflectance: Annotated[float, Field(gt=0, le=1)] = 0.95
    tilt_error_deg: Vec2 | None = None
    #: as-built shift of the mirror's centre along the axis (mm; None: drawn from
    #: ``tolerances.mirror_z_mm``).
    z_error_mm: float | None = None

    @property
    def z_actual_mm(self) -> float:
        """The mirror centre's axial position as built."""
        return self.z_mm + (self.z_error_mm or 0.0)

    @property
    def tilt_deg(self) -> tuple[float, float]:
        """The as-built tilt (0, 0 where none is given)."""
        return tuple(self.tilt_error_deg or (0.0, 0.0))  # type: ignore[return-value]

    @field_validator("angle_deg")
    @classmethod
    def _angle(cls, v: float) -> float:
        if not 0.0 < v < 90.0:
            raise ValueError("mirror angle to the axis must be in (0°, 90°)")
        return v


class Housing(Model):
    """Optional probe tube: an opaque cylinder with a window around the mirrors."""

    outer_diameter_mm: PosFloat = 40.0
    wall_mm: PosFloat = 1.5
    length_mm: PosFloat = 150.0
    window_start_mm: NonNegFloat = 10.0
    window_length_mm: PosFloat = 90.0


class Probe(Model):
    """Shao 2018 Fig. 1: camera at the probe origin looking along +z, laser on the axis at
    ``laser_z_mm`` looking along -z, both mirrors between them."""

    camera_mirror: Mirror = Field(default_factory=lambda: Mirror(z_mm=30.0, angle_deg=45.0))
    laser_mirror: Mirror = Field(
        default_factory=lambda: Mirror(z_mm=80.0, angle_deg=22.5, width_mm=15.0, height_mm=20.0)
    )
    laser_z_mm: float = 120.0
    housing: Housing | None = None
    #: as-built pointing error of the laser module (about the probe x and y axes, °) and
    #: decentring of its exit (probe x, y, mm); None: drawn from ``tolerances.laser_tilt_deg``
    #: and ``laser_offset_mm``. The sheet turns with the module.
    laser_tilt_error_deg: Vec2 | None = None
    laser_offset_error_mm: Vec2 | None = None

    @model_validator(mode="after")
    def _order(self) -> Probe:
        if not 0.0 < self.camera_mirror.z_mm < self.laser_mirror.z_mm < self.laser_z_mm:
            raise field_error(
                "laser_mirror.z_mm",
                self.laser_mirror.z_mm,
                "need 0 < camera_mirror.z_mm < laser_mirror.z_mm < laser_z_mm "
                f"(got {self.camera_mirror.z_mm}, {self.laser_mirror.z_mm}, {self.laser_z_mm})",
            )
        if self.housing and self.housing.wall_mm * 2 >= self.housing.outer_diameter_mm:
            raise field_error("housing.wall_mm", self.housing.wall_mm, "thicker than the tube")
        return self


# --------------------------------------------------------------------------- trajectory


class ProbePose(Model):
    """The probe in the bore frame: ``z_mm`` along the axis, ``roll_deg`` about it, and
    optional decentring / tilt errors."""

    z_mm: float
    roll_deg: float = 0.0
    offset_mm: Vec2 = (0.0, 0.0)
    tilt_deg: Vec2 = (0.0, 0.0)
    #: as-built stage error (z mm, roll °) of the commanded position ``z_mm``, ``roll_deg``
    #: (encoder error); None: drawn from ``tolerances.station_z_mm`` / ``station_roll_deg``.
    #: ``offset_mm`` and ``tilt_deg`` are as-built too (the stage commands neither).
    stage_error: Vec2 | None = None

    def actual(self) -> ProbePose:
        """The pose the probe really has: commanded + stage error."""
        dz, dr = self.stage_error or (0.0, 0.0)
        return self.model_copy(
            update={"z_mm": self.z_mm + dz, "roll_deg": self.roll_deg + dr, "stage_error": None}
        )


class ProbeScan(Model):
    """A regular scan: ``count`` stations from ``z_start_mm`` every ``z_step_mm``, each at
    every roll in ``rolls_deg``."""

    z_start_mm: float
    z_step_mm: float
    count: Annotated[int, Field(ge=1, le=MAX_STATIONS)]
    rolls_deg: list[float] = Field(default_factory=lambda: [0.0], min_length=1)
    #: as-built stage error (z mm, roll °) of each expanded station (count × rolls, in
    #: order); None: drawn from the tolerances.
    stage_errors: list[Vec2] | None = None

    @model_validator(mode="after")
    def _errors(self) -> ProbeScan:
        n = self.count * len(self.rolls_deg)
        if n > MAX_STATIONS:
            raise field_error(
                "count", self.count, f"count × rolls = {n} stations, more than {MAX_STATIONS}"
            )
        per_item("stage_errors", self.stage_errors, n, "station (count × rolls)")
        return self


class Trajectory(Model):
    probe_poses: list[ProbePose] = Field(default_factory=list)
    probe_scan: ProbeScan | None = None
    target_poses: list[Pose] = Field(default_factory=list)

    def probe_stations(self) -> list[ProbePose]:
        """Explicit poses followed by the expanded scan, as commanded (with their as-built
        ``stage_error``; :meth:`ProbePose.actual` gives the pose the probe has)."""
        out = list(self.probe_poses)
        if self.probe_scan is not None:
            s = self.probe_scan
            errs = list(s.stage_errors or [])
            zr = [(s.z_start_mm + i * s.z_step_mm, r) for i in range(s.count) for r in s.rolls_deg]
            out += [
                ProbePose(z_mm=z, roll_deg=r, stage_error=errs[k] if k < len(errs) else None)
                for k, (z, r) in enumerate(zr)
            ]
        return out
