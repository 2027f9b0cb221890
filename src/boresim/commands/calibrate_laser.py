"""``boresim calibrate laser DATASET``: the light plane from step-target frames (seed 1
§3.3, Eq. 5, Table 2) and the depth–displacement relation of a mirror probe from stripe
frames of the calibration cylinder (seed 1 §4.3), with a stripe-accuracy report.

``light_plane`` frames give the plane (:func:`boresim.calib.lightplane.light_plane_dataset`):
printed with its uncertainty, Table 2, and for synthetic data the errors against the truth.
Frames whose stripe lies on the smooth bore give the reference stripe ``v_ref(u)``; frames
on the stepped grooves give the relation (:func:`boresim.calib.groove.calibrate_laser_dataset`).
Writes ``laser_calibration.json`` (with a ``light_plane`` block) and ``stripe_profile.png``.
"""

from __future__ import annotations

import argparse
from typing import Any


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("dataset", help="dataset folder with stripe frames (boresim render)")
    p.add_argument("-o", "--out", default=None, help="output folder (default DATASET/laser)")
    p.add_argument("--method", default="steger", help="stripe centre method (default steger)")
    p.add_argument("--u-degree", type=int, default=None, help="column dependence (auto)")


def run(args: argparse.Namespace) -> int:
    import sys
    from pathlib import Path

    import numpy as np

    from boresim.calib import groove as G
    from boresim.calib.result import write_json_atomic
    from boresim.cli import StageFailure, UsageError
    from boresim.dataset import DatasetError, open_dataset

    try:
        ds = open_dataset(args.dataset)
    except DatasetError as err:
        raise UsageError(str(err)) from None
    out = Path(args.out) if args.out else Path(args.dataset) / "laser"
    has_lp = any(True for _ in ds.of_kind("light_plane"))
    lp_payload = _light_plane(ds, args.method) if has_lp else None
    info: dict[str, Any] = (
        G.part_info(ds) if any(True for _ in ds.of_kind("stripe")) else {"kind": None}
    )
    if info["kind"] != "calibration_cylinder":
        if lp_payload is None:
            raise UsageError(
                "calibrate laser needs light_plane frames or a calibration-cylinder dataset"
            )
        out.mkdir(parents=True, exist_ok=True)
        write_json_atomic(
            out / "laser_calibration.json",
            {
                "command": " ".join(sys.argv),
                "dataset": str(args.dataset),
                "method": args.method,
                "light_plane": lp_payload,
            },
        )
        from boresim.commands import console

        console().print(f"wrote {out / 'laser_calibration.json'}")
        if not lp_payload.get("ok"):
            raise StageFailure(lp_payload["reason"])
        return 0
    frames = G.stripe_frames_profiles(ds, args.method)
    if not frames:
        raise UsageError(f"{args.dataset}: no stripe frames")
    cal, smooth, stepped = G.calibrate_laser_dataset(frames, info["part"], u_degree=args.u_degree)
    if not isinstance(cal, G.LaserCalibration):
        raise StageFailure(cal.reason)
    rel, v_ref = cal.relation, cal.v_ref_px
    out.mkdir(parents=True, exist_ok=True)
    payload = {
        "command": " ".join(sys.argv),
        "dataset": str(args.dataset),
        "method": args.method,
        **cal.to_dict(),
    }
    if lp_payload is not None:
        payload["light_plane"] = lp_payload
    write_json_atomic(out / "laser_calibration.json", payload)

    from rich.table import Table

    from boresim.commands import console

    con = console()
    noise = ds.camera.get("noise_model", {})
    t = Table(title=f"stripe centres vs analytic truth ({args.method}, per column)")
    for c in ("frame", "points", "bias px", "std px", "max |e| px", "CRLB σ_v px"):
        t.add_column(c)
    for f in frames:
        if "truth_v" not in f:
            continue
        e = f["v"] - f["truth_v"]
        ok = np.isfinite(e)
        if ok.any():
            crlb = G.stripe_sigma_px(f["result"], noise, np.nonzero(ok)[0]) if f["result"] else 0
            e = e[ok]
            t.add_row(
                f["frame"]["id"],
                str(e.size),
                f"{e.mean():+.4f}",
                f"{e.std():.4f}",
                f"{np.abs(e).max():.3f}",
                f"{crlb:.4f}",
            )
    con.print(t)
    t2 = Table(title="depth–displacement relation (seed 1 §4.3)")
    t2.add_column("item")
    t2.add_column("value")
    t2.add_row("reference frames", str(len(smooth)))
    t2.add_row("step frames", str(len(stepped)))
    t2.add_row("levels (mm)", ", ".join(f"{x:g}" for x in rel.to_dict()["levels_mm"]))
    t2.add_row("coefficients a_k (u⁰)", ", ".join(f"{a:.4g}" for a in rel.coeffs[:, 0]))
    t2.add_row("fit residual (µm)", f"{1e3 * rel.residual_mm:.2f}")
    for note in rel.notes:
        t2.add_row("note", note)
    con.print(t2)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    for f in stepped[:4]:
        ax[0].plot(f["v"] - v_ref, lw=0.8, label=f["frame"]["id"])
    ax[0].set(xlabel="column u (px)", ylabel="displacement v − v_ref (px)", title="stripe profiles")
    ax[0].legend(fontsize=7)
    x = np.linspace(np.nanmin(rel.displacements_px), np.nanmax(rel.displacements_px), 200)
    ax[1].plot(rel.displacements_px[::5], rel.depths_mm[::5], ".", ms=2, label="plateau columns")
    ax[1].plot(x, rel.depth(x), "-", label="fit (u = centre)")
    ax[1].set(xlabel="displacement (px)", ylabel="depth (mm)", title="depth–displacement")
    ax[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "stripe_profile.png", dpi=120)
    plt.close(fig)
    con.print(f"wrote {out / 'laser_calibration.json'} and {out / 'stripe_profile.png'}")
    return 0


def _light_plane(ds: object, method: str) -> dict[str, object]:
    """Calibrate the light plane of the ``light_plane`` frames, print it and Table 2, and
    return the JSON block (``ok`` False with ``reason`` on failure)."""
    from rich.table import Table

    from boresim.calib import lightplane as LP
    from boresim.commands import console

    con = console()
    r = LP.light_plane_dataset(ds, method)
    res = r["result"]
    if not isinstance(res, LP.LightPlaneResult):
        con.print(f"[red]light plane failed:[/red] {res.reason}")
        return {"ok": False, "reason": res.reason, "views": r["views"]}
    payload: dict[str, object] = {**res.to_dict(), "views": r["views"], "table2": r["table2"]}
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
    if "truth" in r:
        tr = r["truth"]
        payload["truth"] = tr
        t.add_row(
            "angle error (truth)",
            f"{tr['angle_error_mrad']:.3f} mrad ({tr['angle_bound_ratio']:.2f} × bound)",
        )
        t.add_row(
            "offset error (truth)",
            f"{tr['offset_error_um']:+.1f} µm ({tr['offset_bound_ratio']:.2f} × bound)",
        )
        t.add_row("dot centres vs truth (RMS per axis)", f"{r['dot_rms_px']:.3f} px")
    for note in res.notes:
        t.add_row("note", note)
    con.print(t)
    dist = r["table2"]["distances"]
    if dist:
        t2 = Table(title=f"seed 1 Table 2 (views {', '.join(r['table2']['check_views'])})")
        for c in (
            "pair",
            "standard mm",
            "measured mm",
            "error µm",
            "σ pred µm",
            "paper mm",
            "paper error µm",
        ):
            t2.add_column(c)
        for k, v in dist.items():
            t2.add_row(
                k,
                f"{v['standard_mm']:.3f}",
                f"{v['measured_mm']:.4f}",
                f"{1e3 * v['error_mm']:+.1f}",
                f"{1e3 * v.get('std_mm', float('nan')):.1f}",
                f"{v['paper_mm']:.3f}",
                f"{1e3 * v['paper_error_mm']:+.0f}",
            )
        con.print(t2)
    else:
        con.print("Table 2: no view has the stripe along a row (pose a row in the plane)")
    return payload
