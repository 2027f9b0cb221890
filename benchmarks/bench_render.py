"""Render benchmark: seconds per frame, render noise vs sensor noise, LLVM vs scalar.

Run: ``.venv/bin/python benchmarks/bench_render.py [--spp 16 64] [--quick]``. Prints figures;
asserts nothing (tests assert correctness, this measures speed).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
SEED1 = REPO / "scenes" / "seed1_checkerboard.toml"


def _seed1_scene():  # type: ignore[no-untyped-def]
    from boresim.scene import load_scene

    return load_scene(SEED1)


def render_noise(spp: int, variant: str) -> dict[str, float]:
    """Time one 1392×1040 checkerboard frame and compare render noise with sensor noise."""
    from boresim.render.checkerboard import CheckerboardSource
    from boresim.render.noise import temporal_noise_dn

    scene = _seed1_scene()
    src = CheckerboardSource()
    spec = src.specs(scene)[0]
    imgs, times = [], []
    for seed in (1, 2):
        spec.params.update(spp=spp, render_seed=seed)
        t = time.perf_counter()
        imgs.append(src.render(scene, spec, variant).photons.astype(np.float64))
        times.append(time.perf_counter() - t)
    s = scene.camera.sensor
    to_dn = s.quantum_efficiency * s.gain_dn_per_e
    render_std = np.abs(imgs[0] - imgs[1]) / np.sqrt(2.0) * to_dn  # per pixel, DN
    sensor_std = temporal_noise_dn(0.5 * (imgs[0] + imgs[1]), s, scene.camera.exposure_s)
    edge = render_std > 1e-6
    return {
        "spp": spp,
        "s_per_frame": min(times),
        "first_frame_s": times[0],
        "edge_pixel_fraction": float(edge.mean()),
        "render_std_dn_edge_rms": float(np.sqrt(np.mean(render_std[edge] ** 2))),
        "sensor_std_dn_edge_rms": float(np.sqrt(np.mean(sensor_std[edge] ** 2))),
        "render_std_dn_all_rms": float(np.sqrt(np.mean(render_std**2))),
        "sensor_std_dn_all_rms": float(np.sqrt(np.mean(sensor_std**2))),
    }


_CHILD = r"""
import json, sys, time
from boresim.render.checkerboard import CheckerboardSource
from boresim.scene import load_scene
scene = load_scene(sys.argv[1], ["camera.image_size=[348,260]", "camera.fx_px=492.6",
    "camera.fy_px=493.5", "camera.cx_px=166.5", "camera.cy_px=135.8"])
src = CheckerboardSource(); spec = src.specs(scene)[0]; spec.params.update(spp=4)
src.render(scene, spec, sys.argv[2])  # compile / warm up
t = time.perf_counter(); src.render(scene, spec, sys.argv[2]); dt = time.perf_counter() - t
print(json.dumps({"variant": sys.argv[2], "s": dt, "samples_per_s": 348 * 260 * 4 / dt}))
"""


def variant_speed(variant: str) -> dict[str, float]:
    env = {**os.environ, "BORESIM_VARIANT": variant}
    r = subprocess.run(
        [sys.executable, "-c", _CHILD, str(SEED1), variant],
        capture_output=True,
        text=True,
        env=env,
        check=True,
    )
    return dict(json.loads(r.stdout.strip().splitlines()[-1]))


def seed1_set(variant: str) -> float:
    from boresim.render.pipeline import render_dataset

    scene = _seed1_scene()
    with tempfile.TemporaryDirectory() as d:
        t = time.perf_counter()
        report = render_dataset(scene, d, variant=variant)
        dt = time.perf_counter() - t
    print(
        f"seed 1 calibration set: {len(report.rendered)} checkerboards 1392x1040 at "
        f"{scene.render.spp} spp in {dt:.1f} s ({dt / len(report.rendered):.2f} s/frame)"
    )
    return dt


def stripe_frames(variant: str, spp: int) -> None:
    try:
        from boresim.render import stripe
    except ImportError:
        print("stripe: boresim.render.stripe not available")
        return
    t = time.perf_counter()
    stripe.render_benchmark_frame(variant, spp=spp)
    t1 = time.perf_counter()
    stripe.render_benchmark_frame(variant, spp=spp)
    t2 = time.perf_counter()
    print(
        f"stripe frame 1392x1040 at {spp} spp: {t2 - t1:.2f} s (first {t1 - t:.2f} s); "
        f"20 frames ≈ {20 * (t2 - t1):.0f} s"
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--spp", type=int, nargs="+", default=[16, 64])
    ap.add_argument("--quick", action="store_true", help="skip the seed-1 set and stripes")
    args = ap.parse_args()
    from boresim.render.variant import choose_variant, versions

    variant = choose_variant()
    print("versions:", versions(variant))
    for spp in args.spp:
        r = render_noise(spp, variant)
        ratio = r["render_std_dn_edge_rms"] / r["sensor_std_dn_edge_rms"]
        print(
            f"checkerboard 1392x1040 {spp:4d} spp: {r['s_per_frame']:.2f} s/frame; render "
            f"noise on edge pixels ({100 * r['edge_pixel_fraction']:.1f} % of pixels) "
            f"{r['render_std_dn_edge_rms']:.2f} DN RMS vs sensor {r['sensor_std_dn_edge_rms']:.2f}"
            f" DN (ratio {ratio:.2f}); whole image {r['render_std_dn_all_rms']:.3f} vs "
            f"{r['sensor_std_dn_all_rms']:.2f} DN"
        )
    fast = variant_speed(variant)
    slow = variant_speed("scalar_rgb")
    print(
        f"{variant}: {fast['samples_per_s'] / 1e6:.2f} M samples/s; scalar_rgb: "
        f"{slow['samples_per_s'] / 1e6:.3f} M samples/s; ratio "
        f"{fast['samples_per_s'] / slow['samples_per_s']:.1f}x (boresim Python camera, "
        "348x260, 4 spp)"
    )
    if not args.quick:
        seed1_set(variant)
        stripe_frames(variant, 16)


if __name__ == "__main__":
    main()
