"""Features.json entries of the probe: its mirrors, laser and housing (probe frame).

The mirror frames and planes themselves are the probe optics' (:mod:`boresim.optics`,
:func:`~boresim.optics.mirror_frame`), shared with the renderer and the measurement.
"""

from __future__ import annotations

import math
from typing import Any

from boresim.optics import MirrorRole, mirror_frame
from boresim.scene import Mirror, Probe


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
