"""Cold and cached build times of the default calibration cylinder and rifled bore.

    .venv/bin/python benchmarks/bench_build.py

Uses a temporary cache directory. "cold" builds the CAD solids, tessellates and writes the
cache entry; "cached" loads the entry (PLY meshes + features.json). Prints the ratio.
"""

from __future__ import annotations

import tempfile
import time

from boresim.geometry import build
from boresim.scene import CalibrationCylinder, RifledBore, Scene


def main() -> None:
    scenes = {
        "calibration_cylinder (default)": Scene(name="cyl", part=CalibrationCylinder()),
        "rifled_bore (default)": Scene(name="rifled", part=RifledBore()),
    }
    print(f"{'part':34s} {'cold s':>8s} {'cached s':>9s} {'ratio':>7s} {'faces':>8s}")
    with tempfile.TemporaryDirectory() as cache:
        for label, scene in scenes.items():
            t0 = time.perf_counter()
            g = build(scene, cache_dir=cache)
            cold = time.perf_counter() - t0
            t0 = time.perf_counter()
            g2 = build(scene, cache_dir=cache)
            warm = time.perf_counter() - t0
            assert g2.cached and not g.cached
            n = len(g.meshes["part"].faces)
            print(f"{label:34s} {cold:8.2f} {warm:9.3f} {cold / warm:7.0f} {n:8d}")


if __name__ == "__main__":
    main()
