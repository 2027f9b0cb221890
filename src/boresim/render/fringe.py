"""Projector pattern frames (``kind = "fringe"``): the trapezoid paper's camera "captures"
for the projector.

For every target pose (``trajectory.target_poses``: ``T_cam_target``) and every pattern of
``projector.patterns`` the projector pattern is projected onto the target plane and imaged.

- The projector is a Mitsuba ``projector`` emitter at ``T_cam_proj`` (the only emitter).
  That emitter has square texels, a centred principal point and no distortion, so the
  texture is sampled on a symmetric grid of *undistorted normalised* projector coordinates
  (pitch ``1/(oversample·max(fx, fy))``) wide enough for the whole DMD, and each texel holds
  the pattern at the DMD position ``u_p = fx·x_d + cx`` (``x_d`` the Brown-distorted
  coordinates): fx ≠ fy, the principal point and the distortion are pre-warped into the
  texture exactly. Texels outside the DMD are dark.
- Patterns are evaluated at the continuous DMD coordinate (the pixel grid of the DMD is
  not modelled; ``pixelated=True`` holds each DMD pixel constant instead).
- ``power_mw`` is the projector's power for a full white frame; the projector's texture
  gives ``E = π·scale·T`` on its plane z = 1, so ``scale = P·1e6/(π·A)`` with ``A`` the DMD's
  area on that plane (normalised units).
- The target is rendered as a uniform diffuse plane (``albedo``; the board print is not
  modelled) over the board outline (a checkerboard target) or a 400 mm square.

Pattern sets (values in [0, 1]): ``trapezoidal`` (trapezoid paper), ``sinusoidal`` (N-step),
``gray`` (bit planes of the Gray code of the DMD column/row) and ``white`` / ``black``, evaluated by
:func:`boresim.patterns.pattern_value` (the one definition of the patterns, shared with the
decoders).

Truth (analytic): per camera pixel centre, the ray meets the exact target plane; the point
projected by the projector model gives ``proj_uv`` (u_p, v_p in DMD pixels, (0, 0) = centre of
the first DMD pixel); ``mask`` marks pixels that see the board and are lit by the projector.
The truth is the same for every pattern of a pose, so only the pose's first frame carries it
(``truth/NNNNNN.npz`` with proj_uv, position_cam_mm, mask); the pose's other frames have an
empty truth file and name that frame in frames.json (``truth_frame``). At full trapezoid-paper
size the per-frame truth was ≈ 50 MB uncompressed × 36 frames per pose.

Objects: ``FringeSource(surface=SphereObject(...) | CylinderObject(...))`` replaces the plane
by an exact analytic Mitsuba ``sphere`` / open ``cylinder`` shape given in the target frame
(placed by each ``T_cam_target``); the truth is the analytic ray–surface intersection.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from boresim.camera import CameraModel, distort_normalized
from boresim.patterns import pattern_value
from boresim.render.common import RenderError
from boresim.render.frames import FrameSpec, RenderedFrame
from boresim.scene import Checkerboard, PatternSet, Projector, Scene
from boresim.transforms import Array, apply, invert

log = logging.getLogger(__name__)

KIND = "fringe"

#: Half side (mm) of the target plane when the scene's target is not a checkerboard.
DEFAULT_PLANE_HALF_MM = 200.0


# --------------------------------------------------------------------------- patterns


def pattern_frames(ps: PatternSet) -> list[dict[str, Any]]:
    """The frames of one pattern set: dicts with kind, axis, index, count, period_px."""
    if ps.kind in ("white", "black"):
        return [{"kind": ps.kind, "axis": None, "index": 0, "count": 1, "period_px": None}]
    axes = ["x", "y"] if ps.axis == "both" else [ps.axis]
    n = {"trapezoidal": 3, "sinusoidal": ps.n_steps, "gray": ps.n_bits}[ps.kind]
    period = ps.period_px if ps.kind != "gray" else None
    return [
        {"kind": ps.kind, "axis": a, "index": k, "count": n, "period_px": period}
        for a in axes
        for k in range(n)
    ]


# --------------------------------------------------------------------------- texture


@dataclass(frozen=True)
class ProjectorTexture:
    """Texture grid of the projector emitter (square texels in normalised coordinates)."""

    pitch: float
    half_x: float
    half_y: float
    u_p: NDArray[np.float64]  # (H, W) DMD coordinate of each texel centre
    v_p: NDArray[np.float64]
    inside: NDArray[np.bool_]  # texel lies on the DMD

    @property
    def fov_deg(self) -> float:
        return math.degrees(2.0 * math.atan(self.half_x))

    @property
    def frame_area(self) -> float:
        """Area of the DMD on the plane z = 1 of the projector (normalised units)."""
        return float(self.inside.sum()) * self.pitch**2


def projector_texture(proj: Projector, oversample: int = 2) -> ProjectorTexture:
    """The pre-warped texture grid of a projector (see the module docstring)."""
    model = proj.model()
    w, h = model.image_size
    corners = np.array(
        [
            [-0.5, -0.5],
            [w - 0.5, -0.5],
            [-0.5, h - 0.5],
            [w - 0.5, h - 0.5],
            [model.cx, -0.5],
            [model.cx, h - 0.5],
            [-0.5, model.cy],
            [w - 0.5, model.cy],
        ]
    )
    rays = model.rays(corners)
    xy = rays[:, :2] / rays[:, 2:]
    half_x = 1.02 * float(np.max(np.abs(xy[:, 0])))
    half_y = 1.02 * float(np.max(np.abs(xy[:, 1])))
    s = 1.0 / (oversample * max(model.fx, model.fy))
    W, H = math.ceil(2 * half_x / s), math.ceil(2 * half_y / s)
    half_x, half_y = W * s / 2.0, H * s / 2.0
    xs = (np.arange(W) + 0.5) * s - half_x
    ys = (np.arange(H) + 0.5) * s - half_y
    X, Y = np.meshgrid(xs, ys)
    q = model.normalized_to_pixels(distort_normalized(np.stack([X, Y], -1), model.dist))
    u, v = q[..., 0], q[..., 1]
    inside = (u >= -0.5) & (u <= w - 0.5) & (v >= -0.5) & (v <= h - 0.5)
    return ProjectorTexture(s, half_x, half_y, u, v, inside)


# --------------------------------------------------------------------------- truth


def _plane_outline(scene: Scene) -> Array:
    if isinstance(scene.target, Checkerboard):
        from boresim.render.checkerboard import board_outline_mm

        return np.asarray(board_outline_mm(scene.target), dtype=np.float64)
    a = DEFAULT_PLANE_HALF_MM
    return np.array([[-a, -a, 0.0], [a, -a, 0.0], [a, a, 0.0], [-a, a, 0.0]])


def fringe_truth(
    camera: CameraModel, proj: Projector, T_cam_target: Array, outline: Array
) -> dict[str, NDArray[Any]]:
    """Projector coordinates per camera pixel (analytic).

    Returns
    -------
    dict with
        ``proj_uv`` : (H, W, 2) float64 — (u_p, v_p) DMD pixels, NaN where masked.
        ``position_cam_mm`` : (H, W, 3) float64 — the target point, camera frame, mm.
        ``mask`` : (H, W) bool — pixel sees the target and the point is lit by the projector.
    """
    w, h = camera.image_size
    q = camera.pixel_grid().reshape(-1, 2)
    d = camera.rays(q)
    T = np.asarray(T_cam_target, dtype=np.float64)
    n = T[:3, 2]
    c = T[:3, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (c @ n) / (d @ n)
    p = t[:, None] * d
    ok = np.isfinite(t) & (t > 0)
    p_t = apply(invert(T), np.nan_to_num(p))
    lo, hi = outline[:, :2].min(0), outline[:, :2].max(0)
    ok &= np.all((p_t[:, :2] >= lo) & (p_t[:, :2] <= hi), axis=1)
    T_cp = proj.pose_matrix()
    p_p = apply(invert(T_cp), np.nan_to_num(p))
    uv = proj.model().project(p_p)
    pw, ph = proj.resolution
    with np.errstate(invalid="ignore"):
        ok &= (p_p[:, 2] > 0) & np.isfinite(uv).all(1)
        ok &= (uv[:, 0] >= -0.5) & (uv[:, 0] <= pw - 0.5) & (uv[:, 1] >= -0.5)
        ok &= uv[:, 1] <= ph - 0.5
    # the projector must light the face the camera sees
    ok &= np.sign(-(c @ n)) == np.sign((T_cp[:3, 3] - c) @ n)
    uv[~ok] = np.nan
    p[~ok] = np.nan
    return {
        "proj_uv": uv.reshape(h, w, 2),
        "position_cam_mm": p.reshape(h, w, 3),
        "mask": ok.reshape(h, w),
    }


# --------------------------------------------------------------------------- objects


@dataclass(frozen=True)
class SphereObject:
    """A sphere lit by the projector instead of the target plane (target frame, mm).

    Parameters
    ----------
    centre_mm : (3,) centre in the target frame, mm.
    radius_mm : radius, mm. The near (convex) side is seen.
    """

    centre_mm: tuple[float, float, float]
    radius_mm: float

    def intersect(self, T_cam_target: Array, dirs: Array) -> Array:
        """Ray parameter (N,) of the first hit of camera rays ``dirs`` (unit), NaN on a miss."""
        c = apply(T_cam_target, np.asarray(self.centre_mm, dtype=np.float64)[None])[0]
        b = -(dirs @ c)
        disc = b * b - (c @ c - self.radius_mm**2)
        with np.errstate(invalid="ignore"):
            t = -b - np.sqrt(disc)
        return np.where((disc >= 0) & (t > 0), t, np.nan)

    def normal(self, T_cam_target: Array, p: Array) -> Array:
        """Outward unit normals (N, 3) at camera-frame points ``p`` (mm)."""
        c = apply(T_cam_target, np.asarray(self.centre_mm, dtype=np.float64)[None])[0]
        d = p - c
        return np.asarray(d / np.linalg.norm(d, axis=1, keepdims=True))

    def mitsuba(self, T_cam_target: Array, bsdf: dict[str, Any]) -> dict[str, Any]:
        c = apply(T_cam_target, np.asarray(self.centre_mm, dtype=np.float64)[None])[0]
        return {"type": "sphere", "center": c.tolist(), "radius": self.radius_mm, "bsdf": bsdf}

    def to_json(self) -> dict[str, Any]:
        return {"kind": "sphere", "centre_mm": list(self.centre_mm), "radius_mm": self.radius_mm}


@dataclass(frozen=True)
class CylinderObject:
    """An open cylinder section lit by the projector (target frame, mm); outside seen.

    Parameters
    ----------
    point_mm : (3,) a point on the axis (the section's middle), target frame, mm.
    axis : (3,) axis direction (any length), target frame.
    radius_mm : radius, mm. half_length_mm : half the section's length along the axis, mm.
    """

    point_mm: tuple[float, float, float]
    axis: tuple[float, float, float]
    radius_mm: float
    half_length_mm: float

    def _line(self, T: Array) -> tuple[Array, Array]:
        p = apply(T, np.asarray(self.point_mm, dtype=np.float64)[None])[0]
        a = np.asarray(T, dtype=np.float64)[:3, :3] @ np.asarray(self.axis, dtype=np.float64)
        return p, a / np.linalg.norm(a)

    def intersect(self, T_cam_target: Array, dirs: Array) -> Array:
        """Ray parameter (N,) of the first hit of camera rays ``dirs`` (unit), NaN on a miss."""
        p0, a = self._line(T_cam_target)
        oc = -p0
        dp = dirs - np.outer(dirs @ a, a)
        op = oc - (oc @ a) * a
        A = np.sum(dp * dp, axis=1)
        B = dp @ op
        C = op @ op - self.radius_mm**2
        disc = B * B - A * C
        with np.errstate(invalid="ignore", divide="ignore"):
            t = (-B - np.sqrt(disc)) / A
            s = (oc + t[:, None] * dirs) @ a
            ok = (disc >= 0) & (t > 0) & (np.abs(s) <= self.half_length_mm)
        return np.where(ok, t, np.nan)

    def normal(self, T_cam_target: Array, p: Array) -> Array:
        """Outward unit normals (N, 3) at camera-frame points ``p`` (mm)."""
        p0, a = self._line(T_cam_target)
        d = p - p0
        perp = d - np.outer(d @ a, a)
        return np.asarray(perp / np.linalg.norm(perp, axis=1, keepdims=True))

    def mitsuba(self, T_cam_target: Array, bsdf: dict[str, Any]) -> dict[str, Any]:
        p0, a = self._line(T_cam_target)
        h = self.half_length_mm
        return {
            "type": "cylinder",
            "p0": (p0 - h * a).tolist(),
            "p1": (p0 + h * a).tolist(),
            "radius": self.radius_mm,
            "bsdf": bsdf,
        }

    def to_json(self) -> dict[str, Any]:
        return {
            "kind": "cylinder",
            "point_mm": list(self.point_mm),
            "axis": list(self.axis),
            "radius_mm": self.radius_mm,
            "half_length_mm": self.half_length_mm,
        }


FringeObject = SphereObject | CylinderObject


def object_truth(
    camera: CameraModel, proj: Projector, T_cam_target: Array, obj: FringeObject
) -> dict[str, NDArray[Any]]:
    """Like :func:`fringe_truth` for a sphere or cylinder object (same keys, same frames).

    A pixel is valid when its ray hits the object, the projector sees the same side of the
    surface as the camera (convex objects do not shadow themselves) and the point projects
    onto the DMD.
    """
    w, h = camera.image_size
    d = camera.rays(camera.pixel_grid().reshape(-1, 2))
    T = np.asarray(T_cam_target, dtype=np.float64)
    t = obj.intersect(T, d)
    ok = np.isfinite(t)
    p = np.nan_to_num(t)[:, None] * d
    T_cp = proj.pose_matrix()
    p_p = apply(invert(T_cp), p)
    with np.errstate(invalid="ignore", divide="ignore"):
        uv = proj.model().project(p_p)
        pw, ph = proj.resolution
        ok &= (p_p[:, 2] > 0) & np.isfinite(uv).all(1)
        ok &= (uv[:, 0] >= -0.5) & (uv[:, 0] <= pw - 0.5) & (uv[:, 1] >= -0.5)
        ok &= uv[:, 1] <= ph - 0.5
        nrm = obj.normal(T, np.where(ok[:, None], p, p + 1.0))
        ok &= (np.sum(nrm * -p, axis=1) > 0) & (np.sum(nrm * (T_cp[:3, 3] - p), axis=1) > 0)
    uv[~ok] = np.nan
    p[~ok] = np.nan
    return {
        "proj_uv": uv.reshape(h, w, 2),
        "position_cam_mm": p.reshape(h, w, 3),
        "mask": ok.reshape(h, w),
    }


# --------------------------------------------------------------------------- source


@dataclass
class FringeSource:
    """Frame source of projector pattern images (see the module docstring).

    Parameters
    ----------
    geometry : accepted for the pipeline's uniform construction; unused (the target plane
        is built from the scene).
    albedo : diffuse reflectance of the target plane.
    oversample : texels per DMD pixel (along the larger focal length).
    pixelated : hold each DMD pixel constant (else the pattern is continuous in u_p).
    surface : a :class:`SphereObject` or :class:`CylinderObject` rendered instead of the
        target plane (placed by each target pose), or None for the plane.
    """

    geometry: Any = None
    albedo: float = 0.8
    oversample: int = 2
    pixelated: bool = False
    surface: FringeObject | None = None
    kind: str = field(default=KIND, init=False)

    def truth(self, scene: Scene, T_cam_target: Array) -> dict[str, NDArray[Any]]:
        """The analytic truth of one pose (see :func:`fringe_truth`, :func:`object_truth`)."""
        proj = self._projector(scene)
        if self.surface is not None:
            return object_truth(scene.camera.model(), proj, T_cam_target, self.surface)
        return fringe_truth(scene.camera.model(), proj, T_cam_target, _plane_outline(scene))

    def _projector(self, scene: Scene) -> Projector:
        if scene.projector is None:
            raise RenderError("fringe frames need scene.projector")
        return scene.projector

    def specs(self, scene: Scene) -> list[FrameSpec]:
        proj = self._projector(scene)
        if not scene.trajectory.target_poses:
            raise RenderError("fringe frames need trajectory.target_poses (T_cam_target)")
        out = []
        for i, pose in enumerate(scene.trajectory.target_poses):
            truth = self.truth(scene, pose.matrix())
            if not truth["mask"].any():
                raise RenderError(
                    f"trajectory.target_poses.{i}: no camera pixel sees the target lit by "
                    "the projector (target out of view or outside the projector's frustum)"
                )
            first: str | None = None
            for j, ps in enumerate(proj.patterns):
                for fr in pattern_frames(ps):
                    axis = fr["axis"] or "-"
                    fid = f"{KIND}-{i:04d}-{j:02d}-{fr['kind']}-{axis}-{fr['index']:02d}"
                    first = first or fid
                    params = {"pose_index": i, "set_index": j, "frame": fr, "truth_frame": first}
                    out.append(FrameSpec(id=fid, kind=KIND, params=params))
        return out

    def texture(self, proj: Projector, frame: dict[str, Any], n_bits: int) -> NDArray[np.float32]:
        tex = projector_texture(proj, self.oversample)
        u, v = tex.u_p, tex.v_p
        if self.pixelated:
            u, v = np.floor(u + 0.5), np.floor(v + 0.5)
        val = pattern_value(frame, u, v, n_bits) * tex.inside
        return np.asarray(val, dtype=np.float32)

    def render(self, scene: Scene, spec: FrameSpec, variant: str) -> RenderedFrame:
        from boresim.render.common import diffuse, mitsuba_mesh, sampler_for
        from boresim.render.radiometry import WHITE_WAVELENGTH_NM, radiance_to_photons
        from boresim.render.sensor import sensor_dict
        from boresim.render.variant import set_variant

        proj = self._projector(scene)
        T = scene.trajectory.target_poses[int(spec.params["pose_index"])].matrix()
        ps = proj.patterns[int(spec.params["set_index"])]
        frame = dict(spec.params["frame"])
        outline = _plane_outline(scene)
        truth = self.truth(scene, T)
        truth_frame = str(spec.params.get("truth_frame") or spec.id)
        spp = int(spec.params.get("spp", scene.render.spp))
        exposure_s = float(spec.params.get("exposure_s", scene.camera.exposure_s))
        grid = projector_texture(proj, self.oversample)
        data = self.texture(proj, frame, ps.n_bits)
        mi = set_variant(variant)
        flip = np.diag([-1.0, -1.0, 1.0, 1.0])
        scale = proj.power_mw * 1e-3 * 1e6 / (math.pi * grid.frame_area)
        lo, hi = outline[:, :2].min(0), outline[:, :2].max(0)
        V = np.array([[lo[0], lo[1], 0], [hi[0], lo[1], 0], [hi[0], hi[1], 0], [lo[0], hi[1], 0]])
        F = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int64)
        target = (
            mitsuba_mesh(mi, "target", apply(T, V), F, diffuse(self.albedo))
            if self.surface is None
            else self.surface.mitsuba(T, diffuse(self.albedo))
        )
        d: dict[str, Any] = {
            "type": "scene",
            "integrator": {"type": "path", "max_depth": 2, "hide_emitters": True},
            "sensor": sensor_dict(
                scene.camera,
                np.eye(4),
                spp,
                seed=int(spec.params.get("render_seed", scene.seed)),
                sampler=sampler_for(spp),
            ),
            "projector": {
                "type": "projector",
                "fov": grid.fov_deg,
                "fov_axis": "x",
                "scale": float(scale),
                "to_world": mi.ScalarTransform4f((proj.pose_matrix() @ flip).tolist()),
                "irradiance": {
                    "type": "bitmap",
                    "bitmap": mi.Bitmap(data[..., None]),
                    "raw": True,
                    "filter_type": "bilinear",
                },
            },
            "target": target,
        }
        radiance = np.array(mi.render(mi.load_dict(d), spp=spp), dtype=np.float64)
        photons = radiance_to_photons(radiance, scene.camera, WHITE_WAVELENGTH_NM, exposure_s)
        meta = {
            "kind": KIND,
            "pattern": {
                "kind": frame["kind"],
                "axis": frame["axis"],
                "shift_index": frame["index"],
                "count": frame["count"],
                "period_px": frame["period_px"],
                "n_bits": ps.n_bits if frame["kind"] == "gray" else None,
                "pixelated": self.pixelated,
            },
            "T_cam_target": T.tolist(),
            "T_cam_proj": proj.pose_matrix().tolist(),
            "exposure_s": exposure_s,
            "spp": spp,
            "lit_pixels": int(truth["mask"].sum()),
            "truth_frame": truth_frame,
        }
        if self.surface is not None:
            meta["object"] = self.surface.to_json()
        return RenderedFrame(
            photons=photons, truth=truth if truth_frame == spec.id else {}, meta=meta
        )
