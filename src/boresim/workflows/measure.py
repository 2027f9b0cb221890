"""``boresim measure``'s chain on one stripe dataset: the groove depths of a calibration
cylinder (:func:`boresim.calib.measure.cylinder.measure_cylinder`) or the rifling profile,
wear and defects of a rifled bore (:func:`boresim.calib.measure.bore.measure_rifled_bore`),
written as ``surface.ply`` (inner surface, bore frame) and ``measure.json`` in the output
folder.

:func:`measure_dataset` takes :class:`MeasureOptions` (the opened dataset, camera and laser
calibration) and returns a :class:`MeasureReport`, or a falsy :class:`MeasureFailure` whose
``reason`` is the one-line message (``usage``: the input, not the measurement, is at fault).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from boresim.calib import laser as G
from boresim.calib.camera.result import write_json_atomic
from boresim.calib.failure import Failure
from boresim.calib.measure.bore import BoreMeasurement, measure_rifled_bore
from boresim.calib.measure.cylinder import CylinderMeasurement, measure_cylinder, write_ply
from boresim.camera import CameraModel
from boresim.geom import Plane
from boresim.provenance import result_header


@dataclass(frozen=True)
class MeasureOptions:
    """What ``boresim measure`` measures with.

    dataset : the opened stripe dataset (:func:`boresim.dataset.open_dataset`).
    dataset_arg : the dataset path as given (named in messages and in measure.json).
    camera, camera_file : the calibrated camera and the file it was read from.
    laser_file, calibration, plane : the laser calibration file (or None), its depth
        relation and its light plane (None: not calibrated; the rig's nominal plane).
    out : the output folder. method : the stripe centre method.
    """

    dataset: Any
    dataset_arg: str
    camera: CameraModel
    camera_file: str
    out: Path
    laser_file: str | None = None
    calibration: G.LaserCalibration | None = None
    plane: Plane | None = None
    method: str = "steger"


@dataclass
class MeasureReport:
    """What :func:`measure_dataset` measured and wrote.

    part : ``"calibration_cylinder"`` or ``"rifled_bore"``; exactly one of ``cylinder`` and
    ``rifled`` is set, to the measurement of that part. ply, json : the files written
    (surface.ply, measure.json). n_points : points in the PLY. caliber_mm, n_grooves : the
    rifled bore's nominal land diameter and groove count (NaN, 0 for a cylinder).
    """

    part: str
    out: Path
    ply: Path
    json: Path
    n_points: int
    cylinder: CylinderMeasurement | None = None
    rifled: BoreMeasurement | None = None
    caliber_mm: float = math.nan
    n_grooves: int = 0

    def __bool__(self) -> bool:
        return True


@dataclass
class MeasureFailure(Failure):
    """The measurement could not be made (falsy); ``reason`` is the message. ``usage``: the
    dataset does not allow the measurement (bad input) rather than the measurement failing."""

    usage: bool = False


def measure_dataset(opts: MeasureOptions) -> MeasureReport | MeasureFailure:
    """Measure the dataset's part and write surface.ply and measure.json (module docstring)."""
    info = G.part_info(opts.dataset)
    head = {
        **result_header("measurement"),
        "input": Path(opts.dataset_arg).name,
        "camera": Path(opts.camera_file).name,
        "laser": Path(opts.laser_file).name if opts.laser_file else None,
        "plane": "calibrated" if opts.plane is not None else "nominal (rig.json)",
        "part": info.kind,
    }
    if info.kind == "rifled_bore":
        return _measure_rifled(opts, head)
    return _measure_cylinder(opts, head)


def _measure_cylinder(opts: MeasureOptions, head: dict[str, Any]) -> MeasureReport | MeasureFailure:
    m = measure_cylinder(opts.dataset, opts.camera, opts.calibration, opts.plane, opts.method)
    if not isinstance(m, CylinderMeasurement):
        return MeasureFailure(f"{opts.dataset_arg}: {m.reason}")
    scores, pts, calibrated = m.scores, m.points_bore_mm, m.calibration_frames
    if not scores:
        return MeasureFailure(f"{opts.dataset_arg}: no plateau measured in any stripe frame")
    payload = {
        **head,
        "plateaus": [{**s.to_dict(), "calibration_frame": s.frame in calibrated} for s in scores],
        "n_points": len(pts),
    }
    return _write(opts, "calibration_cylinder", pts, payload, cylinder=m)


def _measure_rifled(opts: MeasureOptions, head: dict[str, Any]) -> MeasureReport | MeasureFailure:
    frames = G.stripe_frames_profiles(opts.dataset, opts.camera, opts.plane, opts.method)
    if not frames:
        return MeasureFailure(f"{opts.dataset_arg}: no stripe frames", usage=True)
    part = opts.dataset.rig_section("part")
    m = measure_rifled_bore(frames, part, opts.dataset.noise_model)
    if not m:
        return MeasureFailure(f"rifled-bore measurement failed: {getattr(m, 'reason', '')}")
    assert isinstance(m, BoreMeasurement)
    payload = {**head, **m.to_dict()}
    caliber = float(part.get("caliber_mm", math.nan))
    return _write(
        opts,
        "rifled_bore",
        m.points_bore_mm,
        payload,
        rifled=m,
        caliber_mm=caliber,
        n_grooves=int(part["n_grooves"]),
    )


def _write(
    opts: MeasureOptions, part: str, points: Any, payload: dict[str, Any], **found: Any
) -> MeasureReport:
    """Write surface.ply and measure.json into ``opts.out``; the report."""
    out = Path(opts.out)
    out.mkdir(parents=True, exist_ok=True)
    write_ply(out / "surface.ply", points)
    write_json_atomic(out / "measure.json", payload)
    return MeasureReport(part, out, out / "surface.ply", out / "measure.json", len(points), **found)
