"""Regenerate scenes/*.toml (the presets). Run: .venv/bin/python scripts/make_presets.py

Board poses are drawn once from a fixed seed and kept only if the whole board (inner corners,
outer squares and half the border) projects at least 30 px inside the image, so the presets
are reproducible and the detector sees every board.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from boresim.scene import (
    CalibrationCylinder,
    Camera,
    Checkerboard,
    Crack,
    Laser,
    Lighting,
    MeshSettings,
    Mirror,
    PatternSet,
    Pit,
    Pose,
    Probe,
    ProbePose,
    ProbeScan,
    Projector,
    RenderSettings,
    RifledBore,
    Scene,
    Scratch,
    Sensor,
    SteppedGroove,
    Trajectory,
    WearProfile,
    save_scene,
)
from boresim.transforms import apply, euler_xyz_deg

OUT = Path(__file__).resolve().parent.parent / "scenes"
#: first-pass samples per pixel (render noise measured in docs/rendering.md, "Speed")
CHECKER_SPP = 1
STRIPE_SPP = 1


def board_poses(
    n: int,
    camera: Camera,
    board: Checkerboard,
    dist_mm: tuple[float, float],
    tilt_deg: float,
    rng: np.random.Generator,
    margin_px: float = 30.0,
) -> list[Pose]:
    model = camera.model()
    nx, ny = board.inner_corners
    obj = np.array(
        [[i * board.square_mm, j * board.square_mm, 0.0] for j in range(ny) for i in range(nx)]
    )
    centre = obj.mean(axis=0)
    # The detector needs the outer squares and a light margin around them in view: check the
    # board outline half-way into the border, not only the inner corners.
    s, b = board.square_mm, board.square_mm + board.border_mm / 2
    outline = np.array(
        [[x, y, 0.0] for x in np.linspace(-b, nx * s - s + b, 9) for y in (-b, ny * s - s + b)]
        + [[x, y, 0.0] for y in np.linspace(-b, ny * s - s + b, 9) for x in (-b, nx * s - s + b)]
    )
    w, h = camera.image_size
    out: list[Pose] = []
    while len(out) < n:
        rx, ry = rng.uniform(-tilt_deg, tilt_deg, 2)
        rz = rng.uniform(-15.0, 15.0)
        z = rng.uniform(*dist_mm)
        u, v = rng.uniform(0.3 * w, 0.7 * w), rng.uniform(0.3 * h, 0.7 * h)
        ray = model.rays(np.array([[u, v]]))[0]
        c = ray / ray[2] * z
        R = euler_xyz_deg((rx, ry, rz))
        pose = Pose(
            rotation_deg=(round(rx, 3), round(ry, 3), round(rz, 3)),
            translation_mm=tuple(round(float(a), 3) for a in c - R @ centre),  # type: ignore[arg-type]
        )
        q = model.project(apply(pose.matrix(), np.vstack([obj, outline])))
        if (q.min(axis=0) > margin_px).all() and (
            q.max(axis=0) < [w - margin_px, h - margin_px]
        ).all():
            out.append(pose)
    return out


def cylinder_stations(part: CalibrationCylinder, probe: Probe) -> list[ProbePose]:
    """Probe stations that put the stripe where Shao 2018's relative method needs it.

    The sheet meets the nominal bore (radius R) at z_s = z_probe + laser_mirror.z − R (45°
    exit, Shao 2018 Fig. 1) and, in a groove of depth d, the floor at z_s − d: a ring groove
    [g0, g0 + w] shows its floor for z_s in [g0 + d, g0 + w] (the groove wall shadows the
    rest), so each groove gets a station at the middle of that window. Stepped (axial)
    sections get a station at their middle at rolls −8°, 0°, +8° (the steps cross the image
    at three columns: the relation's column dependence); the smooth bore between sections
    gives the reference stripe.
    """
    offset = probe.laser_mirror.z_mm - part.bore_radius_mm
    poses: list[ProbePose] = []
    prev_end = 0.0
    for sec in part.sections:
        gap = (prev_end + sec.start_mm) / 2
        if sec.start_mm - prev_end > 8.0:  # smooth bore before the section: reference
            poses.append(ProbePose(z_mm=round(gap - offset, 3)))
        if isinstance(sec, SteppedGroove):
            mid = sec.start_mm + sec.length_mm / 2
            poses += [ProbePose(z_mm=round(mid - offset, 3), roll_deg=r) for r in (-8.0, 0.0, 8.0)]
        else:
            for k in range(sec.count):
                g0 = sec.start_mm + k * sec.pitch_mm
                z_s = g0 + (sec.depth_mm + sec.width_mm) / 2
                poses.append(ProbePose(z_mm=round(z_s - offset, 3)))
        prev_end = sec.start_mm + sec.length_mm
    return [p for p in poses if 0.0 <= p.z_mm <= part.length_mm]


def main() -> None:
    rng = np.random.default_rng(20181008)
    cam = Camera()  # JAI CM-140, Shao 2018 Table 1 reference column
    board = Checkerboard(squares=(11, 8), square_mm=4.0, border_mm=4.0)
    save_scene(
        Scene(
            name="shao2018_checkerboard",
            description="Shao 2018 §4: 15 board poses (calibrate on 14, check on the 15th) for "
            "the JAI CM-140 camera; a small 11x8-square board of 4 mm squares at 85-110 mm.",
            seed=1,
            camera=cam,
            target=board,
            # light squares (ρ = 0.85) ≈ 68 % of full well at f/8, 10 ms (docs/rendering.md)
            lighting=Lighting(radiance_w_m2_sr=5.0, wavelength_nm=550.0),
            trajectory=Trajectory(target_poses=board_poses(15, cam, board, (85, 110), 25, rng)),
            # first pass; pixels on board edges get a second pass (CheckerboardSource.edge_spp)
            render=RenderSettings(spp=CHECKER_SPP),
        ),
        OUT / "shao2018_checkerboard.toml",
    )
    save_scene(
        Scene(
            name="shao2018_cylinder",
            description="Shao 2018 rig: mirror probe (45° camera mirror, 22.5° laser mirror, "
            "Shao 2018 Fig. 1) with a 250 mW laser in the stepped-groove calibration cylinder.",
            seed=1,
            part=CalibrationCylinder(),
            probe=Probe(),
            # 250 mW over a 90° fan (Shao 2018): f/11 and 35 µs put the stripe peak at ≈ 63 % of
            # full well (10 ms at f/8 would be ≈ 1.6e7 photons, 350x full well)
            camera=cam.model_copy(update={"f_number": 11.0, "exposure_s": 35e-6}),
            laser=Laser(power_mw=250.0),
            trajectory=Trajectory(probe_poses=cylinder_stations(CalibrationCylinder(), Probe())),
            # first pass; the stripe band gets a second pass (StripeSource.band_spp)
            render=RenderSettings(spp=STRIPE_SPP),
        ),
        OUT / "shao2018_cylinder.toml",
    )
    save_scene(
        Scene(
            name="rifled_bore_scan",
            description="A 30 mm rifled bore (16 grooves, one turn in 28 calibres) eroded "
            "near the origin of rifling, with three labelled defects, scanned along and "
            "around the axis.",
            seed=2,
            part=RifledBore(
                wear=WearProfile(
                    z_mm=[0.0, 30.0, 80.0, 150.0], diameter_growth_mm=[0.6, 0.4, 0.1, 0.0]
                ),
                defects=[
                    Pit(id="pit1", z_mm=40.0, azimuth_deg=10.0, diameter_mm=1.0, depth_mm=0.3),
                    Scratch(
                        id="scratch1", z_mm=70.0, azimuth_deg=100.0, length_mm=6.0, angle_deg=30.0
                    ),
                    Crack(id="crack1", z_mm=110.0, azimuth_deg=200.0, length_mm=4.0),
                ],
            ),
            probe=Probe(
                camera_mirror=Mirror(
                    z_mm=15.0, angle_deg=45.0, width_mm=10.0, height_mm=14.0, thickness_mm=1.5
                ),
                laser_mirror=Mirror(
                    z_mm=30.0, angle_deg=22.5, width_mm=6.0, height_mm=8.0, thickness_mm=1.5
                ),
                laser_z_mm=50.0,
            ),
            # 50 mW at f/8, 10 ms put ≈ 5.7e6 e⁻ (358x full well) on the stripe peak; f/11
            # and 30 µs bring it to ≈ 57 % of full well (measured on one full-size frame)
            camera=cam.model_copy(update={"f_number": 11.0, "exposure_s": 30e-6}),
            laser=Laser(power_mw=50.0, thickness_mm=0.05),
            trajectory=Trajectory(
                probe_scan=ProbeScan(
                    z_start_mm=5.0, z_step_mm=10.0, count=14, rolls_deg=[0.0, 90.0, 180.0, 270.0]
                )
            ),
            # the camera sees this 30 mm bore at ≈ 66 px/mm: a chord sags by ≈ 1/4 of the
            # tolerance on average, so 0.002 mm biased the stripe by ≈ 0.035 px against the
            # exact-surface truth; 0.0005 mm keeps it below 0.01 px
            mesh=MeshSettings(tolerance_mm=0.0005),
        ),
        OUT / "rifled_bore_scan.toml",
    )
    cam2 = Camera(
        name="Basler acA1300-30gm + Computar M1614-MP (trapezoid paper Eq. 4)",
        image_size=(1296, 966),
        fx_px=1953.98628,
        fy_px=1975.60256,
        cx_px=442.81141,
        cy_px=143.97243,
        dist=(-0.44429, 0.48021, 0.00267, 0.00165, 0.0),
        exposure_s=0.006,  # light squares ≈ 60 % of full well (10 ms saturates them)
        sensor=Sensor(
            quantum_efficiency=0.5,
            gain_dn_per_e=0.1,
            read_noise_e=7.0,
            full_well_e=10000.0,
            bit_depth=12,
            pixel_pitch_um=3.75,
        ),
    )
    board2 = Checkerboard(squares=(9, 7), square_mm=15.0, border_mm=10.0, thickness_mm=5.0)
    save_scene(
        Scene(
            name="trapezoid_projector_camera",
            description="Trapezoid paper rig: Basler camera (A and kc of trapezoid paper Eq. 4) and a DMD "
            "projector, 120 mm baseline; 20 board poses; trapezoidal three-step patterns per "
            "axis (six in all), sinusoidal 4-step and Gray code for comparison.",
            seed=3,
            camera=cam2,
            projector=Projector(
                name="DMD 1024x768",
                # cy = 700 of 768: the projector throws above its axis, so it is tilted
                # down onto the board (lights 885 of 960 corners of the 20 poses).
                T_cam_proj=Pose(
                    rotation_deg=(-20.0, -14.0, 0.0), translation_mm=(120.0, 0.0, 10.0)
                ),
                patterns=[
                    PatternSet(kind="trapezoidal", period_px=32.0),
                    PatternSet(kind="sinusoidal", period_px=32.0, n_steps=4),
                    PatternSet(kind="gray", n_bits=10),
                ],
            ),
            target=board2,
            lighting=Lighting(radiance_w_m2_sr=5.0, wavelength_nm=550.0),
            trajectory=Trajectory(target_poses=board_poses(20, cam2, board2, (380, 450), 20, rng)),
        ),
        OUT / "trapezoid_projector_camera.toml",
    )


if __name__ == "__main__":
    main()
