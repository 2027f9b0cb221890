"""`boresim calibrate laser`: the laser calibration of a mirror probe from what the rig
records, with a calibrated camera (docs/calibration.md, laser stripe chain).

- ``light_plane`` frames (the 3D step target) give the light plane by cross-ratio (Shao 2018
  §3.3, Eq. 5), with its uncertainty and Shao 2018 Table 2
  (:func:`boresim.calib.laser.dataset.light_plane_dataset`);
- ``stripe`` frames of the calibration cylinder give the depth–displacement relation (seed
  1 §4.3, :func:`calibrate_laser_dataset`): frames on the smooth bore give the reference
  stripe, frames on the stepped grooves the relation. Stripes are placed on the part
  through the calibrated plane (or the rig's nominal one when no light-plane frames are
  given) and the probe as drawn at the commanded stations.

:func:`calibrate_laser` runs both on the command's datasets and returns the result file's
content with the typed parts it was made from (:class:`LaserReport`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from boresim.calib.laser.dataset import (
    LightPlaneDataset,
    StripeFrame,
    light_plane_dataset,
    part_info,
    stripe_frames_profiles,
)
from boresim.calib.laser.depth import (
    DepthRelation,
    GrooveFailure,
    LaserCalibration,
    calibrate_depth_relation,
)
from boresim.calib.laser.lightplane import LightPlaneResult
from boresim.camera import CameraModel
from boresim.dataset import Dataset
from boresim.provenance import result_header


def _section_at(sections: Sequence[dict[str, Any]], z: float, margin: float = 2.0) -> Any:
    for s in sections:
        if s["start_mm"] - margin <= z <= s["start_mm"] + s["length_mm"] + margin:
            return s
    return None


@dataclass
class DepthRelationRun:
    """The depth relation of one calibration-cylinder dataset
    (:func:`calibrate_laser_dataset`).

    Attributes
    ----------
    calibration : the calibration, or its falsy failure.
    reference_frames : the frames on the smooth bore (their median stripe is the reference).
    step_frames : the frames on stepped groove sections (they calibrate the relation).
    """

    calibration: LaserCalibration | GrooveFailure
    reference_frames: list[StripeFrame]
    step_frames: list[StripeFrame]


def calibrate_laser_dataset(
    frames: Sequence[StripeFrame],
    part: dict[str, Any],
    *,
    u_degree: int | None = None,
) -> DepthRelationRun:
    """The depth–displacement relation from the stripe frames of a calibration cylinder.

    Parameters
    ----------
    frames : the stripe frames (:func:`stripe_frames_profiles`).
    part : the scene's ``part`` (sections with their ``start_mm``, ``length_mm``, kind).
    u_degree : column dependence of the relation (default 2 with ≥ 3 step frames, else 0).

    Frames whose stripe (median triangulated z) lies outside every groove section are the
    smooth-bore reference; frames on stepped sections calibrate, with the largest
    ``n_steps`` of those sections (levels are numbered by displacement cluster, so frames of
    a 4-step and a 5-step section share levels 1–4).

    Returns
    -------
    :class:`DepthRelationRun`: the calibration (or its falsy failure) with the reference and
    step frames.
    """
    sections = part.get("sections", [])
    smooth = [f for f in frames if np.isfinite(f.z_mm) and _section_at(sections, f.z_mm) is None]
    stepped = [
        f
        for f in frames
        if np.isfinite(f.z_mm)
        and (s := _section_at(sections, f.z_mm)) is not None
        and s.get("kind") == "stepped"
    ]
    if not smooth:
        return DepthRelationRun(
            GrooveFailure("no frame on the smooth bore for the reference stripe"),
            smooth,
            stepped,
        )
    if not stepped:
        return DepthRelationRun(
            GrooveFailure("no frame on a stepped groove section"), smooth, stepped
        )
    vs = np.array([f.v for f in smooth])
    v_ref = np.full(vs.shape[1], np.nan)
    some = np.isfinite(vs).any(axis=0)
    v_ref[some] = np.nanmedian(vs[:, some], axis=0)
    secs = [_section_at(sections, f.z_mm) for f in stepped]
    n_steps = max(int(s.get("n_steps", 4)) for s in secs)
    step = float(secs[0].get("step_depth_mm", 1.0))
    ud = u_degree if u_degree is not None else (2 if len(stepped) >= 3 else 0)
    rel = calibrate_depth_relation([f.v - v_ref for f in stepped], step, n_steps, u_degree=ud)
    if not isinstance(rel, DepthRelation):
        return DepthRelationRun(rel, smooth, stepped)
    cal = LaserCalibration(
        rel,
        v_ref,
        [f.frame["id"] for f in smooth],
        [f.frame["id"] for f in stepped],
        n_steps,
        step,
    )
    return DepthRelationRun(cal, smooth, stepped)


# --------------------------------------------------------------------------- the command


class LaserInputError(ValueError):
    """The datasets given cannot make a laser calibration (a usage error of the command)."""


@dataclass(frozen=True)
class LaserOptions:
    """The inputs of :func:`calibrate_laser`.

    Attributes
    ----------
    camera : the calibrated camera. camera_file : its file, as given (its name is recorded).
    datasets : the opened datasets. dataset_paths : their paths, as given (names recorded).
    method : stripe centre method. u_degree : column dependence of the relation (None: auto).
    """

    camera: CameraModel
    camera_file: str
    datasets: Sequence[Dataset]
    dataset_paths: Sequence[str]
    method: str = "steger"
    u_degree: int | None = None


@dataclass
class LaserReport:
    """What :func:`calibrate_laser` made.

    Attributes
    ----------
    payload : the result file's content (LASER.json), header included.
    light_plane : the step-target dataset's light plane (None without one).
    depth_relation : the calibration cylinder's relation (None without one).
    failures : one line per part that failed (the result is then a failed one).
    dataset_roots : the datasets' folders (for scoring against their truth).
    """

    payload: dict[str, Any]
    light_plane: LightPlaneDataset | None = None
    depth_relation: DepthRelationRun | None = None
    failures: list[str] = field(default_factory=list)
    dataset_roots: list[Path] = field(default_factory=list)


def _camera_block(camera: CameraModel) -> dict[str, Any]:
    return {
        "image_size": list(camera.image_size),
        "K": camera.K.tolist(),
        "dist": camera.dist.tolist(),
    }


def light_plane_block(lp: LightPlaneDataset) -> dict[str, Any]:
    """The ``light_plane`` section of LASER.json."""
    res = lp.result
    base = {
        "views": lp.views,
        "dots_px": lp.dots,
        "dot_reprojection_px": lp.dot_reprojection_px,
    }
    if not isinstance(res, LightPlaneResult):
        return {"ok": False, "reason": res.reason, **base}
    return {**res.to_dict(), **base, "table2": lp.table2}


def calibrate_laser(opts: LaserOptions) -> LaserReport:
    """The light plane (step-target dataset) and the depth relation (calibration-cylinder
    dataset, placed through that plane) of the command's datasets.

    Raises :class:`LaserInputError` when a dataset has neither kind of frames or more than
    one dataset of a kind is given; a part that fails is a line of ``failures``.
    """
    dss = list(opts.datasets)
    lp_sets = [ds for ds in dss if any(True for _ in ds.of_kind("light_plane"))]
    cyl_sets = [
        ds
        for ds in dss
        if any(True for _ in ds.of_kind("stripe")) and part_info(ds).kind == "calibration_cylinder"
    ]
    unused = [str(ds.root) for ds in dss if ds not in lp_sets and ds not in cyl_sets]
    if unused:
        raise LaserInputError(
            f"{', '.join(unused)}: calibrate laser needs light_plane frames (step target) or "
            "stripe frames of a calibration cylinder; this has neither"
        )
    if len(lp_sets) > 1:
        raise LaserInputError("give one step-target (light_plane) dataset")
    if len(cyl_sets) > 1:
        raise LaserInputError("give one calibration-cylinder dataset")
    payload: dict[str, Any] = {
        **result_header("laser_calibration"),
        "inputs": [Path(d).name for d in opts.dataset_paths],
        "camera": {"file": Path(opts.camera_file).name, **_camera_block(opts.camera)},
        "method": opts.method,
        "light_plane": None,
        "depth_relation": None,
    }
    report = LaserReport(payload, dataset_roots=[ds.root for ds in dss])
    plane = None
    if lp_sets:
        lp = light_plane_dataset(lp_sets[0], opts.camera, opts.method)
        report.light_plane = lp
        payload["light_plane"] = light_plane_block(lp)
        if isinstance(lp.result, LightPlaneResult):
            plane = lp.result.plane
        else:
            report.failures.append(f"light plane: {lp.result.reason}")
    if cyl_sets:
        ds = cyl_sets[0]
        frames = stripe_frames_profiles(ds, opts.camera, plane, opts.method)
        run = calibrate_laser_dataset(frames, part_info(ds).part, u_degree=opts.u_degree)
        report.depth_relation = run
        cal = run.calibration
        if isinstance(cal, LaserCalibration):
            payload["depth_relation"] = {
                "ok": True,
                "dataset": ds.root.name,
                "plane": "calibrated" if plane is not None else "nominal (rig.json)",
                **cal.to_dict(),
                "stripes_v_px": {
                    f.frame["id"]: [None if v != v else round(float(v), 5) for v in f.v]
                    for f in frames
                },
            }
        else:
            payload["depth_relation"] = {"ok": False, "reason": cal.reason}
            report.failures.append(f"depth relation: {cal.reason}")
    return report
