"""The parts a probe inspects: the calibration cylinder and its groove sections (Shao 2018
§3.1), the rifled bore with its wear and defects."""

from __future__ import annotations

import itertools
import math
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    Field,
    model_validator,
)

from boresim.scene.base import (
    Model,
    NonNegFloat,
    PosFloat,
    field_error,
    per_item,
)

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
        per_item("step_depth_errors_mm", self.step_depth_errors_mm, self.n_steps, "step")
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
        per_item("depth_errors_mm", self.depth_errors_mm, self.count, "groove")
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
    """Shao 2018 §3.1: a thick-walled cylinder with groove sections cut into its bore.

    Default bore diameter 100 mm (Shao 2018 gives none; see docs/geometry.md). The bore frame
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
