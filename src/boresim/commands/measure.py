"""``boresim measure DATASET``: groove depths (calibration cylinder) or the rifling profile,
wear and defects (rifled bore) from stripe frames.

Calibration cylinder: plateau depths by the relative method (a ``boresim calibrate laser``
result) and by triangulation through the light plane, side by side, each matched to its
feature in features.json and scored against its CAD depth with the noise-derived tolerance
(:func:`boresim.calib.measure.cylinder.score_plateaus`). Rifled bore:
:mod:`boresim.calib.measure.bore`.
Writes a PLY point cloud of the inner surface (bore frame), ``measure.json`` and PNG plots;
the chain is :func:`boresim.workflows.measure.measure_dataset`, this module parses the
arguments and prints the report.
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from boresim.calib.laser.dataset import StripeFrame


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

    from boresim.dataset import folder_lock
    from boresim.errors import StageFailure, UsageError
    from boresim.workflows.measure import MeasureFailure, MeasureOptions, measure_dataset

    ds, camera = _open(args)
    cal, plane = _laser(args.laser)
    if not any(True for _ in ds.of_kind("stripe")):
        raise UsageError(f"{args.dataset}: the dataset has no stripe frames to measure")
    opts = MeasureOptions(
        dataset=ds,
        dataset_arg=args.dataset,
        camera=camera,
        camera_file=args.camera,
        out=Path(args.out),
        laser_file=args.laser,
        calibration=cal,
        plane=plane,
        method=args.method,
    )
    # one run writes the folder at a time: its PLY, JSON and PNG are one run's
    with folder_lock(opts.out, wait=True):
        report = measure_dataset(opts)
        if isinstance(report, MeasureFailure):
            raise (UsageError if report.usage else StageFailure)(report.reason)
        if report.cylinder is not None:
            _print_cylinder(report.cylinder)
            _plot_cylinder(report.out, report.cylinder.frames, report.cylinder.scores)
        else:
            assert report.rifled is not None
            _print_rifled(report.rifled, report.caliber_mm)
            _plot_rifled(report.out, report.rifled, report.caliber_mm, report.n_grooves)
        _wrote(report, args.dataset)
    return 0


def _open(args: argparse.Namespace) -> tuple[Any, Any]:
    """The dataset and the camera calibration (UsageError when either cannot be read, or
    the camera is not of the dataset's image size)."""
    from boresim.calib.camera.result import CameraFileError, read_camera
    from boresim.commands import check_camera_fits
    from boresim.dataset import DatasetError, open_dataset
    from boresim.errors import UsageError

    try:
        ds = open_dataset(args.dataset, validate=True)
        camera = read_camera(args.camera)
    except (DatasetError, CameraFileError) as err:
        raise UsageError(str(err)) from None
    check_camera_fits(camera, args.camera, [ds])
    return ds, camera


def _wrote(report: Any, dataset: str) -> None:
    """Score the result when the dataset has truth, and say what was written."""
    from boresim.commands import console
    from boresim.commands.score import score_if_truth

    written = [str(report.ply), "measure.json", "measure.png"]
    if scored := score_if_truth(report.json, dataset):
        written.append(scored.path.name)
    console().print(f"wrote {', '.join(written)} ({report.n_points} points)")


def _print_cylinder(m: Any) -> None:
    """The plateau table of a calibration cylinder."""
    from rich.table import Table

    from boresim.commands import console

    scores, calibrated = m.scores, m.calibration_frames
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


def _plot_cylinder(out: Any, frames: list[StripeFrame], scores: list[Any]) -> None:
    """measure.png of a calibration cylinder: depth deviations, one stripe profile."""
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
            key=lambda f: int(np.isfinite(f.v).sum()) * (np.nanmax(f.v) - np.nanmin(f.v)),
        )
        ax[1].plot(f.v, lw=0.8, label=f"{f.frame['id']} measured")
        ax[1].invert_yaxis()
        ax[1].set(xlabel="column u (px)", ylabel="stripe v (px)", title="stripe profile")
        ax[1].legend(fontsize=7)
    fig.tight_layout()
    from boresim.commands import save_figure

    save_figure(fig, out / "measure.png")
    plt.close(fig)


def _print_rifled(m: Any, cal: float) -> None:
    """The per-station table, the rifling line and the defect candidates of a rifled bore."""
    import math

    from rich.table import Table

    from boresim.commands import console

    con = console()
    t = Table(title="rifled bore per station: land / floor radius, depth, diameter")
    for c in ("station z", "z mm", "rolls", "land r", "floor r", "depth", "D mm", "growth mm"):
        t.add_column(c)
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


def _plot_rifled(out: Any, m: Any, cal: float, n_grooves: int) -> None:
    """measure.png of a rifled bore: wear profile, one frame's radius profile, coverage."""
    import math

    import matplotlib
    import numpy as np

    from boresim.calib.measure.bore_twist import Helix, model_is_groove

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
    if isinstance(m.helix, Helix) and len(m.widths.groove_mm):
        g, _ = model_is_groove(
            pr.theta_rad,
            pr.z_mm,
            m.helix,
            n_grooves,
            float(np.median(m.widths.groove_mm)) / m.truth.radius_mm,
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
