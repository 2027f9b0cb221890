"""``boresim reconstruct DATASET -o cloud.ply``: a point cloud from fringe frames.

Decodes one board pose's fringe frames, triangulates every valid pixel (camera ray with the
projector ray: midpoint; or with the projector's column plane) and writes a binary PLY
(camera frame, mm). The devices come from ``--calibration RESULT.json`` (``boresim calibrate
projector``) or, for a synthetic dataset, from its truth. With truth present, the RMS
deviation from the true surface points is printed. Nothing heavy is imported at module level.
"""

from __future__ import annotations

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("dataset", help="dataset folder with fringe frames")
    p.add_argument("-o", "--output", required=True, help="cloud.ply (binary, camera frame, mm)")
    p.add_argument(
        "--calibration",
        help="RESULT.json of 'boresim calibrate projector' "
        "(default: the dataset's true camera and projector)",
    )
    p.add_argument(
        "--pose",
        type=int,
        default=None,
        help="board pose index to reconstruct (default: the first)",
    )
    p.add_argument("--phase", choices=("trapezoidal", "sinusoidal"), default="trapezoidal")
    p.add_argument(
        "--mode",
        choices=("uv", "u", "v"),
        default="uv",
        help="uv: two-ray triangulation; u / v: camera ray ∩ column / row plane",
    )
    p.add_argument("--method", choices=("midpoint", "linear"), default="midpoint")


def run(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    import numpy as np

    from boresim.calib import fringe as fr
    from boresim.calib import projector as pj
    from boresim.camera import CameraModel
    from boresim.cli import StageFailure, UsageError
    from boresim.dataset import DatasetError, open_dataset

    try:
        ds = open_dataset(args.dataset)
    except DatasetError as err:
        raise UsageError(str(err)) from None
    if args.calibration:
        try:
            sel = json.loads(Path(args.calibration).read_text())["selected"]
            cam = CameraModel(
                tuple(sel["camera"]["image_size"]),
                np.asarray(sel["camera"]["K"]),
                np.asarray(sel["camera"]["dist"]),
            )
            prj = CameraModel(
                tuple(sel["projector"]["image_size"]),
                np.asarray(sel["projector"]["K"]),
                np.asarray(sel["projector"]["dist"]),
            )
            T_cp = np.asarray(sel["T_cam_proj"], dtype=np.float64)
        except (OSError, KeyError, TypeError, ValueError) as err:
            raise UsageError(f"{args.calibration}: not a projector calibration ({err})") from None
        source = f"calibration {args.calibration}"
    else:
        p_true, T_true = pj.true_projector(args.dataset)
        if p_true is None or T_true is None:
            raise UsageError("the dataset has no projector truth: give --calibration")
        cam, prj, T_cp = ds.camera_model(), p_true, T_true
        source = "the dataset's true camera and projector"
    corrs, poses = pj.decode_dataset(args.dataset, phase=args.phase)
    if not corrs:
        raise UsageError(f"{args.dataset}: no fringe frames")
    i = min(corrs) if args.pose is None else args.pose
    if i not in corrs:
        raise UsageError(f"no fringe frames for pose {i} (poses: {sorted(corrs)})")
    c = corrs[i]
    if not isinstance(c, fr.Correspondence):
        raise StageFailure(f"pose {i}: {c.reason}")
    pc = pj.reconstruct(c, cam, prj, T_cp, args.mode, method=args.method)
    pj.write_ply(args.output, pc.points, pc.values)
    print(f"{args.output}: {len(pc)} points of pose {i} ({args.mode}, devices from {source})")
    t = poses[i].truth
    if "position_cam_mm" in t:
        P = np.asarray(t["position_cam_mm"])[
            pc.pixels[:, 1].astype(int), pc.pixels[:, 0].astype(int)
        ]
        ok = np.all(np.isfinite(P), axis=1)
        d = np.linalg.norm(pc.points[ok] - P[ok], axis=1)
        T_ct = poses[i].T_cam_target
        msg = f"vs truth: point error RMS {1000 * np.sqrt(np.mean(d * d)):.1f} µm"
        if T_ct is not None:
            plane = fr.Plane.from_pose(T_ct)
            dz = plane.distance(pc.points)
            msg += f", distance to the true plane RMS {1000 * np.sqrt(np.mean(dz * dz)):.1f} µm"
        print(msg)
    return 0
