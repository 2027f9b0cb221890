"""The end-to-end seed 1 demo: build, render, calibrate and report against ground truth.

Each step is a function ``step(ctx) -> Section``; :func:`run_demo` runs them in order and
returns the report. The CLI (``boresim demo``) prints it; nothing here prints.
"""

from __future__ import annotations

import functools
import logging
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from boresim.scene import Scene, load_scene, with_image_scale

log = logging.getLogger(__name__)

SCENES = Path(__file__).resolve().parents[3] / "scenes"


@dataclass
class Section:
    """One part of the report: a titled table (header + rows) and free-text notes."""

    title: str
    header: list[str]
    rows: list[list[str]]
    notes: list[str] = field(default_factory=list)
    seconds: float = 0.0


@dataclass
class DemoContext:
    out: Path
    fast: bool
    scenes: dict[str, Scene] = field(default_factory=dict)
    results: dict[str, Any] = field(default_factory=dict)


def _scene(ctx: DemoContext, name: str) -> Scene:
    if name not in ctx.scenes:
        ctx.scenes[name] = load_scene(SCENES / f"{name}.toml")
    return ctx.scenes[name]


def step_build(ctx: DemoContext) -> Section:
    """Build the seed 1 calibration cylinder and tabulate its features (the truth)."""
    from boresim import geometry

    scene = _scene(ctx, "seed1_cylinder")
    geo = geometry.build(scene)
    geometry.write_atomic(geo, ctx.out / "cylinder")
    ctx.results["geometry"] = geo
    part = geo.features["part"]
    rows = []
    for f in part["features"]:
        if f["kind"] == "land":
            continue
        z0, z1 = f["z_mm"]
        rows.append(
            [
                f["id"],
                f["kind"],
                f.get("orientation", ""),
                f"{z0:.1f}–{z1:.1f}",
                f"{f['width_mm']:.3f}",
                f"{f['depth_mm']:.3f}",
            ]
        )
    return Section(
        "Calibration cylinder (seed 1 §3.1): features, exact",
        ["feature", "kind", "orientation", "z (mm)", "width (mm)", "depth (mm)"],
        rows,
        [
            f"bore {scene.part.bore_diameter_mm:g} mm, volume {part['volume_mm3']:.1f} mm³;"  # type: ignore[union-attr]
            f" {'cached' if geo.cached else 'built'} → {ctx.out / 'cylinder'}"
        ],
    )


def _render(ctx: DemoContext, scene: Scene, name: str, geometry: Any = None) -> Path:
    from boresim.dataset import DatasetError
    from boresim.render.pipeline import render_dataset

    out = ctx.out / name
    try:
        report = render_dataset(scene, out, geometry=geometry)
    except DatasetError:
        # The demo owns its folder: a dataset there of an older scene is replaced.
        log.warning("%s holds a dataset of another scene: replacing it", out)
        shutil.rmtree(out)
        report = render_dataset(scene, out, geometry=geometry)
    log.info(
        "%s: %d rendered, %d reused (%s)",
        name,
        len(report.rendered),
        len(report.skipped),
        report.variant,
    )
    ctx.results.setdefault("variant", report.variant)
    from boresim.check import check_dataset

    ctx.results.setdefault("checks", {})[name] = check_dataset(out)
    return out


#: The figures the demo's check table shows, per frame kind.
CHECK_FIGURES = {
    "checkerboard": ("corner_bias_px", "corner_rms_px"),
    "stripe": ("truth_dark", "light_untrue", "stripe_bias_px"),
    "light_plane": ("dot_bias_px", "crossing_dark"),
}


def step_check(ctx: DemoContext) -> Section:
    """``boresim check`` on every dataset the demo rendered: truth against image."""
    rows = []
    for name, rep in ctx.results.get("checks", {}).items():
        for kind in rep.kinds():
            figs = [f"{fig} {rep.worst(kind, fig):.4g}" for fig in CHECK_FIGURES.get(kind, ())]
            rows.append(
                [
                    name,
                    kind,
                    str(len(rep.of_kind(kind))),
                    ", ".join(figs),
                    "ok" if all(f.ok for f in rep.of_kind(kind)) else "FAILED",
                ]
            )
    notes = [
        f"{name}: {line}"
        for name, rep in ctx.results.get("checks", {}).items()
        for line in rep.failures[:5]
    ]
    notes.append("worst frame of each figure; thresholds in docs/check.md")
    return Section(
        "Truth against image (boresim check)",
        ["dataset", "kind", "frames", "worst figures", "verdict"],
        rows,
        notes,
    )


def step_camera(ctx: DemoContext) -> Section:
    """Seed 1 §4.1: render the 15-pose board set, calibrate on 14 poses, check on the 15th."""
    from boresim.calib import calibrate_camera, calibrate_with_holdout, evaluate
    from boresim.calib.io import load_observations
    from boresim.calib.presets import SEED1_TABLE1

    scene = _scene(ctx, "seed1_checkerboard")
    if ctx.fast:
        scene = with_image_scale(scene, 0.5)
    ds = _render(ctx, scene, "checkerboard")
    loaded = load_observations(ds)
    obs = loaded.observations
    truth = scene.camera.model()
    header = ["", "true"]
    cols: dict[str, list[str]] = {}
    notes = [f"boards found in {obs.n_views} of {len(scene.trajectory.target_poses)} images"]
    evals = {}
    for method in ("zhang", "tsai", "opencv"):
        res, held = calibrate_with_holdout(obs, functools.partial(calibrate_camera, method=method))
        if not res:
            notes.append(f"{method}: failed: {res.reason}")  # type: ignore[union-attr]
            continue
        ev = evaluate(truth, res, holdout=held)  # type: ignore[arg-type]
        evals[method] = ev
        header += [method, f"{method} error"]
        for n in ("fx", "fy", "cx", "cy"):
            e = ev.params[n]
            cols.setdefault(n, []).extend([f"{e.calibrated:.3f}", f"{100 * e.rel_error:+.3f}%"])
        for n in ("k1", "k2"):
            e = ev.params[n]
            cols.setdefault(n, []).extend([f"{e.calibrated:.4f}", f"{e.abs_error:+.4f}"])
        cols.setdefault("RMS", []).extend([f"{ev.rms_px:.3f}", ""])
        hold = f"{ev.holdout_rms_px:.3f}" if ev.holdout_rms_px is not None else "-"
        cols.setdefault("hold-out RMS", []).extend([hold, ""])
    ctx.results["camera_evals"] = evals
    true_vals = {
        "fx": truth.fx,
        "fy": truth.fy,
        "cx": truth.cx,
        "cy": truth.cy,
        "k1": truth.dist[0],
        "k2": truth.dist[1],
    }
    paper = {k: str(v) for k, v in SEED1_TABLE1["error"].items()}
    header.append("seed 1 error")
    rows = []
    for n, vals in cols.items():
        tv = true_vals.get(n)
        rows.append(
            [
                n,
                f"{tv:.4f}" if tv is not None else "",
                *vals,
                paper.get(n, "0.085" if n == "RMS" else ""),
            ]
        )
    notes.append(
        "errors relative for fx, fy, u0 (cx), v0 (cy); absolute for k1, k2; RMS in px "
        "(OpenCV convention); hold-out = the 15th pose, solved with the calibrated "
        "intrinsics"
    )
    return Section("Camera calibration on rendered images (seed 1 Table 1)", header, rows, notes)


def step_laser(ctx: DemoContext) -> Section:
    """Seed 1 §4.3: stripe images of the calibration cylinder through the mirror probe; the
    depth-displacement relation from the stepped grooves (1 mm steps), then the groove
    arrays measured with it and by triangulation, scored against the CAD feature table."""
    import numpy as np

    from boresim.calib import groove as G
    from boresim.dataset import open_dataset

    scene = _scene(ctx, "seed1_cylinder")
    if ctx.fast:
        scene = with_image_scale(scene, 0.5)
    out = _render(ctx, scene, "stripes", geometry=ctx.results.get("geometry"))
    ds = open_dataset(out)
    frames = G.stripe_frames_profiles(ds, "steger")
    info = G.part_info(ds)
    cal, _, _ = G.calibrate_laser_dataset(frames, info["part"])
    if not isinstance(cal, G.LaserCalibration):
        return Section("Laser stripes (seed 1 §4.3)", ["result"], [[f"failed: {cal.reason}"]])
    calibrated = set(cal.calibration_frames)
    scores = G.score_plateaus(frames, cal, G.part_features(ds), ds.camera.get("noise_model", {}))
    by_feature: dict[str, list[G.DepthScore]] = {}
    for sc in scores:
        if sc.frame in calibrated or not sc.feature.startswith(("s3.groove", "s4.groove")):
            continue
        by_feature.setdefault(sc.feature, []).append(sc)
    rows = []
    errs_rel, errs_tri, within = [], [], 0
    for feat, group in sorted(by_feature.items()):
        best = max(group, key=lambda g: g.plateau.n)  # the plateau seen over most columns
        errs_rel.append(best.err_relative_mm)
        errs_tri.append(best.err_triangulated_mm)
        ok = abs(best.err_relative_mm) <= best.tol_mm and abs(best.err_triangulated_mm) <= (
            best.tol_mm
        )
        within += ok
        rows.append(
            [
                feat,
                f"{best.truth_mm:.3f}",
                f"{best.plateau.relative_mm:.4f}",
                f"{1000 * best.err_relative_mm:+.1f}",
                f"{best.plateau.triangulated_mm:.4f}",
                f"{1000 * best.err_triangulated_mm:+.1f}",
                f"{1000 * best.tol_mm:.1f}",
                str(best.plateau.n),
                "yes" if ok else "NO",
            ]
        )
    rel = cal.relation
    levels = ", ".join(f"{d:g}" for d in sorted({round(float(x), 6) for x in rel.depths_mm}))
    notes = [
        f"{len(frames)} stripe frames; relation from {len(calibrated)} frames on the stepped "
        f"grooves (levels {levels} mm), fit residual "
        f"{1000 * rel.residual_mm:.2f} µm",
        f"{within} of {len(rows)} grooves within tolerance (4·σ_h + model floor, σ_h from "
        "each plateau's own stripe noise, DESIGN.md §8)",
    ]
    if errs_rel:
        notes.append(
            f"RMS error: relative {1000 * float(np.sqrt(np.mean(np.square(errs_rel)))):.2f} µm, "
            f"triangulated {1000 * float(np.sqrt(np.mean(np.square(errs_tri)))):.2f} µm"
        )
    ctx.results["laser_scores"] = scores
    return Section(
        "Groove depths of the groove arrays (seed 1 §3.1 sections 3-4), rendered stripes",
        [
            "groove",
            "truth mm",
            "relative mm",
            "err µm",
            "triangulated mm",
            "err µm",
            "tol µm",
            "columns",
            "within",
        ],
        rows,
        notes,
    )


def step_light_plane(ctx: DemoContext) -> Section:
    """Seed 1 §3.3 and Table 2: the 3D step target through the probe, control points by
    cross-ratio invariance (Eq. 5), the least-squares light plane, and the 4/8/12 mm
    distances between feature points measured through the calibrated model."""
    from boresim.calib import lightplane as LP
    from boresim.dataset import open_dataset

    scene = _scene(ctx, "seed1_lightplane")
    if ctx.fast:
        scene = with_image_scale(scene, 0.5)
    ds = open_dataset(_render(ctx, scene, "light_plane"))
    r = LP.light_plane_dataset(ds)
    res = r["result"]
    title = "Light plane and seed 1 Table 2 (rendered step target)"
    if not isinstance(res, LP.LightPlaneResult):
        return Section(title, ["result"], [[f"failed: {res.reason}"]])
    rows = []
    for pair, d in r["table2"]["distances"].items():
        rows.append(
            [
                pair,
                f"{d['standard_mm']:.3f}",
                f"{d['measured_mm']:.4f}",
                f"{1000 * d['error_mm']:+.1f}",
                f"{1000 * d.get('std_mm', float('nan')):.1f}",
                f"{d['paper_mm']:.3f}",
                f"{1000 * d['paper_error_mm']:+.0f}",
            ]
        )
    notes = [
        f"{len(r['views'])} target poses, {len(res.fit.points)} control points; plane "
        f"σ(angle) {1e3 * res.fit.angle_std_rad:.3f} mrad, σ(d) {1e3 * res.fit.offset_std_mm:.1f}"
        " µm from σ̂²(JᵀJ)⁻¹",
    ]
    tr = r.get("truth")
    if tr:
        notes.append(
            f"against the true sheet: angle {tr['angle_error_mrad']:.3f} mrad "
            f"({tr['angle_bound_ratio']:.2f} × bound), offset {tr['offset_error_um']:+.1f} µm "
            f"({tr['offset_bound_ratio']:.2f} × bound); feature points detected to "
            f"{r['dot_rms_px']:.3f} px RMS"
        )
    return Section(
        title,
        [
            "pair",
            "standard mm",
            "measured mm",
            "error µm",
            "predicted σ µm",
            "seed 1 mm",
            "seed 1 error µm",
        ],
        rows,
        notes,
    )


STEPS: list[Callable[[DemoContext], Section]] = [
    step_build,
    step_camera,
    step_light_plane,
    step_laser,
    step_check,
]


def run_demo(
    out: str | Path,
    fast: bool = False,
    on_section: Callable[[Section], None] | None = None,
) -> list[Section]:
    """Run every demo step, handing each finished section to ``on_section``."""
    ctx = DemoContext(Path(out), fast)
    ctx.out.mkdir(parents=True, exist_ok=True)
    sections = []
    for step in STEPS:
        t0 = time.perf_counter()
        section = step(ctx)
        section.seconds = time.perf_counter() - t0
        log.info("%s: %.1f s", section.title, section.seconds)
        sections.append(section)
        if on_section is not None:
            on_section(section)
    return sections
