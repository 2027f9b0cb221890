"""``boresim measure DATASET``: groove depths (calibration cylinder) or the rifling profile,
wear and defects (rifled bore) from stripe frames.

Calibration cylinder: plateau depths by the relative method (a ``boresim calibrate laser``
result) and by triangulation through the light plane, side by side, each matched to its
feature in features.json and scored against its CAD depth with the noise-derived tolerance
(:func:`boresim.calib.groove.score_plateaus`). Rifled bore: :mod:`boresim.calib.bore`.
Writes a PLY point cloud of the inner surface (bore frame), ``measure.json`` and PNG plots.
"""

from __future__ import annotations

import argparse
from typing import Any


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("dataset", help="dataset folder with stripe frames")
    p.add_argument(
        "--camera",
        required=True,
        help="the camera calibration (`boresim calibrate camera` RESULT.json or its YAML)",
    )
    p.add_argument(
        "--laser",
        default=None,
        help="the laser calibration (`boresim calibrate laser` LASER.json): its light plane "
        "triangulates and its depth relation gives the relative-method depths; without it "
        "the rig's nominal plane is used and only triangulation",
    )
    p.add_argument("-o", "--out", required=True, help="output folder")
    p.add_argument("--method", default="steger", help="stripe centre method")


def _laser(path: str | None) -> tuple[Any, Any]:
    """(depth relation calibration or None, calibrated plane or None) of a LASER.json."""
    import json
    from pathlib import Path

    from boresim.calib import laser as G
    from boresim.errors import UsageError
    from boresim.geom import Plane

    if path is None:
        return None, None
    p = Path(path)
    try:
        d = json.loads(p.read_text())
    except (OSError, json.JSONDecodeError, UnicodeDecodeError) as err:
        raise UsageError(f"{p}: not a readable laser calibration ({err})") from None
    if not isinstance(d, dict) or d.get("kind") != "laser_calibration":
        raise UsageError(f"{p}: not a `boresim calibrate laser` result (kind laser_calibration)")
    lp, rel = d.get("light_plane") or {}, d.get("depth_relation") or {}
    try:
        plane = Plane.from_list(lp["plane_cam"]) if lp.get("ok") else None
        cal = G.LaserCalibration.from_dict(rel) if rel.get("ok") else None
    except (KeyError, TypeError, ValueError) as err:
        raise UsageError(f"{p}: laser calibration unreadable ({err})") from None
    import numpy as np

    if plane is not None and not (
        np.all(np.isfinite(plane.as_list())) and np.linalg.norm(plane.as_list()[:3]) > 0
    ):
        raise UsageError(f"{p}: light_plane.plane_cam is not a finite plane")
    if cal is not None:
        if not (np.all(np.isfinite(cal.relation.coeffs)) and np.isfinite(cal.relation.u_scale)):
            raise UsageError(f"{p}: depth_relation.relation has non-finite coefficients")
        if not np.isfinite(cal.v_ref_px).any():
            raise UsageError(f"{p}: depth_relation.v_ref_px has no finite column")
    return cal, plane


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from boresim.calib import laser as G
    from boresim.calib.result import CameraFileError, read_camera
    from boresim.dataset import DatasetError, open_dataset
    from boresim.errors import UsageError
    from boresim.provenance import result_header

    try:
        ds = open_dataset(args.dataset, validate=True)
        camera = read_camera(args.camera)
    except (DatasetError, CameraFileError) as err:
        raise UsageError(str(err)) from None
    from boresim.commands import check_camera_fits

    check_camera_fits(camera, args.camera, [ds])
    cal, plane = _laser(args.laser)
    out = Path(args.out)
    info = G.part_info(ds)
    head = {
        **result_header("measurement"),
        "input": Path(args.dataset).name,
        "camera": Path(args.camera).name,
        "laser": Path(args.laser).name if args.laser else None,
        "plane": "calibrated" if plane is not None else "nominal (rig.json)",
        "part": info.kind,
    }
    if not any(True for _ in ds.of_kind("stripe")):
        raise UsageError(f"{args.dataset}: the dataset has no stripe frames to measure")
    from boresim.dataset import folder_lock

    # one run writes the folder at a time: its PLY, JSON and PNG are one run's
    with folder_lock(out, wait=True):
        if info.kind == "rifled_bore":
            return _run_rifled(args, ds, out, camera, plane, head)
        return _run_cylinder(args, ds, out, camera, cal, plane, head)


def _run_cylinder(
    args: argparse.Namespace, ds: Any, out: Any, camera: Any, cal: Any, plane: Any, head: Any
) -> int:
    from boresim.calib.measure import cylinder as G
    from boresim.calib.result import write_json_atomic
    from boresim.errors import StageFailure

    m = G.measure_cylinder(ds, camera, cal, plane, args.method)
    if not isinstance(m, G.CylinderMeasurement):
        raise StageFailure(f"{args.dataset}: {m.reason}")
    frames, scores, pts, calibrated = m.frames, m.scores, m.points_bore_mm, m.calibration_frames
    if not scores:
        raise StageFailure(f"{args.dataset}: no plateau measured in any stripe frame")
    out.mkdir(parents=True, exist_ok=True)
    G.write_ply(out / "surface.ply", pts)
    payload = {
        **head,
        "plateaus": [{**s.to_dict(), "calibration_frame": s.frame in calibrated} for s in scores],
        "n_points": len(pts),
    }
    write_json_atomic(out / "measure.json", payload)

    from rich.table import Table

    from boresim.commands import console

    con = console()
    t = Table(title="plateau depths: relative method vs triangulation, vs the drawing")
    for c in (
        "frame",
        "feature",
        "z mm",
        "cols",
        "nominal",
        "relative",
        "triangulated",
        "dev rel µm",
        "dev tri µm",
        "σ_h µm",
    ):
        t.add_column(c)
    for s in scores:
        er, et = 1e3 * s.dev_relative_mm, 1e3 * s.dev_triangulated_mm
        t.add_row(
            s.frame + (" (cal)" if s.frame in calibrated else ""),
            s.feature,
            f"{s.plateau.z_mm:.2f}",
            str(s.plateau.n),
            f"{s.nominal_mm:.3f}",
            f"{s.plateau.relative_mm:.4f}",
            f"{s.plateau.triangulated_mm:.4f}",
            f"{er:+.1f}",
            f"{et:+.1f}",
            f"{1e3 * s.sigma_h_mm:.2f}",
        )
    con.print(t)
    _plot(out, frames, scores)
    written = [str(out / "surface.ply"), "measure.json", "measure.png"]
    from boresim.commands.score import score_if_truth

    if scored := score_if_truth(out / "measure.json", args.dataset):
        written.append(scored.path.name)
    con.print(f"wrote {', '.join(written)} ({len(pts)} points)")
    return 0


def _plot(out: Any, frames: list[Any], scores: list[Any]) -> None:
    import matplotlib
    import numpy as np

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    tr = np.array([s.nominal_mm for s in scores], float)
    tl = np.array([s.tol_mm for s in scores], float)
    for key, lab, dx in (
        ("dev_relative_mm", "relative", -0.04),
        ("dev_triangulated_mm", "tri", 0.04),
    ):
        e = np.array([getattr(s, key) for s in scores], float)
        ax[0].plot(tr + dx, 1e3 * e, "o", ms=3, label=lab)
    order = np.argsort(tr)
    ax[0].plot(tr[order], 1e3 * tl[order], "k:", lw=0.8, label="± noise tolerance")
    ax[0].plot(tr[order], -1e3 * tl[order], "k:", lw=0.8)
    ax[0].set(xlabel="nominal depth (mm)", ylabel="deviation (µm)", title="depths vs the drawing")
    ax[0].legend(fontsize=7)
    if frames:
        f = max(
            frames,
            key=lambda f: int(np.isfinite(f["v"]).sum()) * (np.nanmax(f["v"]) - np.nanmin(f["v"])),
        )
        ax[1].plot(f["v"], lw=0.8, label=f"{f['frame']['id']} measured")
        ax[1].invert_yaxis()
        ax[1].set(xlabel="column u (px)", ylabel="stripe v (px)", title="stripe profile")
        ax[1].legend(fontsize=7)
    fig.tight_layout()
    from boresim.commands import save_figure

    save_figure(fig, out / "measure.png")
    plt.close(fig)


def _run_rifled(
    args: argparse.Namespace, ds: Any, out: Any, camera: Any, plane: Any, head: dict[str, Any]
) -> int:
    """Rifled bore: :func:`boresim.calib.bore.measure_rifled_bore`, tables, PLY, plots."""
    import math
    from pathlib import Path

    import numpy as np
    from rich.table import Table

    from boresim.calib import bore as B
    from boresim.calib import laser as G
    from boresim.calib.measure.cylinder import write_ply
    from boresim.calib.result import write_json_atomic
    from boresim.commands import console

    out = Path(str(out))
    from boresim.errors import StageFailure, UsageError

    frames = G.stripe_frames_profiles(ds, camera, plane, args.method)
    if not frames:
        raise UsageError(f"{args.dataset}: no stripe frames")
    part = ds.rig_section("part")
    m = B.measure_rifled_bore(frames, part, ds.noise_model)
    if not m:
        raise StageFailure(f"rifled-bore measurement failed: {getattr(m, 'reason', '')}")
    assert isinstance(m, B.BoreMeasurement)
    out.mkdir(parents=True, exist_ok=True)
    write_ply(out / "surface.ply", m.points_bore_mm)
    write_json_atomic(out / "measure.json", {**head, **m.to_dict()})
    con = console()
    t = Table(title="rifled bore per station: land / floor radius, depth, diameter")
    for c in ("station z", "z mm", "rolls", "land r", "floor r", "depth", "D mm", "growth mm"):
        t.add_column(c)
    cal = float(part.get("caliber_mm", math.nan))
    for s in m.stations:
        t.add_row(
            f"{s.station_z_mm:.1f}",
            f"{s.z_mm:.2f}",
            str(s.n_frames),
            f"{s.land_radius_mm:.4f}",
            f"{s.floor_radius_mm:.4f}",
            f"{s.depth_mm:.4f}",
            f"{2 * s.land_radius_mm:.4f}",
            f"{2 * s.land_radius_mm - cal:+.4f}",
        )
    con.print(t)
    d = m.to_dict()
    h, w = d["helix"], d["widths"]
    if "failure" not in h:
        con.print(
            f"rifling: helix angle {h['helix_angle_deg']:.4f}° "
            f"({h['n_used']} grooves, {h['n_rejected']} rejected); groove width "
            f"{w['groove_median_mm']:.4f} mm, land width {w['land_median_mm']:.4f} mm (medians)"
        )
    else:
        con.print(f"rifling: no twist model ({h['failure']})")
    t3 = Table(title="defect candidates")
    for c in ("z mm", "θ°", "depth mm", "points", "frames"):
        t3.add_column(c)
    for cand in m.candidates:
        t3.add_row(
            f"{cand.z_mm:.2f}",
            f"{math.degrees(cand.theta_rad):.1f}",
            f"{cand.depth_mm:.3f}",
            str(cand.n_points),
            ", ".join(cand.frames),
        )
    con.print(t3)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(16, 4.2))
    st = m.stations
    zz = np.array([s.z_mm for s in st])
    ax[0].errorbar(
        zz,
        [2 * s.land_radius_mm - cal for s in st],
        yerr=[s.diameter_tol_mm for s in st],
        fmt="o",
        ms=3,
        label="measured (± noise tolerance)",
    )
    ax[0].set(xlabel="z (mm)", ylabel="diameter growth (mm)", title="wear profile")
    ax[0].legend(fontsize=7)
    pr = max(m.profiles, key=lambda p: len(p.r_mm) * p.two_level)
    ax[1].plot(np.degrees(pr.theta_rad), pr.r_mm, ".", ms=2, label=f"{pr.frame_id} points")
    if isinstance(m.helix, B.Helix) and len(m.widths.groove_mm):
        g, _ = B.model_is_groove(
            pr.theta_rad,
            pr.z_mm,
            m.helix,
            int(part["n_grooves"]),
            float(np.median(m.widths.groove_mm)) / m.truth["R"],
        )
        lo, hi = pr.levels_mm
        ax[1].fill_between(
            np.degrees(pr.theta_rad), lo, hi, where=g, color="C1", alpha=0.2, label="groove (model)"
        )
    ax[1].set(xlabel="θ (deg)", ylabel="r (mm)", title="radius profile, one frame")
    lo, hi = pr.levels_mm
    top = hi if np.isfinite(hi) else lo
    ax[1].set_ylim(top + 0.25, lo - 0.25)  # inverted: depth down; stray points off-scale
    ax[1].legend(fontsize=7)
    P = m.points_bore_mm
    ax[2].scatter(np.degrees(np.arctan2(P[:, 1], P[:, 0])), P[:, 2], s=0.3, c="0.6")
    for cand in m.candidates:
        ax[2].plot(math.degrees(cand.theta_rad), cand.z_mm, "rx", ms=8)
    ax[2].set(xlabel="θ (deg)", ylabel="z (mm)", title="coverage; defect candidates (x)")
    fig.tight_layout()
    from boresim.commands import save_figure

    save_figure(fig, out / "measure.png")
    plt.close(fig)
    written = [str(out / "surface.ply"), "measure.json", "measure.png"]
    from boresim.commands.score import score_if_truth

    if scored := score_if_truth(out / "measure.json", args.dataset):
        written.append(scored.path.name)
    con.print(f"wrote {', '.join(written)} ({len(P)} points)")
    return 0
