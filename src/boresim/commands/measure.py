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
    out = Path(args.out) if args.out else Path(args.dataset) / "measure"
    out.mkdir(parents=True, exist_ok=True)
    info = G._part_info(ds)
    if info["kind"] == "rifled_bore":
        raise UsageError(
            "rifled-bore measurement (profile, widths, wear, defects) is not implemented yet"
        )
    cal_path = Path(args.calibration or Path(args.dataset) / "laser" / "laser_calibration.json")
    cal = None
    if cal_path.exists():
        cal = G.LaserCalibration.from_dict(json.loads(cal_path.read_text()))
    frames = G.stripe_frames_profiles(ds, args.method)
    if not frames:
        raise UsageError(f"{args.dataset}: no stripe frames")
    features = G.part_features(ds)
    scores = G.score_plateaus(frames, cal, features, ds.camera.get("noise_model", {}))
    cloud = []
    for f in frames:
        v = f["v"]
        ok = np.isfinite(v)
        if ok.any():
            cloud.append(G.triangulate_bore(f["view"], np.stack([np.nonzero(ok)[0], v[ok]], 1)))
    pts = np.concatenate(cloud) if cloud else np.zeros((0, 3))
    G.write_ply(out / "surface.ply", pts)
    calibrated = set(cal.calibration_frames) if cal is not None else set()
    write_json_atomic(
        out / "measure.json",
        {
            "command": " ".join(sys.argv),
            "calibration": str(cal_path) if cal is not None else None,
            "plateaus": [
                {**s.to_dict(), "calibration_frame": s.frame in calibrated} for s in scores
            ],
            "part": info["kind"],
            "n_points": len(pts),
        },
    )

    from rich.table import Table

    from boresim.commands import console

    con = console()
    t = Table(title="plateau depths: relative method vs triangulation, vs features.json")
    for c in (
        "frame",
        "feature",
        "z mm",
        "cols",
        "truth",
        "relative",
        "triangulated",
        "err rel µm",
        "err tri µm",
        "σ_h µm",
        "tol µm",
        "ok",
    ):
        t.add_column(c)
    for s in scores:
        er, et = 1e3 * s.err_relative_mm, 1e3 * s.err_triangulated_mm
        ok_r = not np.isfinite(er) or abs(er) <= 1e3 * s.tol_mm
        ok_t = abs(et) <= 1e3 * s.tol_mm
        mark = ("" if ok_r else "R✗") + ("" if ok_t else "T✗") or "✓"
        if s.frame in calibrated:
            mark += " (cal)"
        t.add_row(
            s.frame,
            s.feature,
            f"{s.plateau.z_mm:.2f}",
            str(s.plateau.n),
            f"{s.truth_mm:.3f}",
            f"{s.plateau.relative_mm:.4f}",
            f"{s.plateau.triangulated_mm:.4f}",
            f"{er:+.1f}",
            f"{et:+.1f}",
            f"{1e3 * s.sigma_h_mm:.2f}",
            f"{1e3 * s.tol_mm:.1f}",
            mark,
        )
    con.print(t)
    grooves = [s for s in scores if s.feature.startswith("s") and "groove" in s.feature]
    if grooves:
        t2 = Table(title="groove arrays (sections 3, 4): per groove, not used in calibration")
        for c in ("groove", "truth mm", "err rel µm", "err tri µm", "tol µm", "within"):
            t2.add_column(c)
        for s in grooves:
            er, et = 1e3 * s.err_relative_mm, 1e3 * s.err_triangulated_mm
            within = f"{abs(er) <= 1e3 * s.tol_mm}/{abs(et) <= 1e3 * s.tol_mm}"
            t2.add_row(
                s.feature,
                f"{s.truth_mm:.3f}",
                f"{er:+.1f}",
                f"{et:+.1f}",
                f"{1e3 * s.tol_mm:.1f}",
                within,
            )
        con.print(t2)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    tr = np.array([s.truth_mm for s in scores], float)
    tl = np.array([s.tol_mm for s in scores], float)
    for key, lab, dx in (
        ("err_relative_mm", "relative", -0.04),
        ("err_triangulated_mm", "tri", 0.04),
    ):
        e = np.array([getattr(s, key) for s in scores], float)
        ax[0].plot(tr + dx, 1e3 * e, "o", ms=3, label=lab)
    order = np.argsort(tr)
    ax[0].plot(tr[order], 1e3 * tl[order], "k:", lw=0.8, label="± tolerance")
    ax[0].plot(tr[order], -1e3 * tl[order], "k:", lw=0.8)
    ax[0].set(xlabel="true depth (mm)", ylabel="error (µm)", title="depth errors vs features.json")
    ax[0].legend(fontsize=7)
    if frames:
        f = max(
            frames,
            key=lambda f: int(np.isfinite(f["v"]).sum()) * (np.nanmax(f["v"]) - np.nanmin(f["v"])),
        )
        ax[1].plot(f["v"], lw=0.8, label=f"{f['frame']['id']} measured")
        if "truth_v" in f:
            ax[1].plot(f["truth_v"], "--", lw=0.8, label="analytic truth")
        ax[1].invert_yaxis()
        ax[1].set(xlabel="column u (px)", ylabel="stripe v (px)", title="stripe profile")
        ax[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "measure.png", dpi=120)
    plt.close(fig)
    con.print(f"wrote {out / 'surface.ply'} ({len(pts)} points), measure.json, measure.png")
    return 0
