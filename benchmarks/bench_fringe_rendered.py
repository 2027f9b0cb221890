"""Fringe projection on *rendered* images: surfaces and defocus.

Renders, with Mitsuba and the preset's EMVA sensor model, the trapezoid paper rig at a reduced scale
(``--scale``, intrinsics scaled so that a small pixel covers ``scale²`` full ones) and prints:

1. a plane (board outline), a sphere R50 and a cylinder section R40 — exact analytic Mitsuba
   shapes (:class:`boresim.render.fringe.SphereObject` / ``CylinderObject``) — decoded
   (trapezoid + top Gray planes) and triangulated, RMS distance to the true surface (µm),
   with the true calibration and, given ``--calibration RESULT.json`` of ``boresim calibrate
   projector``, with the calibrated one; the decode RMS against the analytic proj_uv and the
   phase noise predicted from the sensor model beside it;
2. trapezoid decoding error against camera thin-lens defocus (``aperture_radius_mm``,
   focus distance moved off the plane), next to the 4-step sinusoid's.

Usage: ``python benchmarks/bench_fringe_rendered.py [--scale 4] [--spp 16]
[--calibration RESULT.json] [--power-mw 400]``.
"""

from __future__ import annotations

import argparse
import json
import pickle
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from boresim.calib import fringe as F
from boresim.calib import projector as PJ
from boresim.camera import CameraModel
from boresim.geom import Cylinder, Plane, Sphere
from boresim.render.frames import FrameSpec
from boresim.render.fringe import CylinderObject, FringeSource, SphereObject, pattern_frames
from boresim.render.noise import apply_sensor_noise
from boresim.scene import PatternSet, Pose, Scene, load_scene

PRESET = Path(__file__).resolve().parents[1] / "scenes" / "trapezoid_projector_camera.toml"
T_PERIOD = 32.0
GRAY_BITS = 10
#: Object placement (target frame = camera axes, origin here): in the lit field at 430 mm.
OBJECT_POSE = Pose(rotation_deg=(0.0, 0.0, 0.0), translation_mm=(10.0, 55.0, 430.0))


def scaled_scene(scale: int, power_mw: float, spp: int, **camera: Any) -> Scene:
    """The trapezoid paper preset with the camera scaled down by ``scale`` and one object pose."""
    sc = load_scene(PRESET)
    c = sc.camera
    w, h = c.image_size
    cam = c.model_copy(
        update={
            "image_size": (w // scale, h // scale),
            "fx_px": c.fx_px / scale,
            "fy_px": c.fy_px / scale,
            "cx_px": (c.cx_px + 0.5) / scale - 0.5,
            "cy_px": (c.cy_px + 0.5) / scale - 0.5,
            **camera,
        }
    )
    assert sc.projector is not None
    proj = sc.projector.model_copy(
        update={
            "power_mw": power_mw,
            "patterns": [
                PatternSet(kind="trapezoidal", period_px=T_PERIOD),
                PatternSet(kind="gray", n_bits=GRAY_BITS),
                PatternSet(kind="sinusoidal", period_px=T_PERIOD, n_steps=4),
            ],
        }
    )
    traj = sc.trajectory.model_copy(update={"target_poses": [OBJECT_POSE]})
    render = sc.render.model_copy(update={"spp": spp})
    return sc.model_copy(
        update={"camera": cam, "projector": proj, "trajectory": traj, "render": render}
    )


def render_stacks(
    scene: Scene,
    src: FringeSource,
    kinds: tuple[str, ...],
    axes: tuple[str, ...],
    variant: str,
    rng: np.random.Generator,
) -> tuple[list[F.FrameStack], dict[str, Any]]:
    """Render the chosen pattern sets of pose 0 (noise applied), as decoder stacks + truth.

    Gray code: only the planes the decoder uses with period ``T_PERIOD`` are rendered.
    """
    assert scene.projector is not None
    use = F.gray_bits_for_period(T_PERIOD, GRAY_BITS)
    T = scene.trajectory.target_poses[0].matrix()
    truth = src.truth(scene, T)
    stacks = []
    for j, ps in enumerate(scene.projector.patterns):
        for axis in axes:
            if ps.kind not in kinds:
                continue
            frs = [f for f in pattern_frames(ps) if f["axis"] == axis]
            if ps.kind == "gray":
                frs = frs[:use]
            imgs = []
            for fr in frs:
                spec = FrameSpec(
                    id=f"bench-{ps.kind}-{axis}-{fr['index']}",
                    kind="fringe",
                    params={
                        "pose_index": 0,
                        "set_index": j,
                        "frame": fr,
                        "render_seed": int(rng.integers(2**31)),
                    },
                )
                out = src.render(scene, spec, variant)
                img = apply_sensor_noise(
                    out.photons, scene.camera.sensor, scene.camera.exposure_s, rng
                )
                imgs.append(img.astype(np.float64))
            spec_f = F.PatternSpec(
                ps.kind,
                "x" if axis == "x" else "y",
                T_PERIOD,
                n_steps=ps.n_steps,
                n_bits=GRAY_BITS,
            )
            stacks.append(F.FrameStack(spec_f, np.stack(imgs)))
    return stacks, truth


def predicted_trapezoid_sigma_px(stack: F.FrameStack, sensor: Any) -> float:
    """Phase noise (DMD px) the sensor's temporal noise gives a trapezoid decode.

    u = (T/6)·(2N + ±r), r = (I_mid − I_min)/(I_max − I_min): σ_u = (T/6)·σ_r with
    σ_r² = σ_I²·(1 + r² + (1 − r)²)/(I_max − I_min)², σ_I² = K·(I − black) + (K·σ_read)².
    """
    im = stack.images
    imax, imin = im.max(0), im.min(0)
    imid = im.sum(0) - imax - imin
    d = imax - imin
    ok = d > 0.3 * np.percentile(d, 99)
    r = (imid - imin)[ok] / d[ok]
    K = sensor.gain_dn_per_e
    var = lambda x: K * np.maximum(x - sensor.black_level_dn, 0.0) + (K * sensor.read_noise_e) ** 2  # noqa: E731
    vr = (var(imid[ok]) + r**2 * var(imax[ok]) + (1 - r) ** 2 * var(imin[ok])) / d[ok] ** 2
    return float(T_PERIOD / 6.0 * np.sqrt(np.mean(vr + 1.0 / (12.0 * d[ok] ** 2))))


def surfaces(args: argparse.Namespace, variant: str) -> None:
    scene = scaled_scene(args.scale, args.power_mw, args.spp)
    assert scene.projector is not None
    cam = scene.camera.model()
    proj = scene.projector.model()
    T_cp = scene.projector.T_cam_proj.matrix()
    T_ct = OBJECT_POSE.matrix()
    calibs: list[tuple[str, CameraModel, CameraModel, np.ndarray]] = [("true", cam, proj, T_cp)]
    if args.calibration:
        sel = json.loads(Path(args.calibration).read_text())["selected"]

        def model(d: dict[str, Any]) -> CameraModel:
            return CameraModel(tuple(d["image_size"]), np.asarray(d["K"]), np.asarray(d["dist"]))

        c_T = np.asarray(sel["T_cam_proj"], dtype=np.float64)
        calibs.append(("calibrated", model(sel["camera"]), model(sel["projector"]), c_T))
    objs: list[tuple[str, Any, Any]] = [
        ("plane", None, Plane.from_pose(T_ct)),
        (
            "sphere R50",
            SphereObject((0.0, 0.0, 0.0), 50.0),
            Sphere((T_ct[0, 3], T_ct[1, 3], T_ct[2, 3]), 50.0),
        ),
        (
            "cylinder R40",
            CylinderObject((0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 40.0, 60.0),
            Cylinder((T_ct[0, 3], T_ct[1, 3], T_ct[2, 3]), (0.0, 1.0, 0.0), 40.0, 60.0),
        ),
    ]
    print(
        f"1. rendered surfaces, 1/{args.scale} trapezoid paper camera {cam.image_size}, "
        f"{args.spp} spp, "
        f"projector {args.power_mw:g} mW, sensor noise of the preset; trapezoid T = {T_PERIOD:g}"
        f" + top {F.gray_bits_for_period(T_PERIOD, GRAY_BITS)} Gray planes per axis"
    )
    print(
        f"   {'surface':<14}{'white DN':>9}{'σu pred':>9}{'σu meas':>9}{'pixels':>8}"
        + "".join(f"{n + ' uv':>15}{n + ' u':>15}" for n, *_ in calibs)
        + "   (µm RMS from the true surface)"
    )
    rng = np.random.default_rng(args.seed)
    for name, obj, surf in objs:
        t0 = time.perf_counter()
        src = FringeSource(surface=obj)
        cache = Path(args.cache) / f"{name.split()[0]}-{args.scale}-{args.spp}.pkl"
        if cache.exists():
            stacks, truth = pickle.loads(cache.read_bytes())
        else:
            stacks, truth = render_stacks(
                scene, src, ("trapezoidal", "gray"), ("x", "y"), variant, rng
            )
            cache.parent.mkdir(parents=True, exist_ok=True)
            cache.write_bytes(pickle.dumps((stacks, truth)))
        corr = F.decode_correspondence(stacks, scene.projector.resolution)
        if not isinstance(corr, F.Correspondence):
            print(f"   {name:<14} decode failed: {corr.reason}")
            continue
        ok = corr.mask & truth["mask"]
        e = corr.u_p[ok] - truth["proj_uv"][..., 0][ok]
        pred = predicted_trapezoid_sigma_px(stacks[0], scene.camera.sensor)
        white = float(np.percentile(stacks[0].images.max(0)[truth["mask"]], 50))
        row = []
        for _, c, p, T in calibs:
            for mode in ("uv", "u"):
                pc = PJ.reconstruct(corr, c, p, T, mode)
                row.append(1000 * float(np.sqrt(np.mean(surf.distance(pc.points) ** 2))))
        print(
            f"   {name:<14}{white:>9.0f}{pred:>9.3f}{np.sqrt(np.mean(e * e)):>9.3f}"
            + f"{int(ok.sum()):>8}"
            + "".join(f"{v:>15.1f}" for v in row)
            + f"   ({time.perf_counter() - t0:.0f} s)"
        )


def defocus(args: argparse.Namespace, variant: str) -> None:
    print(
        "\n2. trapezoid vs 4-step sinusoid under camera thin-lens defocus (plane at 430 mm, "
        f"{4 * args.spp} spp), RMS % of period (wrapped phase vs truth, u axis)"
    )
    print(f"   {'aperture mm':<12}{'focus mm':>9}{'blur σ px':>10}{'trapezoid':>10}{'sin 4':>10}")
    rng = np.random.default_rng(args.seed + 1)
    base = scaled_scene(args.scale, args.power_mw, 4 * args.spp)
    # the radiometric pupil of a pinhole render is f/8 (docs/rendering.md): keep the photon
    # count of a white pattern by scaling the exposure with the pupil area
    c0 = base.camera.model()
    f_mm = float(np.sqrt(c0.fx * c0.fy)) * base.camera.sensor.pixel_pitch_um * 1e-3
    r_f8 = f_mm / (2.0 * base.camera.f_number)
    for ap, fd in ((0.0, 0.0), (2.0, 300.0), (4.0, 300.0)):
        kw: dict[str, Any] = {}
        if ap > 0:
            kw = {
                "aperture_radius_mm": ap,
                "focus_distance_mm": fd,
                "exposure_s": base.camera.exposure_s * (r_f8 / ap) ** 2,
            }
        scene = scaled_scene(args.scale, args.power_mw, 4 * args.spp, **kw)
        cam = scene.camera.model()
        stacks, truth = render_stacks(
            scene, FringeSource(), ("trapezoidal", "sinusoidal"), ("x",), variant, rng
        )
        from scipy import ndimage

        m = ndimage.binary_erosion(truth["mask"], iterations=4)
        out = []
        for st in stacks:
            dec = F.decode_trapezoid if st.spec.kind == "trapezoidal" else F.decode_sinusoid
            ph = dec(st.images, T_PERIOD)
            e = np.mod(ph.frac - truth["proj_uv"][..., 0] / T_PERIOD + 0.5, 1.0) - 0.5
            out.append(100 * float(np.sqrt(np.mean(e[m] ** 2))))
        # circle of confusion radius on the sensor (px) for a point at 430 mm; σ of a uniform
        # disc = radius / 2
        f_px = float(np.sqrt(cam.fx * cam.fy))
        z = 430.0
        coc = ap * f_px * abs(z - fd) / (z * fd) if ap > 0 else 0.0
        print(f"   {ap:<12.1f}{fd:>9.0f}{coc / 2:>10.2f}{out[0]:>10.4f}{out[1]:>10.4f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scale", type=int, default=4)
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--power-mw", type=float, default=400.0)
    ap.add_argument("--calibration", help="RESULT.json of 'boresim calibrate projector'")
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--skip-defocus", action="store_true")
    ap.add_argument(
        "--cache",
        default=str(Path(tempfile.gettempdir()) / "boresim-bench" / "fringe-rendered"),
        help="folder for the rendered surface stacks (re-runs only re-evaluate)",
    )
    args = ap.parse_args()
    from boresim.render.variant import choose_variant

    variant = choose_variant()
    surfaces(args, variant)
    if not args.skip_defocus:
        defocus(args, variant)


if __name__ == "__main__":
    main()
