"""Stripe extraction: time per 1392×1040 frame (band Steger vs full-frame Steger, same run)
and the accuracy table (bias, per-row std, ratio to the CRLB, std of the 50-row mean vs
CRLB/√50) per method at several A/σ. Prints figures; asserts nothing (tests do)."""

from __future__ import annotations

import math
import time

import numpy as np

from boresim.calib import stripe as S
from boresim.evaluate.stripe import centre_errors
from boresim.synth.stripe import synthetic_stripe_image


def main() -> None:
    rng = np.random.default_rng(1)
    H, W, w = 1040, 1392, 2.0

    def fn(v: np.ndarray) -> np.ndarray:
        return 700.3 + 0.0137 * v + 30 * np.sin(v / 300)

    img0, _truth = synthetic_stripe_image((H, W), fn, width_px=w, amplitude=100.0, background=10)
    img = (img0 + rng.standard_normal(img0.shape)).astype(np.float32)
    times = {}
    for m in ("steger", "steger_full", "centroid", "gauss3", "gauss_fit"):
        S.extract_stripe(img, m)
        best = math.inf
        for _ in range(7):
            t = time.perf_counter()
            S.extract_stripe(img, m)
            best = min(best, time.perf_counter() - t)
        times[m] = 1e3 * best
        print(f"{m:12s} {times[m]:7.2f} ms/frame (best of 7, 1392x1040)")
    print(f"band / full-frame Steger: {times['steger'] / times['steger_full']:.2f}")
    print("\nA/σ  method      bias px    std px  std/CRLB  mean50/(CRLB/√50)")
    for snr in (100.0, 30.0, 10.0):
        crlb = S.crlb_centre_sampled(w, snr, 1.0)
        base, tr = synthetic_stripe_image(
            (H, 300), lambda v: 150.3 + 0.0137 * v, width_px=w, amplitude=snr
        )
        for m in ("steger", "gauss_fit", "centroid", "gauss3"):
            per, means = [], []
            for _ in range(4):
                r = S.extract_stripe(base + rng.standard_normal(base.shape), m, noise_dn=1.0)
                e = centre_errors(r, tr)[20:-20, 0]
                e = e[np.isfinite(e)]
                per.append(e)
                n = e.size // 50
                means.append(e[: 50 * n].reshape(n, 50).mean(axis=1))
            p, mm = np.concatenate(per), np.concatenate(means)
            print(
                f"{snr:4.0f} {m:10s} {p.mean():+9.5f} {p.std():9.5f} {p.std() / crlb:8.2f} "
                f"{mm.std() / (crlb / math.sqrt(50)):10.2f}   (CRLB {crlb:.4f} px)"
            )


if __name__ == "__main__":
    main()
