"""Probe mirror frames and planes (pure numpy; the renderer reuses these, docs/rendering.md).

Probe frame: camera centre at the origin looking along +z; the laser on the axis at
``laser_z_mm`` shining along −z; both mirrors centred on the axis and facing +x (seed 1
Fig. 1).

- Camera mirror (plane at ``a`` to the axis): reflecting normal ``n = (cos a, 0, −sin a)``.
  A camera ray travelling +z leaves along ``(sin 2a, 0, cos 2a)``: +x for a = 45°.
- Laser mirror: ``n = (cos a, 0, sin a)``. The beam travelling −z leaves along
  ``(sin 2a, 0, −cos 2a)``: at 2a to the axis, outward to +x and on towards the camera
  (45° for a = 22.5°), so it meets the wall of radius R at ``laser_mirror.z − R/tan 2a``.
- Tilt error ``(δy, δx)``: ``R_err = R_y(δy) · R_x(δx)`` applied about the mirror centre to
  the nominal orientation; δy (in the plane of incidence) deflects the reflected ray by 2δy.

Mirror local frame (``T_probe_mirror``): columns ``(e_w, e_h, n)`` with ``e_w`` the width
axis (probe +y when untilted), ``e_h`` the height axis (in the plane, in the x–z plane) and
``n`` the reflecting normal; ``e_w × e_h = n``. The reflecting face is the plane through the
centre; the body lies behind it (``−n``), ``thickness_mm`` thick.
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np

from boresim.scene import Mirror, Probe
from boresim.transforms import Array, make_T, rot_x, rot_y

MirrorRole = Literal["camera", "laser"]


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


def mirror_truth(mirror: Mirror, role: MirrorRole) -> dict[str, Any]:
    """Features.json entry of one mirror (probe frame, mm)."""
    T = mirror_frame(mirror, role)
    return {
        "role": role,
        "centre_mm": T[:3, 3].tolist(),
        "normal": T[:3, 2].tolist(),
        "axis_width": T[:3, 0].tolist(),
        "axis_height": T[:3, 1].tolist(),
        "semi_axes_mm": [mirror.width_mm / 2.0, mirror.height_mm / 2.0],
        "thickness_mm": mirror.thickness_mm,
        "angle_deg": mirror.angle_deg,
        "tilt_error_deg": list(mirror.tilt_deg),
        "reflectance": mirror.reflectance,
        "T_probe_mirror": T.tolist(),
        "body": "elliptical disc behind the reflecting face (along -normal)",
    }


def probe_truth(probe: Probe) -> dict[str, Any]:
    """Features.json ``probe`` block: mirrors, laser and housing (probe frame)."""
    out: dict[str, Any] = {
        "frame": "probe",
        "camera_mirror": mirror_truth(probe.camera_mirror, "camera"),
        "laser_mirror": mirror_truth(probe.laser_mirror, "laser"),
        "laser_origin_mm": [*(probe.laser_offset_error_mm or (0.0, 0.0)), probe.laser_z_mm],
        "laser_direction": [0.0, 0.0, -1.0],
        "camera_origin_mm": [0.0, 0.0, 0.0],
        "camera_direction": [0.0, 0.0, 1.0],
        "housing": None,
    }
    h = probe.housing
    if h is not None:
        out["housing"] = {
            "outer_radius_mm": h.outer_diameter_mm / 2.0,
            "inner_radius_mm": h.outer_diameter_mm / 2.0 - h.wall_mm,
            "z_mm": [0.0, h.length_mm],
            "window_z_mm": [h.window_start_mm, h.window_start_mm + h.window_length_mm],
            "window_theta_rad": [-math.pi / 2.0, math.pi / 2.0],
            "window": "the +x half of the tube (x > 0) removed over window_z_mm",
        }
    return out
