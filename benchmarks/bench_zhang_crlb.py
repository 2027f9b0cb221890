"""Zhang 2000 §5.1 Monte Carlo: accuracy vs σ, empirical std vs the Cramér–Rao bound,
own Zhang vs OpenCV (agreement and speed), Tsai's model bias, and the seed cameras in the
shape of Shao 2018 Table 1.

    .venv/bin/python benchmarks/bench_zhang_crlb.py [--trials 300]

Prints figures and ratios; asserts nothing (tests do that, smaller).
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from boresim.calib.camera import (
    CalibrationFlags,
    calibrate_opencv,
    calibrate_tsai,
    calibrate_with_holdout,
    calibrate_zhang,
    crlb,
)
from boresim.calib.camera.model import intrinsics_vector
from boresim.camera import CameraModel
from boresim.evaluate.camera import evaluate, format_table1
from boresim.synth.camera import (
    SHAO2018_TABLE1,
    shao2018_setup,
    synthesize,
    trapezoid_setup,
    zhang2000_setup,
)

NAMES = ("fx", "fy", "cx", "cy", "skew")


def sigma_sweep(trials: int) -> None:
    s = zhang2000_setup()
    flags = CalibrationFlags(fix_skew=False, fix_distortion=True)
    print(f"== Zhang 2000 §5.1 (3 planes, 10x14 points, skew estimated), {trials} trials/σ")
    print(
        f"{'σ px':>5} {'fx %':>7} {'fy %':>7} {'u0 px':>7} {'v0 px':>7} | "
        + " ".join(f"{n + ' std/CRLB':>13}" for n in NAMES)
        + " | z-std fx fy cx cy skew"
    )
    rng = np.random.default_rng(2000)
    for sigma in (0.1, 0.25, 0.5, 1.0, 1.5):
        C = crlb(s.camera, [s.object_points] * 3, s.T_cam_target, sigma, flags.free_mask())
        bound = np.sqrt(np.diag(C))[:5]
        E, Z = [], []
        for _ in range(trials):
            r = calibrate_zhang(
                synthesize(s.camera, s.object_points, s.T_cam_target, sigma, rng), flags
            )
            assert r
            e = (intrinsics_vector(r.camera) - intrinsics_vector(s.camera))[:5]
            E.append(e)
            Z.append(e / r.std[:5])
        Ea, Za = np.array(E), np.array(Z)
        rmse = np.sqrt(np.mean(Ea**2, axis=0))
        ratio = Ea.std(axis=0, ddof=1) / bound
        print(
            f"{sigma:5.2f} {100 * rmse[0] / 1250:7.3f} {100 * rmse[1] / 900:7.3f} "
            f"{rmse[2]:7.3f} {rmse[3]:7.3f} | "
            + " ".join(f"{v:13.3f}" for v in ratio)
            + " | "
            + " ".join(f"{v:.3f}" for v in Za.std(axis=0, ddof=1))
        )
    print(f"(std/CRLB standard error at n={trials}: {1 / np.sqrt(2 * (trials - 1)):.3f})")


def zhang_vs_opencv(trials: int) -> None:
    rng = np.random.default_rng(7)
    s = shao2018_setup(rng)
    t_own = t_cv = 0.0
    worst = 0.0
    n = max(5, trials // 20)
    for _ in range(n):
        obs = synthesize(s.camera, s.object_points, s.T_cam_target, 0.2, rng)
        t0 = time.perf_counter()
        a = calibrate_zhang(obs)
        t1 = time.perf_counter()
        b = calibrate_opencv(obs)
        t2 = time.perf_counter()
        assert a and b
        t_own += t1 - t0
        t_cv += t2 - t1
        d = np.abs(intrinsics_vector(a.camera) - intrinsics_vector(b.camera))[a.free]
        worst = max(worst, float(np.max(d / a.std[a.free])))
    print(
        f"== own Zhang vs cv2.calibrateCamera, Shao 2018 setup (15 views x 70 pts), σ=0.2, {n} runs"
    )
    print(f"largest |zhang − opencv| / std over all free parameters: {worst:.2e}")
    print(
        f"time per calibration: own {1e3 * t_own / n:.1f} ms, OpenCV {1e3 * t_cv / n:.1f} ms,"
        f" ratio own/OpenCV {t_own / t_cv:.2f}"
    )


def tsai_bias() -> None:
    base: dict[str, Any] = {
        "image_size": (1392, 1040),
        "fx": 1970.478,
        "fy": 1973.910,
        "cx": 666.158,
        "cy": 543.303,
    }
    print("== Tsai on Shao 2018 camera, σ=0.1, principal point given")
    for label, dist in (
        ("k1 only", (-0.091, 0, 0, 0, 0)),
        ("k1 + p1=0.002 p2=-0.0015", (-0.091, 0, 0.002, -0.0015, 0)),
        ("Shao 2018 (k1, k2)", (-0.091, 0.168, 0, 0, 0)),
    ):
        cam = CameraModel.from_params(**base, dist=dist)
        rng = np.random.default_rng(9)
        s = shao2018_setup(rng)
        obs = synthesize(cam, s.object_points, s.T_cam_target, 0.1, np.random.default_rng(10))
        r = calibrate_tsai(obs, principal_point=(cam.cx, cam.cy))
        assert r
        ev = evaluate(cam, r, truth_poses=s.T_cam_target)
        print(
            f"{label:>26}: fx err {ev.params['fx'].abs_error:+.3f} px "
            f"({ev.params['fx'].z:+.1f} std), fy err {ev.params['fy'].abs_error:+.3f} px "
            f"({ev.params['fy'].z:+.1f} std), k1 err {ev.params['k1'].abs_error:+.5f}, "
            f"σ̂/σ {ev.model_bias['sigma_ratio']:.2f}"
        )


def seed_tables() -> None:
    for name, sigma in (("shao2018", 0.1), ("shao2018", 0.3), ("trapezoid", 0.2)):
        rng = np.random.default_rng(1000 + int(10 * sigma))
        s = shao2018_setup(rng) if name == "shao2018" else trapezoid_setup(rng, n_views=15)
        obs = synthesize(s.camera, s.object_points, s.T_cam_target, sigma, rng)
        print(f"== {name}, σ = {sigma} px, calibrate on 14 poses, check on the 15th")
        for method in ("zhang", "opencv", "tsai"):

            def cal(o, m=method, cam=s.camera):  # type: ignore[no-untyped-def]
                if m == "tsai":
                    return calibrate_tsai(o, principal_point=(cam.cx, cam.cy))
                return calibrate_zhang(o) if m == "zhang" else calibrate_opencv(o)

            res, held = calibrate_with_holdout(obs, cal)
            if not res:
                print(f"{method}: failed: {res.reason}")
                continue
            ev = evaluate(s.camera, res, holdout=held, truth_poses=s.T_cam_target[:14])
            print(format_table1(ev, SHAO2018_TABLE1 if name == "shao2018" else None))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--trials", type=int, default=300)
    args = ap.parse_args()
    sigma_sweep(args.trials)
    zhang_vs_opencv(args.trials)
    tsai_bias()
    seed_tables()


if __name__ == "__main__":
    main()
