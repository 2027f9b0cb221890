"""The scene: one typed, validated description of everything a rig has.

A scene flows through every stage (``build``, ``render``, ``calibrate_*``). It is written as
TOML by people (presets in ``scenes/``) and stored as JSON inside datasets. Unknown keys are
rejected, and every bad value is reported with its field path, the value and the reason
(:class:`SceneError`).

Units: mm, degrees only where the name says ``_deg``, pixels where it says ``_px``.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
import tomllib
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Annotated, Any, Literal, get_args

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)
from pydantic_core import PydanticCustomError

from boresim.camera import CameraModel
from boresim.transforms import Array, euler_xyz_deg, make_T

SCHEMA_VERSION = 1

PosFloat = Annotated[float, Field(gt=0)]
NonNegFloat = Annotated[float, Field(ge=0)]
Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]
#: one side of a camera image or a projector's DMD (px)
ImageSide = Annotated[int, Field(gt=0, le=16384)]
#: an as-built tolerance bound (mm, degrees): a bound past these is no longer a tolerance
ToleranceMm = Annotated[float, Field(ge=0, le=10)]
ToleranceDeg = Annotated[float, Field(ge=0, le=10)]
#: the most probe stations a trajectory may expand to
MAX_STATIONS = 10000
#: ``auto`` or a Mitsuba variant name (scalar_/llvm_/cuda_ [ad_] mono|rgb|spectral ...)
VARIANT_PATTERN = r"^(auto|(scalar|llvm|cuda)(_ad)?_(mono|rgb|spectral)(_polarized)?(_double)?)$"


class SceneError(ValueError):
    """A scene failed to load or validate.

    ``problems`` holds one ``(path, value, reason)`` per bad field, e.g.
    ``("part.sections.2.depth_mm", 20.0, "groove deeper than the wall (15 mm)")``.
    """

    def __init__(self, problems: Sequence[tuple[str, Any, str]], source: str = "") -> None:
        self.problems = list(problems)
        self.source = source
        where = f"{source}: " if source else ""
        lines = [
            f"{where}{p} = {v!r}: {r}" if v is not _MISSING else f"{where}{p}: {r}"
            for p, v, r in self.problems
        ]
        super().__init__("\n".join(lines))


_MISSING = object()


def field_error(field: str, value: Any, reason: str) -> PydanticCustomError:
    """An error for a model validator that names the sub-field that is wrong."""
    return PydanticCustomError(
        "scene_field", "{reason}", {"field": field, "value": value, "reason": reason}
    )


def _five_coefficients(v: Any) -> Any:
    if isinstance(v, list | tuple) and len(v) != 5:
        raise ValueError(f"needs 5 coefficients (k1, k2, p1, p2, k3), got {len(v)}")
    return v


def _per_item(field: str, values: list[Any] | None, n: int, what: str) -> None:
    """An as-built list must have one value per item (a SceneError naming the field)."""
    if values is not None and len(values) != n:
        raise field_error(field, values, f"needs {n} values, one per {what} (got {len(values)})")


#: No number in a scene is larger than this (mm, px, s, mW, e⁻, ...): beyond any rig's
#: scale it is a typo that would fail late (a 1e30 mm part breaks the CAD kernel).
MAX_MAGNITUDE = 1e7


def _has_type(annotation: Any, types: tuple[type, ...]) -> bool:
    if annotation in types:
        return True
    return any(_has_type(a, types) for a in get_args(annotation))


def _numbers(v: Any) -> Iterator[Any]:
    """The numbers (bools included) of a raw field value, through lists and tuples."""
    if isinstance(v, bool | int | float):
        yield v
    elif isinstance(v, list | tuple):
        for x in v:
            yield from _numbers(x)


class Model(BaseModel):
    """Base of all scene models: unknown keys are errors; assignment is re-validated; no
    float may be NaN or infinite (they would fail late, or hang the CAD kernel); ``true``
    is not a number; no number exceeds :data:`MAX_MAGNITUDE`."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True, allow_inf_nan=False)

    @model_validator(mode="before")
    @classmethod
    def _plain_numbers(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return data
        for name, v in data.items():
            f = cls.model_fields.get(name)
            if f is None:
                continue  # an unknown key: refused by extra="forbid"
            if not _has_type(f.annotation, (int, float)):
                continue  # strings, flags, models: their own validation
            allows_bool = _has_type(f.annotation, (bool,))
            for x in _numbers(v):
                if isinstance(x, bool):
                    if not allows_bool:
                        raise field_error(name, v, "true/false is not a number")
                elif name != "seed" and math.isfinite(x) and abs(x) > MAX_MAGNITUDE:
                    raise field_error(
                        name, v, f"|{x:g}| is beyond any rig's scale (limit {MAX_MAGNITUDE:g})"
                    )
        return data


# --------------------------------------------------------------------------- poses


class Pose(Model):
    """A rigid pose: extrinsic x-y-z rotation (``Rz @ Ry @ Rx``) then translation."""

    rotation_deg: Vec3 = (0.0, 0.0, 0.0)
    translation_mm: Vec3 = (0.0, 0.0, 0.0)
    #: step-target poses only: the operator aligns row k with the laser sheet (seed 1's
    #: Table-2 check view, the stripe along the row), so the pose is corrected by the small
    #: rotation and shift that put row k in the as-built sheet plane.
    align_row_to_sheet: Annotated[int, Field(ge=0)] | None = None

    def matrix(self) -> Array:
        return make_T(euler_xyz_deg(self.rotation_deg), self.translation_mm)


# --------------------------------------------------------------------------- parts

Orientation = Literal["axial", "ring"]


class SteppedGroove(Model):
    """A staircase groove: step k (1-based) is ``k * step_depth_mm`` deep.

    ``ring``: the steps follow each other along the axis, each a full ring of
    ``step_width_mm`` axial width. ``axial``: the groove runs along the axis over
    ``length_mm`` and the steps follow each other around the circumference, each
    ``step_width_mm`` wide as an arc on the bore surface, starting at ``azimuth_deg``.
    """

    kind: Literal["stepped"] = "stepped"
    orientation: Orientation = "axial"
    start_mm: NonNegFloat
    length_mm: PosFloat
    n_steps: Annotated[int, Field(ge=1, le=50)] = 4
    step_depth_mm: PosFloat = 1.0
    step_width_mm: PosFloat = 4.0
    azimuth_deg: float = 0.0
    #: as-built machining error of each step's depth (mm, one per step; None: drawn from
    #: ``tolerances.groove_depth_mm``). Step k's floor lies at ``k·step_depth_mm + e_k``.
    step_depth_errors_mm: list[float] | None = None

    def step_depths_mm(self) -> list[float]:
        """Depth of each step's floor below the bore surface (mm), as built."""
        e = self.step_depth_errors_mm or [0.0] * self.n_steps
        return [k * self.step_depth_mm + e[k - 1] for k in range(1, self.n_steps + 1)]

    @property
    def max_depth_mm(self) -> float:
        return self.n_steps * self.step_depth_mm

    @property
    def footprint_mm(self) -> float:
        """Extent along the run of the features: axial (ring) or arc length (axial)."""
        return self.n_steps * self.step_width_mm

    @model_validator(mode="after")
    def _fits(self) -> SteppedGroove:
        _per_item("step_depth_errors_mm", self.step_depth_errors_mm, self.n_steps, "step")
        if self.orientation == "ring" and self.footprint_mm > self.length_mm + 1e-9:
            raise field_error(
                "length_mm",
                self.length_mm,
                f"{self.n_steps} ring steps of {self.step_width_mm} mm need "
                f"{self.footprint_mm} mm along the axis",
            )
        return self


class GrooveArray(Model):
    """``count`` identical grooves at equal ``pitch_mm`` (centre to centre).

    ``ring``: ring grooves spaced along the axis, the first starting at ``start_mm``.
    ``axial``: grooves running along the axis over ``length_mm``, spaced around the
    circumference (pitch and width as arcs on the bore surface) from ``azimuth_deg``.
    """

    kind: Literal["array"] = "array"
    orientation: Orientation = "ring"
    start_mm: NonNegFloat
    length_mm: PosFloat
    count: Annotated[int, Field(ge=1, le=500)] = 5
    width_mm: PosFloat = 3.0
    depth_mm: PosFloat = 1.0
    pitch_mm: PosFloat = 8.0
    azimuth_deg: float = 0.0
    #: as-built machining error of each groove's depth (mm, one per groove; None: drawn
    #: from ``tolerances.groove_depth_mm``).
    depth_errors_mm: list[float] | None = None

    def groove_depths_mm(self) -> list[float]:
        """Depth of each groove (mm), as built."""
        e = self.depth_errors_mm or [0.0] * self.count
        return [self.depth_mm + e[j] for j in range(self.count)]

    @property
    def max_depth_mm(self) -> float:
        return self.depth_mm

    @property
    def footprint_mm(self) -> float:
        return (self.count - 1) * self.pitch_mm + self.width_mm

    @model_validator(mode="after")
    def _fits(self) -> GrooveArray:
        _per_item("depth_errors_mm", self.depth_errors_mm, self.count, "groove")
        if self.pitch_mm <= self.width_mm and self.count > 1:
            raise field_error(
                "pitch_mm",
                self.pitch_mm,
                f"pitch must exceed the groove width ({self.width_mm} mm) or grooves merge",
            )
        if self.orientation == "ring" and self.footprint_mm > self.length_mm + 1e-9:
            raise field_error(
                "length_mm",
                self.length_mm,
                f"{self.count} ring grooves at {self.pitch_mm} mm pitch need "
                f"{self.footprint_mm} mm along the axis",
            )
        return self


Section = Annotated[SteppedGroove | GrooveArray, Field(discriminator="kind")]


def _default_sections() -> list[Section]:
    return [
        SteppedGroove(start_mm=20.0, length_mm=50.0, n_steps=4, orientation="axial"),
        SteppedGroove(start_mm=90.0, length_mm=50.0, n_steps=5, orientation="axial"),
        GrooveArray(start_mm=160.0, length_mm=50.0, count=5, depth_mm=1.0, pitch_mm=10.0),
        GrooveArray(start_mm=230.0, length_mm=50.0, count=5, depth_mm=2.0, pitch_mm=10.0),
    ]


class CalibrationCylinder(Model):
    """Seed 1 §3.1: a thick-walled cylinder with groove sections cut into its bore.

    Default bore diameter 100 mm (seed 1 gives none; see docs/geometry.md). The bore frame
    has z along the axis from the start face, azimuth measured from +x towards +y.
    """

    kind: Literal["calibration_cylinder"] = "calibration_cylinder"
    bore_diameter_mm: PosFloat = 100.0
    outer_diameter_mm: PosFloat = 130.0
    length_mm: PosFloat = 300.0
    sections: list[Section] = Field(default_factory=_default_sections)

    @property
    def bore_radius_mm(self) -> float:
        return self.bore_diameter_mm / 2.0

    @property
    def wall_mm(self) -> float:
        return (self.outer_diameter_mm - self.bore_diameter_mm) / 2.0

    @model_validator(mode="after")
    def _consistent(self) -> CalibrationCylinder:
        if self.outer_diameter_mm <= self.bore_diameter_mm:
            raise field_error(
                "outer_diameter_mm",
                self.outer_diameter_mm,
                f"must exceed the bore diameter ({self.bore_diameter_mm} mm)",
            )
        circumference = math.pi * self.bore_diameter_mm
        spans: list[tuple[float, float, int]] = []
        for i, s in enumerate(self.sections):
            depth_field = "depth_mm" if isinstance(s, GrooveArray) else "n_steps"
            depth_value = s.depth_mm if isinstance(s, GrooveArray) else s.n_steps
            if s.max_depth_mm >= self.wall_mm:
                raise field_error(
                    f"sections.{i}.{depth_field}",
                    depth_value,
                    f"groove {s.max_depth_mm} mm deep is not shallower than the wall "
                    f"({self.wall_mm} mm)",
                )
            if s.start_mm + s.length_mm > self.length_mm + 1e-9:
                raise field_error(
                    f"sections.{i}.length_mm",
                    s.length_mm,
                    f"section ends at {s.start_mm + s.length_mm} mm, beyond the cylinder "
                    f"({self.length_mm} mm)",
                )
            if s.orientation == "axial" and s.footprint_mm >= circumference:
                raise field_error(
                    f"sections.{i}.orientation",
                    s.orientation,
                    f"features span {s.footprint_mm:.1f} mm of arc, more than the "
                    f"circumference ({circumference:.1f} mm)",
                )
            spans.append((s.start_mm, s.start_mm + s.length_mm, i))
        spans.sort()
        for (_, e0, i0), (s1, _, i1) in itertools.pairwise(spans):
            if s1 < e0 - 1e-9:
                raise field_error(
                    f"sections.{i1}.start_mm",
                    self.sections[i1].start_mm,
                    f"overlaps section {i0}, which ends at {e0} mm",
                )
        return self


class WearProfile(Model):
    """Bore diameter growth (erosion) along the axis, linear between the given points."""

    z_mm: list[float] = Field(min_length=2)
    diameter_growth_mm: list[NonNegFloat] = Field(min_length=2)

    @model_validator(mode="after")
    def _shape(self) -> WearProfile:
        if len(self.z_mm) != len(self.diameter_growth_mm):
            raise field_error(
                "diameter_growth_mm",
                self.diameter_growth_mm,
                f"needs one value per z_mm point ({len(self.z_mm)})",
            )
        if any(b <= a for a, b in itertools.pairwise(self.z_mm)):
            raise field_error("z_mm", self.z_mm, "must be strictly increasing")
        return self

    def growth_at(self, z_mm: Any) -> Any:
        """Diameter growth (mm) at axial positions ``z_mm``; held constant past the ends."""
        return np.interp(z_mm, self.z_mm, self.diameter_growth_mm)


class Pit(Model):
    kind: Literal["pit"] = "pit"
    id: str
    z_mm: float
    azimuth_deg: float
    diameter_mm: PosFloat
    depth_mm: PosFloat


class Scratch(Model):
    """A straight shallow cut on the bore surface; ``angle_deg`` from the axis direction."""

    kind: Literal["scratch"] = "scratch"
    id: str
    z_mm: float
    azimuth_deg: float
    length_mm: PosFloat
    width_mm: PosFloat = 0.2
    depth_mm: PosFloat = 0.05
    angle_deg: float = 0.0


class Crack(Model):
    """A narrow deep slit (a thin scratch, ``width_mm`` ≪ ``depth_mm``)."""

    kind: Literal["crack"] = "crack"
    id: str
    z_mm: float
    azimuth_deg: float
    length_mm: PosFloat
    width_mm: PosFloat = 0.05
    depth_mm: PosFloat = 0.3
    angle_deg: float = 90.0


Defect = Annotated[Pit | Scratch | Crack, Field(discriminator="kind")]


class RifledBore(Model):
    """A rifled bore: ``n_grooves`` helical grooves cut into a bore of diameter ``caliber_mm``.

    ``caliber_mm`` is the land (bore) diameter; groove floors lie at
    ``caliber_mm / 2 + groove_depth_mm``. Widths are arcs on the land surface. The twist is
    given in calibres per turn (``twist_calibers``) or as the helix angle to the axis
    (``twist_angle_deg``), not both.
    """

    kind: Literal["rifled_bore"] = "rifled_bore"
    caliber_mm: PosFloat = 30.0
    outer_diameter_mm: PosFloat = 60.0
    length_mm: PosFloat = 150.0
    n_grooves: Annotated[int, Field(ge=1, le=200)] = 16
    groove_width_mm: PosFloat = 3.5
    land_width_mm: PosFloat | None = None
    groove_depth_mm: PosFloat = 0.5
    twist_calibers: PosFloat | None = 28.0
    twist_angle_deg: float | None = None
    right_hand: bool = True
    wear: WearProfile | None = None
    defects: list[Defect] = Field(default_factory=list)

    @property
    def bore_radius_mm(self) -> float:
        return self.caliber_mm / 2.0

    @property
    def pitch_arc_mm(self) -> float:
        return math.pi * self.caliber_mm / self.n_grooves

    @property
    def land_width_resolved_mm(self) -> float:
        return self.pitch_arc_mm - self.groove_width_mm

    @property
    def helix_angle_rad(self) -> float:
        """Angle of the grooves to the axis: tan α = π·caliber / twist length."""
        if self.twist_angle_deg is not None:
            return math.radians(self.twist_angle_deg)
        assert self.twist_calibers is not None
        return math.atan(math.pi / self.twist_calibers)

    @property
    def twist_length_mm(self) -> float:
        """Axial length of one full turn (inf for straight grooves)."""
        a = self.helix_angle_rad
        return math.inf if a == 0.0 else math.pi * self.caliber_mm / math.tan(a)

    @model_validator(mode="before")
    @classmethod
    def _twist_given_as_angle(cls, data: Any) -> Any:
        # twist_calibers has a default and TOML has no null: a scene that gives the helix
        # angle (and a JSON scene written without the None) means "no calibres per turn".
        if isinstance(data, dict) and "twist_angle_deg" in data and "twist_calibers" not in data:
            data = {**data, "twist_calibers": None}
        return data

    @model_validator(mode="after")
    def _consistent(self) -> RifledBore:
        wall = (self.outer_diameter_mm - self.caliber_mm) / 2.0
        if wall <= 0:
            raise field_error(
                "outer_diameter_mm",
                self.outer_diameter_mm,
                f"must exceed the caliber ({self.caliber_mm} mm)",
            )
        max_wear = max(self.wear.diameter_growth_mm) / 2.0 if self.wear else 0.0
        if self.groove_depth_mm + max_wear >= wall:
            raise field_error(
                "groove_depth_mm",
                self.groove_depth_mm,
                f"groove (plus wear) is not shallower than the wall ({wall} mm)",
            )
        if self.groove_width_mm >= self.pitch_arc_mm:
            raise field_error(
                "groove_width_mm",
                self.groove_width_mm,
                f"{self.n_grooves} grooves of this width leave no land (pitch "
                f"{self.pitch_arc_mm:.4f} mm of arc)",
            )
        if self.land_width_mm is not None and not math.isclose(
            self.land_width_mm, self.land_width_resolved_mm, abs_tol=1e-3
        ):
            raise field_error(
                "land_width_mm",
                self.land_width_mm,
                f"lands and grooves must fill the circumference: expected "
                f"{self.land_width_resolved_mm:.4f} mm",
            )
        if (self.twist_calibers is None) == (self.twist_angle_deg is None):
            raise field_error(
                "twist_calibers",
                self.twist_calibers,
                "give exactly one of twist_calibers and twist_angle_deg",
            )
        if self.twist_angle_deg is not None and not 0.0 <= self.twist_angle_deg < 45.0:
            raise field_error("twist_angle_deg", self.twist_angle_deg, "must be in [0°, 45°)")
        ids = [d.id for d in self.defects]
        for i, d in enumerate(self.defects):
            if not 0.0 <= d.z_mm <= self.length_mm:
                raise field_error(
                    f"defects.{i}.z_mm", d.z_mm, f"outside the bore (0 to {self.length_mm} mm)"
                )
            if d.depth_mm >= wall - self.groove_depth_mm:
                raise field_error(f"defects.{i}.depth_mm", d.depth_mm, "deeper than the wall")
            if ids.count(d.id) > 1:
                raise field_error(f"defects.{i}.id", d.id, "defect ids must be unique")
        return self


Part = Annotated[CalibrationCylinder | RifledBore, Field(discriminator="kind")]


# --------------------------------------------------------------------------- probe


class Mirror(Model):
    """A flat elliptical mirror centred on the probe axis at ``z_mm`` from the camera centre.

    ``angle_deg`` is the angle between the mirror plane and the axis (seed 1 Fig. 1: 45° for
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
    """Seed 1 Fig. 1: camera at the probe origin looking along +z, laser on the axis at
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
    """Pinhole + Brown camera (docs/conventions.md). Defaults: JAI CM-140 near seed 1 Table 1."""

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

    _dist = field_validator("dist", mode="before")(_five_coefficients)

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
    """One family of projected patterns (seed 2 and docs/calibration.md)."""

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
    _dist = field_validator("dist", mode="before")(_five_coefficients)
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
    """Seed 1's 3D step target: ``n_steps`` steps, each face carrying a row of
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
        _per_item("step_height_errors_mm", self.step_height_errors_mm, self.n_steps, "step")
        _per_item("point_errors_mm", self.point_errors_mm, self.n_steps, "step")
        for k, row in enumerate(self.point_errors_mm or []):
            _per_item(f"point_errors_mm.{k}", row, self.n_points, "point")
        span = (self.n_points - 1) * self.point_spacing_mm + self.point_diameter_mm
        if span > self.width_mm:
            raise field_error(
                "n_points",
                self.n_points,
                f"a row spans {span} mm, wider than the target ({self.width_mm} mm)",
            )
        return self


Target = Annotated[Checkerboard | StepTarget, Field(discriminator="kind")]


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
        _per_item("stage_errors", self.stage_errors, n, "station (count × rolls)")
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


class Lighting(Model):
    """Illumination of checkerboard and flat-field frames: a uniform environment of
    ``radiance_w_m2_sr`` (W·m⁻²·sr⁻¹) at ``wavelength_nm`` (the photon energy of white
    light). A diffuse face of reflectance ρ then has radiance ρ·L (docs/rendering.md)."""

    radiance_w_m2_sr: PosFloat = 5.0
    wavelength_nm: Annotated[float, Field(gt=200, lt=2000)] = 550.0


# --------------------------------------------------------------------------- settings


class MeshSettings(Model):
    """Tessellation of the CAD parts. ``tolerance_mm`` bounds the chord error (the largest
    distance between the mesh and the exact surface) of curved faces."""

    tolerance_mm: Annotated[float, Field(ge=1e-4, le=10)] = 0.002
    angular_tolerance_deg: Annotated[float, Field(ge=0.5, le=45)] = 1.0


class Tolerances(Model):
    """Bounds (±) of the as-built deviations from the nominal rig. Where the scene does not
    give an as-built value it is drawn uniformly within ± its bound with the scene seed
    (:func:`boresim.rig.as_built`); all zero is the ``ideal`` rig. Defaults and sources:
    docs/rig.md."""

    #: print scale error of a laser-printed board, per axis (relative): ±0.2 %
    board_scale_rel: Annotated[float, Field(ge=0, le=0.1)] = 0.002
    #: machined step heights of the 3D step target: ±5 µm
    step_height_mm: ToleranceMm = 0.005
    #: the step target's dot positions along their rows (drilled / engraved): ±10 µm
    dot_position_mm: ToleranceMm = 0.01
    #: machined groove and step depths of the calibration cylinder: ±5 µm
    groove_depth_mm: ToleranceMm = 0.005
    #: a mirror glued into the probe, per axis: ±0.1°
    mirror_tilt_deg: ToleranceDeg = 0.1
    #: a mirror's seat along the probe axis (machined mount): ±50 µm
    mirror_z_mm: ToleranceMm = 0.05
    #: the laser line module's pointing in its mount, per axis: ±0.1°
    laser_tilt_deg: ToleranceDeg = 0.1
    #: the laser module's decentring in its bore, per axis: ±50 µm
    laser_offset_mm: ToleranceMm = 0.05
    #: the projector's mount, per axis: ±0.2° and ±0.5 mm
    projector_pose_deg: ToleranceDeg = 0.2
    projector_pose_mm: ToleranceMm = 0.5
    #: linear-stage encoder error of a station's axial position: ±10 µm
    station_z_mm: ToleranceMm = 0.01
    #: rotary-stage error of a station's roll: ±0.02°
    station_roll_deg: ToleranceDeg = 0.02

    @classmethod
    def ideal(cls) -> Tolerances:
        """All bounds zero: every as-built value equals its nominal one."""
        return cls(**dict.fromkeys(cls.model_fields, 0.0))


class RenderSettings(Model):
    variant: Annotated[str, Field(pattern=VARIANT_PATTERN)] = "auto"
    spp: Annotated[int, Field(ge=1, le=65536)] = 16
    max_depth: Annotated[int, Field(ge=1, le=64)] = 3
    oversample: Annotated[int, Field(ge=1, le=8)] = 2
    sensor_noise: bool = True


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


# --------------------------------------------------------------------------- I/O


def _format_loc(loc: Iterable[Any]) -> str:
    # Discriminated unions add the tag to the path ("part.calibration_cylinder.length_mm");
    # drop it so the path is the one a user writes.
    parts = [str(p) for p in loc]
    tags = {
        "calibration_cylinder",
        "rifled_bore",
        "stepped",
        "array",
        "pit",
        "scratch",
        "crack",
        "checkerboard",
        "step_target",
    }
    return ".".join(p for p in parts if p not in tags)


def _problems(err: ValidationError) -> list[tuple[str, Any, str]]:
    out = []
    for e in err.errors(include_url=False):
        path = _format_loc(e["loc"])
        ctx = e.get("ctx") or {}
        if e["type"] == "scene_field":
            path = f"{path}.{ctx['field']}" if path else ctx["field"]
            out.append((path, ctx["value"], ctx["reason"]))
        elif e["type"] == "extra_forbidden":
            out.append((path, _MISSING, "unknown key"))
        elif e["type"] == "missing":
            out.append((path, _MISSING, "required field is missing"))
        else:
            msg = e["msg"].removeprefix("Value error, ")
            out.append((path, e.get("input", _MISSING), msg))
    return out


def scene_from_dict(data: dict[str, Any], source: str = "") -> Scene:
    """Validate a plain dict into a :class:`Scene`, raising :class:`SceneError`."""
    try:
        return Scene.model_validate(data)
    except ValidationError as err:
        raise SceneError(_problems(err), source) from None


def scene_to_dict(scene: Scene) -> dict[str, Any]:
    """Plain JSON-able dict; ``None`` fields are left out (TOML has no null)."""
    return scene.model_dump(mode="json", exclude_none=True)


_TOML_ARRAY = re.compile(r"= \[\n((?:    [^\[\]{}\n]+,\n)+)\]")


def dumps_toml(scene: Scene) -> str:
    """TOML for people: arrays of plain values stay on one line (``image_size = [1392, 1040]``)."""
    import tomli_w

    text = tomli_w.dumps(scene_to_dict(scene))
    return _TOML_ARRAY.sub(
        lambda m: "= [" + ", ".join(v.strip().rstrip(",") for v in m.group(1).splitlines()) + "]",
        text,
    )


def dumps_json(scene: Scene) -> str:
    return json.dumps(scene_to_dict(scene), indent=2, sort_keys=True)


def _with_overrides(data: dict[str, Any], overrides: Sequence[str], source: str) -> Scene:
    """Apply ``--set`` overrides and validate. A value parsed as TOML that lands on a string
    field (``--set camera.name=2024``) is taken as the text the user typed."""
    d = apply_overrides(data, overrides)
    try:
        return Scene.model_validate(d)
    except ValidationError as err:
        raw = {k.strip(): v for k, _, v in (o.partition("=") for o in overrides)}
        retry = [
            path
            for e in err.errors(include_url=False)
            if e["type"] == "string_type" and (path := _format_loc(e["loc"])) in raw
        ]
        if not retry:
            raise SceneError(_problems(err), source) from None
        d = apply_overrides(d, [f"{p}={json.dumps(raw[p])}" for p in retry])
        return scene_from_dict(d, source)


def loads_toml(text: str, overrides: Sequence[str] = (), source: str = "") -> Scene:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise SceneError([("(file)", _MISSING, f"not valid TOML: {err}")], source) from None
    except RecursionError:
        problem = ("(file)", _MISSING, "nested too deeply to be a scene")
        raise SceneError([problem], source) from None
    return _with_overrides(data, overrides, source)


def load_scene(path: str | Path, overrides: Sequence[str] = ()) -> Scene:
    """Load a scene from ``.toml`` or ``.json``, apply ``--set`` overrides, validate."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise SceneError([("(file)", str(path), err.strerror or str(err))]) from None
    except UnicodeDecodeError as err:
        raise SceneError([("(file)", str(path), f"not UTF-8 text ({err.reason})")]) from None
    if path.suffix == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as err:
            raise SceneError([("(file)", _MISSING, f"not valid JSON: {err}")], str(path)) from None
        if not isinstance(data, dict):
            raise SceneError([("(file)", _MISSING, "a scene is a JSON object")], str(path))
        return _with_overrides(data, overrides, str(path))
    return loads_toml(text, overrides, str(path))


def save_scene(scene: Scene, path: str | Path) -> None:
    """Write a scene as TOML or JSON (by suffix), atomically."""
    path = Path(path)
    text = dumps_json(scene) if path.suffix == ".json" else dumps_toml(scene)
    from boresim.dataset import atomic_write_bytes

    atomic_write_bytes(path, text.encode())


def _parse_value(text: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text  # a bare word is a string: --set camera.name=Basler


def apply_overrides(data: dict[str, Any], overrides: Sequence[str]) -> dict[str, Any]:
    """Apply ``path.to.field=value`` overrides (values parsed as TOML) to a scene dict.

    List items are addressed by index (``part.sections.0.depth_mm=2``). Missing tables are
    created, so ``--set laser.power_mw=100`` adds a laser with defaults otherwise.
    """
    data = json.loads(json.dumps(data))  # deep copy; TOML data is JSON-compatible
    for ov in overrides:
        key, sep, raw = ov.partition("=")
        key = key.strip()
        if not sep or not key:
            raise SceneError([(ov, _MISSING, "an override reads path.to.field=value")])
        node: Any = data
        parts = key.split(".")
        for i, p in enumerate(parts):
            last = i == len(parts) - 1
            if isinstance(node, list):
                if not p.isdigit() or int(p) >= len(node):
                    where = ".".join(parts[: i + 1])
                    raise SceneError([(where, _MISSING, f"no item {p} (list of {len(node)})")])
                if last:
                    node[int(p)] = _parse_value(raw)
                else:
                    node = node[int(p)]
            elif isinstance(node, dict):
                if last:
                    node[p] = _parse_value(raw)
                else:
                    node = node.setdefault(p, {})
            else:
                where = ".".join(parts[:i])
                raise SceneError([(where, node, "is a value, not a table")])
    return data


def scene_hash(scene: Scene, fields: Sequence[str] | None = None) -> str:
    """SHA-256 (hex, 16 chars) of the canonical JSON of the scene or of some top-level fields.

    ``scene_hash(scene, ["part", "probe", "target", "mesh"])`` keys the geometry cache.
    """
    d = scene_to_dict(scene)
    if fields is not None:
        d = {k: d.get(k) for k in fields}
    blob = json.dumps(d, sort_keys=True, separators=(",", ":")).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def with_image_scale(scene: Scene, scale: float) -> Scene:
    """The scene with its camera image scaled by ``scale`` (e.g. 0.5 for half size).

    Focal lengths and the principal point scale with the image so every ray lands on the
    scaled image point; pixel centres stay aligned (``c' = (c + 0.5)·scale − 0.5``). Tests
    and ``--fast`` runs use it to render small images of full-size presets.
    """
    if not scale > 0:
        raise SceneError([("scale", scale, "must be positive")])
    c = scene.camera
    w, h = c.image_size
    overrides = [
        f"camera.image_size=[{max(1, round(w * scale))}, {max(1, round(h * scale))}]",
        f"camera.fx_px={c.fx_px * scale!r}",
        f"camera.fy_px={c.fy_px * scale!r}",
        f"camera.skew_px={c.skew_px * scale!r}",
        f"camera.cx_px={(c.cx_px + 0.5) * scale - 0.5!r}",
        f"camera.cy_px={(c.cy_px + 0.5) * scale - 0.5!r}",
    ]
    return scene_from_dict(apply_overrides(scene_to_dict(scene), overrides))
