"""Fringe projection benchmark: accuracy against exact truth and decode speed.

Prints, in one run:

1. trapezoid decoding error vs defocus (Gaussian blur σ): projector blur (exact, on the
   1-D patterns, DMD px) and camera blur (image filter, camera px, on the synthetic rig),
   next to the sinusoid's (unbiased under blur); a PNG plot of the curve;
2. N-step sinusoid phase std / CRLB;
3. decode speed: trapezoid (3 images) vs sinusoid (3 and 4 images), same images size;
4. projector calibration by both corner transfers (Moreno–Taubin homography, trapezoid paper
   bilinear), own Zhang vs OpenCV, stereo (pose only / joint / cv2.stereoCalibrate), with
   camera and projector reprojection RMS and the magnification that explains their ratio;
5. reconstructed plane, sphere and cylinder: RMS deviation from the true surface (µm).

Usage: ``python benchmarks/bench_fringe.py [--scale 4] [--views 12] [--png PATH]``; the plot
goes to ``$TMPDIR/boresim-bench/fringe_blur.png`` unless ``--png`` says otherwise (never into
the repository tree by default).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from boresim.calib import fringe as F
from boresim.calib import projector as PJ
from boresim.calib.camera.observations import Observations, board_points
from boresim.calib.camera.result import CalibrationResult
from boresim.evaluate import projector as EP
from boresim.geom import Cylinder, Plane, Sphere
from boresim.synth import fringe as SF
from boresim.synth import projector as SP
from boresim.transforms import apply, invert

T = 32.0
SENSOR = {"signal_dn": 800.0, "offset_dn": 20.0, "noise_dn": 0.7, "gain_dn_per_e": 0.1}


def wrap(e: np.ndarray) -> np.ndarray:
    return (e + 0.5) % 1.0 - 0.5


def blur_curve(sigmas: list[float]) -> dict[str, list[float]]:
    x = np.linspace(0.0, 4 * T, 8001)[:-1]
    out: dict[str, list[float]] = {"trap": [], "sin3": [], "sin4": []}
    for s in sigmas:
        ph = F.decode_trapezoid(F.trapezoid_patterns(x, T, s)[:, None, :], T)
        out["trap"].append(100 * float(np.sqrt(np.mean(wrap(ph.frac[0] - x / T) ** 2))))
        for n in (3, 4):
            ps = F.decode_sinusoid(F.sinusoid_patterns(x, T, n, s)[:, None, :], T)
            out[f"sin{n}"].append(100 * float(np.sqrt(np.mean(wrap(ps.frac[0] - x / T) ** 2))))
    return out


def camera_blur_curve(sigmas: list[float], scale: int) -> dict[str, list[float]]:
    cam, proj, Tcp = SP.trapezoid_rig(scale)
    plane = Plane.from_pose(SP.trapezoid_board_pose(3))
    specs = [F.PatternSpec("trapezoidal", "x", T), F.PatternSpec("sinusoidal", "x", T, 4)]
    out: dict[str, list[float]] = {"trap": [], "sin4": [], "px_per_period": []}
    for s in sigmas:
        syn = SF.synthesize_fringe(
            cam,
            proj,
            Tcp,
            plane,
            specs,
            np.random.default_rng(0),
            noise_dn=0.0,
            signal_dn=800.0,
            cam_blur_px=s,
        )
        from scipy.ndimage import binary_erosion

        inner = binary_erosion(syn.mask, iterations=int(4 * s) + 2)
        tu = syn.proj_uv[..., 0] / T
        for key, st in (("trap", syn.stacks[0]), ("sin4", syn.stacks[1])):
            ph = (
                F.decode_trapezoid(st.images, T)
                if key == "trap"
                else F.decode_sinusoid(st.images, T)
            )
            e = wrap(ph.frac - tu)[inner & ph.mask]
            out[key].append(100 * float(np.sqrt(np.mean(e * e))))
        du = np.nanmedian(np.abs(np.diff(syn.proj_uv[..., 0], axis=1)))
        out["px_per_period"].append(float(T / du))
    return out


def crlb_ratio(n_steps: int, rng: np.random.Generator) -> float:
    x = rng.uniform(0.0, 1000.0, 200000)
    b, a, sigma = 400.0, 500.0, 8.0
    stack = (a - b) + 2 * b * F.sinusoid_patterns(x, T, n_steps)
    stack = stack + sigma * rng.standard_normal(stack.shape)
    ph = F.decode_sinusoid(stack[:, None, :], T)
    return float(np.std(2 * np.pi * wrap(ph.frac[0] - x / T))) / F.sinusoid_crlb_rad(
        sigma, b, n_steps
    )


def speed(shape: tuple[int, int], repeats: int = 7) -> dict[str, float]:
    rng = np.random.default_rng(0)
    x = rng.uniform(0, 1024, shape)
    stacks = {
        "trapezoid (3)": (F.decode_trapezoid, 100 + 3000 * F.trapezoid_patterns(x, T)),
        "sinusoid (3)": (F.decode_sinusoid, 100 + 3000 * F.sinusoid_patterns(x, T, 3)),
        "sinusoid (4)": (F.decode_sinusoid, 100 + 3000 * F.sinusoid_patterns(x, T, 4)),
    }
    out = {}
    for name, (f, stack) in stacks.items():
        ts = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            f(stack, T)
            ts.append(time.perf_counter() - t0)
        out[name] = float(np.median(ts))
    return out


def calibration(scale: int, n_views: int, corner_sigma: float) -> None:
    cam, proj, Tcp = SP.trapezoid_rig(scale)
    rng = np.random.default_rng(5)
    X = board_points((8, 6), 15.0)
    specs = [F.PatternSpec("trapezoidal", a, T) for a in "xy"] + [
        F.PatternSpec("gray", a, n_bits=10) for a in "xy"
    ]
    objs, imgs, ids, corrs = [], [], [], {}
    for i in range(n_views):
        Tct = SP.trapezoid_board_pose(i)
        syn = SF.synthesize_fringe(
            cam,
            proj,
            Tcp,
            Plane.from_pose(Tct),
            specs,
            rng,
            albedo=SF.checker_albedo(Tct, 15.0),
            **SENSOR,
        )
        c = F.decode_correspondence(syn.stacks, proj.image_size, white=syn.white, black=syn.black)
        assert isinstance(c, F.Correspondence)
        q = cam.project(apply(Tct, X)) + corner_sigma * rng.standard_normal((len(X), 2))
        vid = f"v{i:02d}"
        objs.append(X)
        imgs.append(q)
        ids.append(vid)
        corrs[vid] = c
    obs = Observations(cam.image_size, objs, imgs, ids)
    M = float(np.median([PJ.magnification(c) for c in corrs.values()]))
    print(
        f"\n4. projector calibration: camera 1/{scale} ({cam.image_size[0]}x"
        f"{cam.image_size[1]}), {n_views} views, corner noise {corner_sigma} px/axis, "
        f"magnification {M:.2f} DMD px per camera px"
    )
    # transfer accuracy alone (exact camera corners)
    for tm in PJ.TRANSFER_METHODS:
        e = []
        for i, vid in enumerate(ids):
            Tct = SP.trapezoid_board_pose(i)
            t = PJ.transfer_corners(cam.project(apply(Tct, X)), corrs[vid], tm, camera=cam)
            e.append((t.uv_p - proj.project(apply(invert(Tcp), apply(Tct, X))))[t.ok])
        ee = np.concatenate(e)
        print(
            f"   transfer {tm:<10} (exact camera corners): RMS "
            f"{np.sqrt(np.mean(np.sum(ee**2, 1))):.4f} DMD px over {len(ee)} corners"
        )
    print(
        f"   {'':<34}{'fx %':>8}{'fy %':>8}{'cx px':>8}{'cy px':>8}{'rot °':>8}{'t mm':>8}"
        f"{'camRMS':>8}{'prjRMS':>8}"
    )
    for tm in PJ.TRANSFER_METHODS:
        t0 = time.perf_counter()
        r = PJ.calibrate_projector(obs, corrs, tm)
        dt = time.perf_counter() - t0
        for label, cal in (("Zhang", r.projector), ("OpenCV", r.projector_opencv)):
            if not cal:
                print(f"   {tm}/{label}: failed: {cal.reason}")
                continue
            assert isinstance(cal, CalibrationResult)
            e = EP.intrinsic_errors(cal.camera, proj)
            print(
                f"   {tm + ' projector ' + label:<34}{e['fx_pct']:>8.3f}{e['fy_pct']:>8.3f}"
                f"{e['cx']:>8.2f}{e['cy']:>8.2f}{'':>16}{'':>8}{cal.rms_px:>8.4f}"
            )
        for label, st in (
            ("pose (K fixed)", r.stereo),
            ("joint (K free)", r.stereo_joint),
            ("cv2.stereoCalibrate", r.stereo_opencv),
        ):
            if not st:
                print(f"   {tm}/{label}: failed: {st.reason}")
                continue
            assert isinstance(st, PJ.StereoResult)
            pe = EP.pose_error(st.T_cam_proj, Tcp)
            ep = EP.intrinsic_errors(st.projector, proj)
            print(
                f"   {tm + ' ' + label:<34}{ep['fx_pct']:>8.3f}{ep['fy_pct']:>8.3f}"
                f"{ep['cx']:>8.2f}{ep['cy']:>8.2f}{pe['rotation_deg']:>8.4f}"
                f"{pe['translation_mm']:>8.3f}{st.rms_camera_px:>8.4f}"
                f"{st.rms_projector_px:>8.4f}"
            )
        print(f"   ({tm}: {dt:.2f} s)")
    print(
        f"   projector/camera RMS ratio ≈ magnification {M:.2f}: the projector's corners are the "
        "camera's corners mapped through the correspondence, so camera corner noise arrives "
        "×M; the decode noise left after the local fit adds a little."
    )


def surfaces(scale: int) -> None:
    cam, proj, Tcp = SP.trapezoid_rig(scale)
    specs = [
        F.PatternSpec(k, a, T, n_steps=4) for k in ("trapezoidal", "sinusoidal") for a in "xy"
    ] + [F.PatternSpec("gray", a, n_bits=10) for a in "xy"]
    surfs = {
        "plane": Plane.from_pose(SP.trapezoid_board_pose(3)),
        "sphere R50": Sphere((40.0, 65.0, 420.0), 50.0),
        "cylinder R40": Cylinder((40.0, 65.0, 440.0), (0.0, 1.0, 0.0), 40.0, 60.0),
    }
    print(
        "\n5. reconstruction (true calibration, sensor of the trapezoid paper preset:"
        " ~8000 e− at white, 0.1 DN/e−, read 0.7 DN), RMS deviation from the true surface, µm"
    )
    print(
        f"   {'surface':<14}{'points':>8}{'trap uv':>10}{'trap u':>10}{'sin4 uv':>10}{'sin4 u':>10}"
    )
    rng = np.random.default_rng(9)
    for name, sf in surfs.items():
        syn = SF.synthesize_fringe(cam, proj, Tcp, sf, specs, rng, shading=True, **SENSOR)
        row = []
        n = 0
        for kind in ("trapezoidal", "sinusoidal"):
            c = F.decode_correspondence(
                syn.stacks, proj.image_size, white=syn.white, black=syn.black, phase_kind=kind
            )
            assert isinstance(c, F.Correspondence)
            for mode in ("uv", "u"):
                pc = PJ.reconstruct(c, cam, proj, Tcp, mode)
                n = len(pc)
                row.append(1000 * float(np.sqrt(np.mean(sf.distance(pc.points) ** 2))))
        print(f"   {name:<14}{n:>8}" + "".join(f"{v:>10.1f}" for v in row))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--scale", type=int, default=4, help="camera downscale of trapezoid paper (1 = full)"
    )
    ap.add_argument("--views", type=int, default=12)
    ap.add_argument("--corner-sigma", type=float, default=0.05)
    import tempfile
    from pathlib import Path

    default_png = Path(tempfile.gettempdir()) / "boresim-bench" / "fringe_blur.png"
    ap.add_argument("--png", default=str(default_png), help="blur-curve plot (PNG)")
    args = ap.parse_args()

    sig = [0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0]
    bc = blur_curve(sig)
    print(
        f"1. decoding error vs blur, period {T:g} px, RMS % of period (anchor: trapezoid "
        "0.04/0.16/0.22 at σ 1/2/3)"
    )
    print(f"   {'σ (DMD px)':<12}{'trapezoid':>10}{'sin 3':>10}{'sin 4':>10}")
    for i, s in enumerate(sig):
        print(f"   {s:<12.1f}{bc['trap'][i]:>10.4f}{bc['sin3'][i]:>10.2e}{bc['sin4'][i]:>10.2e}")
    csig = [0.0, 0.5, 1.0, 2.0]
    cbs = {sc: camera_blur_curve(csig, sc) for sc in sorted({args.scale, 2})}
    print("   camera defocus σ (camera px; noise-free synthetic rig):")
    print(
        f"   {'scale':<8}{'px/period':>10}"
        + "".join(f"{'σ=' + str(s):>10}" for s in csig)
        + "   (trapezoid | sinusoid 4)"
    )
    for sc, cb in cbs.items():
        print(
            f"   1/{sc:<6}{cb['px_per_period'][0]:>10.1f}"
            + "".join(f"{v:>10.4f}" for v in cb["trap"])
            + "   trapezoid"
        )
        print(f"   {'':<8}{'':>10}" + "".join(f"{v:>10.4f}" for v in cb["sin4"]) + "   sinusoid")
    print(
        "   (at 8 camera px per period a point-sampled trapezoid aliases and the camera blur "
        "costs more than the same blur in the projector; at 16 px the two agree)"
    )
    cb = cbs[2]
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        Path(args.png).parent.mkdir(parents=True, exist_ok=True)
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.plot(sig, bc["trap"], "o-", label="trapezoid, projector blur (DMD px)")
        ax.plot(sig, bc["sin4"], "s-", label="sinusoid 4-step, projector blur")
        ax.plot(
            np.array(csig) * (T / cb["px_per_period"][0]),
            cb["trap"],
            "^--",
            label="trapezoid, camera blur, 1/2 rig (σ in DMD px)",
        )
        ax.plot([1, 2, 3], [0.04, 0.16, 0.22], "kx", ms=9, label="docs/anchors.md")
        ax.set_xlabel("Gaussian blur σ (DMD px, period 32 px)")
        ax.set_ylabel("RMS error (% of period)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(args.png, dpi=120)
        print(f"   plot: {args.png}")
    except ImportError:
        print("   (matplotlib not installed: no plot)")

    rng = np.random.default_rng(1)
    print("\n2. sinusoid least-squares phase, std / CRLB (σ/b)·√(2/N), 200k samples:")
    for n in (3, 4, 8):
        print(f"   N = {n}: {crlb_ratio(n, rng):.4f}")

    shape = (966, 1296)
    sp = speed(shape)
    print(f"\n3. decode speed, {shape[1]}x{shape[0]} (median of 7, this machine):")
    for k, v in sp.items():
        print(f"   {k:<14} {1000 * v:8.1f} ms")
    print(
        f"   sinusoid(3)/trapezoid = {sp['sinusoid (3)'] / sp['trapezoid (3)']:.2f}x, "
        f"sinusoid(4)/trapezoid = {sp['sinusoid (4)'] / sp['trapezoid (3)']:.2f}x"
    )

    calibration(args.scale, args.views, args.corner_sigma)
    surfaces(args.scale)


if __name__ == "__main__":
    main()
