"""``boresim calibrate laser DATASET [DATASET ...] --camera CAMERA.json -o LASER.json``.

The laser calibration of a mirror probe from what the rig records, with a calibrated camera:

- ``light_plane`` frames (the 3D step target) give the light plane by cross-ratio (seed 1
  §3.3, Eq. 5), with its uncertainty and seed 1 Table 2
  (:func:`boresim.calib.lightplane.light_plane_dataset`);
- ``stripe`` frames of the calibration cylinder give the depth–displacement relation (seed
  1 §4.3, :func:`boresim.calib.groove.calibrate_laser_dataset`): frames on the smooth bore
  give the reference stripe, frames on the stepped grooves the relation. Stripes are placed
  on the part through the calibrated plane (or the rig's nominal one when no light-plane
  frames are given) and the probe as drawn at the commanded stations.

LASER.json holds both; ``boresim measure`` reads it. When a dataset has ``truth/``, the
result is scored into ``LASER.score.json`` (:mod:`boresim.evaluate.laser`); the result file
itself is the same with or without it.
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

    from boresim.calib import groove as G
    from boresim.calib import lightplane as LP
    from boresim.calib.result import CameraFileError, read_camera
    from boresim.commands import console
    from boresim.dataset import DatasetError, open_dataset
    from boresim.errors import StageFailure, UsageError
    from boresim.provenance import result_header

    try:
        camera = read_camera(args.camera)
        dss = [open_dataset(d, validate=True) for d in args.datasets]
    except (DatasetError, CameraFileError) as err:
        raise UsageError(str(err)) from None
    from boresim.commands import check_camera_fits

    check_camera_fits(camera, args.camera, dss)
    lp_sets = [ds for ds in dss if any(True for _ in ds.of_kind("light_plane"))]
    cyl_sets = [
        ds
        for ds in dss
        if any(True for _ in ds.of_kind("stripe"))
        and G.part_info(ds)["kind"] == "calibration_cylinder"
    ]
    unused = [str(ds.root) for ds in dss if ds not in lp_sets and ds not in cyl_sets]
    if unused:
        raise UsageError(
            f"{', '.join(unused)}: calibrate laser needs light_plane frames (step target) or "
            "stripe frames of a calibration cylinder; this has neither"
        )
    con = console()
    payload: dict[str, Any] = {
        **result_header("laser_calibration"),
        "inputs": [Path(d).name for d in args.datasets],
        "camera": {"file": Path(args.camera).name, **_camera_block(camera)},
        "method": args.method,
        "light_plane": None,
        "depth_relation": None,
    }
    failures: list[str] = []
    plane = None
    if lp_sets:
        if len(lp_sets) > 1:
            raise UsageError("give one step-target (light_plane) dataset")
        lp = LP.light_plane_dataset(lp_sets[0], camera, args.method)
        payload["light_plane"] = _light_plane_block(lp)
        _print_light_plane(con, lp)
        if isinstance(lp["result"], LP.LightPlaneResult):
            plane = lp["result"].plane
        else:
            failures.append(f"light plane: {lp['result'].reason}")
    if cyl_sets:
        if len(cyl_sets) > 1:
            raise UsageError("give one calibration-cylinder dataset")
        ds = cyl_sets[0]
        frames = G.stripe_frames_profiles(ds, camera, plane, args.method)
        cal, smooth, stepped = G.calibrate_laser_dataset(
            frames, G.part_info(ds)["part"], u_degree=args.u_degree
        )
        if isinstance(cal, G.LaserCalibration):
            payload["depth_relation"] = {
                "ok": True,
                "dataset": ds.root.name,
                "plane": "calibrated" if plane is not None else "nominal (rig.json)",
                **cal.to_dict(),
                "stripes_v_px": {
                    f["frame"]["id"]: [None if v != v else round(float(v), 5) for v in f["v"]]
                    for f in frames
                },
            }
            _print_relation(con, cal, smooth, stepped)
        else:
            payload["depth_relation"] = {"ok": False, "reason": cal.reason}
            failures.append(f"depth relation: {cal.reason}")
    out = Path(args.output)
    from boresim.commands import write_result

    if failures:  # a part failed: the previous LASER.json (if any) stays
        failed_file = write_result(out, payload, ok=False)
        raise StageFailure(f"{'; '.join(failures)} (report in {failed_file})")
    write_result(out, payload, ok=True)
    written = [str(out)]
    from boresim.commands.score import score_if_truth

    if scored := score_if_truth(out, *[ds.root for ds in dss]):
        written.append(str(scored.path))
    con.print("wrote " + ", ".join(written))
    return 0


def _camera_block(camera: Any) -> dict[str, Any]:
    return {
        "image_size": list(camera.image_size),
        "K": camera.K.tolist(),
        "dist": camera.dist.tolist(),
    }


def _light_plane_block(lp: dict[str, Any]) -> dict[str, Any]:
    from boresim.calib import lightplane as LP

    res = lp["result"]
    base = {
        "views": lp["views"],
        "dots_px": lp["dots"],
        "dot_reprojection_px": lp["dot_reprojection_px"],
    }
    if not isinstance(res, LP.LightPlaneResult):
        return {"ok": False, "reason": res.reason, **base}
    return {**res.to_dict(), **base, "table2": lp.get("table2")}


def _print_light_plane(con: Any, lp: dict[str, Any]) -> None:
    from rich.table import Table

    from boresim.calib import lightplane as LP

    res = lp["result"]
    if not isinstance(res, LP.LightPlaneResult):
        con.print(f"[red]light plane failed:[/red] {res.reason}")
        return
    t = Table(title=f"light plane (seed 1 Eq. 5), {len(res.fit.points)} control points")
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
    t.add_row("dot reprojection RMS (PnP)", f"{lp['dot_reprojection_px']:.3f} px")
    for note in res.notes:
        t.add_row("note", note)
    con.print(t)
    dist = (lp.get("table2") or {}).get("distances") or {}
    if not dist:
        con.print("Table 2: no view has the stripe along a row (pose a row in the plane)")
        return
    t2 = Table(title=f"seed 1 Table 2 (views {', '.join(lp['table2']['check_views'])})")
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
    t = Table(title="depth–displacement relation (seed 1 §4.3)")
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
