"""The dataset-level chains of ``boresim calibrate projector`` and ``boresim reconstruct``
(docs/calibration.md): reading a dataset's fringe frames by board pose, decoding them,
calibrating camera, projector and stereo, building the result; decoding one pose and
triangulating it into a point cloud (written as PLY). Scoring against the truth is
:mod:`boresim.evaluate.projector`.

Each command calls one function here with typed options and gets a typed report back:
:func:`run_calibrate_projector` (:class:`CalibrateProjectorOptions` →
:class:`CalibrateProjectorReport`) and :func:`run_reconstruct` (:class:`ReconstructOptions`
→ :class:`ReconstructReport`, or a falsy :class:`ReconstructFailure`). Bad input found on
the way raises :class:`ProjectorInputError` (the command's usage error).
"""

from __future__ import annotations

import logging
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from boresim.calib.camera.io import load_observations
from boresim.calib.camera.model import CalibrationFlags
from boresim.calib.failure import Failure
from boresim.calib.fringe import (
    Correspondence,
    FrameStack,
    FringeFailure,
    PatternSpec,
    decode_correspondence,
    flag_counts,
)
from boresim.calib.projector import (
    TRANSFER_METHODS,
    PointCloud,
    ProjectorCalibration,
    StereoResult,
    calibrate_projector,
    magnification,
    reconstruct,
    write_ply,
)
from boresim.camera import CameraModel
from boresim.dataset import open_dataset
from boresim.provenance import result_header

Array = NDArray[np.float64]
log = logging.getLogger(__name__)


class ProjectorInputError(Exception):
    """Bad input found by a workflow (a missing pose, no fringe frames): the command reports
    it in one line as a usage error."""


# --------------------------------------------------------------------------- reading


@dataclass
class FringePose:
    """The fringe frames of one board pose of a dataset, grouped for decoding.

    Attributes
    ----------
    pose_index : the board pose (frame ids ``fringe-PPPP-…``).
    stacks : one :class:`~boresim.calib.fringe.FrameStack` per (pattern set, axis).
    white, black : (H, W) DN of the full-on / full-off frames, or None.
    frame_ids : the frames, in the order read.
    """

    pose_index: int
    stacks: list[FrameStack]
    white: Array | None
    black: Array | None
    frame_ids: list[str]


def load_fringe_poses(root: str | Path) -> dict[int, FringePose]:
    """Group a dataset's ``kind = "fringe"`` frames by board pose and pattern set.

    Frame ids ``fringe-PPPP-SS-KIND-AXIS-KK`` (``boresim.render.fringe``) give the pose and
    set; each frame's ``pattern`` entry gives kind, axis, shift index, period and bit count.
    """
    ds = open_dataset(root)
    groups: dict[int, dict[tuple[int, str, str], list[tuple[int, dict[str, Any]]]]] = {}
    meta: dict[int, dict[str, Any]] = {}
    for f in ds.of_kind("fringe"):
        m = re.match(r"fringe-(\d+)-(\d+)-", str(f["id"]))
        pat = f.get("pattern", {})
        if m is None or not pat:
            log.warning("frame %s: not a fringe frame id/pattern this reader knows", f["id"])
            continue
        pose, sset = int(m.group(1)), int(m.group(2))
        key = (sset, str(pat.get("kind")), str(pat.get("axis") or "-"))
        groups.setdefault(pose, {}).setdefault(key, []).append((int(pat.get("shift_index", 0)), f))
        meta.setdefault(pose, f)
    out: dict[int, FringePose] = {}
    for pose, sets in sorted(groups.items()):
        stacks: list[FrameStack] = []
        white = black = None
        ids: list[str] = []
        for (_, kind, axis), frames in sorted(sets.items()):
            frames.sort(key=lambda t: t[0])
            imgs = np.stack([ds.image(f).astype(np.float64) for _, f in frames])
            ids += [str(f["id"]) for _, f in frames]
            p0 = frames[0][1]["pattern"]
            if kind == "white":
                white = imgs[0]
            elif kind == "black":
                black = imgs[0]
            elif kind in ("trapezoidal", "sinusoidal", "gray"):
                spec = PatternSpec(
                    kind,  # type: ignore[arg-type]
                    "x" if axis == "x" else "y",
                    float(p0.get("period_px") or 32.0),
                    int(p0.get("count") or len(frames)),
                    int(p0.get("n_bits") or p0.get("count") or len(frames)),
                )
                if len(frames) != spec.count:
                    log.warning(
                        "pose %d: %s/%s has %d of %d frames; skipped",
                        pose,
                        kind,
                        axis,
                        len(frames),
                        spec.count,
                    )
                    continue
                stacks.append(FrameStack(spec, imgs))
        out[pose] = FringePose(pose, stacks, white, black, ids)
    return out


def saturation_level_dn(camera_json: Mapping[str, Any]) -> float | None:
    """The DN at which the sensor clips: min(ADC full scale, full well × gain + black)."""
    bits = camera_json.get("bit_depth")
    nm = camera_json.get("noise_model") or {}
    levels = []
    if bits:
        levels.append(float(2 ** int(bits) - 1))
    fw, g = nm.get("full_well_e"), nm.get("gain_dn_per_e")
    if fw and g:
        levels.append(float(fw) * float(g) + float(nm.get("black_level_dn") or 0.0))
    return min(levels) if levels else None


def decode_dataset(
    root: str | Path, *, phase: str = "trapezoidal", **kwargs: Any
) -> tuple[dict[int, Correspondence | FringeFailure], dict[int, FringePose]]:
    """Decode the correspondence of every board pose of a dataset."""
    ds = open_dataset(root)
    poses = load_fringe_poses(root)
    size = None
    pj = ds.rig_section("projector")
    if "resolution" in pj:
        size = (int(pj["resolution"][0]), int(pj["resolution"][1]))
    if size is None:
        raise ValueError(f"{root}: rig.json does not give the projector's resolution")
    sat = saturation_level_dn(ds.rig_camera)
    out: dict[int, Correspondence | FringeFailure] = {}
    for i, fp in poses.items():
        out[i] = decode_correspondence(
            fp.stacks,
            size,
            phase_kind=phase,
            white=fp.white,
            black=fp.black,
            saturation_dn=sat,
            **kwargs,
        )
    return out, poses


@dataclass
class DatasetCalibration:
    """``boresim calibrate projector`` on one dataset: results per transfer method."""

    results: dict[str, ProjectorCalibration]
    decode_failures: dict[int, str]
    flag_counts: dict[int, dict[str, int]]
    magnification: float
    corrs: dict[str, Correspondence] = field(default_factory=dict, repr=False)
    info: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        best = self.results.get("homography") or next(iter(self.results.values()), None)
        sel: dict[str, Any] = {}
        if best is not None:
            st = best.stereo_joint if best.stereo_joint else best.stereo
            if isinstance(st, StereoResult):
                sel = {
                    "transfer": best.transfer,
                    "stereo": st.method,
                    **{
                        k: v
                        for k, v in st.to_dict().items()
                        if k in ("camera", "projector", "T_cam_proj")
                    },
                }
        return {
            "selected": sel,
            "results": {k: v.to_dict() for k, v in self.results.items()},
            "decode_failures": {str(k): v for k, v in self.decode_failures.items()},
            "flag_counts": {str(k): v for k, v in self.flag_counts.items()},
            "magnification_dmd_per_camera_px": self.magnification,
            "info": self.info,
        }


def calibrate_projector_dataset(
    root: str | Path,
    *,
    transfers: Sequence[str] = TRANSFER_METHODS,
    phase: str = "trapezoidal",
    flags: CalibrationFlags | None = None,
    timeout_s: float | None = None,
) -> DatasetCalibration:
    """Camera, projector and stereo calibration from a dataset's checkerboard + fringe frames.

    Checkerboard frame ``checkerboard-PPPP`` and fringe frames ``fringe-PPPP-…`` of the same
    pose index PPPP are paired. Corners are detected
    (``boresim.calib.camera.io.load_observations``).
    """
    loaded = load_observations(root, timeout_s=timeout_s)
    corrs_by_pose, _ = decode_dataset(root, phase=phase)
    corrs: dict[str, Correspondence] = {}
    failures: dict[int, str] = {}
    counts: dict[int, dict[str, int]] = {}
    for vid in loaded.observations.view_ids:
        m = re.match(r"checkerboard-(\d+)$", vid)
        if m is None:
            continue
        i = int(m.group(1))
        c = corrs_by_pose.get(i)
        if isinstance(c, Correspondence):
            corrs[vid] = c
    for i, c in corrs_by_pose.items():
        if not isinstance(c, Correspondence):
            failures[i] = c.reason
            continue
        counts[i] = flag_counts(c.flags)
    results = {}
    for tm in transfers:
        results[tm] = calibrate_projector(loaded.observations, corrs, tm, flags=flags)
    mags = [magnification(c) for c in corrs.values()]
    return DatasetCalibration(
        results,
        failures,
        counts,
        float(np.nanmedian(mags)) if np.isfinite(mags).any() else float("nan"),
        corrs,
        {"dataset": Path(root).name, "phase": phase, "views_paired": len(corrs)},
    )


# --------------------------------------------------------------------------- calibrate projector


@dataclass(frozen=True)
class CalibrateProjectorOptions:
    """What ``boresim calibrate projector`` was asked to do.

    Attributes
    ----------
    dataset : the dataset folder (checkerboard and fringe frames).
    transfer : "homography", "bilinear" or "both" (side by side).
    phase : phase patterns giving the fine coordinate ("trapezoidal" | "sinusoidal").
    timeout_s : per-image guard of the corner detector, None for no guard.
    """

    dataset: str
    transfer: str = "both"
    phase: str = "trapezoidal"
    timeout_s: float | None = None

    @property
    def transfers(self) -> tuple[str, ...]:
        """The corner-transfer methods to run."""
        return TRANSFER_METHODS if self.transfer == "both" else (self.transfer,)


@dataclass
class CalibrateProjectorReport:
    """What :func:`run_calibrate_projector` produced.

    Attributes
    ----------
    calibration : the results per transfer method (:class:`DatasetCalibration`).
    payload : the result file's content (provenance header, input name, results).
    """

    calibration: DatasetCalibration
    payload: dict[str, Any]

    @property
    def ok(self) -> bool:
        """At least one transfer method gave a projector calibration and its stereo pose."""
        return any(bool(r) for r in self.calibration.results.values())

    @property
    def failure_reasons(self) -> str:
        """Why each transfer method failed, in one line."""
        return "; ".join(
            f"{k}: {getattr(r.projector, 'reason', '') or getattr(r.stereo, 'reason', '')}"
            for k, r in self.calibration.results.items()
        )


def run_calibrate_projector(options: CalibrateProjectorOptions) -> CalibrateProjectorReport:
    """Check every file of the dataset, then calibrate (:func:`calibrate_projector_dataset`)
    and build the result payload. Raises ``DatasetError``, ``InputError`` or ``ValueError``
    on bad input (before any result exists)."""
    open_dataset(options.dataset, validate=True)  # every file checked before any work
    rep = calibrate_projector_dataset(
        options.dataset,
        transfers=options.transfers,
        phase=options.phase,
        timeout_s=options.timeout_s,
    )
    payload = {
        **result_header("projector_calibration"),
        "input": Path(options.dataset).name,
        **rep.to_dict(),
    }
    return CalibrateProjectorReport(rep, payload)


# --------------------------------------------------------------------------- reconstruct


@dataclass(frozen=True)
class ProjectorDevices:
    """The calibrated devices a reconstruction uses (the ``selected`` block of a projector
    calibration result): camera, projector and ``T_cam_proj`` (4, 4), mm."""

    camera: CameraModel
    projector: CameraModel
    T_cam_proj: Array


@dataclass(frozen=True)
class ReconstructOptions:
    """What ``boresim reconstruct`` was asked to do.

    Attributes
    ----------
    dataset : the dataset folder with fringe frames. output : the PLY file to write.
    devices : the calibrated devices. pose : board pose index (None: the first decoded).
    phase : "trapezoidal" | "sinusoidal". mode : "uv" | "u" | "v" (see
    :func:`boresim.calib.projector.reconstruct`). method : "midpoint" | "linear".
    """

    dataset: str
    output: str
    devices: ProjectorDevices
    pose: int | None = None
    phase: str = "trapezoidal"
    mode: str = "uv"
    method: str = "midpoint"


@dataclass
class ReconstructReport:
    """A written point cloud.

    Attributes
    ----------
    pose : the board pose reconstructed. cloud : its points. output : the PLY written.
    frame_ids : the pose's fringe frames (where its truth is).
    """

    pose: int
    cloud: PointCloud
    output: str
    frame_ids: list[str] = field(default_factory=list)

    def __bool__(self) -> bool:
        return True


class ReconstructFailure(Failure):
    """A reconstruction that ran and gave nothing (falsy; ``reason`` names the pose)."""


def run_reconstruct(options: ReconstructOptions) -> ReconstructReport | ReconstructFailure:
    """Decode the dataset's fringe frames, triangulate one pose and write its PLY.

    Raises :class:`ProjectorInputError` for a dataset without fringe frames or a pose it
    does not have; no cloud is written for a failure."""
    corrs, poses = decode_dataset(options.dataset, phase=options.phase)
    if not corrs:
        raise ProjectorInputError(f"{options.dataset}: no fringe frames")
    i = min(corrs) if options.pose is None else options.pose
    if i not in corrs:
        raise ProjectorInputError(f"no fringe frames for pose {i} (poses: {sorted(corrs)})")
    c = corrs[i]
    if not isinstance(c, Correspondence):
        return ReconstructFailure(f"pose {i}: {c.reason}")
    dev = options.devices
    pc = reconstruct(
        c, dev.camera, dev.projector, dev.T_cam_proj, options.mode, method=options.method
    )
    if len(pc) == 0:  # nothing decoded (blank or saturated fringes): no empty cloud written
        return ReconstructFailure(f"pose {i}: no pixel decoded to a projector coordinate; no cloud")
    write_ply(options.output, pc.points, pc.values)
    return ReconstructReport(i, pc, options.output, list(poses[i].frame_ids))
