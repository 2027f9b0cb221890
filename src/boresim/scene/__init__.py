"""The scene: one typed, validated description of everything a rig has.

A scene flows through every stage (``build``, ``render``, ``calibrate_*``). It is written as
TOML by people (presets in ``scenes/``) and stored as JSON inside datasets. Unknown keys are
rejected, and every bad value is reported with its field path, the value and the reason
(:class:`SceneError`).

Units: mm, degrees only where the name says ``_deg``, pixels where it says ``_px``.

Modules by topic: :mod:`~boresim.scene.base` (base model, field types, errors, poses),
:mod:`~boresim.scene.parts` (cylinder, rifled bore), :mod:`~boresim.scene.probe` (probe,
trajectory), :mod:`~boresim.scene.camera` (camera, sensor), :mod:`~boresim.scene.emitters`
(laser, projector, lighting), :mod:`~boresim.scene.targets` (checkerboard, step target),
:mod:`~boresim.scene.settings` (render, mesh, tolerances), :mod:`~boresim.scene.root`
(:class:`Scene`), :mod:`~boresim.scene.io` (files, overrides, hash).
"""

from __future__ import annotations

from boresim.scene.base import (
    MAX_MAGNITUDE,
    MAX_STATIONS,
    MISSING,
    SCHEMA_VERSION,
    VARIANT_PATTERN,
    ImageSide,
    Model,
    NonNegFloat,
    Pose,
    PosFloat,
    SceneError,
    ToleranceDeg,
    ToleranceMm,
    Vec2,
    Vec3,
    field_error,
    five_coefficients,
    per_item,
)
from boresim.scene.camera import (
    Camera,
    Sensor,
)
from boresim.scene.emitters import (
    Laser,
    Lighting,
    PatternSet,
    Projector,
)
from boresim.scene.io import (
    apply_overrides,
    dumps_json,
    dumps_toml,
    load_scene,
    loads_toml,
    save_scene,
    scene_from_dict,
    scene_hash,
    scene_to_dict,
    with_image_scale,
)
from boresim.scene.parts import (
    CalibrationCylinder,
    Crack,
    Defect,
    GrooveArray,
    Orientation,
    Part,
    Pit,
    RifledBore,
    Scratch,
    Section,
    SteppedGroove,
    WearProfile,
)
from boresim.scene.probe import (
    Housing,
    Mirror,
    Probe,
    ProbePose,
    ProbeScan,
    Trajectory,
)
from boresim.scene.root import (
    Scene,
)
from boresim.scene.settings import (
    MeshSettings,
    RenderSettings,
    Tolerances,
)
from boresim.scene.targets import (
    Checkerboard,
    StepTarget,
    Target,
)

__all__ = [
    "MAX_MAGNITUDE",
    "MAX_STATIONS",
    "MISSING",
    "SCHEMA_VERSION",
    "VARIANT_PATTERN",
    "CalibrationCylinder",
    "Camera",
    "Checkerboard",
    "Crack",
    "Defect",
    "GrooveArray",
    "Housing",
    "ImageSide",
    "Laser",
    "Lighting",
    "MeshSettings",
    "Mirror",
    "Model",
    "NonNegFloat",
    "Orientation",
    "Part",
    "PatternSet",
    "Pit",
    "PosFloat",
    "Pose",
    "Probe",
    "ProbePose",
    "ProbeScan",
    "Projector",
    "RenderSettings",
    "RifledBore",
    "Scene",
    "SceneError",
    "Scratch",
    "Section",
    "Sensor",
    "StepTarget",
    "SteppedGroove",
    "Target",
    "ToleranceDeg",
    "ToleranceMm",
    "Tolerances",
    "Trajectory",
    "Vec2",
    "Vec3",
    "WearProfile",
    "apply_overrides",
    "dumps_json",
    "dumps_toml",
    "field_error",
    "five_coefficients",
    "load_scene",
    "loads_toml",
    "per_item",
    "save_scene",
    "scene_from_dict",
    "scene_hash",
    "scene_to_dict",
    "with_image_scale",
]
