"""``boresim calibrate laser DATASET``: the depth–displacement relation of a mirror probe
from stripe frames of the calibration cylinder (seed 1 §4.3), with a stripe-accuracy report.

Frames whose stripe lies on the smooth bore give the reference stripe ``v_ref(u)``; frames
on the stepped grooves give the relation. Writes ``laser_calibration.json`` and PNG plots.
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
    from typing import Any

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
    sections = info["part"].get("sections", [])

    def section_at(z: float) -> dict[str, Any] | None:
        for s in sections:
            if s["start_mm"] - 2 <= z <= s["start_mm"] + s["length_mm"] + 2:
                return s
        return None

    smooth = [f for f in frames if np.isfinite(f["z_mm"]) and section_at(f["z_mm"]) is None]
    stepped = [f for f in frames if (s := section_at(f["z_mm"])) and s.get("kind") == "stepped"]
    if not smooth:
        raise StageFailure("no frame on the smooth bore for the reference stripe")
    v_ref = np.nanmedian(np.array([f["v"] for f in smooth]), axis=0)
    if not stepped:
        raise StageFailure("no frame on a stepped groove section")
    sec = section_at(stepped[0]["z_mm"]) or {}
    profiles = [f["v"] - v_ref for f in stepped]
    ud = args.u_degree if args.u_degree is not None else (2 if len(stepped) >= 3 else 0)
    rel = G.calibrate_depth_relation(
        profiles, float(sec.get("step_depth_mm", 1.0)), int(sec.get("n_steps", 4)), u_degree=ud
    )
    if not isinstance(rel, G.DepthRelation):
        raise StageFailure(rel.reason)
    out = Path(args.out) if args.out else Path(args.dataset) / "laser"
    out.mkdir(parents=True, exist_ok=True)
    payload = {
        "command": " ".join(sys.argv),
        "dataset": str(args.dataset),
        "method": args.method,
        "relation": rel.to_dict(),
        "v_ref_px": [None if not np.isfinite(x) else float(x) for x in v_ref],
        "reference_frames": [f["frame"]["id"] for f in smooth],
        "calibration_frames": [f["frame"]["id"] for f in stepped],
    }
    write_json_atomic(out / "laser_calibration.json", payload)

    from rich.console import Console
    from rich.table import Table

    con = Console()
    t = Table(title=f"stripe centres vs analytic truth ({args.method}, per column)")
    for c in ("frame", "points", "bias px", "std px", "max |e| px"):
        t.add_column(c)
    errs = []
    for f in frames:
        if "truth_v" not in f:
            continue
        e = f["v"] - f["truth_v"]
        e = e[np.isfinite(e)]
        if e.size:
            errs.append(e)
            t.add_row(
                f["frame"]["id"],
                str(e.size),
                f"{e.mean():+.4f}",
                f"{e.std():.4f}",
                f"{np.abs(e).max():.3f}",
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
    con.print(t2)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    for f in stepped[:3]:
        ax[0].plot(f["v"] - v_ref, lw=0.8, label=f["frame"]["id"])
    ax[0].set(xlabel="column u (px)", ylabel="displacement v − v_ref (px)", title="stripe profiles")
    ax[0].legend(fontsize=7)
    x = np.linspace(np.nanmin(rel.displacements_px), np.nanmax(rel.displacements_px), 200)
    ax[1].plot(rel.displacements_px[::20], rel.depths_mm[::20], ".", ms=2, label="plateau columns")
    ax[1].plot(x, rel.depth(x), "-", label="fit (u = centre)")
    ax[1].set(xlabel="displacement (px)", ylabel="depth (mm)", title="depth–displacement")
    ax[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "stripe_profile.png", dpi=120)
    plt.close(fig)
    con.print(f"wrote {out / 'laser_calibration.json'} and {out / 'stripe_profile.png'}")
    return 0
