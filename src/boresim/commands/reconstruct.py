"""``boresim reconstruct DATASET -o cloud.ply``: a point cloud from fringe frames.

Decodes one board pose's fringe frames, triangulates every valid pixel (camera ray with the
projector ray: midpoint; or with the projector's column plane) and writes a binary PLY
(camera frame, mm). The devices come from ``--calibration RESULT.json`` (``boresim calibrate
projector``). With truth present, the RMS deviation from the true surface points is printed
(the point cloud is the same without it). Nothing heavy is imported at module level.
"""

from __future__ import annotations

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("dataset", help="dataset folder with fringe frames")
    p.add_argument("-o", "--output", required=True, help="cloud.ply (binary, camera frame, mm)")
    p.add_argument(
        "--calibration", required=True, help="RESULT.json of 'boresim calibrate projector'"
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
    from boresim.dataset import DatasetError, open_dataset
    from boresim.errors import StageFailure, UsageError

    try:
        ds = open_dataset(args.dataset, validate=True)  # every file checked before any work
    except DatasetError as err:
        raise UsageError(str(err)) from None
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
    if T_cp.shape != (4, 4):
        raise UsageError(f"{args.calibration}: selected.T_cam_proj must be a 4x4 matrix")
    for name, arrays in (
        ("camera", (cam.K, cam.dist)),
        ("projector", (prj.K, prj.dist)),
        ("T_cam_proj", (T_cp,)),
    ):
        if not all(np.all(np.isfinite(a)) for a in arrays):
            raise UsageError(f"{args.calibration}: selected.{name} is not finite")
    from boresim.commands import check_camera_fits

    check_camera_fits(cam, args.calibration, [ds])
    source = f"calibration {args.calibration}"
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
    if len(pc) == 0:  # nothing decoded (blank or saturated fringes): no empty cloud written
        raise StageFailure(f"pose {i}: no pixel decoded to a projector coordinate; no cloud")
    pj.write_ply(args.output, pc.points, pc.values)
    print(f"{args.output}: {len(pc)} points of pose {i} ({args.mode}, devices from {source})")
    from boresim.evaluate.truth import has_truth

    if has_truth(args.dataset):
        from boresim.evaluate.projector import score_cloud
        from boresim.evaluate.truth import open_truth

        try:
            sc = score_cloud(pc, open_truth(args.dataset), poses[i].frame_ids)
        except (DatasetError, OSError, EOFError, KeyError, ValueError) as err:
            raise UsageError(f"{args.output} written, not scored: {err}") from None
        print(
            f"vs truth: point error RMS {sc['point_rms_um']:.1f} µm, distance to the true "
            f"plane RMS {sc['plane_rms_um']:.1f} µm"
        )
    return 0
