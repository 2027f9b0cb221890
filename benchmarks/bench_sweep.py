"""Sweep and benchmark speed, as ratios measured in one run: own Zhang vs OpenCV, band vs
full-frame Steger, LLVM vs scalar rendering (tiny stripe frame), sweep throughput on 1 vs
2 local workers.

    .venv/bin/python benchmarks/bench_sweep.py [--repeats 3]

Prints figures and ratios; asserts nothing (tests assert correctness, not speed).
"""

from __future__ import annotations

import argparse
import os

from boresim.bench.regression import perf_figures


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    print(f"cores: {os.cpu_count()}")
    for f in perf_figures(args.repeats):
        print(f"{f.name:45s} {f.value:7.3f}   {f.detail}")


if __name__ == "__main__":
    main()
