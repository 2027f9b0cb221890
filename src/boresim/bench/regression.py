"""Regression benchmarks: a fixed suite of seeded cases compared with stored baselines.

Each case is a small sweep (run through :func:`boresim.bench.sweep.run_sweep` in a
temporary folder, serially, so the suite exercises the sweep code too) and the metrics it
yields. Every metric is deterministic (fixed seeds), so a change beyond its tolerance means
the algorithm changed. Baselines live in ``benchmarks/baselines/baselines.json``::

    {"metrics": {"zhang2000.zhang.fx_rel_rmse_pct": {"value": 0.31, "tolerance": 0.05,
     "direction": "lower", "suite": "fast", "description": "..."}, ...}}

``direction``: "lower" (a regression when now > value + tolerance), "higher" (now < value −
tolerance) or "equal" (|now − value| > tolerance). The ``full`` suite adds more trials,
OpenCV and the performance ratios (reported, never compared: they depend on the machine).
"""

from __future__ import annotations

import json
import logging
import math
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from boresim.bench.sweepfile import spec_from_dict

log = logging.getLogger(__name__)

DEFAULT_BASELINES = Path(__file__).resolve().parents[3] / "benchmarks" / "baselines"


@dataclass(frozen=True)
class MetricDef:
    """A benchmark metric: how to compare it and the tolerance given to a new baseline."""

    name: str
    direction: str  # lower | higher | equal
    abs_tol: float
    rel_tol: float
    description: str

    def tolerance_for(self, value: float) -> float:
        return max(self.abs_tol, self.rel_tol * abs(value))


@dataclass
class Comparison:
    """One metric now against its baseline."""

    name: str
    now: float
    baseline: float | None
    tolerance: float | None
    direction: str
    status: str  # ok | REGRESSION | improved | new | skipped | info
    description: str = ""


@dataclass
class Case:
    """A benchmark case: a sweep dict and the metrics read from its rows."""

    name: str
    suites: tuple[str, ...]
    sweep: dict[str, Any]
    metrics: list[MetricDef]
    extract: Callable[[list[dict[str, Any]]], dict[str, float]]
    needs_render: bool = False


def _row(rows: list[dict[str, Any]], algorithm: str, **params: Any) -> dict[str, Any]:
    for r in rows:
        if r["algorithm"] == algorithm and all(r.get(f"param.{k}") == v for k, v in params.items()):
            return r
    raise KeyError(f"no row for {algorithm} {params}")


def _calib_extract(prefix: str, algos: tuple[str, ...]) -> Callable[..., dict[str, float]]:
    def f(rows: list[dict[str, Any]]) -> dict[str, float]:
        out = {}
        for a in algos:
            r = _row(rows, a)
            out[f"{prefix}.{a}.fx_rel_rmse_pct"] = float(r["fx_rel_rmse_pct"])
            out[f"{prefix}.{a}.fx_rmse_over_crlb"] = float(r["fx_rmse_over_crlb"])
            out[f"{prefix}.{a}.cx_rmse_px"] = float(r["cx_rmse"])
            out[f"{prefix}.{a}.failures"] = float(r["n_failed"])
        return out

    return f


def _calib_metrics(prefix: str, algos: tuple[str, ...], what: str) -> list[MetricDef]:
    out = []
    for a in algos:
        out += [
            MetricDef(f"{prefix}.{a}.fx_rel_rmse_pct", "lower", 0.02, 0.15, f"{a}: {what}"),
            MetricDef(f"{prefix}.{a}.fx_rmse_over_crlb", "lower", 0.1, 0.15, f"{a}: fx RMSE/CRLB"),
            MetricDef(f"{prefix}.{a}.cx_rmse_px", "lower", 0.05, 0.15, f"{a}: cx RMSE (px)"),
            MetricDef(f"{prefix}.{a}.failures", "lower", 0.0, 0.0, f"{a}: failed trials"),
        ]
    return out


def _stripe_extract(prefix: str, algos: tuple[str, ...]) -> Callable[..., dict[str, float]]:
    def f(rows: list[dict[str, Any]]) -> dict[str, float]:
        out = {}
        for a in algos:
            r = _row(rows, a)
            out[f"{prefix}.{a}.std_over_crlb"] = float(r["std_over_crlb"])
            out[f"{prefix}.{a}.abs_bias_px"] = abs(float(r["bias_px"]))
        return out

    return f


def _stripe_metrics(prefix: str, algos: tuple[str, ...], what: str) -> list[MetricDef]:
    out = []
    for a in algos:
        out += [
            MetricDef(f"{prefix}.{a}.std_over_crlb", "lower", 0.05, 0.1, f"{a}: std/CRLB {what}"),
            MetricDef(f"{prefix}.{a}.abs_bias_px", "lower", 0.005, 0.25, f"{a}: |bias| {what}"),
        ]
    return out


ZHANG_BASE = {"preset": "zhang2000", "flags": {"fix_skew": False, "fix_distortion": True}}
STRIPE_ALGOS = ("steger", "centroid", "gauss3")
RENDER_SCENE = {
    "name": "bench-stripe-tiny",
    "seed": 3,
    "part": {"kind": "calibration_cylinder", "sections": []},
    "probe": {},
    "laser": {"thickness_mm": 0.8, "power_mw": 5.0},
    "camera": {
        "image_size": [174, 130],
        "fx_px": 246.3,
        "fy_px": 246.75,
        "cx_px": 83.25,
        "cy_px": 67.9,
        "dist": [-0.09, 0.17, 0.0, 0.0, 0.0],
    },
    "trajectory": {"probe_poses": [{"z_mm": 50.0}]},
}


def cases() -> list[Case]:
    """The suite. ``fast`` runs in well under 30 s on 2 cores; ``full`` adds the rest."""
    return [
        Case(
            "zhang2000_sigma0.5",
            ("fast", "full"),
            {
                "kind": "calib_points",
                "seed": 2000,
                "algorithms": ["zhang"],
                "base": {**ZHANG_BASE, "trials": 12, "noise.sigma_px": 0.5},
            },
            _calib_metrics("zhang2000.s0.5.K12", ("zhang",), "fx RMSE % at σ=0.5 (anchor 0.35)"),
            _calib_extract("zhang2000.s0.5.K12", ("zhang",)),
        ),
        Case(
            "tsai_bias_shao2018",
            ("fast", "full"),
            {
                "kind": "calib_points",
                "seed": 7,
                "algorithms": ["tsai"],
                "base": {"preset": "shao2018", "trials": 4, "noise.sigma_px": 0.1},
            },
            _calib_metrics("shao2018.s0.1.K4", ("tsai",), "fx RMSE % (Tsai's k1-only model bias)"),
            _calib_extract("shao2018.s0.1.K4", ("tsai",)),
        ),
        Case(
            "stripe_snr100",
            ("fast", "full"),
            {
                "kind": "stripe_synthetic",
                "seed": 100,
                "algorithms": list(STRIPE_ALGOS),
                "base": {"stripe.snr": 100.0, "stripe.width_px": 2.0, "image.rows": 400},
            },
            _stripe_metrics("stripe.w2.snr100", STRIPE_ALGOS, "at A/σ = 100, w = 2 px"),
            _stripe_extract("stripe.w2.snr100", STRIPE_ALGOS),
        ),
        Case(
            "render_stripe_tiny",
            ("fast", "full"),
            {
                "kind": "stripe_render",
                "seed": 11,
                "algorithms": ["steger", "centroid"],
                "base": {"scene": RENDER_SCENE, "spp": 4, "max_depth": 2},
            },
            [
                MetricDef(
                    f"render.tiny.{a}.{m}",
                    "lower",
                    0.01,
                    0.25,
                    f"{a}: {m} on a rendered 174×130 cylinder frame (spp 4)",
                )
                for a in ("steger", "centroid")
                for m in ("abs_bias_px", "std_px")
            ],
            lambda rows: {
                f"render.tiny.{a}.{m}": (
                    abs(float(_row(rows, a)["bias_px"]))
                    if m == "abs_bias_px"
                    else float(_row(rows, a)["std_px"])
                )
                for a in ("steger", "centroid")
                for m in ("abs_bias_px", "std_px")
            },
            needs_render=True,
        ),
        Case(
            "zhang_opencv_tsai_K100",
            ("full",),
            {
                "kind": "calib_points",
                "seed": 2001,
                "algorithms": ["zhang", "opencv", "tsai"],
                "base": {
                    "preset": "zhang2000",
                    "flags": {"fix_skew": True, "fix_distortion": True},
                    "camera.skew_px": 0.0,
                    "trials": 100,
                    "noise.sigma_px": 0.5,
                },
            },
            _calib_metrics("zhang2000noskew.s0.5.K100", ("zhang", "opencv", "tsai"), "fx RMSE %"),
            _calib_extract("zhang2000noskew.s0.5.K100", ("zhang", "opencv", "tsai")),
        ),
        Case(
            "stripe_snr100_long",
            ("full",),
            {
                "kind": "stripe_synthetic",
                "seed": 101,
                "algorithms": ["steger", "centroid", "gauss3", "gauss_fit"],
                "base": {"stripe.snr": 100.0, "stripe.width_px": 2.0, "image.rows": 4000},
            },
            _stripe_metrics(
                "stripe.w2.snr100.L4000",
                ("steger", "centroid", "gauss3", "gauss_fit"),
                "at A/σ=100 (4000 rows)",
            ),
            _stripe_extract(
                "stripe.w2.snr100.L4000", ("steger", "centroid", "gauss3", "gauss_fit")
            ),
        ),
    ]


def _render_available() -> str | None:
    """None when a Mitsuba variant runs here, else the reason."""
    try:
        from boresim.render.variant import choose_variant

        choose_variant()
    except (ImportError, RuntimeError) as err:
        return str(err)
    return None


def run_suite(
    suite: str = "fast", on_case: Callable[[str, float], None] | None = None
) -> tuple[dict[str, float], dict[str, MetricDef], list[str]]:
    """Run the cases of ``suite``; returns (metric values, their definitions, skipped cases)."""
    from boresim.bench.executors import SerialExecutor
    from boresim.bench.sweep import read_results, run_sweep

    values: dict[str, float] = {}
    defs: dict[str, MetricDef] = {}
    skipped: list[str] = []
    render_why: str | None = None
    checked = False
    for case in cases():
        if suite not in case.suites:
            continue
        for m in case.metrics:
            defs[m.name] = m
        if case.needs_render:
            if not checked:
                render_why, checked = _render_available(), True
            if render_why:
                log.warning("skipping %s: %s", case.name, render_why)
                skipped.append(case.name)
                continue
        t0 = time.perf_counter()
        spec = spec_from_dict({"name": f"bench-{case.name}", **case.sweep})
        with tempfile.TemporaryDirectory(prefix="boresim-bench-") as tmp:
            run_sweep(spec, tmp, SerialExecutor())
            rows = read_results(tmp)
        values.update(case.extract(rows))
        if on_case:
            on_case(case.name, time.perf_counter() - t0)
    return values, defs, skipped


def load_baselines(path: Path) -> dict[str, dict[str, Any]]:
    if not path.exists():
        return {}
    return dict(json.loads(path.read_text()).get("metrics", {}))


def compare(
    values: dict[str, float],
    defs: dict[str, MetricDef],
    baselines: dict[str, dict[str, Any]],
    skipped_metrics: set[str] | None = None,
) -> list[Comparison]:
    """Each defined metric against its baseline (see the module docstring for the rule)."""
    out = []
    for name, d in defs.items():
        b = baselines.get(name)
        now = values.get(name, math.nan)
        if skipped_metrics and name in skipped_metrics:
            out.append(Comparison(name, now, None, None, d.direction, "skipped", d.description))
            continue
        if b is None:
            out.append(Comparison(name, now, None, None, d.direction, "new", d.description))
            continue
        base, tol, direc = float(b["value"]), float(b["tolerance"]), str(b["direction"])
        if not math.isfinite(now):
            status = "REGRESSION"
        elif direc == "lower":
            status = "REGRESSION" if now > base + tol else "improved" if now < base - tol else "ok"
        elif direc == "higher":
            status = "REGRESSION" if now < base - tol else "improved" if now > base + tol else "ok"
        else:
            status = "REGRESSION" if abs(now - base) > tol else "ok"
        out.append(Comparison(name, now, base, tol, direc, status, d.description))
    return out


def update_baselines(
    path: Path,
    values: dict[str, float],
    defs: dict[str, MetricDef],
    suite: str,
) -> None:
    """Write the current values as baselines (keeping the tolerance and direction of
    metrics already there; new ones get their definition's tolerance)."""
    from boresim.provenance import git_sha, package_versions

    data = json.loads(path.read_text()) if path.exists() else {}
    metrics = dict(data.get("metrics", {}))
    suite_of = {m.name: c.suites[0] for c in cases() for m in c.metrics}
    for name, v in values.items():
        d = defs[name]
        old = metrics.get(name, {})
        metrics[name] = {
            "value": float(f"{v:.6g}"),
            "tolerance": float(old.get("tolerance", float(f"{d.tolerance_for(v):.3g}"))),
            "direction": old.get("direction", d.direction),
            "suite": suite_of.get(name, suite),
            "description": d.description,
        }
    data = {
        "about": "boresim regression baselines: `boresim bench --update-baselines` rewrites "
        "the values; tolerances and directions are kept (edit them by hand).",
        "updated_with": {"git_sha": git_sha(), "versions": json.loads(package_versions())},
        "metrics": dict(sorted(metrics.items())),
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(data, indent=2) + "\n")
    tmp.replace(path)


# --------------------------------------------------------------------------- performance


@dataclass
class PerfFigure:
    name: str
    value: float
    detail: str = ""
    extra: dict[str, float] = field(default_factory=dict)


def _best(fn: Callable[[], Any], n: int) -> float:
    best = math.inf
    for _ in range(n):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def perf_figures(repeats: int = 3) -> list[PerfFigure]:
    """Speed ratios measured in this run (each against its peer, same process)."""
    import numpy as np

    from boresim.calib import stripe as S
    from boresim.calib.camera import calibrate_opencv, calibrate_zhang
    from boresim.synth.camera import shao2018_setup, synthesize
    from boresim.synth.stripe import synthetic_stripe_image

    out: list[PerfFigure] = []
    rng = np.random.default_rng(7)
    s = shao2018_setup(rng)
    obs = synthesize(s.camera, s.object_points, s.T_cam_target, 0.2, rng)
    calibrate_zhang(obs)
    calibrate_opencv(obs)
    tz = _best(lambda: calibrate_zhang(obs), repeats)
    tc = _best(lambda: calibrate_opencv(obs), repeats)
    out.append(
        PerfFigure("own Zhang / OpenCV time", tz / tc, f"{1e3 * tz:.1f} vs {1e3 * tc:.1f} ms")
    )
    img0, _ = synthetic_stripe_image(
        (1040, 1392), lambda v: 700.3 + 0.0137 * v, width_px=2.0, amplitude=100.0, background=10
    )
    img = (img0 + rng.standard_normal(img0.shape)).astype(np.float32)
    S.extract_stripe(img, "steger")
    tb = _best(lambda: S.extract_stripe(img, "steger"), repeats)
    tf = _best(lambda: S.extract_stripe(img, "steger_full"), repeats)
    out.append(
        PerfFigure("band / full-frame Steger time", tb / tf, f"{1e3 * tb:.1f} vs {1e3 * tf:.1f} ms")
    )
    out += _render_speed(repeats)
    out.append(sweep_throughput())
    return out


def _render_speed(repeats: int) -> list[PerfFigure]:
    if _render_available():
        return []
    from boresim.render.stripe import StripeSource
    from boresim.render.variant import available_variants, probe_variant
    from boresim.scene import scene_from_dict

    scene = scene_from_dict(RENDER_SCENE)
    src = StripeSource(max_depth=2)
    spec = src.specs(scene)[0]
    spec.params["spp"] = 16
    times: dict[str, float] = {}

    def render(v: str) -> Callable[[], Any]:
        return lambda: src.render(scene, spec, v)

    for v in ("llvm_ad_rgb", "scalar_rgb"):
        if v not in available_variants() or not probe_variant(v):
            continue
        try:
            render(v)()
        except Exception as err:  # a variant that cannot render this scene is reported
            log.warning("render speed: %s failed: %s", v, err)
            return [PerfFigure("LLVM / scalar render time", math.nan, f"{v} failed: {err}")]
        times[v] = _best(render(v), repeats)
    if len(times) < 2:
        return []
    return [
        PerfFigure(
            "LLVM / scalar render time (174×130, spp 16)",
            times["llvm_ad_rgb"] / times["scalar_rgb"],
            f"{1e3 * times['llvm_ad_rgb']:.0f} vs {1e3 * times['scalar_rgb']:.0f} ms (rgb)",
        )
    ]


def sweep_throughput(n_points: int = 8, trials: int = 4) -> PerfFigure:
    """Tasks per second of one calib sweep on 1 and on 2 local worker processes (warm pools:
    the spawn start-up is left out)."""
    from boresim.bench.executors import LocalExecutor
    from boresim.bench.sweep import run_sweep

    def sweep(seed: int, n: int) -> Any:
        return spec_from_dict(
            {
                "name": "throughput",
                "kind": "calib_points",
                "seed": seed,
                "algorithms": ["zhang"],
                "base": {**ZHANG_BASE, "trials": trials},
                "grid": {"noise.sigma_px": {"start": 0.1, "stop": 1.0, "num": n}},
            }
        )

    rate = {}
    for w in (1, 2):
        with LocalExecutor(w, threads=1) as ex, tempfile.TemporaryDirectory() as tmp:
            run_sweep(sweep(1, w), Path(tmp) / "warm", ex)
            t0 = time.perf_counter()
            run_sweep(sweep(2, n_points), Path(tmp) / "timed", ex)
            rate[w] = n_points / (time.perf_counter() - t0)
    return PerfFigure(
        "sweep throughput 2 / 1 workers",
        rate[2] / rate[1],
        f"{rate[1]:.2f} vs {rate[2]:.2f} tasks/s",
        {"tasks_per_s_1": rate[1], "tasks_per_s_2": rate[2]},
    )
