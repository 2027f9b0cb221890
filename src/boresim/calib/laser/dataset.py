"""Reading a rig's datasets for the laser chain: stripe frames of the calibration cylinder
(stripe per column, placed on the part through the probe as drawn), step-target views of the
``light_plane`` frames and the light plane they give, and the part as drawn (rig.json, its
feature table).

Everything here reads observations: the images, frames.json's commanded stations and the
nominal rig (rig.json), never ``truth/``. Stripe centres and dots come from
:mod:`boresim.calib.stripe` and :mod:`boresim.calib.laser.dots`; the probe optics from
:mod:`boresim.optics`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from boresim import optics as P
from boresim.calib.laser.lightplane import (
    LightPlane,
    LightPlaneResult,
    StepTargetView,
    calibrate_light_plane,
)
from boresim.calib.laser.plateaus import cylindrical, triangulate_bore
from boresim.calib.laser.table2 import in_plane_rows, table2, table2_std_mm
from boresim.camera import CameraModel
from boresim.geom import Plane
from boresim.optics import ProbeView
from boresim.scene import Laser, Probe, ProbePose, StepTarget

if TYPE_CHECKING:
    from boresim.calib.stripe import StripeExtraction

Array = P.Array


# --------------------------------------------------------------------------- the part


@dataclass(frozen=True)
class PartInfo:
    """The rig's part as drawn.

    Attributes
    ----------
    kind : ``"calibration_cylinder"`` or ``"rifled_bore"``.
    radius_mm : nominal bore radius R (mm).
    part : the rig.json ``part`` block.
    """

    kind: str
    radius_mm: float
    part: dict[str, Any]


def part_info(ds: Any) -> PartInfo:
    """The rig's part as drawn (:class:`PartInfo`)."""
    part = ds.rig_section("part")
    if part.get("kind") == "rifled_bore":
        return PartInfo("rifled_bore", part.get("caliber_mm", 30.0) / 2.0, part)
    return PartInfo("calibration_cylinder", part.get("bore_diameter_mm", 100.0) / 2.0, part)


def part_features(ds: Any) -> dict[str, Any] | None:
    """The feature table of the part as drawn (rig.json ``part``, by
    :mod:`boresim.geometry.analytic`: the function that writes features.json at build
    time), or None when the rig names no part."""
    return features_of(ds.rig_section("part"))


def features_of(part: dict[str, Any] | None) -> dict[str, Any] | None:
    """The feature table of a part block (a scene's or rig.json's ``part``)."""
    if not part:
        return None
    from boresim.geometry import analytic
    from boresim.scene import CalibrationCylinder, RifledBore

    if part.get("kind") == "rifled_bore":
        return analytic.rifled_features(RifledBore.model_validate(part))
    return analytic.cylinder_features(CalibrationCylinder.model_validate(part))


def feature_at(features: dict[str, Any] | None, z_mm: float, theta_rad: float) -> dict[str, Any]:
    """The deepest calibration-cylinder feature (step / groove) containing bore point (z, θ);
    a synthetic ``{"id": "bore", "depth_mm": 0}`` on the smooth bore (features.json
    semantics: half-open ``[z0, z1) × [θ0, θ1)``)."""
    best: dict[str, Any] = {"id": "bore", "kind": "bore", "depth_mm": 0.0, "section": None}
    for f in (features or {}).get("features", []):
        z0, z1 = f["z_mm"]
        t0, t1 = f["theta_rad"]
        if not z0 <= z_mm < z1:
            continue
        if t1 - t0 < 2 * math.pi - 1e-12 and not (
            math.fmod(theta_rad - t0 + 4 * math.pi, 2 * math.pi) < t1 - t0
        ):
            continue
        if f["depth_mm"] > best["depth_mm"] or best["id"] == "bore":
            best = f
    return best


# --------------------------------------------------------------------------- stripe frames


def rig_plane_cam(ds: Any) -> Plane:
    """The nominal light plane (virtual-camera frame) of the rig's probe and laser as drawn:
    what :func:`stripe_frames_profiles` uses when no calibrated plane is given."""
    probe = Probe.model_validate(ds.rig_section("probe"))
    laser = Laser.model_validate(ds.rig_section("laser"))
    D = P.working_distance_mm(probe, part_info(ds).radius_mm)
    pl = P.sheet_planes_probe(probe, laser, D)[0]
    pc = pl.transformed(P.invert_any(P.T_probe_cam_virtual(probe)))
    return Plane.from_list(pc.as_list())


def rig_probe(ds: Any) -> tuple[Array, float]:
    """The rig's probe as drawn (rig.json): ``T_probe_cam`` of its unfolded camera (4x4)
    and the part's nominal bore radius (mm)."""
    probe = Probe.model_validate(ds.rig_section("probe"))
    return P.T_probe_cam_virtual(probe), part_info(ds).radius_mm


def rig_view(
    frame: dict[str, Any],
    camera: CameraModel,
    plane_cam: Plane,
    T_probe_cam: Array,
    radius_mm: float,
) -> ProbeView:
    """The probe view of one stripe frame as the rig knows it: ``camera`` and ``plane_cam``
    (calibrated), the probe as drawn (:func:`rig_probe`) at the frame's commanded stage
    position (frames.json ``stage``)."""
    stage = frame.get("stage") or {}
    if "z_mm" not in stage:
        raise ValueError(f"frame {frame['id']!r}: frames.json gives no stage position (stage.z_mm)")
    pose = ProbePose(z_mm=float(stage["z_mm"]), roll_deg=float(stage.get("roll_deg", 0.0)))
    return ProbeView(camera, plane_cam, P.T_bore_probe(pose) @ T_probe_cam, radius_mm)


@dataclass(frozen=True, eq=False)
class StripeFrame:
    """One stripe frame's stripe, extracted and placed on the part
    (:func:`stripe_frames_profiles`).

    Attributes
    ----------
    frame : the frame's frames.json entry (``id``, ``stage``, ``exposure_s``, ...).
    v : (W,) float64 — the stripe centre's row per image column (px), NaN where none.
    z_mm : median bore-frame z of the stripe's points (mm), NaN when it has none.
    result : the extraction — :class:`~boresim.calib.stripe.StripeCentres`, or the falsy
        :class:`~boresim.calib.stripe.StripeFailure` (then ``v`` is all NaN).
    view : the probe view the stripe is triangulated through (:func:`rig_view`).
    """

    frame: dict[str, Any]
    v: Array
    z_mm: float
    result: StripeExtraction
    view: ProbeView


def stripe_frames_profiles(
    ds: Any, camera: CameraModel, plane_cam: Plane | None = None, method: str = "steger"
) -> list[StripeFrame]:
    """Extract the stripe of every stripe frame: v per column and its bore z, triangulated
    through ``camera``, ``plane_cam`` (default: the rig's nominal plane) and the probe at
    the commanded station (:func:`rig_view`).

    Returns one :class:`StripeFrame` per frame, in frames.json order.
    """
    from boresim.calib.stripe import StripeCentres, extract_stripe, noise_floor_dn

    plane = plane_cam if plane_cam is not None else rig_plane_cam(ds)
    T_probe_cam, radius = rig_probe(ds)
    noise = ds.noise_model
    out: list[StripeFrame] = []
    for f in ds.of_kind("stripe"):
        img = ds.image(f)
        nf = noise_floor_dn(img, noise, float(f.get("exposure_s", 0.01)))
        res = extract_stripe(img, method, scan="cols", noise_dn=nf)
        W = img.shape[1]
        v = res.position_px[:, 0] if isinstance(res, StripeCentres) else np.full(W, np.nan)
        view = rig_view(f, camera, plane, T_probe_cam, radius)
        ok = np.isfinite(v)
        z = math.nan
        if ok.any():
            _, _, zz = cylindrical(triangulate_bore(view, np.stack([np.nonzero(ok)[0], v[ok]], 1)))
            z = float(np.median(zz))
        out.append(StripeFrame(f, v, z, res, view))
    return out


# --------------------------------------------------------------------------- step target


def step_target_design(ds: Any) -> Any:
    """The step target of the dataset's nominal rig (rig.json ``target``)."""
    t = ds.rig_section("target")
    if t.get("kind") != "step_target":
        raise ValueError(f"{ds.root}: rig.json describes no step target")
    return StepTarget.model_validate(t)


def views_from_dataset(
    ds: Any, camera: CameraModel, method: str = "steger"
) -> list[tuple[StepTargetView, dict[str, Any]]]:
    """Step-target views of every ``light_plane`` frame, from the images alone: dots found
    and ordered by :func:`boresim.calib.laser.dots.find_step_target_dots` on the nominal target
    layout (rig.json) with ``camera``; stripe centres by
    :func:`boresim.calib.stripe.extract_stripe` (one per column); pose left to PnP.

    Returns (view, info) pairs; ``info`` has ``frame`` and ``dots`` (the detector's result,
    falsy with a reason when the dots were not found; such a view has no rows).
    """
    from boresim.calib.laser.dots import DotResult, find_step_target_dots
    from boresim.calib.stripe import StripeCentres, extract_stripe, noise_floor_dn
    from boresim.geometry.targets import step_target_points

    design = step_target_design(ds)
    obj = step_target_points(design)
    out = []
    for f in ds.of_kind("light_plane"):
        img = ds.image(f).astype(np.float64)
        # the noise floor matters: a dim frame's dark background clips at 0 DN, the image
        # estimate collapses to 0 and every noise speck becomes a stripe centre
        noise = noise_floor_dn(img, ds.noise_model, float(f.get("exposure_s", 0.01)))
        dots = find_step_target_dots(
            img, obj, camera, noise, dot_diameter_mm=design.point_diameter_mm
        )
        found = dots if isinstance(dots, DotResult) else None
        rows_obj = list(obj) if found is not None else []
        rows_img = list(found.points_px) if found is not None else []
        res = extract_stripe(img, method, scan="cols", noise_dn=noise)
        stripe = (
            res.points_px(good_only=True) if isinstance(res, StripeCentres) else np.zeros((0, 2))
        )
        view = StepTargetView(rows_obj, rows_img, stripe, None, f["id"])
        out.append((view, {"frame": f, "dots": dots}))
    return out


@dataclass
class LightPlaneDataset:
    """The light plane of a dataset's ``light_plane`` frames and Shao 2018 Table 2.

    Attributes
    ----------
    result : :class:`~boresim.calib.laser.lightplane.LightPlaneResult` or falsy failure.
    views : ids of the views with dots.
    dots : per frame id, the dot pixels (list of [u, v]), or the reason none were found.
    dot_reprojection_px : RMS of the dots against their PnP pose (the pixel noise the
        Table-2 standard deviations assume).
    table2 : :func:`~boresim.calib.laser.table2.table2` plus ``std_mm`` per pair and
        ``check_views``; None when the plane failed.
    """

    result: LightPlane
    views: list[str]
    dots: dict[str, Any]
    dot_reprojection_px: float
    table2: dict[str, Any] | None = None


def light_plane_dataset(ds: Any, camera: CameraModel, method: str = "steger") -> LightPlaneDataset:
    """Light plane of a dataset's ``light_plane`` frames and Shao 2018 Table 2, from the images,
    the nominal target and the calibrated ``camera``.

    Frames whose stripe runs along a row (:func:`in_plane_rows`) are the Table-2 check
    views; the others give control points (Eq. 5) and the plane. Poses are solved from
    the detected feature points (PnP with ``camera``).
    """
    pairs = views_from_dataset(ds, camera, method)
    dots = {
        info["frame"]["id"]: (
            np.asarray(info["dots"].points_px).tolist() if info["dots"] else info["dots"].reason
        )
        for _, info in pairs
    }
    views = [v for v, info in pairs if info["dots"]]
    res = calibrate_light_plane(views, camera)
    reproj = [info["dots"].rms_px for _, info in pairs if info["dots"]]
    sig_q = float(np.sqrt(np.mean(np.square(reproj)))) if reproj else math.nan
    out = LightPlaneDataset(res, [v.view_id for v in views], dots, sig_q)
    if not isinstance(res, LightPlaneResult):
        return out
    rows = in_plane_rows(views, camera)
    t2 = table2(
        camera,
        res.plane,
        [q for _, _, q in rows],
        [views[a].rows_object_mm[b] for a, b, _ in rows],
    )
    if rows:
        # pixel noise of the dots: their PnP reprojection RMS (per axis), else Shao 2018's 0.1 px
        s_px = sig_q / math.sqrt(2.0) if math.isfinite(sig_q) and sig_q > 0 else 0.1
        stds = [table2_std_mm(camera, res.fit, q, s_px) for _, _, q in rows]
        for k, v in t2["distances"].items():
            v["std_mm"] = float(
                math.sqrt(np.mean([sd[k] ** 2 for sd in stds])) / math.sqrt(len(stds))
            )
    t2["check_views"] = [views[a].view_id for a, _, _ in rows]
    out.table2 = t2
    return out
