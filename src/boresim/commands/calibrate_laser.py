"""``boresim calibrate laser DATASET [DATASET ...] --camera CAMERA.json -o LASER.json``.

The laser calibration of a mirror probe from what the rig records, with a calibrated camera:

- ``light_plane`` frames (the 3D step target) give the light plane by cross-ratio (Shao 2018
  §3.3, Eq. 5), with its uncertainty and Shao 2018 Table 2
  (:func:`boresim.calib.laser.dataset.light_plane_dataset`);
- ``stripe`` frames of the calibration cylinder give the depth–displacement relation (seed
  1 §4.3, :func:`boresim.workflows.laser.calibrate_laser_dataset`): frames on the smooth bore
  give the reference stripe, frames on the stepped grooves the relation. Stripes are placed
  on the part through the calibrated plane (or the rig's nominal one when no light-plane
  frames are given) and the probe as drawn at the commanded stations.

LASER.json holds both; ``boresim measure`` reads it. When a dataset has ``truth/``, the
result is scored into ``LASER.score.json`` (:mod:`boresim.evaluate.laser`); the result file
itself is the same with or without it. The chain is
:func:`boresim.workflows.laser.calibrate_laser`; this module parses, prints and writes.
"""

from __future__ import annotations

import argparse
from typing import Any


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "datasets",
        nargs="+",
        metavar="DATASET",
        help="step-target (light_plane) and/or calibration-cylinder (stripe) datasets",
    )
    p.add_argument(
        "--camera",
        required=True,
        help="the camera calibration: a `boresim calibrate camera` RESULT.json (or its YAML)",
    )
    p.add_argument("-o", "--output", required=True, help="LASER.json (written atomically)")
    p.add_argument("--method", default="steger", help="stripe centre method (default steger)")
    p.add_argument("--u-degree", type=int, default=None, help="column dependence (auto)")


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from boresim.calib.camera.result import CameraFileError, read_camera
    from boresim.commands import check_camera_fits, console, write_result
    from boresim.commands.score import score_if_truth
    from boresim.dataset import DatasetError, open_dataset
    from boresim.errors import StageFailure, UsageError
    from boresim.workflows.laser import LaserInputError, LaserOptions, calibrate_laser

    try:
        camera = read_camera(args.camera)
        dss = [open_dataset(d, validate=True) for d in args.datasets]
    except (DatasetError, CameraFileError) as err:
        raise UsageError(str(err)) from None
    check_camera_fits(camera, args.camera, dss)
    opts = LaserOptions(camera, args.camera, dss, args.datasets, args.method, args.u_degree)
    try:
        report = calibrate_laser(opts)
    except LaserInputError as err:
        raise UsageError(str(err)) from None
    con = console()
    _print_report(con, report)
    out = Path(args.output)
    if report.failures:  # a part failed: the previous LASER.json (if any) stays
        failed_file = write_result(out, report.payload, ok=False)
        raise StageFailure(f"{'; '.join(report.failures)} (report in {failed_file})")
    write_result(out, report.payload, ok=True)
    written = [str(out)]
    if scored := score_if_truth(out, *report.dataset_roots):
        written.append(str(scored.path))
    con.print("wrote " + ", ".join(written))
    return 0


def _print_report(con: Any, report: Any) -> None:
    if report.light_plane is not None:
        _print_light_plane(con, report.light_plane)
    rel = report.depth_relation
    if rel is not None and rel.calibration:
        _print_relation(con, rel.calibration, rel.reference_frames, rel.step_frames)


def _print_light_plane(con: Any, lp: Any) -> None:
    from rich.table import Table

    from boresim.calib.laser.lightplane import LightPlaneResult

    res = lp.result
    if not isinstance(res, LightPlaneResult):
        con.print(f"[red]light plane failed:[/red] {res.reason}")
        return
    t = Table(title=f"light plane (Shao 2018 Eq. 5), {len(res.fit.points)} control points")
    t.add_column("item")
    t.add_column("value")
    n = res.plane.n
    t.add_row(
        "plane n·X = d (camera frame)",
        f"n = ({n[0]:+.5f}, {n[1]:+.5f}, {n[2]:+.5f}), d = {res.plane.d:.4f} mm",
    )
    t.add_row(
        "σ(angle) / σ(d) (σ̂²(JᵀJ)⁻¹)",
        f"{1e3 * res.fit.angle_std_rad:.3f} mrad / {1e3 * res.fit.offset_std_mm:.1f} µm",
    )
    t.add_row("control-point residual σ̂", f"{1e3 * res.fit.sigma_mm:.1f} µm")
    t.add_row("dot reprojection RMS (PnP)", f"{lp.dot_reprojection_px:.3f} px")
    for note in res.notes:
        t.add_row("note", note)
    con.print(t)
    dist = (lp.table2 or {}).get("distances") or {}
    if not dist:
        con.print("Table 2: no view has the stripe along a row (pose a row in the plane)")
        return
    t2 = Table(title=f"Shao 2018 Table 2 (views {', '.join(lp.table2['check_views'])})")
    for c in ("pair", "standard mm", "measured mm", "error µm", "σ pred µm", "paper error µm"):
        t2.add_column(c)
    for k, v in dist.items():
        t2.add_row(
            k,
            f"{v['standard_mm']:.3f}",
            f"{v['measured_mm']:.4f}",
            f"{1e3 * v['error_mm']:+.1f}",
            f"{1e3 * v.get('std_mm', float('nan')):.1f}",
            f"{1e3 * v['paper_error_mm']:+.0f}",
        )
    con.print(t2)


def _print_relation(con: Any, cal: Any, smooth: list[Any], stepped: list[Any]) -> None:
    from rich.table import Table

    rel = cal.relation
    t = Table(title="depth–displacement relation (Shao 2018 §4.3)")
    t.add_column("item")
    t.add_column("value")
    t.add_row("reference frames", str(len(smooth)))
    t.add_row("step frames", str(len(stepped)))
    t.add_row("levels (mm)", ", ".join(f"{x:g}" for x in rel.to_dict()["levels_mm"]))
    t.add_row("coefficients a_k (u⁰)", ", ".join(f"{a:.4g}" for a in rel.coeffs[:, 0]))
    t.add_row("fit residual (µm)", f"{1e3 * rel.residual_mm:.2f}")
    for note in rel.notes:
        t.add_row("note", note)
    con.print(t)
