"""Light-plane calibration frames (``kind = "light_plane"``): Shao 2018's 3D step target in
the mirror probe's view, lit by the laser sheet and a weak uniform light.

Rig choice: the real probe, unfolded (docs/rendering.md). The target is posed in the *virtual*
camera frame (the camera reflected in its 45° mirror, the frame the stripe frames'
``planes_cam`` live in) where the bore wall would be, and lit by the virtual laser through
the laser-mirror aperture, so the plane calibrated from these frames is the plane that
:func:`boresim.calib.laser.plateaus.triangulate_bore` triangulates with. World = probe
frame (probe at the origin).
``trajectory.target_poses`` are ``T_cam_target`` in that virtual camera frame. No part is
rendered (the target stands in for the wall); the camera-mirror aperture masks the image.

Light: the laser is the main emitter (same texture and power as the stripe frames); a
constant environment of ``lighting.radiance_w_m2_sr`` (default :data:`AMBIENT_W_M2_SR`)
with ``sampling_weight`` :data:`AMBIENT_SAMPLING_WEIGHT` makes the dark feature points
visible (docs/rendering.md: a second emitter at full weight multiplies the stripe's render
noise). All light is converted to photons at the laser wavelength.

Target mesh (target frame, :func:`boresim.geometry.targets.step_target_layout`): light
treads ``z = −k·h`` over each step's ``y`` range, light risers between them, and dark
discs (the feature points, 1 mm) raised :data:`DOT_LIFT_MM` towards the camera.

Truth (analytic): ``points_px`` (n_steps, n_points, 2), ``object_points_mm`` (n_steps,
n_points, 3), ``crossing_px``/``crossing_cam_mm``/``crossing_s_mm`` (n_steps, ·) where the
sheet meets each row line (s along the row from its first point; NaN where the sheet misses
the row's face or the crossing is outside the apertures), ``plane_cam`` (4,) ``[n, d]``,
``T_cam_target`` (4, 4); frames.json has the same poses and plane.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from boresim import optics as P
from boresim.geom import Plane
from boresim.render.frames import FrameSpec, RenderedFrame
from boresim.scene import Scene, StepTarget
from boresim.transforms import Array, apply

log = logging.getLogger(__name__)

KIND = "light_plane"
#: Radiance (W·m⁻²·sr⁻¹) of the weak uniform light when the scene has no ``lighting``.
AMBIENT_W_M2_SR = 1.5
#: Sampling weight of the uniform light (the laser has 1).
AMBIENT_SAMPLING_WEIGHT = 0.05
#: Height of the feature discs above their face (mm), towards the camera.
DOT_LIFT_MM = 0.005
#: Polygon sides of a feature disc.
DOT_SIDES = 32
#: Nominal wall radius (mm) that sets the sheet's working distance when the scene has no part.
NOMINAL_RADIUS_MM = 50.0


def _quad(c: Array, a: Array, b: Array) -> tuple[Array, NDArray[np.int64]]:
    V = np.array([c, c + a, c + a + b, c + b])
    return V, np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int64)


def _merge(parts: list[tuple[Array, NDArray[np.int64]]]) -> tuple[Array, NDArray[np.int64]]:
    Vs, Fs, n = [], [], 0
    for V, F in parts:
        Vs.append(V)
        Fs.append(F + n)
        n += len(V)
    return np.concatenate(Vs), np.concatenate(Fs)


def target_meshes(t: StepTarget) -> dict[str, tuple[Array, NDArray[np.int64]]]:
    """``{"light": (V, F), "dark": (V, F)}`` of the step target, target frame, mm."""
    from boresim.geometry.targets import step_target_layout, step_target_points

    lay = step_target_layout(t)
    x0, x1 = lay["x"]
    light = []
    for k in range(t.n_steps):
        y0, y1 = lay["y"][k]
        z = lay["z"][k]
        light.append(
            _quad(np.array([x0, y0, z]), np.array([x1 - x0, 0, 0]), np.array([0, y1 - y0, 0]))
        )
        if k + 1 < t.n_steps:  # riser up to the next (nearer) tread
            light.append(
                _quad(
                    np.array([x0, y1, z]),
                    np.array([x1 - x0, 0, 0]),
                    np.array([0, 0, lay["z"][k + 1] - z]),
                )
            )
    dark = []
    ang = 2 * np.pi * np.arange(DOT_SIDES) / DOT_SIDES
    r = 0.5 * t.point_diameter_mm
    # polygon with the disc's area (a regular n-gon inscribed in r has less area)
    r *= math.sqrt(2 * math.pi / (DOT_SIDES * math.sin(2 * math.pi / DOT_SIDES)))
    for p in step_target_points(t).reshape(-1, 3):
        ring = p + np.stack([r * np.cos(ang), r * np.sin(ang), np.full(DOT_SIDES, -DOT_LIFT_MM)], 1)
        V = np.vstack([p + np.array([0.0, 0.0, -DOT_LIFT_MM]), ring])
        F = np.array(
            [[0, 1 + i, 1 + (i + 1) % DOT_SIDES] for i in range(DOT_SIDES)], dtype=np.int64
        )
        dark.append((V, F))
    return {"light": _merge(light), "dark": _merge(dark)}


def sheet_plane_cam(scene: Scene) -> tuple[Plane, float]:
    """The (first) sheet plane in the virtual camera frame, and the working distance (mm)."""
    assert scene.probe is not None and scene.laser is not None
    R = float(getattr(scene.part, "bore_radius_mm", NOMINAL_RADIUS_MM))
    D = P.working_distance_mm(scene.probe, R)
    pl = P.sheet_planes_probe(scene.probe, scene.laser, D)[0]
    return pl.transformed(P.invert_any(P.T_probe_cam_virtual(scene.probe))), D


def posed_target(scene: Scene, index: int) -> Array:
    """``T_cam_target`` of target pose ``index``. A pose with ``align_row_to_sheet = k`` is
    given relative to the sheet as designed: the operator holds the target to the sheet as
    built the way the pose holds it to the nominal sheet (Shao 2018's Table-2 check view, the
    stripe along row k). The pose is turned about row k's midpoint by the rotation taking
    the nominal sheet normal to the as-built one, then moved along it by the change of the
    plane's offset there."""
    pose = scene.trajectory.target_poses[index]
    T = pose.matrix()
    k = pose.align_row_to_sheet
    if k is None:
        return T
    from boresim.geometry.targets import step_target_points
    from boresim.transforms import make_T

    t = scene.target
    assert isinstance(t, StepTarget) and scene.probe is not None
    if k >= t.n_steps:
        raise ValueError(f"trajectory.target_poses.{index}.align_row_to_sheet: no row {k}")
    from boresim.rig import designed_probe

    designed = designed_probe(scene.probe)
    p_nom, _ = sheet_plane_cam(scene.model_copy(update={"probe": designed}))
    p_act, _ = sheet_plane_cam(scene)
    n0, n1 = np.asarray(p_nom.n, float), np.asarray(p_act.n, float)
    p0 = apply(T, step_target_points(t)[k]).mean(axis=0)
    axis = np.cross(n0, n1)
    s = float(np.linalg.norm(axis))
    R = np.eye(3)
    if s > 1e-15:
        a = axis / s
        ang = math.atan2(s, float(n0 @ n1))
        K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
        R = np.eye(3) + math.sin(ang) * K + (1 - math.cos(ang)) * K @ K
    off = float(n0 @ p0) - float(p_nom.d)  # the pose's distance from the nominal sheet
    shift = (float(p_act.d) + off - float(n1 @ p0)) * n1
    return make_T(R, p0 - R @ p0 + shift) @ T


def step_target_truth_frame(scene: Scene, T_cam_target: Array) -> dict[str, NDArray[Any]]:
    """Analytic truth of one light-plane frame (module docstring)."""
    from boresim.geometry.targets import step_target_layout, step_target_points

    t = scene.target
    assert isinstance(t, StepTarget) and scene.probe is not None and scene.laser is not None
    model = scene.camera.model()
    plane, _ = sheet_plane_cam(scene)
    X = step_target_points(t)
    Xc = apply(T_cam_target, X.reshape(-1, 3)).reshape(X.shape)
    q = model.project(Xc.reshape(-1, 3)).reshape(*X.shape[:2], 2)
    lay = step_target_layout(t)
    T_probe_cam = P.T_probe_cam_virtual(scene.probe)
    cross_s = np.full(t.n_steps, np.nan)
    cross_c = np.full((t.n_steps, 3), np.nan)
    for k in range(t.n_steps):
        a, b = Xc[k, 0], Xc[k, -1]
        e = (b - a) / np.linalg.norm(b - a)
        den = float(plane.n @ e)
        if abs(den) < 1e-12:
            continue
        s = (plane.d - float(plane.n @ a)) / den
        if not lay["x"][0] <= s + X[k, 0, 0] <= lay["x"][1]:
            continue
        p = a + s * e
        pp = apply(T_probe_cam, p[None])
        if not (
            P.camera_direction_ok(scene.probe, pp)[0]
            and P.laser_direction_ok(scene.probe, scene.laser, pp)[0]
        ):
            continue
        cross_s[k], cross_c[k] = s, p
    cq = model.project(cross_c)
    return {
        "points_px": q,
        "object_points_mm": X,
        "points_cam_mm": Xc,
        "crossing_s_mm": cross_s,
        "crossing_cam_mm": cross_c,
        "crossing_px": cq,
        "plane_cam": np.array(plane.as_list()),
        "T_cam_target": np.asarray(T_cam_target, dtype=np.float64),
    }


@dataclass
class StepTargetSource:
    """Frame source of light-plane calibration images: one per ``trajectory.target_poses``.

    Parameters
    ----------
    albedo : reflectance of the target's light faces; ``dot_albedo`` of the feature points.
    max_depth : path depth; None: ``scene.render.max_depth``.
    """

    geometry: Any = None
    albedo: float = 0.8
    dot_albedo: float = 0.05
    max_depth: int | None = None
    kind: str = field(default=KIND, init=False)

    def specs(self, scene: Scene) -> list[FrameSpec]:
        if not isinstance(scene.target, StepTarget):
            raise ValueError("light-plane frames need scene.target of kind step_target")
        if scene.probe is None or scene.laser is None:
            raise ValueError("light-plane frames need scene.probe and scene.laser")
        return [
            FrameSpec(id=f"{KIND}-{i:04d}", kind=KIND, params={"pose": i})
            for i in range(len(scene.trajectory.target_poses))
        ]

    def render(self, scene: Scene, spec: FrameSpec, variant: str) -> RenderedFrame:
        from boresim.render.common import diffuse, mitsuba_mesh, sampler_for
        from boresim.render.laser_sheet import camera_coverage, laser_projector, laser_texture
        from boresim.render.radiometry import radiance_to_photons
        from boresim.render.sensor import sensor_dict
        from boresim.render.variant import set_variant

        t = scene.target
        assert isinstance(t, StepTarget) and scene.probe is not None and scene.laser is not None
        probe, laser = scene.probe, scene.laser
        T_cam_target = posed_target(scene, int(spec.params["pose"]))
        truth = step_target_truth_frame(scene, T_cam_target)
        plane, D = sheet_plane_cam(scene)
        T_probe_cam = P.T_probe_cam_virtual(probe)
        T_w_t = T_probe_cam @ T_cam_target
        spp = int(spec.params.get("spp", scene.render.spp))
        exposure_s = float(spec.params.get("exposure_s", scene.camera.exposure_s))
        mi = set_variant(variant)
        tex = laser_texture(probe, laser, D)
        lighting = getattr(scene, "lighting", None)
        ambient = float(lighting.radiance_w_m2_sr) if lighting is not None else AMBIENT_W_M2_SR
        meshes = target_meshes(t)
        max_depth = self.max_depth if self.max_depth is not None else scene.render.max_depth
        d: dict[str, Any] = {
            "type": "scene",
            "integrator": {"type": "path", "max_depth": int(max_depth), "hide_emitters": True},
            "sensor": sensor_dict(
                scene.camera,
                T_probe_cam,
                spp,
                seed=int(spec.params.get("render_seed", scene.seed)),
                sampler=sampler_for(spp),
            ),
            "laser": laser_projector(mi, tex, P.T_probe_laser_virtual(probe)),
            "ambient": {
                "type": "constant",
                "radiance": {"type": "uniform", "value": ambient},
                "sampling_weight": AMBIENT_SAMPLING_WEIGHT,
            },
        }
        for name, bsdf in (("light", diffuse(self.albedo)), ("dark", diffuse(self.dot_albedo))):
            V, F = meshes[name]
            d[f"target_{name}"] = mitsuba_mesh(mi, f"target_{name}", apply(T_w_t, V), F, bsdf)
        radiance = np.array(mi.render(mi.load_dict(d), spp=spp), dtype=np.float64)
        if radiance.ndim == 3:
            radiance = radiance.mean(axis=-1)
        coverage = camera_coverage(probe, scene.camera)
        radiance *= coverage * probe.camera_mirror.reflectance
        truth["mask"] = coverage > 0.5
        photons = radiance_to_photons(radiance, scene.camera, laser.wavelength_nm, exposure_s)
        meta = {
            "kind": KIND,
            "pose": int(spec.params["pose"]),
            "T_cam_target": T_cam_target.tolist(),
            "T_probe_cam_virtual": T_probe_cam.tolist(),
            "laser": {
                "planes_cam": [plane.as_list()],
                "plane_convention": "n·p = d, n unit, mm; camera frame = virtual camera",
                "working_distance_mm": D,
                "power_mw": laser.power_mw,
                "wavelength_nm": laser.wavelength_nm,
            },
            "ambient_w_m2_sr": ambient,
            "ambient_sampling_weight": AMBIENT_SAMPLING_WEIGHT,
            "exposure_s": exposure_s,
            "spp": spp,
            "rows_crossed": int(np.isfinite(truth["crossing_s_mm"]).sum()),
        }
        return RenderedFrame(photons=photons.astype(np.float32), truth=truth, meta=meta)


def sources(scene: Scene, geometry: Any = None) -> list[StepTargetSource]:
    """The pipeline's entry point: one source when the scene has a step target + probe."""
    if isinstance(scene.target, StepTarget) and scene.probe is not None and scene.laser is not None:
        return [StepTargetSource(geometry=geometry)]
    return []
