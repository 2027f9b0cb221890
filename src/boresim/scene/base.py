"""The scene's building blocks: the base model (no unknown keys, no NaN, no
magnitudes beyond any rig), the shared field types, :class:`SceneError` and poses."""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from typing import Annotated, Any, get_args

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    model_validator,
)
from pydantic_core import PydanticCustomError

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
            f"{where}{p} = {v!r}: {r}" if v is not MISSING else f"{where}{p}: {r}"
            for p, v, r in self.problems
        ]
        super().__init__("\n".join(lines))


#: the value of a :class:`SceneError` problem that has none (a missing key, a bad file)
MISSING = object()


def field_error(field: str, value: Any, reason: str) -> PydanticCustomError:
    """An error for a model validator that names the sub-field that is wrong."""
    return PydanticCustomError(
        "scene_field", "{reason}", {"field": field, "value": value, "reason": reason}
    )


def five_coefficients(v: Any) -> Any:
    """A field validator: a distortion vector has 5 coefficients (k1, k2, p1, p2, k3)."""
    if isinstance(v, list | tuple) and len(v) != 5:
        raise ValueError(f"needs 5 coefficients (k1, k2, p1, p2, k3), got {len(v)}")
    return v


def per_item(field: str, values: list[Any] | None, n: int, what: str) -> None:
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
    #: step-target poses only: the operator aligns row k with the laser sheet (Shao 2018's
    #: Table-2 check view, the stripe along the row), so the pose is corrected by the small
    #: rotation and shift that put row k in the as-built sheet plane.
    align_row_to_sheet: Annotated[int, Field(ge=0)] | None = None

    def matrix(self) -> Array:
        return make_T(euler_xyz_deg(self.rotation_deg), self.translation_mm)
