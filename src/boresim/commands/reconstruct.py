"""``boresim reconstruct DATASET -o cloud.ply``: a point cloud from fringe frames.

Decodes one board pose's fringe frames, triangulates every valid pixel (camera ray with the
projector ray: midpoint; or with the projector's column plane) and writes a binary PLY
(camera frame, mm). The devices come from ``--calibration RESULT.json`` (``boresim calibrate
projector``). With truth present, the RMS deviation from the true surface points is printed
(the point cloud is the same without it). Nothing heavy is imported at module level.
"""

from __future__ import annotations

import argparse
from typing import Any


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


def _devices(path: str) -> Any:
    """The ``selected`` devices of a projector calibration file, checked (UsageError naming
    the file otherwise)."""
    import json
    from pathlib import Path

    import numpy as np

    from boresim.camera import CameraModel
    from boresim.errors import UsageError
    from boresim.workflows.projector import ProjectorDevices

    try:
        sel = json.loads(Path(path).read_text())["selected"]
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
        raise UsageError(f"{path}: not a projector calibration ({err})") from None
    if T_cp.shape != (4, 4):
        raise UsageError(f"{path}: selected.T_cam_proj must be a 4x4 matrix")
    for name, arrays in (
        ("camera", (cam.K, cam.dist)),
        ("projector", (prj.K, prj.dist)),
        ("T_cam_proj", (T_cp,)),
    ):
        if not all(np.all(np.isfinite(a)) for a in arrays):
            raise UsageError(f"{path}: selected.{name} is not finite")
    return ProjectorDevices(cam, prj, T_cp)


def _print_score(rep: Any, dataset: str, output: str) -> None:
    """The cloud against the truth, when the dataset has truth (UsageError when its truth
    cannot be read: the cloud is written all the same)."""
    from boresim.evaluate.truth import has_truth

    if not has_truth(dataset):
        return
    from boresim.dataset import DatasetError
    from boresim.errors import UsageError
    from boresim.evaluate.projector import score_cloud
    from boresim.evaluate.truth import open_truth

    try:
        sc = score_cloud(rep.cloud, open_truth(dataset), rep.frame_ids)
    except (DatasetError, OSError, EOFError, KeyError, ValueError) as err:
        raise UsageError(f"{output} written, not scored: {err}") from None
    print(
        f"vs truth: point error RMS {sc.point_rms_um:.1f} µm, distance to the true "
        f"plane RMS {sc.plane_rms_um:.1f} µm"
    )


def run(args: argparse.Namespace) -> int:
    from boresim.commands import check_camera_fits
    from boresim.dataset import DatasetError, open_dataset
    from boresim.errors import StageFailure, UsageError
    from boresim.workflows import projector as wf

    try:
        ds = open_dataset(args.dataset, validate=True)  # every file checked before any work
    except DatasetError as err:
        raise UsageError(str(err)) from None
    devices = _devices(args.calibration)
    check_camera_fits(devices.camera, args.calibration, [ds])
    options = wf.ReconstructOptions(
        args.dataset, args.output, devices, args.pose, args.phase, args.mode, args.method
    )
    try:
        rep = wf.run_reconstruct(options)
    except wf.ProjectorInputError as err:
        raise UsageError(str(err)) from None
    if isinstance(rep, wf.ReconstructFailure):
        raise StageFailure(rep.reason)
    n, source = len(rep.cloud), f"calibration {args.calibration}"
    print(f"{args.output}: {n} points of pose {rep.pose} ({args.mode}, devices from {source})")
    _print_score(rep, args.dataset, args.output)
    return 0
