"""Camera calibration on rendered images of the Shao 2018 rig and of trapezoid paper's camera.

Renders the checkerboard frames of ``scenes/shao2018_checkerboard.toml`` (JAI CM-140, 15 poses)
and of ``scenes/trapezoid_projector_camera.toml`` (Basler, A and kc of the trapezoid paper's
Eq. 4, 20 poses)
at the scene's realistic sensor noise, detects the corners, calibrates with own Zhang, Tsai
and OpenCV (Shao 2018 protocol: 14 poses, check on the 15th), and prints each next to the truth
and next to the papers' own errors.

Run: ``.venv/bin/python benchmarks/bench_camera_rendered.py [--scale 2] [--out DIR]``.
Prints figures; asserts nothing.
"""

from __future__ import annotations

import argparse
import functools
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent

# Shao 2018 Table 1 errors; trapezoid paper gives no calibration errors, only its toolbox's values.
PAPER = {
    "shao2018": {"fx": "0.503%", "fy": "0.572%", "cx": "2.52%", "cy": "0.801%", "rms": "0.085"},
    "trapezoid": {"fx": "(A, Eq. 4)", "fy": "", "cx": "", "cy": "", "rms": ""},
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scale", type=int, default=1, help="render at 1/scale size (default 1)")
    ap.add_argument("--out", type=Path, default=None, help="keep the datasets here")
    args = ap.parse_args()

    from boresim.calib.camera import calibrate_camera, calibrate_with_holdout
    from boresim.calib.camera.io import load_observations
    from boresim.evaluate.camera import evaluate
    from boresim.evaluate.truth import open_truth
    from boresim.render.checkerboard import CheckerboardSource
    from boresim.render.pipeline import render_dataset
    from boresim.scene import load_scene, with_image_scale

    out = args.out or Path(tempfile.mkdtemp(prefix="bench-camera-"))
    for key, preset in (
        ("shao2018", "shao2018_checkerboard"),
        ("trapezoid", "trapezoid_projector_camera"),
    ):
        scene = load_scene(REPO / "scenes" / f"{preset}.toml")
        if args.scale > 1:
            scene = with_image_scale(scene, 1.0 / args.scale)
        t0 = time.perf_counter()
        report = render_dataset(scene, out / key, sources=[CheckerboardSource()])
        t_render = time.perf_counter() - t0
        t0 = time.perf_counter()
        loaded = load_observations(out / key)
        obs = loaded.observations
        t_detect = time.perf_counter() - t0
        dataset_truth = open_truth(out / key)
        truth = dataset_truth.camera_model()  # the as-built camera the images were made with
        print(
            f"\n== {preset}: {scene.camera.name}, {scene.camera.image_size[0]}x"
            f"{scene.camera.image_size[1]}, {len(report.rendered)} frames rendered in "
            f"{t_render:.1f} s ({report.variant}); boards found in {obs.n_views} of "
            f"{len(scene.trajectory.target_poses)}, detection {t_detect:.1f} s"
        )
        worst = max(
            float(
                np.sqrt(np.mean(np.sum((q - dataset_truth.arrays(v)["corners_px"]) ** 2, axis=1)))
            )
            for v, q in zip(obs.view_ids, obs.image_points, strict=True)
        )
        print(f"   detected vs true corners: worst image RMS {worst:.3f} px")
        head = (
            f"{'':8}{'true':>12}"
            + "".join(f"{m:>12}{'error':>10}" for m in ("zhang", "tsai", "opencv"))
            + "   paper"
        )
        print(head)
        evs = {}
        for m in ("zhang", "tsai", "opencv"):
            res, held = calibrate_with_holdout(obs, functools.partial(calibrate_camera, method=m))
            evs[m] = evaluate(truth, res, holdout=held) if res else None  # type: ignore[arg-type]
        for n in ("fx", "fy", "cx", "cy", "k1", "k2"):
            tv = {
                "fx": truth.fx,
                "fy": truth.fy,
                "cx": truth.cx,
                "cy": truth.cy,
                "k1": truth.dist[0],
                "k2": truth.dist[1],
            }[n]
            line = f"{n:8}{tv:12.4f}"
            for m in ("zhang", "tsai", "opencv"):
                ev = evs[m]
                if ev is None:
                    line += f"{'failed':>22}"
                    continue
                e = ev.params[n]
                err = (
                    f"{100 * e.rel_error:+.3f}%"
                    if n in ("fx", "fy", "cx", "cy")
                    else f"{e.abs_error:+.4f}"
                )
                line += f"{e.calibrated:12.4f}{err:>10}"
            print(line + f"   {PAPER[key].get(n, '')}")
        line = f"{'RMS':8}{'':12}"
        for m in ("zhang", "tsai", "opencv"):
            ev = evs[m]
            line += f"{ev.rms_px:12.4f}{'':10}" if ev else f"{'failed':>22}"
        print(line + f"   {PAPER[key]['rms']}")
        line = f"{'hold-out':8}{'':12}"
        for m in ("zhang", "tsai", "opencv"):
            ev = evs[m]
            h = ev.holdout_rms_px if ev else None
            line += f"{h:12.4f}{'':10}" if h is not None else f"{'-':>22}"
        print(line)
    print(f"\ndatasets in {out}")


if __name__ == "__main__":
    main()
