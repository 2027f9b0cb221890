"""Render, mesh and tolerance settings of a scene."""

from __future__ import annotations

from typing import Annotated

from pydantic import (
    Field,
)

from boresim.scene.base import (
    VARIANT_PATTERN,
    Model,
    ToleranceDeg,
    ToleranceMm,
)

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
