"""Scenes and cameras shared by the render tests."""

from __future__ import annotations

import numpy as np

from boresim.scene import Camera, Checkerboard, Pose, RenderSettings, Scene, Sensor, Trajectory


def distorted_camera(size: tuple[int, int] = (320, 240), **kw: object) -> Camera:
    """A camera with fx ≠ fy, skew, radial and tangential distortion (scaled to ``size``)."""
    s = size[0] / 640.0
    args: dict[str, object] = {
        "image_size": size,
        "fx_px": 672.0 * s,
        "fy_px": 648.0 * s,
        "cx_px": 322.1 * s,
        "cy_px": 237.9 * s,
        "skew_px": 0.6 * s,
        "dist": (-0.22, 0.09, 0.0015, -0.001, 0.0),
        "exposure_s": 0.01,
        "sensor": Sensor(black_level_dn=16, bit_depth=12, gain_dn_per_e=0.25, full_well_e=16000),
    }
    args.update(kw)
    return Camera(**args)  # type: ignore[arg-type]


def board_poses(n: int, seed: int = 1) -> list[Pose]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        rot = (rng.uniform(-25, 25), rng.uniform(-25, 25), rng.uniform(-10, 10))
        t = (-60 + rng.uniform(-15, 15), -40 + rng.uniform(-10, 10), 330 + rng.uniform(-30, 30))
        out.append(Pose(rotation_deg=rot, translation_mm=t))
    return out


def checkerboard_scene(
    n_poses: int = 3, size: tuple[int, int] = (320, 240), spp: int = 4, seed: int = 7
) -> Scene:
    return Scene(
        name="test-checkerboard",
        seed=seed,
        camera=distorted_camera(size),
        target=Checkerboard(squares=(9, 7), square_mm=15.0, border_mm=15.0),
        trajectory=Trajectory(target_poses=board_poses(n_poses)),
        render=RenderSettings(spp=spp),
    )
