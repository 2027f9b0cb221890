"""The nominal rig and the as-built rig (docs/rig.md).

A scene describes a rig twice: as designed (the *nominal* rig: drawings and datasheets) and
as built (what the renderer images). As-built values are either explicit in the scene
(``camera.fx_px`` ... ``dist``, a mirror's ``tilt_error_deg``, a board's ``print_scale``,
...) or drawn uniformly within ± the scene's :class:`~boresim.scene.Tolerances` with the
scene seed. :func:`as_built` resolves every deviation; :func:`nominal_rig` is what a user of
the rig knows, written to ``rig.json``: it holds no as-built value.

Each component draws from its own stream (scene seed + the component's name), so the same
component in two scenes of one seed (the probe of the light-plane and the cylinder scenes)
is the same as-built part, and an explicit value leaves the other draws alone.
"""

from __future__ import annotations

import hashlib
from typing import Any

import numpy as np

from boresim.scene import (
    CalibrationCylinder,
    Checkerboard,
    GrooveArray,
    Probe,
    Scene,
    SteppedGroove,
    StepTarget,
    scene_from_dict,
    scene_to_dict,
)

#: the stream of as-built draws: ``default_rng([seed, AS_BUILT_STREAM])``
AS_BUILT_STREAM = 0xB17
#: rounding of the datasheet focal length when the scene gives none (mm)
DATASHEET_FOCAL_STEP_MM = 0.1


def as_built(scene: Scene) -> Scene:
    """The scene with every as-built deviation resolved (explicit values kept; the others
    drawn from ``scene.tolerances`` with ``scene.seed``). Idempotent."""
    tol = scene.tolerances

    def draw(bound: float, n: int, what: str) -> list[float]:
        """``n`` values uniform in ±bound from the stream of component ``what``: the same
        component of two scenes with one seed (the probe of a light-plane and of a cylinder
        scene) is the same as-built component."""
        key = int.from_bytes(hashlib.sha256(what.encode()).digest()[:4], "little")
        u = np.random.default_rng([scene.seed, AS_BUILT_STREAM, key]).uniform(-1.0, 1.0, n)
        return [float(bound * x) + 0.0 for x in u]  # + 0.0: no -0.0 (hashes, JSON)

    d = scene_to_dict(scene)
    part = d.get("part")
    if isinstance(scene.part, CalibrationCylinder) and part is not None:
        for i, (sec, s) in enumerate(zip(part["sections"], scene.part.sections, strict=True)):
            if isinstance(s, SteppedGroove):
                e = draw(tol.groove_depth_mm, s.n_steps, f"part.sections.{i}")
                sec.setdefault("step_depth_errors_mm", e)
            elif isinstance(s, GrooveArray):
                e = draw(tol.groove_depth_mm, s.count, f"part.sections.{i}")
                sec.setdefault("depth_errors_mm", e)
    if scene.probe is not None:
        for name in ("camera_mirror", "laser_mirror"):
            e = draw(tol.mirror_tilt_deg, 2, f"probe.{name}")
            d["probe"][name].setdefault("tilt_error_deg", e)
            d["probe"][name].setdefault(
                "z_error_mm", draw(tol.mirror_z_mm, 1, f"probe.{name}.z")[0]
            )
        d["probe"].setdefault("laser_tilt_error_deg", draw(tol.laser_tilt_deg, 2, "probe.laser"))
        d["probe"].setdefault(
            "laser_offset_error_mm", draw(tol.laser_offset_mm, 2, "probe.laser.offset")
        )
    if isinstance(scene.target, Checkerboard):
        e = draw(tol.board_scale_rel, 2, "target.checkerboard")
        d["target"].setdefault("print_scale", [1.0 + e[0], 1.0 + e[1]])
    elif isinstance(scene.target, StepTarget):
        t = scene.target
        e = draw(tol.step_height_mm, t.n_steps, "target.step_target")
        d["target"].setdefault("step_height_errors_mm", e)
        e = draw(tol.dot_position_mm, t.n_steps * t.n_points, "target.step_target.dots")
        rows = [e[k * t.n_points : (k + 1) * t.n_points] for k in range(t.n_steps)]
        d["target"].setdefault("point_errors_mm", rows)
    if scene.projector is not None:
        rot = draw(tol.projector_pose_deg, 3, "projector.pose.rotation")
        shift = draw(tol.projector_pose_mm, 3, "projector.pose.translation")
        d["projector"].setdefault("pose_error", {"rotation_deg": rot, "translation_mm": shift})
    traj = d.get("trajectory") or {}
    poses = traj.get("probe_poses", [])
    ez, er = (
        draw(tol.station_z_mm, len(poses), "stage.z"),
        draw(tol.station_roll_deg, len(poses), "stage.roll"),
    )
    for k, pose in enumerate(poses):
        pose.setdefault("stage_error", [ez[k], er[k]])
    scan = traj.get("probe_scan")
    if scan is not None:
        n = int(scan["count"]) * len(scan.get("rolls_deg", [0.0]))
        ez, er = draw(tol.station_z_mm, n, "scan.z"), draw(tol.station_roll_deg, n, "scan.roll")
        scan.setdefault("stage_errors", [[a, b] for a, b in zip(ez, er, strict=True)])
    return scene_from_dict(d, "as-built scene")


def designed_probe(probe: Probe) -> Probe:
    """The probe as drawn: every as-built deviation removed."""
    mirrors = {
        name: getattr(probe, name).model_copy(update={"tilt_error_deg": None, "z_error_mm": None})
        for name in ("camera_mirror", "laser_mirror")
    }
    return probe.model_copy(
        update={**mirrors, "laser_tilt_error_deg": None, "laser_offset_error_mm": None}
    )


def nominal_focal_length_mm(scene: Scene) -> float:
    """The lens's datasheet focal length (mm): ``camera.lens_focal_length_mm``, else the
    as-built one rounded to :data:`DATASHEET_FOCAL_STEP_MM`."""
    c = scene.camera
    if c.lens_focal_length_mm is not None:
        return float(c.lens_focal_length_mm)
    f = 0.5 * (c.fx_px + c.fy_px) * c.sensor.pixel_pitch_um * 1e-3
    return round(round(f / DATASHEET_FOCAL_STEP_MM) * DATASHEET_FOCAL_STEP_MM, 6)


def nominal_camera(scene: Scene) -> dict[str, Any]:
    """rig.json's camera: the datasheet camera (``fx = fy = f / pitch``, principal point at
    the image centre, zero distortion), its sensor's noise model and the exposure set."""
    from boresim.camera import CameraModel, camera_json

    c = scene.camera
    w, h = c.image_size
    f_px = nominal_focal_length_mm(scene) / (c.sensor.pixel_pitch_um * 1e-3)
    model = CameraModel.from_params((w, h), f_px, f_px, (w - 1) / 2.0, (h - 1) / 2.0, 0.0)
    return {
        "name": c.name,
        **camera_json(model, c.sensor.model_dump(mode="json")),
        "lens_focal_length_mm": nominal_focal_length_mm(scene),
        "f_number": c.f_number,
        "exposure_s": c.exposure_s,
        "nominal": "datasheet focal length / pixel pitch; principal point at the image "
        "centre; no distortion",
    }


def nominal_projector(scene: Scene) -> dict[str, Any]:
    """rig.json's projector: resolution, patterns, power, the pose as drawn
    (``T_cam_proj``) and the datasheet optics: the focal length rounded to 3 significant
    digits, the principal point at the DMD's centre column and its throw-offset row rounded
    to 10 px, no distortion."""
    import math

    pj = scene.projector
    assert pj is not None
    f = 0.5 * (pj.fx_px + pj.fy_px)
    f = round(f, 2 - math.floor(math.log10(abs(f))))
    w, _ = pj.resolution
    return {
        "name": pj.name,
        "resolution": list(pj.resolution),
        "power_mw": pj.power_mw,
        "patterns": [p.model_dump(mode="json") for p in pj.patterns],
        "T_cam_proj": pj.T_cam_proj.model_dump(mode="json", exclude_none=True),
        "K": [[f, 0.0, (w - 1) / 2.0], [0.0, f, round(pj.cy_px, -1)], [0.0, 0.0, 1.0]],
        "dist": [0.0] * 5,
        "nominal": "datasheet focal length and throw offset; the pose as drawn",
    }


def _strip(d: dict[str, Any], *keys: str) -> None:
    for k in keys:
        d.pop(k, None)


def nominal_rig(scene: Scene) -> dict[str, Any]:
    """What rig.json holds: the rig as designed, with no as-built value (the same for
    ``scene`` and ``as_built(scene)``).

    Kept: the nominal camera (:func:`nominal_camera`), the part, probe, laser and targets as
    drawn, the projector's resolution and patterns, and the commanded probe stations. Left
    out: every as-built deviation, the true intrinsics of camera and projector, the
    projector's pose, the target poses (a rig does not know them), lighting, render
    settings, the tolerances and the seed (which would let the as-built draws be redone).
    """
    d = scene_to_dict(scene)
    out: dict[str, Any] = {"name": scene.name, "camera": nominal_camera(scene)}
    if "part" in d:
        part = d["part"]
        for sec in part.get("sections", []):
            _strip(sec, "step_depth_errors_mm", "depth_errors_mm")
        # a rifled bore's wear and defects are what the inspection finds, not its drawing
        _strip(part, "wear", "defects")
        out["part"] = part
    if scene.probe is not None:
        out["probe"] = designed_probe(scene.probe).model_dump(mode="json", exclude_none=True)
    if "laser" in d:
        out["laser"] = d["laser"]
    if "target" in d:
        _strip(d["target"], "print_scale", "step_height_errors_mm", "point_errors_mm")
        out["target"] = d["target"]
    if scene.projector is not None:
        out["projector"] = nominal_projector(scene)
    stations = [
        {"index": i, "z_mm": p.z_mm, "roll_deg": p.roll_deg}
        for i, p in enumerate(scene.trajectory.probe_stations())
    ]
    if stations:
        out["stations"] = stations
    return out


def commanded_station(scene: Scene, index: int) -> dict[str, Any]:
    """The stage position commanded for probe station ``index`` (frames.json's ``stage``)."""
    p = scene.trajectory.probe_stations()[index]
    return {"z_mm": p.z_mm, "roll_deg": p.roll_deg}


#: rig.json blocks that are scene blocks as drawn (validated with the scene's models)
RIG_SCENE_BLOCKS = ("part", "probe", "laser", "target")


def rig_problems(rig: dict[str, Any]) -> list[str]:
    """Problems of a rig.json's drawn blocks (part, probe, laser, target: validated as the
    scene validates them) and of its commanded stations, as ``field = value: reason``."""
    import math

    from boresim.scene import SceneError

    d = {"name": "rig", **{k: rig[k] for k in RIG_SCENE_BLOCKS if k in rig}}
    out: list[str] = []
    try:
        scene_from_dict(d)
    except SceneError as err:
        out += str(err).splitlines()
    stations = rig.get("stations", [])
    if not isinstance(stations, list):
        out.append(f"stations must be a list, not {stations!r}")
        stations = []
    for i, st in enumerate(stations):
        ok = isinstance(st, dict) and all(
            isinstance(st.get(k), int | float)
            and not isinstance(st.get(k), bool)
            and math.isfinite(st[k])
            for k in ("z_mm", "roll_deg")
        )
        if not ok:
            out.append(f"stations.{i} must hold finite z_mm and roll_deg, not {st!r}")
    return out
