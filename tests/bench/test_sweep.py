"""Sweeps: identical rows on every executor, resume after an interruption or a kill,
noise-only points reuse one render, plots and report."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from bench_helpers import calib_sweep, stripe_sweep

from boresim.bench.executors import DaskExecutor, LocalExecutor, SerialExecutor
from boresim.bench.report import write_report
from boresim.bench.spec import SweepError
from boresim.bench.sweep import NONDETERMINISTIC, read_results, run_sweep
from boresim.bench.sweepfile import load_sweep

REPO = Path(__file__).resolve().parents[2]


def comparable(rows: list[dict[str, Any]]) -> list[tuple[Any, ...]]:
    """Rows without the timing column, NaN made comparable."""
    out = []
    for r in rows:
        items = []
        for k in sorted(r):
            if k in NONDETERMINISTIC:
                continue
            v = r[k]
            items.append((k, "nan" if isinstance(v, float) and math.isnan(v) else v))
        out.append(tuple(items))
    return out


def test_serial_local_and_dask_give_identical_rows(tmp_path: Path) -> None:
    spec = stripe_sweep()
    run_sweep(spec, tmp_path / "serial", SerialExecutor())
    with LocalExecutor(2, threads=1) as ex:
        r = run_sweep(spec, tmp_path / "local", ex)
    assert r.n_rows == 3 * 2 * 2
    with DaskExecutor(n_workers=2, processes=False) as dx:
        run_sweep(spec, tmp_path / "dask", dx)
    serial = comparable(read_results(tmp_path / "serial"))
    assert serial == comparable(read_results(tmp_path / "local"))
    assert serial == comparable(read_results(tmp_path / "dask"))
    rows = read_results(tmp_path / "serial")
    assert {r["algorithm"] for r in rows} == {"steger", "centroid"}
    for r in rows:  # provenance columns
        assert r["boresim_version"] and r["sweep_hash"] == spec.hash and r["scene_hash"]
        assert '"numpy"' in r["versions"]
    # std falls with A/σ and stays near the bound (Steger beats the per-line bound a bit:
    # its 2-D filter uses neighbouring rows)
    st = sorted(
        (r["param.stripe.snr"], r["std_over_crlb"]) for r in rows if r["algorithm"] == "steger"
    )
    assert all(0.2 < v < 2.0 for _, v in st)


class Stop(Exception):
    pass


def test_interrupted_sweep_resumes_without_lost_or_duplicated_rows(tmp_path: Path) -> None:
    spec = calib_sweep()
    full = tmp_path / "full"
    run_sweep(spec, full)
    n = {"parts": 0}

    def interrupt(_part: str) -> None:
        n["parts"] += 1
        if n["parts"] == 2:
            raise Stop

    part = tmp_path / "part"
    with pytest.raises(Stop):
        run_sweep(spec, part, on_part=interrupt)
    assert len(list((part / "parts").glob("*.parquet"))) == 2
    r = run_sweep(spec, part)
    assert (r.n_skipped, r.n_run) == (2, len(spec.tasks()) - 2)
    a, b = read_results(full), read_results(part)
    assert comparable(a) == comparable(b)
    keys = [(x["point"], x["seed"], x["algorithm"]) for x in b]
    assert len(keys) == len(set(keys)) == len(spec.tasks()) * len(spec.algorithms)
    # a folder holds one sweep
    with pytest.raises(SweepError, match="another sweep"):
        run_sweep(calib_sweep(seed=4), part)


def test_killed_sweep_process_resumes(tmp_path: Path) -> None:
    sweep_file = tmp_path / "s.toml"
    sweep_file.write_text(
        'name = "kill"\nkind = "calib_points"\nseed = 1\nseeds = 3\nalgorithms = ["zhang"]\n'
        '[base]\npreset = "zhang2000"\ntrials = 3\n'
        '[grid]\n"noise.sigma_px" = [0.1, 0.3, 1.0]\n'
    )
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(REPO / "src")}
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "boresim.cli",
            "sweep",
            str(sweep_file),
            "-o",
            str(out),
            "--workers",
            "0",
            "--no-plots",
        ],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and proc.poll() is None:
            if len(list((out / "parts").glob("*.parquet"))) >= 2:
                break
            time.sleep(0.02)
        assert proc.poll() is None, "the sweep finished before it could be killed"
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
    done = len(list((out / "parts").glob("*.parquet")))
    spec = load_sweep(sweep_file)
    assert 2 <= done < len(spec.tasks())
    assert not (out / "results.parquet").exists()
    r = run_sweep(spec, out)
    assert r.n_skipped == done and r.n_rows == len(spec.tasks())
    ref = tmp_path / "ref"
    run_sweep(spec, ref)
    assert comparable(read_results(out)) == comparable(read_results(ref))


def test_report_and_plots(tmp_path: Path) -> None:
    spec = calib_sweep(grid={"noise.sigma_px": [0.2, 1.0], "views.n": [2, 3]})
    run_sweep(spec, tmp_path)
    rows = read_results(tmp_path)
    rep = write_report(spec, rows, tmp_path)
    text = rep.read_text()
    assert "plots/noise_sigma_px.png" in text and "plots/views_n.png" in text
    assert (tmp_path / "plots" / "noise_sigma_px.png").stat().st_size > 1000
    z = [r for r in rows if r["algorithm"] == "zhang" and r["param.views.n"] == 3]
    # the bound scales with σ and the error is of its order
    for r in z:
        assert math.isclose(r["fx_crlb"] / r["param.noise.sigma_px"], z[0]["fx_crlb"] / 0.2)
        assert 0.1 < r["fx_rmse_over_crlb"] < 5


def test_render_sweep_reuses_one_render_for_noise_points(tmp_path: Path, variant: str) -> None:
    spec = load_sweep(REPO / "sweeps" / "stripe_render_noise.toml")
    spec.grid = {"camera.sensor.read_noise_e": [2.0, 40.0], "laser.power_mw": [1.0, 5.0]}
    spec.seeds = [0]
    spec.algorithms = ["steger", "centroid"]
    r = run_sweep(spec, tmp_path)
    assert (r.n_renders, r.n_rows) == (1, 4 * 2)
    rows = read_results(tmp_path)
    assert {x["render_key"] for x in rows} == {rows[0]["render_key"]}
    assert all(x["variant"] == variant for x in rows)
    peaks = {x["param.laser.power_mw"]: x["peak_dn"] for x in rows}
    assert peaks[5.0] == pytest.approx(5 * peaks[1.0], rel=1e-3)  # photon budget scales
    cen = {
        (x["param.camera.sensor.read_noise_e"], x["param.laser.power_mw"]): x
        for x in rows
        if x["algorithm"] == "centroid"
    }
    assert all(x["ok"] and abs(x["bias_px"]) < 0.1 for x in cen.values())
    assert cen[(40.0, 1.0)]["std_px"] > cen[(2.0, 5.0)]["std_px"]
    r2 = run_sweep(spec, tmp_path)  # resumed: nothing to do, no render
    assert (r2.n_run, r2.n_renders, r2.n_renders_cached) == (0, 0, 0)


def test_render_is_linear_in_laser_power(variant: str) -> None:
    """What lets a power sweep reuse a render: photons ∝ laser power (same sampler seed)."""
    import numpy as np

    from boresim.bench.regression import RENDER_SCENE
    from boresim.render.stripe import StripeSource
    from boresim.scene import apply_overrides, scene_from_dict

    src = StripeSource(max_depth=2)
    imgs = []
    for p in (5.0, 1.25):
        sc = scene_from_dict(apply_overrides(RENDER_SCENE, [f"laser.power_mw={p}"]))
        spec = src.specs(sc)[0]
        spec.params.update(spp=2, render_seed=1)
        imgs.append(src.render(sc, spec, variant).photons.astype(np.float64))
    assert imgs[0].max() > 0
    np.testing.assert_allclose(imgs[0], 4.0 * imgs[1], rtol=1e-4, atol=1e-3 * imgs[0].max())
