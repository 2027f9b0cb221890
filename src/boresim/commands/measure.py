"""``boresim measure DATASET``: groove depths and bore wear from stripe frames, by the
relative method (a ``boresim calibrate laser`` result) and by triangulation through the
light plane, side by side, scored against the dataset's truth when it has some. Writes a
PLY point cloud of the inner surface (bore frame), ``measure.json`` and PNG plots."""

from __future__ import annotations

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("dataset", help="dataset folder with stripe frames")
    p.add_argument(
        "--calibration",
        default=None,
        help="laser_calibration.json (default DATASET/laser/laser_calibration.json;"
        " without one only triangulation is used)",
    )
    p.add_argument("-o", "--out", default=None, help="output folder (default DATASET/measure)")
    p.add_argument("--method", default="steger", help="stripe centre method")


def run(args: argparse.Namespace) -> int:
    import json
    import sys
    from pathlib import Path

    import numpy as np

    from boresim.calib import groove as G
    from boresim.calib.result import write_json_atomic
    from boresim.cli import UsageError
    from boresim.dataset import DatasetError, open_dataset

    try:
        ds = open_dataset(args.dataset)
    except DatasetError as err:
        raise UsageError(str(err)) from None
    cal_path = Path(args.calibration or Path(args.dataset) / "laser" / "laser_calibration.json")
    rel, v_ref = None, None
    if cal_path.exists():
        cal = json.loads(cal_path.read_text())
        rel = G.DepthRelation.from_dict(cal["relation"])
        v_ref = np.array([np.nan if x is None else x for x in cal["v_ref_px"]], float)
    frames = G.stripe_frames_profiles(ds, args.method)
    if not frames:
        raise UsageError(f"{args.dataset}: no stripe frames")
    info = G._part_info(ds)
    rows, cloud = [], []
    for f in frames:
        v = f["v"]
        ok = np.isfinite(v)
        if ok.any():
            cloud.append(G.triangulate_bore(f["view"], np.stack([np.nonzero(ok)[0], v[ok]], 1)))
        ref = v_ref if v_ref is not None else np.full_like(v, np.nan)
        for p in G.plateau_depths(v, ref if rel is not None else v, rel, f["view"]):
            td = f.get("truth_depth")
            truth = float(np.nanmedian(td[p.start : p.stop])) if td is not None else float("nan")
            rows.append(
                {
                    "frame": f["frame"]["id"],
                    "z_mm": p.z_mm,
                    "theta_rad": p.theta_rad,
                    "columns": [p.start, p.stop],
                    "arc_mm": p.arc_mm,
                    "n": p.n,
                    "relative_mm": p.relative_mm,
                    "triangulated_mm": p.triangulated_mm,
                    "truth_mm": truth,
                }
            )
    out = Path(args.out) if args.out else Path(args.dataset) / "measure"
    out.mkdir(parents=True, exist_ok=True)
    pts = np.concatenate(cloud) if cloud else np.zeros((0, 3))
    with open(out / "surface.ply", "w") as fh:
        fh.write(
            f"ply\nformat ascii 1.0\ncomment bore frame, mm\nelement vertex {len(pts)}\n"
            "property float x\nproperty float y\nproperty float z\nend_header\n"
        )
        np.savetxt(fh, pts, fmt="%.5f")
    write_json_atomic(
        out / "measure.json",
        {
            "command": " ".join(sys.argv),
            "plateaus": rows,
            "part": info["kind"],
            "n_points": len(pts),
        },
    )

    from rich.console import Console
    from rich.table import Table

    con = Console()
    t = Table(title="plateau depths: relative method vs triangulation (mm)")
    for c in (
        "frame",
        "z mm",
        "arc mm",
        "cols",
        "relative",
        "triangulated",
        "truth",
        "err rel µm",
        "err tri µm",
    ):
        t.add_column(c)
    for r in rows:
        er = 1e3 * (r["relative_mm"] - r["truth_mm"])
        et = 1e3 * (r["triangulated_mm"] - r["truth_mm"])
        t.add_row(
            r["frame"],
            f"{r['z_mm']:.2f}",
            f"{r['arc_mm']:.2f}",
            str(r["n"]),
            f"{r['relative_mm']:.4f}",
            f"{r['triangulated_mm']:.4f}",
            f"{r['truth_mm']:.3f}",
            f"{er:+.1f}",
            f"{et:+.1f}",
        )
    con.print(t)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    tr = np.array([r["truth_mm"] for r in rows], float)
    for key, lab in (("relative_mm", "relative"), ("triangulated_mm", "triangulated")):
        ax[0].plot(tr, 1e3 * (np.array([r[key] for r in rows], float) - tr), "o", ms=3, label=lab)
    ax[0].set(xlabel="true depth (mm)", ylabel="error (µm)", title="depth errors")
    ax[0].legend(fontsize=7)
    z = np.array([r["z_mm"] for r in rows], float)
    ax[1].plot(z, 2 * np.array([r["triangulated_mm"] for r in rows], float), ".", label="2·depth")
    part = info["part"]
    if info["kind"] == "rifled_bore" and part.get("wear"):
        w = part["wear"]
        ax[1].plot(w["z_mm"], w["diameter_growth_mm"], "-", label="CAD wear")
    ax[1].set(xlabel="z (mm)", ylabel="diameter growth (mm)", title="wear curve")
    ax[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "measure.png", dpi=120)
    plt.close(fig)
    con.print(f"wrote {out / 'surface.ply'} ({len(pts)} points), measure.json, measure.png")
    return 0
