"""The end-to-end Shao 2018 demo: build, render, run the calibration chain, score it.

The chain is the one a user runs (docs/chain.md), each command reading only what the
previous one wrote and what the rig records::

    boresim calibrate camera  checkerboard/ -o camera.json --method all --holdout -1
    boresim calibrate laser   light_plane/ stripes/ --camera camera.json -o laser.json
    boresim measure           stripes/ --camera camera.json --laser laser.json -o measure/

The figures against the truth come from the ``*.score.json`` files those commands write
beside their results (:mod:`boresim.evaluate`). ``ideal`` renders the rig with every
tolerance zero (as built = nominal): the algorithm limit. Each step is a function
``step(ctx) -> Section``; :func:`run_demo` runs them in order. The CLI prints the report;
the commands' own output goes to ``chain.log``.
"""

from __future__ import annotations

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
    ideal: bool = False
    scenes: dict[str, Scene] = field(default_factory=dict)
    results: dict[str, Any] = field(default_factory=dict)


def _scene(ctx: DemoContext, name: str) -> Scene:
    """A preset as the demo renders it (half size with ``fast``; tolerances zero with
    ``ideal``)."""
    if name not in ctx.scenes:
        scene = load_scene(SCENES / f"{name}.toml")
        if ctx.ideal:
            from boresim.scene import Tolerances

            scene = scene.model_copy(update={"tolerances": Tolerances.ideal()})
        if ctx.fast:
            scene = with_image_scale(scene, 0.5)
        ctx.scenes[name] = scene
    return ctx.scenes[name]


def _command(ctx: DemoContext, *argv: str) -> int:
    """Run one boresim command as a user would; its output is appended to chain.log."""
    import contextlib
    import io

    from boresim.cli import main

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(buf):
        rc = main(list(argv))
    with open(ctx.out / "chain.log", "a") as log_file:
        log_file.write(f"$ boresim {' '.join(argv)}\n{buf.getvalue()}(exit {rc})\n\n")
    return rc


def _json(path: Path) -> dict[str, Any]:
    import json

    return dict(json.loads(path.read_text())) if path.exists() else {}


def step_rig(ctx: DemoContext) -> Section:
    """The as-built rig: what the tolerances drew (none with ``ideal``)."""
    import numpy as np

    from boresim.rig import as_built, nominal_focal_length_mm

    cyl = as_built(_scene(ctx, "shao2018_cylinder"))
    lp = as_built(_scene(ctx, "shao2018_lightplane"))
    cb = as_built(_scene(ctx, "shao2018_checkerboard"))
    tol = cyl.tolerances
    rows = []
    assert cyl.probe is not None and cyl.part is not None
    for name in ("camera_mirror", "laser_mirror"):
        t = getattr(cyl.probe, name).tilt_deg
        rows.append(
            [f"{name} tilt", "0, 0°", f"{t[0]:+.4f}, {t[1]:+.4f}°", f"±{tol.mirror_tilt_deg}°"]
        )
    lt, lo = cyl.probe.laser_tilt_error_deg or (0, 0), cyl.probe.laser_offset_error_mm or (0, 0)
    rows.append(
        [
            "laser pointing; decentring",
            "0°; 0 mm",
            f"{lt[0]:+.4f}, {lt[1]:+.4f}°; {1e3 * lo[0]:+.0f}, {1e3 * lo[1]:+.0f} µm",
            f"±{tol.laser_tilt_deg}°; ±{1e3 * tol.laser_offset_mm:g} µm",
        ]
    )
    scale = getattr(cb.target, "print_scale", None) or (1.0, 1.0)
    rows.append(
        [
            "board print scale x, y",
            "1, 1",
            f"{scale[0]:.5f}, {scale[1]:.5f}",
            f"±{100 * tol.board_scale_rel:g} %",
        ]
    )
    dots = np.asarray(getattr(lp.target, "point_errors_mm", None) or [[0.0]])
    rows.append(
        [
            "step target dots (worst)",
            "4 mm apart",
            f"{1e3 * float(np.abs(dots).max()):.1f} µm",
            f"±{1e3 * tol.dot_position_mm:g} µm",
        ]
    )
    errs = getattr(lp.target, "step_height_errors_mm", None) or []
    rows.append(
        [
            "step target heights",
            "5, 10 mm",
            ", ".join(f"{1e3 * e:+.1f}" for e in errs) + " µm",
            f"±{1e3 * tol.step_height_mm:g} µm",
        ]
    )
    for i, sec in enumerate(cyl.part.sections):  # type: ignore[union-attr]
        e = getattr(sec, "step_depth_errors_mm", None) or getattr(sec, "depth_errors_mm", None)
        rows.append(
            [
                f"cylinder section {i + 1} depths",
                "drawing",
                ", ".join(f"{1e3 * x:+.1f}" for x in e or []) + " µm",
                f"±{1e3 * tol.groove_depth_mm:g} µm",
            ]
        )
    st = [p.stage_error or (0.0, 0.0) for p in cyl.trajectory.probe_stations()]
    if st:
        worst = max(abs(z) for z, _ in st)
        rows.append(
            [
                "stage z error (worst station)",
                "0",
                f"{1e3 * worst:.1f} µm",
                f"±{1e3 * tol.station_z_mm:g} µm",
            ]
        )
    c = cyl.camera
    f_px = nominal_focal_length_mm(cyl) / (c.sensor.pixel_pitch_um * 1e-3)
    rows.append(
        [
            "camera fx, cx, k1",
            f"{f_px:.1f}, {(c.image_size[0] - 1) / 2:.1f}, 0",
            f"{c.fx_px:.1f}, {c.cx_px:.1f}, {c.dist[0]:+.3f}",
            "calibrated",
        ]
    )
    return Section(
        "The rig: nominal (rig.json, what calibration reads) and as built (truth/, rendered)",
        ["quantity", "nominal", "as built", "tolerance"],
        rows,
        [
            "ideal rig: every tolerance zero"
            if ctx.ideal
            else "tolerances and their sources: docs/rig.md"
        ],
    )


def step_build(ctx: DemoContext) -> Section:
    """Build the Shao 2018 calibration cylinder as built and tabulate its features."""
    from boresim import geometry
    from boresim.calib.laser.dataset import features_of
    from boresim.rig import nominal_rig

    scene = _scene(ctx, "shao2018_cylinder")
    geo = geometry.build(scene)
    geometry.write_atomic(geo, ctx.out / "cylinder")
    ctx.results["geometry"] = geo
    part = geo.features["part"]
    nominal = {
        f["id"]: f["depth_mm"]
        for f in (features_of(nominal_rig(scene)["part"]) or {}).get("features", [])
    }
    rows = []
    for f in part["features"]:
        if f["kind"] == "land":
            continue
        z0, z1 = f["z_mm"]
        rows.append(
            [
                f["id"],
                f["kind"],
                f"{z0:.1f}–{z1:.1f}",
                f"{f['width_mm']:.3f}",
                f"{nominal.get(f['id'], float('nan')):.3f}",
                f"{f['depth_mm']:.4f}",
            ]
        )
    return Section(
        "Calibration cylinder (Shao 2018 §3.1): features as drawn and as built",
        ["feature", "kind", "z (mm)", "width (mm)", "nominal depth", "as-built depth"],
        rows,
        [
            f"bore {scene.part.bore_diameter_mm:g} mm, volume {part['volume_mm3']:.1f} mm³;"  # type: ignore[union-attr]
            f" {'cached' if geo.cached else 'built'} → {ctx.out / 'cylinder'}"
        ],
    )


def step_render(ctx: DemoContext) -> Section:
    """Render the three datasets of the chain."""
    rows = []
    for name, folder, geo in (
        ("shao2018_checkerboard", "checkerboard", None),
        ("shao2018_lightplane", "light_plane", None),
        ("shao2018_cylinder", "stripes", ctx.results.get("geometry")),
    ):
        t0 = time.perf_counter()
        out = _render(ctx, _scene(ctx, name), folder, geometry=geo)
        n = len(_json(out / "frames.json").get("frames", []))
        rows.append([folder, name, str(n), f"{time.perf_counter() - t0:.1f}"])
    return Section(
        "Rendered datasets (images + rig.json + frames.json; truth/ beside them)",
        ["dataset", "scene", "frames", "seconds"],
        rows,
        [f"variant {ctx.results.get('variant', '?')}; → {ctx.out}"],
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
    ctx.results.setdefault("datasets", {})[name] = out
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
    """Shao 2018 §4.1: calibrate on 14 of the 15 board poses, check on the 15th
    (``boresim calibrate camera``)."""
    from boresim.synth.camera import SHAO2018_TABLE1

    ds = ctx.results["datasets"]["checkerboard"]
    cam = ctx.out / "camera.json"
    rc = _command(
        ctx, "calibrate", "camera", str(ds), "-o", str(cam), "--method", "all", "--holdout", "-1"
    )
    result, score = _json(cam), _json(ctx.out / "camera.score.json")
    ctx.results["camera_json"] = cam
    if rc != 0 or not result.get("camera"):
        return Section(
            "Camera calibration (Shao 2018 Table 1)",
            ["result"],
            [[f"failed (exit {rc}); see chain.log"]],
        )
    methods = [m for m, r in result["results"].items() if r.get("ok")]
    header = ["", "true"] + [c for m in methods for c in (m, f"{m} error")] + ["Shao 2018 error"]
    paper = {k: str(v) for k, v in SHAO2018_TABLE1["error"].items()}
    rows = []
    for n in ("fx", "fy", "cx", "cy", "k1", "k2"):
        ev0 = score["methods"][methods[0]]["params"][n]
        row = [n, f"{ev0['true']:.4f}"]
        for m in methods:
            e = score["methods"][m]["params"][n]
            err = (
                f"{100 * e['rel_error'] * (1 if e['abs_error'] >= 0 else -1):+.3f}%"
                if n in ("fx", "fy", "cx", "cy")
                else f"{e['abs_error']:+.4f}"
            )
            row += [
                f"{e['calibrated']:.4f}" if n in ("k1", "k2") else f"{e['calibrated']:.3f}",
                err,
            ]
        rows.append([*row, paper.get(n, "")])
    rms = ["RMS px", ""]
    hold = ["hold-out RMS px", ""]
    for m in methods:
        rms += [f"{result['results'][m]['rms_px']:.3f}", ""]
        h = result["results"][m]["info"].get("holdout_rms_px")
        hold += [f"{h:.3f}" if h is not None else "-", ""]
    rows += [[*rms, "0.085"], [*hold, ""]]
    n_ok = sum(f["ok"] for f in result["frames"])
    notes = [
        f"boards found in {n_ok} of {len(result['frames'])} images; relative errors for fx, fy, "
        "u0 (cx), v0 (cy), absolute for k1, k2",
        f"the camera used by the rest of the chain: {methods[0]} ({cam.name})",
    ]
    return Section("Camera calibration on rendered images (Shao 2018 Table 1)", header, rows, notes)


def step_light_plane(ctx: DemoContext) -> Section:
    """Shao 2018 §3.3 and Table 2 through ``boresim calibrate laser`` (light plane + depth
    relation), with the error the same fit has with the true camera beside it."""
    dss = ctx.results["datasets"]
    laser = ctx.out / "laser.json"
    rc = _command(
        ctx,
        "calibrate",
        "laser",
        str(dss["light_plane"]),
        str(dss["stripes"]),
        "--camera",
        str(ctx.results["camera_json"]),
        "-o",
        str(laser),
    )
    ctx.results["laser_json"] = laser
    result, score = _json(laser), _json(ctx.out / "laser.score.json")
    title = "Light plane and Shao 2018 Table 2 (calibrated camera → light plane)"
    lp = result.get("light_plane") or {}
    if not lp.get("ok"):
        return Section(title, ["result"], [[f"failed: {lp.get('reason', f'exit {rc}')}"]])
    sc = score.get("light_plane", {})
    tc = sc.get("table2_true_camera", {})
    rows = []
    for pair, d in ((lp.get("table2") or {}).get("distances") or {}).items():
        rows.append(
            [
                pair,
                f"{d['standard_mm']:.3f}",
                f"{d['measured_mm']:.4f}",
                f"{1000 * d['error_mm']:+.1f}",
                f"{1000 * tc[pair]:+.1f}" if pair in tc else "-",
                f"{1000 * d.get('std_mm', float('nan')):.1f}",
                f"{1000 * d['paper_error_mm']:+.0f}",
            ]
        )
    notes = [
        f"{len(lp['views'])} target poses, {lp['n_control_points']} control points; plane "
        f"σ(angle) {lp['angle_std_mrad']:.3f} mrad, σ(d) {lp['offset_std_um']:.1f} µm",
    ]
    if "angle_error_mrad" in sc:
        notes.append(
            f"against the true sheet: angle {sc['angle_error_mrad']:.3f} mrad "
            f"({sc['angle_bound_ratio']:.2f} σ), offset {sc['offset_error_um']:+.1f} µm "
            f"({sc['offset_bound_ratio']:.2f} σ); with the true camera "
            f"{sc.get('true_camera_angle_error_mrad', float('nan')):.3f} mrad, "
            f"{sc.get('true_camera_offset_error_um', float('nan')):+.1f} µm; dots found to "
            f"{sc['dot_rms_px']:.3f} px RMS"
        )
    notes.append(
        "error = measured − standard; 'true camera' runs the same fit with the true "
        "intrinsics (evaluate only): the difference is the propagated camera error"
    )
    return Section(
        title,
        [
            "pair",
            "standard mm",
            "measured mm",
            "error µm",
            "true-camera error µm",
            "predicted σ µm",
            "Shao 2018 error µm",
        ],
        rows,
        notes,
    )


def step_grooves(ctx: DemoContext) -> Section:
    """Shao 2018 §4.3: ``boresim measure`` on the cylinder's stripe frames with the calibrated
    camera and laser; groove-array depths against the as-built part."""
    import numpy as np

    dss = ctx.results["datasets"]
    out = ctx.out / "measure"
    rc = _command(
        ctx,
        "measure",
        str(dss["stripes"]),
        "--camera",
        str(ctx.results["camera_json"]),
        "--laser",
        str(ctx.results["laser_json"]),
        "-o",
        str(out),
    )
    score = _json(out / "measure.score.json")
    title = "Groove depths of the groove arrays (Shao 2018 §3.1 sections 3-4)"
    if rc != 0 or not score:
        return Section(title, ["result"], [[f"failed (exit {rc}); see chain.log"]])
    best: dict[str, dict[str, Any]] = {}
    for r in score["plateaus"]:
        if r["calibration_frame"] or "groove" not in r["feature"]:
            continue
        best.setdefault(r["feature"], r)
    rows, er, et = [], [], []
    tol = _scene(ctx, "shao2018_cylinder").tolerances.groove_depth_mm
    for feat, r in sorted(best.items()):
        er.append(r["err_relative_mm"])
        et.append(r["err_triangulated_mm"])
        rows.append(
            [
                feat,
                f"{r['nominal_mm']:.3f}",
                f"{r['true_mm']:.4f}",
                f"{1000 * r['err_relative_mm']:+.1f}",
                f"{1000 * r['err_triangulated_mm']:+.1f}",
                f"{1000 * (r['true_mm'] - r['nominal_mm']):+.1f}",
            ]
        )
    rel = (_json(ctx.results["laser_json"]).get("depth_relation") or {}).get("relation", {})
    notes = [
        f"relation from the stepped grooves (levels {rel.get('levels_mm')} mm as drawn), fit "
        f"residual {1e3 * rel.get('residual_mm', float('nan')):.2f} µm; machining tolerance "
        f"±{1e3 * tol:g} µm",
    ]
    if er:
        rms_r = 1e3 * float(np.sqrt(np.mean(np.square(er))))
        rms_t = 1e3 * float(np.sqrt(np.mean(np.square(et))))
        notes.append(
            f"RMS error against the as-built depth: relative {rms_r:.1f} µm, triangulated "
            f"{rms_t:.1f} µm (through the calibrated plane and the probe as drawn at the "
            "commanded stations)"
        )
    return Section(
        title,
        [
            "groove",
            "nominal mm",
            "as built mm",
            "relative err µm",
            "triangulated err µm",
            "machining µm",
        ],
        rows,
        notes,
    )


STEPS: list[Callable[[DemoContext], Section]] = [
    step_rig,
    step_build,
    step_render,
    step_check,
    step_camera,
    step_light_plane,
    step_grooves,
]


def run_demo(
    out: str | Path,
    fast: bool = False,
    on_section: Callable[[Section], None] | None = None,
    ideal: bool = False,
) -> list[Section]:
    """Run every demo step, handing each finished section to ``on_section``."""
    ctx = DemoContext(Path(out), fast, ideal)
    ctx.out.mkdir(parents=True, exist_ok=True)
    (ctx.out / "chain.log").write_text("")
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
