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
    info = G.part_info(ds)
    if info["kind"] == "rifled_bore":
        return _run_rifled(args, ds, out)
    cal_path = Path(args.calibration or Path(args.dataset) / "laser" / "laser_calibration.json")
    cal = None
    if cal_path.exists():
        cal = G.LaserCalibration.from_dict(json.loads(cal_path.read_text()))
    m = G.measure_cylinder(ds, cal, args.method)
    if not isinstance(m, G.CylinderMeasurement):
        raise UsageError(f"{args.dataset}: {m.reason}")
    frames, scores, pts, calibrated = m.frames, m.scores, m.points_bore_mm, m.calibration_frames
    G.write_ply(out / "surface.ply", pts)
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


def _run_rifled(args: argparse.Namespace, ds: object, out: object) -> int:
    """Rifled bore: :func:`boresim.calib.bore.measure_rifled_bore`, tables, PLY, plots."""
    import math
    import sys
    from pathlib import Path

    import numpy as np
    from rich.table import Table

    from boresim.calib import bore as B
    from boresim.calib import groove as G
    from boresim.calib.result import write_json_atomic
    from boresim.commands import console

    out = Path(str(out))
    frames = G.stripe_frames_profiles(ds, args.method)
    if not frames:
        print(f"{args.dataset}: no stripe frames", file=sys.stderr)
        return 2
    part = (getattr(ds, "scene", None) or {}).get("part") or {}
    m = B.measure_rifled_bore(
        frames, part, getattr(ds, "camera", {}).get("noise_model", {}), G.part_features(ds)
    )
    if not m:
        print(f"rifled-bore measurement failed: {getattr(m, 'reason', '')}", file=sys.stderr)
        return 1
    assert isinstance(m, B.BoreMeasurement)
    G.write_ply(out / "surface.ply", m.points_bore_mm)
    write_json_atomic(
        out / "measure.json",
        {"command": " ".join(sys.argv), "part": "rifled_bore", **m.to_dict()},
    )
    con = console()
    t = Table(title="rifled bore per station: land / floor radius, depth, diameter vs CAD")
    for c in (
        "station z",
        "z mm",
        "rolls",
        "land r",
        "err µm",
        "floor r",
        "err µm",
        "depth",
        "truth",
        "err µm",
        "tol µm",
        "D mm",
        "wear mm",
        "CAD wear",
        "err µm",
        "tol µm",
        "ok",
    ):
        t.add_column(c)
    cal = float(part.get("caliber_mm", math.nan))
    for s in m.stations:
        ed = 1e3 * (s.depth_mm - s.truth_depth_mm)
        eD = 2e3 * (s.land_radius_mm - s.truth_land_mm)
        ok = abs(ed) <= 1e3 * s.depth_tol_mm and abs(eD) <= 1e3 * s.diameter_tol_mm
        t.add_row(
            f"{s.station_z_mm:.1f}",
            f"{s.z_mm:.2f}",
            str(s.n_frames),
            f"{s.land_radius_mm:.4f}",
            f"{1e3 * (s.land_radius_mm - s.truth_land_mm):+.1f}",
            f"{s.floor_radius_mm:.4f}",
            f"{1e3 * (s.floor_radius_mm - s.truth_floor_mm):+.1f}",
            f"{s.depth_mm:.4f}",
            f"{s.truth_depth_mm:.4f}",
            f"{ed:+.1f}",
            f"{1e3 * s.depth_tol_mm:.1f}",
            f"{2 * s.land_radius_mm:.4f}",
            f"{2 * s.land_radius_mm - cal:.4f}",
            f"{2 * s.truth_land_mm - cal:.4f}",
            f"{eD:+.1f}",
            f"{1e3 * s.diameter_tol_mm:.1f}",
            "✓" if ok else "✗",
        )
    con.print(t)
    d = m.to_dict()
    t2 = Table(title="rifling: twist and widths (arcs on the nominal land radius)")
    for c in ("quantity", "measured", "truth", "error", "tolerance", "n"):
        t2.add_column(c)
    h = d["helix"]
    if "failure" not in h:
        t2.add_row(
            "helix angle (deg)",
            f"{h['helix_angle_deg']:.4f}",
            f"{h['truth_helix_angle_deg']:.4f}",
            f"{h['helix_angle_deg'] - h['truth_helix_angle_deg']:+.4f}",
            f"σ {math.degrees(h['sigma_rate'] * m.truth['R']):.4f}",
            f"{h['n_used']} (+{h['n_rejected']} rejected)",
        )
    w = d["widths"]
    for key, lab in (("groove", "groove width (mm)"), ("land", "land width (mm)")):
        meas, tru = w[f"{key}_median_mm"], w[f"truth_{key}_mm"]
        t2.add_row(
            lab + " median",
            f"{meas:.4f}",
            f"{tru:.4f}" if tru is not None else "—",
            f"{1e3 * (meas - tru):+.1f} µm" if tru is not None else "—",
            f"{1e3 * w['tol_mm']:.1f} µm",
            str(len(w[f"{key}_mm"])),
        )
    con.print(t2)
    t3 = Table(title="defects (features.json) vs candidates")
    for c in ("id", "kind", "z", "θ°", "depth", "covered pts", "found", "dz", "darc", "depth meas"):
        t3.add_column(c)
    for r in m.defects:
        t3.add_row(
            r["id"],
            r["kind"],
            f"{r['z_mm']:.2f}",
            f"{r['azimuth_deg']:.1f}",
            f"{r['depth_mm']:.3f}",
            str(r["covered_points"]),
            "yes" if r["found"] else ("missed" if r["covered_points"] else "not covered"),
            f"{r['dz_mm']:+.3f}" if r["found"] else "",
            f"{r['darc_mm']:+.3f}" if r["found"] else "",
            f"{r['measured_depth_mm']:.3f}" if r["found"] else "",
        )
    con.print(t3)
    fa = [c for c in m.candidates if c.match is None]
    con.print(f"false alarms: {len(fa)}")
    for cand in fa:
        con.print(
            f"  z {cand.z_mm:.2f} θ {math.degrees(cand.theta_rad):.1f}° "
            f"depth {cand.depth_mm:.3f} ({cand.n_points} pts, {', '.join(cand.frames)})"
        )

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
        label="measured (± tol)",
    )
    feats = G.part_features(ds) or {}
    wear = feats.get("wear")
    if wear:
        zc = np.linspace(0, float(feats.get("length_mm", zz.max())), 400)
        ax[0].plot(
            zc, 2 * np.interp(zc, wear["z_mm"], wear["radius_mm"]) - cal, "k-", lw=0.8, label="CAD"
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
        mk = "rx" if cand.match is None else "g+"
        ax[2].plot(math.degrees(cand.theta_rad), cand.z_mm, mk, ms=8)
    for r in m.defects:
        ax[2].plot(
            r["azimuth_deg"] if r["azimuth_deg"] <= 180 else r["azimuth_deg"] - 360,
            r["z_mm"],
            "ko",
            mfc="none",
            ms=10,
        )
        ax[2].annotate(
            r["id"],
            (r["azimuth_deg"] if r["azimuth_deg"] <= 180 else r["azimuth_deg"] - 360, r["z_mm"]),
            fontsize=7,
        )
    ax[2].set(
        xlabel="θ (deg)",
        ylabel="z (mm)",
        title="coverage; defects (o truth, + found, x false alarm)",
    )
    fig.tight_layout()
    fig.savefig(out / "measure.png", dpi=120)
    plt.close(fig)
    con.print(f"wrote {out / 'surface.ply'} ({len(P)} points), measure.json, measure.png")
    return 0
