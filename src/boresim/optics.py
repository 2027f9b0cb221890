"""Optics of the mirror probe, unfolded (pure numpy, no mitsuba; docs/geometry.md,
docs/rendering.md): mirror frames, light-sheet planes, probe views and ray tracing, for
the CAD (:mod:`boresim.geometry`), the renderer (:mod:`boresim.render`) and the
measurement (:mod:`boresim.calib.laser`).

The probe (Shao 2018 Fig. 1) has two flat elliptical mirrors. Mitsuba cannot sample the path
laser → mirror → diffuse wall → mirror → pinhole (two delta ends and specular links), so the
renderer *unfolds* the mirrors by the method of images: the camera is reflected across the
camera mirror and the laser across the laser mirror, and the wall is rendered directly from
those virtual poses. This module holds everything that unfolding needs and a plain ray
tracer through the real mirror geometry that checks it.

Frames (docs/conventions.md):

- ``probe``: camera centre at the origin looking along +z; the camera mirror sends the view
  to +x; the laser on the axis at ``laser_z_mm`` shines along −z.
- ``cam`` (real camera, OpenCV axes): ``z_cam = +z_probe``, ``x_cam = −y_probe``,
  ``y_cam = +x_probe`` (:data:`T_PROBE_CAM`). Through the 45° mirror the image then reads
  so: image rows (v, downwards) run along the bore axis away from the camera (+z_bore at
  roll 0), image columns (u) across the laser fan (−y_probe).
- ``cam_virtual``: the real camera reflected across the camera mirror,
  ``T_probe_cam_virtual = H_c @ T_PROBE_CAM`` (improper, det −1). It is the frame in which
  the camera "sees" the wall directly: ``camera.project(p_cam_virtual)`` gives the pixel of a
  wall point. All stripe truth in the camera frame (``position_cam_mm``, the light-sheet
  planes) is expressed in this frame.
- ``laser`` (OpenCV-like projector axes): origin at the laser, ``z_laser = −z_probe`` (the
  emission direction), ``x_laser = +y_probe`` (the fan direction), ``y_laser = +x_probe``.
  The sheet is the plane ``y_laser = 0`` before reflection. ``laser_virtual`` is its image
  across the laser mirror.

Mirrors (:func:`mirror_frame`): both centred on the axis and facing +x (Shao 2018 Fig. 1).

- Camera mirror (plane at ``a`` to the axis): reflecting normal ``n = (cos a, 0, −sin a)``.
  A camera ray travelling +z leaves along ``(sin 2a, 0, cos 2a)``: +x for a = 45°.
- Laser mirror: ``n = (cos a, 0, sin a)``. The beam travelling −z leaves along
  ``(sin 2a, 0, −cos 2a)``: at 2a to the axis, outward to +x and on towards the camera
  (45° for a = 22.5°), so it meets the wall of radius R at ``laser_mirror.z − R/tan 2a``.
- Tilt error ``(δy, δx)``: ``R_err = R_y(δy) · R_x(δx)`` applied about the mirror centre to
  the nominal orientation; δy (in the plane of incidence) deflects the reflected ray by 2δy,
  so the reflected sheet turns by 2δ.
- Mirror local frame (``T_probe_mirror``): columns ``(e_w, e_h, n)`` with ``e_w`` the width
  axis (probe +y when untilted), ``e_h`` the height axis (in the plane, in the x–z plane)
  and ``n`` the reflecting normal; ``e_w × e_h = n``. The reflecting face is the plane
  through the centre; the body lies behind it (``−n``), ``thickness_mm`` thick.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from boresim.camera import CameraModel
from boresim.geom import Plane, cylinder_exit
from boresim.scene import Laser, Mirror, Probe, ProbePose
from boresim.transforms import (
    Array,
    apply,
    apply_dir,
    euler_xyz_deg,
    invert,
    make_T,
    reflection,
    rot_x,
    rot_y,
    rot_z,
)

MirrorRole = Literal["camera", "laser"]

#: Real camera (OpenCV axes) in the probe frame: x_cam = −y_probe, y_cam = +x_probe,
#: z_cam = +z_probe, centre at the probe origin.
T_PROBE_CAM: Array = make_T(
    np.column_stack([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]), (0.0, 0.0, 0.0)
)

#: Rays are started this far (mm) past a mirror plane before the wall is intersected.
RAY_EPS_MM = 1e-9


def mirror_frame(mirror: Mirror, role: MirrorRole) -> Array:
    """``T_probe_mirror`` (4x4): mirror local frame (e_w, e_h, n; origin at its centre).

    Parameters
    ----------
    mirror : Mirror
        The scene's mirror (``z_mm``, ``angle_deg``, ``tilt_error_deg``).
    role : {"camera", "laser"}
        Which mirror: it fixes the side the reflecting face looks to (−z for the camera
        mirror, +z for the laser mirror).
    """
    a = math.radians(mirror.angle_deg)
    e_w = np.array([0.0, 1.0, 0.0])
    if role == "camera":
        e_h = np.array([math.sin(a), 0.0, math.cos(a)])
    elif role == "laser":
        e_h = np.array([-math.sin(a), 0.0, math.cos(a)])
    else:
        raise ValueError(f"mirror role must be 'camera' or 'laser', not {role!r}")
    n = np.cross(e_w, e_h)
    R_nom = np.column_stack([e_w, e_h, n])
    dy, dx = (math.radians(t) for t in mirror.tilt_deg)
    R_err = rot_y(dy) @ rot_x(dx)
    return make_T(R_err @ R_nom, (0.0, 0.0, mirror.z_actual_mm))


def mirror_plane(mirror: Mirror, role: MirrorRole) -> tuple[Array, Array]:
    """The reflecting plane: ``(point, normal)``, each (3,) float64 in the probe frame (mm).

    ``normal`` is the unit normal of the reflecting face (pointing to the side light comes
    from). Reflect a direction with :func:`reflect`.
    """
    T = mirror_frame(mirror, role)
    return T[:3, 3].copy(), T[:3, 2].copy()


def reflect(direction: Any, normal: Any) -> Array:
    """Mirror-reflect (N, 3) or (3,) directions off a plane of unit ``normal``."""
    d = np.asarray(direction, dtype=np.float64)
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    return np.asarray(d - 2.0 * (d @ n)[..., None] * n)


@dataclass(frozen=True)
class MirrorGeom:
    """One flat elliptical mirror in the probe frame.

    Attributes
    ----------
    point : (3,) float64 — centre of the reflecting face, probe frame, mm.
    normal : (3,) float64 — unit normal of the reflecting face (towards its device).
    axis_w, axis_h : (3,) float64 — unit in-plane axes of the width and the height.
    half_w_mm, half_h_mm : semi-axes of the elliptical aperture, mm.
    reflectance : fraction of the power reflected (applied once per reflection).
    """

    point: Array
    normal: Array
    axis_w: Array
    axis_h: Array
    half_w_mm: float
    half_h_mm: float
    reflectance: float

    @classmethod
    def from_mirror(cls, mirror: Mirror, role: MirrorRole) -> MirrorGeom:
        T = mirror_frame(mirror, role)
        return cls(
            point=T[:3, 3].copy(),
            normal=T[:3, 2].copy(),
            axis_w=T[:3, 0].copy(),
            axis_h=T[:3, 1].copy(),
            half_w_mm=mirror.width_mm / 2.0,
            half_h_mm=mirror.height_mm / 2.0,
            reflectance=float(mirror.reflectance),
        )

    def reflection(self) -> Array:
        """The 4x4 Householder reflection across the mirror plane (probe frame)."""
        return reflection(self.normal, self.point)

    def signed_distance(self, p: ArrayLike) -> NDArray[np.float64]:
        """(N,) distance (mm) of probe-frame points in front of the reflecting face."""
        return np.asarray((np.asarray(p, dtype=np.float64) - self.point) @ self.normal)

    def in_aperture(self, p: ArrayLike) -> NDArray[np.bool_]:
        """(N,) bool: points of the mirror plane (probe frame) inside the ellipse."""
        q = np.asarray(p, dtype=np.float64) - self.point
        a = (q @ self.axis_w) / self.half_w_mm
        b = (q @ self.axis_h) / self.half_h_mm
        return np.asarray(a * a + b * b <= 1.0)

    def hit(
        self, o: ArrayLike, d: ArrayLike
    ) -> tuple[NDArray[np.float64], Array, NDArray[np.bool_]]:
        """Intersect rays with the mirror plane.

        Parameters
        ----------
        o, d : (N, 3) float64 — ray origins and directions, probe frame.

        Returns
        -------
        t : (N,) float64 — ray parameter of the hit (NaN when parallel or behind).
        p : (N, 3) float64 — hit points, probe frame, mm.
        inside : (N,) bool — hit in front of the origin, on the reflecting side (the ray
            travels against the normal) and inside the elliptical aperture.
        """
        o = np.atleast_2d(np.asarray(o, dtype=np.float64))
        d = np.atleast_2d(np.asarray(d, dtype=np.float64))
        dn = d @ self.normal
        with np.errstate(divide="ignore", invalid="ignore"):
            t = ((self.point - o) @ self.normal) / dn
        t = np.where((dn < 0) & (t > 0), t, np.nan)
        p = o + t[:, None] * d
        inside = np.isfinite(t) & self.in_aperture(np.nan_to_num(p, nan=1e30))
        return t, p, inside


def camera_mirror(probe: Probe) -> MirrorGeom:
    """The camera mirror (45° in Shao 2018) in the probe frame."""
    return MirrorGeom.from_mirror(probe.camera_mirror, "camera")


def laser_mirror(probe: Probe) -> MirrorGeom:
    """The laser mirror (22.5° in Shao 2018) in the probe frame."""
    return MirrorGeom.from_mirror(probe.laser_mirror, "laser")


def reflect_dirs(d: ArrayLike, normal: ArrayLike) -> Array:
    """Mirror-reflect (N, 3) directions off a plane of unit ``normal``."""
    d = np.asarray(d, dtype=np.float64)
    n = np.asarray(normal, dtype=np.float64)
    return np.asarray(d - 2.0 * (d @ n)[..., None] * n)


# --------------------------------------------------------------------------- poses


def T_probe_laser(probe: Probe) -> Array:
    """The real laser (projector-like axes, see the module docstring) in the probe frame,
    as built: turned by ``laser_tilt_error_deg`` (about the probe x, then y axis) and
    decentred by ``laser_offset_error_mm``."""
    R = np.column_stack([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    tx, ty = (math.radians(a) for a in (probe.laser_tilt_error_deg or (0.0, 0.0)))
    ox, oy = probe.laser_offset_error_mm or (0.0, 0.0)
    return make_T(rot_y(ty) @ rot_x(tx) @ R, (ox, oy, probe.laser_z_mm))


def T_probe_cam_virtual(probe: Probe, T_probe_cam: ArrayLike = T_PROBE_CAM) -> Array:
    """Virtual camera: the camera reflected across the camera mirror (det −1)."""
    return camera_mirror(probe).reflection() @ np.asarray(T_probe_cam, dtype=np.float64)


def T_probe_laser_virtual(probe: Probe) -> Array:
    """Virtual laser: the laser reflected across the laser mirror (det −1)."""
    return laser_mirror(probe).reflection() @ T_probe_laser(probe)


def T_bore_probe(pose: ProbePose) -> Array:
    """``T_bore_probe`` of a probe station.

    Translate to ``z_mm`` on the axis, roll ``roll_deg`` about it, then the decentring
    ``offset_mm`` (x, y in the rolled frame) and the tilt ``tilt_deg`` (about the rolled x
    then y axes); z and roll include the pose's ``stage_error``:
    ``T = Trans(offset_x, offset_y, z) · Rz(roll) · Ry(tilt_y) · Rx(tilt_x)``.
    """
    pose = pose.actual()  # the commanded position plus its as-built stage error
    tx, ty = (math.radians(a) for a in pose.tilt_deg)
    R = rot_z(math.radians(pose.roll_deg)) @ rot_y(ty) @ rot_x(tx)
    return make_T(R, (pose.offset_mm[0], pose.offset_mm[1], pose.z_mm))


# --------------------------------------------------------------------------- planes


def sheet_angles_rad(laser: Laser, working_distance_mm: float) -> Array:
    """(S,) angles of the sheets of a grating about the fan axis (rad).

    The sheets diverge from the line generator's pinhole (as those of a diffractive
    multi-line generator); ``sheet_spacing_mm`` is their spacing at ``working_distance_mm``
    from the laser along the central ray. One sheet: ``[0]``.
    """
    k = np.arange(laser.n_sheets, dtype=np.float64) - 0.5 * (laser.n_sheets - 1)
    return np.arctan(k * laser.sheet_spacing_mm / working_distance_mm)


def sheet_planes_laser(laser: Laser, working_distance_mm: float) -> list[Plane]:
    """Sheet planes in the (real or virtual) laser frame: through the pinhole, containing the
    fan axis ``x_laser``, at ``y_laser = tan(α_k)·z_laser``."""
    out = []
    for a in sheet_angles_rad(laser, working_distance_mm):
        out.append(Plane(np.array([0.0, math.cos(a), -math.sin(a)]), 0.0))
    return out


def sheet_planes_probe(probe: Probe, laser: Laser, working_distance_mm: float) -> list[Plane]:
    """The light-sheet planes after the laser mirror, probe frame (mirror tilts included)."""
    T = T_probe_laser_virtual(probe)
    return [p.transformed(T) for p in sheet_planes_laser(laser, working_distance_mm)]


def central_ray_probe(probe: Probe) -> tuple[Array, Array]:
    """The laser's central ray after the laser mirror: (origin on the mirror, direction)."""
    m = laser_mirror(probe)
    T = T_probe_laser(probe)
    o, d = T[:3, 3][None], T[:3, 2][None]  # the laser shines along its own +z
    _, p, _ = m.hit(o, d)
    return p[0], reflect_dirs(d, m.normal)[0]


def working_distance_mm(probe: Probe, wall_radius_mm: float) -> float:
    """Path length (mm) from the laser via its mirror to a coaxial wall of that radius."""
    p, d = central_ray_probe(probe)
    t = cylinder_exit(p[None], d[None], wall_radius_mm)[0]
    return float(np.linalg.norm(T_probe_laser(probe)[:3, 3] - p) + t)


# --------------------------------------------------------------------------- tracing


def camera_rays_probe(
    model: CameraModel, q_px: ArrayLike, T_probe_cam: ArrayLike = T_PROBE_CAM
) -> tuple[Array, Array]:
    """Rays of the real camera through pixels ``q_px`` (N, 2): (origins, unit dirs), probe."""
    q = np.asarray(q_px, dtype=np.float64).reshape(-1, 2)
    d_cam = model.rays(q)
    T = np.asarray(T_probe_cam, dtype=np.float64)
    o = np.broadcast_to(T[:3, 3], d_cam.shape).copy()
    return o, apply_dir(T, d_cam)


def trace_camera_via_mirror(
    probe: Probe, model: CameraModel, q_px: ArrayLike, T_probe_cam: ArrayLike = T_PROBE_CAM
) -> tuple[Array, Array, NDArray[np.bool_]]:
    """Trace camera rays to the real camera mirror and reflect them (no unfolding).

    Returns
    -------
    p_mirror : (N, 3) float64 — hit on the mirror, probe frame, mm (NaN where missed).
    d_out : (N, 3) float64 — reflected unit direction, probe frame.
    inside : (N,) bool — the ray hits the mirror inside its elliptical aperture.
    """
    m = camera_mirror(probe)
    o, d = camera_rays_probe(model, q_px, T_probe_cam)
    _, p, inside = m.hit(o, d)
    return p, reflect_dirs(d, m.normal), inside


def camera_aperture_mask(
    probe: Probe, model: CameraModel, T_probe_cam: ArrayLike = T_PROBE_CAM
) -> NDArray[np.bool_]:
    """(H, W) bool: pixels whose centre ray meets the camera mirror inside its ellipse."""
    w, h = model.image_size
    q = model.pixel_grid().reshape(-1, 2)
    _, _, inside = trace_camera_via_mirror(probe, model, q, T_probe_cam)
    return inside.reshape(h, w)


def camera_aperture_coverage(
    probe: Probe,
    model: CameraModel,
    T_probe_cam: ArrayLike = T_PROBE_CAM,
    supersample: int = 4,
) -> NDArray[np.float32]:
    """(H, W) float32 in [0, 1]: fraction of each pixel's area whose rays meet the camera
    mirror inside its ellipse (pinhole camera).

    Pixels whose own centre and all eight neighbours' centres agree are taken as wholly in
    or out; the others (the rim of the ellipse) are sampled with ``supersample``² rays.
    """
    w, h = model.image_size
    centre = camera_aperture_mask(probe, model, T_probe_cam)
    pad = np.pad(centre, 1, mode="edge")
    win = np.stack([pad[i : i + h, j : j + w] for i in range(3) for j in range(3)])
    rim = win.any(axis=0) & ~win.all(axis=0)
    cov = centre.astype(np.float64)
    if rim.any():
        s = int(supersample)
        offs = (np.arange(s) + 0.5) / s - 0.5
        grid = model.pixel_grid()[rim]
        acc = np.zeros(len(grid))
        for dy in offs:
            for dx in offs:
                q = grid + np.array([dx, dy])
                acc += trace_camera_via_mirror(probe, model, q, T_probe_cam)[2]
        cov[rim] = acc / (s * s)
    return cov.astype(np.float32)


def wall_hits_traced(
    probe: Probe,
    model: CameraModel,
    q_px: ArrayLike,
    T_bore_probe_: ArrayLike,
    radius_mm: float,
    T_probe_cam: ArrayLike = T_PROBE_CAM,
) -> tuple[Array, NDArray[np.bool_]]:
    """Wall points (bore frame, mm) seen through pixels, traced through the real mirror.

    The bore wall is the cylinder ``r = radius_mm`` about the bore z axis. Returns
    ``(points (N, 3), valid (N,))``; valid = inside the mirror aperture and the wall hit.
    """
    p, d, inside = trace_camera_via_mirror(probe, model, q_px, T_probe_cam)
    T = np.asarray(T_bore_probe_, dtype=np.float64)
    pb = apply(T, np.nan_to_num(p))
    db = apply_dir(T, d)
    t = cylinder_exit(pb, db, radius_mm)
    hit = pb + t[:, None] * db
    return hit, inside & np.isfinite(t)


def wall_hits_unfolded(
    probe: Probe,
    model: CameraModel,
    q_px: ArrayLike,
    T_bore_probe_: ArrayLike,
    radius_mm: float,
    T_probe_cam: ArrayLike = T_PROBE_CAM,
) -> tuple[Array, NDArray[np.bool_]]:
    """The same wall points by the method of images: rays of the *virtual* camera, which
    start at the mirror plane and go straight to the wall (what the renderer does)."""
    m = camera_mirror(probe)
    Tv = np.asarray(T_bore_probe_, dtype=np.float64) @ T_probe_cam_virtual(probe, T_probe_cam)
    q = np.asarray(q_px, dtype=np.float64).reshape(-1, 2)
    d_cam = model.rays(q)
    o = np.broadcast_to(Tv[:3, 3], d_cam.shape).copy()
    d = apply_dir(Tv, d_cam)
    # The virtual ray is virtual until it crosses the mirror plane (bore frame).
    Tb = np.asarray(T_bore_probe_, dtype=np.float64)
    n_b = Tb[:3, :3] @ m.normal
    p_b = apply(Tb, m.point[None])[0]
    t0 = ((p_b - o) @ n_b) / (d @ n_b)
    start = o + t0[:, None] * d
    t = cylinder_exit(start, d, radius_mm)
    hit = start + t[:, None] * d
    _, _, inside = m.hit(*camera_rays_probe(model, q, T_probe_cam))
    return hit, inside & np.isfinite(t)


def project_bore_points(
    model: CameraModel, T_bore_cam_virtual: ArrayLike, p_bore: ArrayLike
) -> tuple[Array, Array]:
    """Project bore-frame points seen through the camera mirror: (pixels (N, 2), p_cam (N, 3)),
    ``p_cam`` in the virtual camera frame."""
    p_cam = apply(invert_any(T_bore_cam_virtual), p_bore)
    return model.project(p_cam), p_cam


def invert_any(T: ArrayLike) -> Array:
    """Inverse of a rigid transform or of a reflected (improper orthogonal) one."""
    T = np.asarray(T, dtype=np.float64)
    return invert(T)  # R.T is the inverse of any orthogonal R, det ±1


def laser_direction_ok(
    probe: Probe, laser: Laser, p_probe: ArrayLike, fan_limit: bool = True
) -> NDArray[np.bool_]:
    """(N,) bool: the real laser reaches probe-frame points ``p`` via its mirror aperture.

    The segment from the virtual laser to ``p`` must cross the laser mirror plane inside the
    ellipse, ``p`` must lie in front of the mirror, and the direction must lie inside the fan.
    """
    m = laser_mirror(probe)
    Tv = T_probe_laser_virtual(probe)
    p = np.atleast_2d(np.asarray(p_probe, dtype=np.float64))
    o = Tv[:3, 3]
    d = p - o
    dn = d @ m.normal
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((m.point - o) @ m.normal) / dn
    cross = o + t[:, None] * d
    ok = (t > 0) & (t < 1) & m.in_aperture(np.nan_to_num(cross, nan=1e30))
    ok &= m.signed_distance(p) > 0
    if fan_limit:
        d_l = apply(invert_any(Tv), p)
        with np.errstate(divide="ignore", invalid="ignore"):
            xn = d_l[:, 0] / d_l[:, 2]
        ok &= (d_l[:, 2] > 0) & (np.abs(xn) <= math.tan(math.radians(laser.fan_angle_deg) / 2))
    return np.asarray(ok)


def camera_direction_ok(probe: Probe, p_probe: ArrayLike) -> NDArray[np.bool_]:
    """(N,) bool: the segment from the virtual camera to ``p`` crosses the camera mirror
    inside its ellipse and ``p`` lies in front of it."""
    m = camera_mirror(probe)
    o = T_probe_cam_virtual(probe)[:3, 3]
    p = np.atleast_2d(np.asarray(p_probe, dtype=np.float64))
    d = p - o
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((m.point - o) @ m.normal) / (d @ m.normal)
    cross = o + t[:, None] * d
    ok = (t > 0) & (t < 1) & m.in_aperture(np.nan_to_num(cross, nan=1e30))
    return np.asarray(ok & (m.signed_distance(p) > 0))


def pose_matrix(rotation_deg: ArrayLike, translation_mm: ArrayLike) -> Array:
    """Convenience: a scene-style pose (``Rz Ry Rx`` then translation) as 4x4."""
    return make_T(euler_xyz_deg(rotation_deg), translation_mm)


def meta_block(probe: Probe, T_bore_probe_: ArrayLike) -> dict[str, Any]:
    """Frames.json entries of the probe optics for one station (lists, mm)."""
    Tb = np.asarray(T_bore_probe_, dtype=np.float64)
    Tcv = T_probe_cam_virtual(probe)
    Tlv = T_probe_laser_virtual(probe)
    return {
        "T_bore_probe": Tb.tolist(),
        "T_probe_cam": T_PROBE_CAM.tolist(),
        "T_probe_cam_virtual": Tcv.tolist(),
        "T_bore_cam_virtual": (Tb @ Tcv).tolist(),
        "T_probe_laser": T_probe_laser(probe).tolist(),
        "T_probe_laser_virtual": Tlv.tolist(),
        "camera_mirror": {
            "point_probe_mm": camera_mirror(probe).point.tolist(),
            "normal_probe": camera_mirror(probe).normal.tolist(),
        },
        "laser_mirror": {
            "point_probe_mm": laser_mirror(probe).point.tolist(),
            "normal_probe": laser_mirror(probe).normal.tolist(),
        },
    }


# --------------------------------------------------------------------------- probe views


@dataclass(frozen=True)
class ProbeView:
    """What one stripe frame needs for triangulation.

    Attributes
    ----------
    camera : intrinsics. plane_cam : light plane in the (mirror-unfolded) camera frame.
    T_bore_cam : (4, 4) — unfolded camera frame → bore frame (det −1 through one mirror;
        the probe as drawn at the commanded station,
        :func:`boresim.calib.laser.dataset.rig_view`).
    radius_mm : nominal bore radius R (depth = r − R).
    """

    camera: CameraModel
    plane_cam: Plane
    T_bore_cam: Array
    radius_mm: float


def probe_view_nominal(
    camera: CameraModel,
    radius_mm: float,
    station_z_mm: float = 0.0,
    *,
    camera_mirror_z_mm: float = 30.0,
    laser_mirror_z_mm: float = 80.0,
    sheet_rotation_rad: float = 0.0,
) -> ProbeView:
    """The Shao 2018 probe unfolded (the renderer's conventions, above).

    Virtual camera at ``(−z_cm, 0, z_cm)`` (the camera at the probe origin reflected in the
    45° mirror at ``z_cm``) looking along +x: x_cam = −y_bore, y_cam = +z_bore (image rows
    run along the axis), z_cam = +x_bore; improper (det −1). The sheet leaves the laser
    mirror at ``z_lm`` on the axis along ``(sin β, 0, −cos β)`` with β = 45° +
    ``sheet_rotation_rad``, its fan along y.
    """
    R_cv = np.column_stack([[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    T = np.eye(4)
    T[:3, :3] = R_cv
    T[:3, 3] = (-camera_mirror_z_mm, 0.0, camera_mirror_z_mm + station_z_mm)
    beta = math.pi / 4 + sheet_rotation_rad
    d_out = np.array([math.sin(beta), 0.0, -math.cos(beta)])
    n = np.cross(np.array([0.0, 1.0, 0.0]), d_out)
    n /= np.linalg.norm(n)
    p0 = np.array([0.0, 0.0, laser_mirror_z_mm + station_z_mm])
    plane_bore = Plane(n, float(n @ p0), "bore")
    plane_cam = plane_bore.transformed(np.linalg.inv(T), "cam")
    return ProbeView(camera, plane_cam, T, float(radius_mm))
