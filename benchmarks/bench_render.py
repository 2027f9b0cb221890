"""Render benchmark: seconds per frame, render noise vs sensor noise, LLVM vs scalar.

Run: ``.venv/bin/python benchmarks/bench_render.py [--spp 16] [--quick]``. Prints figures;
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
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parent.parent
SHAO2018 = REPO / "scenes" / "shao2018_checkerboard.toml"
SHAO2018_CYL = REPO / "scenes" / "shao2018_cylinder.toml"


def _shao2018_scene():  # type: ignore[no-untyped-def]
    from boresim.scene import load_scene

    return load_scene(SHAO2018)


def render_noise(spp: int, variant: str, edge_spp: int | None) -> dict[str, float]:
    """Time one 1392×1040 checkerboard frame (first pass at ``spp``, edge pixels at
    ``edge_spp``) and compare render noise with sensor noise on the edge pixels (the
    analytic edge mask: the only pixels with render noise)."""
    from boresim.render.checkerboard import CheckerboardSource, edge_pixel_mask
    from boresim.render.noise import temporal_noise_dn

    scene = _shao2018_scene()
    src = CheckerboardSource(edge_spp=edge_spp)
    spec = src.specs(scene)[0]
    imgs, times = [], []
    for seed in (1, 2, 3):
        spec.params.update(spp=spp, render_seed=seed)
        t = time.perf_counter()
        imgs.append(src.render(scene, spec, variant).photons.astype(np.float64))
        times.append(time.perf_counter() - t)
    imgs = imgs[1:]  # the first render includes kernel compilation
    s = scene.camera.sensor
    to_dn = s.quantum_efficiency * s.gain_dn_per_e
    render_std = np.abs(imgs[0] - imgs[1]) / np.sqrt(2.0) * to_dn  # per pixel, DN
    sensor_std = temporal_noise_dn(0.5 * (imgs[0] + imgs[1]), s, scene.camera.exposure_s)
    T = scene.trajectory.target_poses[0].matrix()
    edge = edge_pixel_mask(scene.target, scene.camera.model(), T)  # type: ignore[arg-type]
    return {
        "spp": spp,
        "edge_spp": edge_spp or 0,
        "s_per_frame": min(times[1:]),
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
src = CheckerboardSource(edge_spp=None); spec = src.specs(scene)[0]
spec.params.update(spp=4)
src.render(scene, spec, sys.argv[2])  # compile / warm up
t = time.perf_counter(); src.render(scene, spec, sys.argv[2]); dt = time.perf_counter() - t
print(json.dumps({"variant": sys.argv[2], "s": dt, "samples_per_s": 348 * 260 * 4 / dt}))
"""


def variant_speed(variant: str) -> dict[str, float]:
    env = {**os.environ, "BORESIM_VARIANT": variant}
    r = subprocess.run(
        [sys.executable, "-c", _CHILD, str(SHAO2018), variant],
        capture_output=True,
        text=True,
        env=env,
        check=True,
    )
    return dict(json.loads(r.stdout.strip().splitlines()[-1]))


def shao2018_set(variant: str) -> float:
    """The Shao 2018 calibration set: the 15 checkerboards and the 20 stripe frames of the
    presets, rendered to datasets (noise, PNG and truth written) as ``boresim render`` does."""
    from boresim.render.pipeline import render_dataset
    from boresim.scene import load_scene

    total = 0.0
    for path in (SHAO2018, SHAO2018_CYL):
        scene = load_scene(path)
        with tempfile.TemporaryDirectory() as d:
            t = time.perf_counter()
            report = render_dataset(scene, d, variant=variant)
            dt = time.perf_counter() - t
        total += dt
        print(
            f"  {path.name}: {len(report.rendered)} frames 1392x1040 in {dt:.1f} s "
            f"({dt / len(report.rendered):.2f} s/frame)"
        )
    print(f"Shao 2018 calibration set (15 checkerboards + 20 stripes): {total:.1f} s")
    return total


def stripe_noise(variant: str, spp: int, band_spp: int | None, station: int = 5) -> None:
    """Seconds per 1392×1040 stripe frame of the Shao 2018 cylinder preset (first pass at
    ``spp``, stripe band at ``band_spp``) and render vs sensor noise on the stripe pixels
    (mean photons above 5 % of the frame's peak)."""
    from boresim.render.noise import temporal_noise_dn
    from boresim.render.stripe import StripeSource
    from boresim.scene import load_scene

    scene = load_scene(SHAO2018_CYL)
    src = StripeSource(band_spp=band_spp)
    spec = src.specs(scene)[station]
    imgs, times = [], []
    for seed in (1, 2, 3):
        spec.params.update(spp=spp, render_seed=seed)
        t = time.perf_counter()
        imgs.append(src.render(scene, spec, variant).photons.astype(np.float64))
        times.append(time.perf_counter() - t)
    a, b = imgs[1:]
    s, t_exp = scene.camera.sensor, scene.camera.exposure_s
    m = 0.5 * (a + b)
    band = m > 0.05 * m.max()
    r = np.abs(a - b) / np.sqrt(2.0) * s.quantum_efficiency * s.gain_dn_per_e
    n = temporal_noise_dn(m, s, t_exp)
    rr, nn = float(np.sqrt(np.mean(r[band] ** 2))), float(np.sqrt(np.mean(n[band] ** 2)))
    print(
        f"stripe 1392x1040 (shao2018_cylinder station {station}) {spp} spp + band {band_spp} spp: "
        f"{min(times[1:]):.2f} s/frame (first {times[0]:.2f} s); peak {m.max():.0f} photons "
        f"= {100 * m.max() * s.quantum_efficiency / s.full_well_e:.0f} % of full well; render "
        f"noise on stripe pixels ({int(band.sum())} px) {rr:.3f} DN RMS vs sensor {nn:.3f} DN "
        f"(ratio {rr / nn:.3f})"
    )


# --------------------------------------------------------------------------- throughput
# One run measures the tree it is given (this checkout, or a previous main checked out into
# a git worktree) in a child process whose ``sys.path`` starts at that tree's ``src``, so
# both trees run on the same machine, in the same session, with the same venv.

_THROUGHPUT_CHILD = r"""
import json, sys, tempfile, time
import numpy as np
from pathlib import Path
from boresim.scene import load_scene, with_image_scale
from boresim.render.pipeline import default_sources, render_dataset
try:
    from boresim.render import profile
except ImportError:  # an older tree without stage profiling
    profile = None
repo, variant = Path(sys.argv[1]), sys.argv[2]
cb, cyl = repo / "scenes" / "shao2018_checkerboard.toml", repo / "scenes" / "shao2018_cylinder.toml"


class Subset:
    def __init__(self, src, keep):
        self.src, self.keep, self.kind = src, keep, src.kind
    def specs(self, scene):
        sp = self.src.specs(scene)
        return [sp[i] for i in self.keep]
    def render(self, *a):
        return self.src.render(*a)


def geometry(scene):
    from boresim.geometry import build
    return build(scene) if scene.part is not None else None


def dataset_time(scene, keep=None, stages=False):
    # (seconds in all, median seconds between frames, frames, stage seconds per frame)
    g = geometry(scene)
    srcs = default_sources(scene, g)
    if keep is not None:
        srcs = [Subset(s, keep) for s in srcs]
    stamps = []
    with tempfile.TemporaryDirectory() as d:
        t = time.perf_counter()
        stamps.append(t)
        kw = dict(sources=srcs, geometry=g, variant=variant,
                  progress=lambda *a: stamps.append(time.perf_counter()))
        if stages and profile is not None:
            with profile.recording() as rec:
                rep = render_dataset(scene, d, **kw)
        else:
            rec = {}
            rep = render_dataset(scene, d, **kw)
        total = time.perf_counter() - t
    n = len(rep.rendered)
    return total, float(np.median(np.diff(stamps))), n, {k: v / n for k, v in rec.items()}


out = {}
for name, path in (("checkerboard", cb), ("stripe", cyl)):
    base = load_scene(path)
    dataset_time(with_image_scale(base, 0.25), keep=[0])  # compile the kernels
    for scale in (0.25, 0.5, 1.0):
        scene = with_image_scale(base, scale) if scale != 1 else base
        dataset_time(scene, keep=[1])  # warm caches of this size
        _, per_frame, n, rec = dataset_time(scene, keep=list(range(2, 9)), stages=True)
        w, h = scene.camera.image_size
        out[f"{name}_{w}x{h}_s"] = per_frame
        out[f"{name}_{w}x{h}_stages"] = rec
for name, path in (("shao2018_checkerboards_s", cb), ("shao2018_stripes_s", cyl)):
    out[name] = dataset_time(load_scene(path))[0]
# calibration last: OpenCV's worker threads slowed the renders that followed them
from boresim.calib import calibrate_opencv, calibrate_zhang
from boresim.synth.camera import shao2018_setup
from boresim.synth.camera import synthesize
rng = np.random.default_rng(7)
s = shao2018_setup(rng)
obs = [synthesize(s.camera, s.object_points, s.T_cam_target, 0.2, rng) for _ in range(10)]
calibrate_zhang(obs[0]); calibrate_opencv(obs[0])
def best_ms(fn):
    # the best of three passes over the same 10 point sets; each method in its own loop,
    # since a method's time depends on what ran just before it (thread pools, caches)
    best = float("inf")
    for _ in range(3):
        t = time.perf_counter()
        for o in obs:
            fn(o)
        best = min(best, time.perf_counter() - t)
    return 1e3 * best / len(obs)
out["opencv_ms"] = best_ms(calibrate_opencv)
out["zhang_ms"] = best_ms(calibrate_zhang)
print(json.dumps(out))
"""


def measure_tree(tree: Path, variant: str) -> dict[str, Any]:
    """The throughput figures of the code in ``tree`` (a checkout with ``src/``)."""
    env = {**os.environ, "PYTHONPATH": str(tree / "src")}
    r = subprocess.run(
        [sys.executable, "-c", _THROUGHPUT_CHILD, str(tree), variant],
        capture_output=True,
        text=True,
        env=env,
        cwd=tree,
    )
    if r.returncode != 0:
        raise RuntimeError(f"throughput run in {tree} failed:\n{r.stderr[-2000:]}")
    return dict(json.loads(r.stdout.strip().splitlines()[-1]))


#: The goals: seconds for the Shao 2018 set, fixed cost per small frame, Zhang / OpenCV time.
GOAL_SHAO2018_S = 20.0
GOAL_SMALL_FRAME_S = 0.1
GOAL_ZHANG_RATIO = 2.0


def throughput(variant: str, against: str | None) -> None:
    """Print the throughput table of this tree and, with ``against``, of that revision
    (checked out into a temporary git worktree) with the ratio now / then."""
    now = measure_tree(REPO, variant)
    then: dict[str, Any] | None = None
    if against:
        with tempfile.TemporaryDirectory() as d:
            wt = Path(d) / "tree"
            subprocess.run(
                ["git", "-C", str(REPO), "worktree", "add", "--detach", str(wt), against],
                check=True,
                capture_output=True,
            )
            try:
                then = measure_tree(wt, variant)
            finally:
                subprocess.run(
                    ["git", "-C", str(REPO), "worktree", "remove", "--force", str(wt)],
                    capture_output=True,
                )
    rows: list[tuple[str, float, float | None, str]] = []
    set_now = now["shao2018_checkerboards_s"] + now["shao2018_stripes_s"]
    set_then = then and then["shao2018_checkerboards_s"] + then["shao2018_stripes_s"]
    rows.append(
        (
            "Shao 2018 set: 15 checkerboards + 19 stripes, 1392x1040 (s)",
            set_now,
            set_then,
            f"<= {GOAL_SHAO2018_S:g}",
        )
    )
    for kind in ("checkerboard", "stripe"):
        for size in ("348x260", "696x520", "1392x1040"):
            key = f"{kind}_{size}_s"
            rows.append(
                (
                    f"{kind} frame {size} (s)",
                    now[key],
                    then and then.get(key),
                    f"<= {GOAL_SMALL_FRAME_S:g} + pixels",
                )
            )
    r_now = now["zhang_ms"] / now["opencv_ms"]
    r_then = then and then["zhang_ms"] / then["opencv_ms"]
    rows.append(
        ("own Zhang / cv2.calibrateCamera, same corners", r_now, r_then, f"<= {GOAL_ZHANG_RATIO:g}")
    )
    print(f"== throughput ({variant}); then = {against or '-'}")
    print(f"{'work':58s} {'now':>9s} {'then':>9s} {'now/then':>9s}  goal")
    for name, a, b, goal in rows:
        bs = f"{b:9.3f}" if b else f"{'-':>9s}"
        rs = f"{a / b:9.2f}" if b else f"{'-':>9s}"
        print(f"{name:58s} {a:9.3f} {bs} {rs}  {goal}")
    print(
        f"  Shao 2018 set now: checkerboards {now['shao2018_checkerboards_s']:.1f} s + stripes "
        f"{now['shao2018_stripes_s']:.1f} s; Zhang {now['zhang_ms']:.1f} ms vs OpenCV "
        f"{now['opencv_ms']:.1f} ms"
    )
    print("  per-frame time by stage (s, mean over the frames; noise and write run in the")
    print("  writer thread, overlapping the next frame's render), this tree:")
    for kind in ("checkerboard", "stripe"):
        for size in ("348x260", "1392x1040"):
            st = now.get(f"{kind}_{size}_stages") or {}
            total = now[f"{kind}_{size}_s"]
            parts = ", ".join(f"{k} {v:.3f}" for k, v in sorted(st.items(), key=lambda x: -x[1]))
            # noise and write run in the writer thread, overlapping the next render
            other = total - sum(v for k, v in st.items() if k not in ("noise", "write"))
            print(f"    {kind} {size}: interval {total:.3f}: {parts}, other {other:.3f}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument(
        "--spp",
        type=int,
        nargs="+",
        default=[16],
        help="one-pass checkerboard spp to compare with the two-pass default",
    )
    ap.add_argument("--quick", action="store_true", help="skip the Shao 2018 set and stripes")
    ap.add_argument("--no-checkerboard", action="store_true", help="skip the checkerboard noise")
    ap.add_argument(
        "--throughput",
        action="store_true",
        help="only the throughput table (Shao 2018 set, frames by size and stage, Zhang/OpenCV)",
    )
    ap.add_argument(
        "--against",
        metavar="REV",
        help="with --throughput: also measure git revision REV (e.g. the previous main)",
    )
    args = ap.parse_args()
    from boresim.render.checkerboard import EDGE_SPP
    from boresim.render.stripe import BAND_SPP
    from boresim.render.variant import choose_variant, versions

    variant = choose_variant()
    print("versions:", versions(variant))
    if args.throughput:
        throughput(variant, args.against)
        return
    preset = _shao2018_scene().render.spp
    runs = [] if args.no_checkerboard else [(preset, EDGE_SPP)] + [(s, None) for s in args.spp]
    for spp, edge_spp in runs:
        r = render_noise(spp, variant, edge_spp)
        ratio = r["render_std_dn_edge_rms"] / r["sensor_std_dn_edge_rms"]
        how = f"{spp} spp + edges {edge_spp} spp" if edge_spp else f"{spp} spp one pass"
        print(
            f"checkerboard 1392x1040 {how}: {r['s_per_frame']:.2f} s/frame; render "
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
        from boresim.scene import load_scene

        stripe_noise(variant, load_scene(SHAO2018_CYL).render.spp, BAND_SPP)
        shao2018_set(variant)


if __name__ == "__main__":
    main()
