"""``boresim calibrate laser DATASET``: the depth–displacement relation of a mirror probe
from stripe frames of the calibration cylinder (seed 1 §4.3), with a stripe-accuracy report.

Frames whose stripe lies on the smooth bore give the reference stripe ``v_ref(u)``; frames
on the stepped grooves give the relation (:func:`boresim.calib.groove.calibrate_laser_dataset`).
Writes ``laser_calibration.json`` and ``stripe_profile.png``.
"""

from __future__ import annotations

import argparse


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
    info = G._part_info(ds)
    if info["kind"] != "calibration_cylinder":
        raise UsageError("calibrate laser needs a calibration-cylinder dataset")
    frames = G.stripe_frames_profiles(ds, args.method)
    if not frames:
        raise UsageError(f"{args.dataset}: no stripe frames")
    cal, smooth, stepped = G.calibrate_laser_dataset(frames, info["part"], u_degree=args.u_degree)
    if not isinstance(cal, G.LaserCalibration):
        raise StageFailure(cal.reason)
    rel, v_ref = cal.relation, cal.v_ref_px
    out = Path(args.out) if args.out else Path(args.dataset) / "laser"
    out.mkdir(parents=True, exist_ok=True)
    payload = {
        "command": " ".join(sys.argv),
        "dataset": str(args.dataset),
        "method": args.method,
        **cal.to_dict(),
    }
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
