"""Calibration results and failures, and their exports (JSON, OpenCV FileStorage YAML).

A result carries what produced it (observations, flags, method options, seed), so it can be
re-run and audited (mrcal style). A calibration that cannot be done returns a
:class:`CalibrationFailure`: falsy, with a ``reason``; sweeps count these instead of
catching exceptions.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from boresim.calib.camera.model import INTRINSIC_NAMES, CalibrationFlags
from boresim.calib.camera.observations import Observations
from boresim.calib.failure import Failure
from boresim.camera import CameraModel

Array = NDArray[np.float64]


@dataclass
class CalibrationResult:
    """A calibrated camera with its uncertainty and provenance.

    Attributes
    ----------
    method : "zhang" | "tsai" | "opencv".
    camera : the calibrated :class:`~boresim.camera.CameraModel`.
    T_cam_target : list of (4, 4) — estimated pose of the target in each view (mm).
    std : (10,) — standard deviation of each intrinsic of :data:`INTRINSIC_NAMES`
        (px for fx fy cx cy skew, dimensionless for distortion); 0 for fixed ones.
    covariance : (10, 10) — σ̂²(JᵀJ)⁻¹ of the intrinsics (zero rows for fixed ones).
    pose_std : (V, 6) — std of (rx ry rz [rad], tx ty tz [mm]) per view.
    rms_px : reprojection RMS over all points, sqrt(mean |r|²) (OpenCV convention).
    rms_per_view_px : (V,) the same per view.
    sigma_px : σ̂ per axis, sqrt(Σr²/dof). dof : 2N − number of free parameters.
    free : (10,) bool — which intrinsics were estimated.
    observations, flags : what was calibrated, with which options.
    options : method options (principal point given to Tsai, seed, ...).
    notes : warnings a reader must see (model bias, dropped views, ...).
    """

    method: str
    camera: CameraModel
    T_cam_target: list[Array]
    std: Array
    covariance: Array
    pose_std: Array
    rms_px: float
    rms_per_view_px: Array
    sigma_px: float
    dof: int
    free: NDArray[np.bool_]
    observations: Observations
    flags: CalibrationFlags
    options: dict[str, Any] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    info: dict[str, Any] = field(default_factory=dict)

    def __bool__(self) -> bool:
        return True

    @property
    def params(self) -> dict[str, float]:
        """The ten intrinsics by name."""
        from boresim.calib.camera.model import intrinsics_vector

        return dict(zip(INTRINSIC_NAMES, intrinsics_vector(self.camera).tolist(), strict=True))

    @property
    def std_by_name(self) -> dict[str, float]:
        return dict(zip(INTRINSIC_NAMES, self.std.tolist(), strict=True))

    def to_dict(self, include_observations: bool = True) -> dict[str, Any]:
        """JSON-able form: camera, std, covariance, poses, RMS, flags, options, notes."""
        d: dict[str, Any] = {
            "ok": True,
            "method": self.method,
            "image_size": list(self.camera.image_size),
            "K": self.camera.K.tolist(),
            "dist": self.camera.dist.tolist(),
            "params": self.params,
            "std": self.std_by_name,
            "free": dict(zip(INTRINSIC_NAMES, self.free.tolist(), strict=True)),
            "covariance": self.covariance.tolist(),
            "covariance_order": list(INTRINSIC_NAMES),
            "rms_px": self.rms_px,
            "rms_per_view_px": dict(
                zip(self.observations.view_ids, self.rms_per_view_px.tolist(), strict=True)
            ),
            "sigma_px": self.sigma_px,
            "dof": self.dof,
            "T_cam_target": dict(
                zip(
                    self.observations.view_ids,
                    [np.asarray(T).tolist() for T in self.T_cam_target],
                    strict=True,
                )
            ),
            "pose_std": self.pose_std.tolist(),
            "flags": self.flags.to_dict(),
            "options": self.options,
            "notes": list(self.notes),
            "info": self.info,
        }
        if include_observations:
            d["observations"] = self.observations.to_dict()
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> CalibrationResult:
        """Read back :meth:`to_dict` (with its observations)."""
        obs = Observations.from_dict(d["observations"])
        ids = obs.view_ids
        return cls(
            method=str(d["method"]),
            camera=CameraModel(
                (int(d["image_size"][0]), int(d["image_size"][1])),
                np.asarray(d["K"], np.float64),
                np.asarray(d["dist"], np.float64),
            ),
            T_cam_target=[np.asarray(d["T_cam_target"][v], np.float64) for v in ids],
            std=np.array([d["std"][n] for n in INTRINSIC_NAMES], np.float64),
            covariance=np.asarray(d["covariance"], np.float64),
            pose_std=np.asarray(d["pose_std"], np.float64),
            rms_px=float(d["rms_px"]),
            rms_per_view_px=np.array([d["rms_per_view_px"][v] for v in ids], np.float64),
            sigma_px=float(d["sigma_px"]),
            dof=int(d["dof"]),
            free=np.array([d["free"][n] for n in INTRINSIC_NAMES], bool),
            observations=obs,
            flags=CalibrationFlags(**d.get("flags", {})),
            options=dict(d.get("options", {})),
            notes=list(d.get("notes", [])),
            info=dict(d.get("info", {})),
        )


class CameraFileError(ValueError):
    """A camera calibration file that cannot be used (the message says why)."""


def read_camera(path: str | os.PathLike[str], method: str | None = None) -> CameraModel:
    """The calibrated camera of a ``boresim calibrate camera`` result file (its ``camera``
    block, or the ``results[method]`` one) or of an OpenCV FileStorage YAML."""
    p = Path(path)
    if p.is_dir():
        raise CameraFileError(f"{p}: is a folder, not a camera calibration file")
    if not p.is_file():
        raise CameraFileError(f"{p}: no such camera calibration file")
    if p.suffix in (".yaml", ".yml", ".xml"):
        import cv2

        try:
            cam = read_opencv_yaml(p)
        except (cv2.error, SystemError, AttributeError, TypeError, ValueError) as err:
            raise CameraFileError(f"{p}: not an OpenCV camera file ({err})") from None
        return _checked_camera(p, cam)
    try:
        d = json.loads(p.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise CameraFileError(f"{p}: not a JSON camera calibration ({err})") from None
    if not isinstance(d, dict):
        raise CameraFileError(f"{p}: a camera calibration file holds a JSON object")
    results: dict[str, Any] = d["results"] if isinstance(d.get("results"), dict) else {}
    block = results.get(method) if method else d.get("camera")
    if not isinstance(block, dict) or not block.get("ok", True) or "K" not in block:
        what = f"results.{method}" if method else "camera"
        raise CameraFileError(f"{p}: no successful calibration in '{what}'")
    try:
        cam = CameraModel(
            (int(block["image_size"][0]), int(block["image_size"][1])),
            np.asarray(block["K"], np.float64),
            np.asarray(block["dist"], np.float64),
        )
    except (KeyError, TypeError, ValueError) as err:
        raise CameraFileError(f"{p}: camera block unreadable ({err})") from None
    return _checked_camera(p, cam)


def _checked_camera(p: Path, cam: CameraModel) -> CameraModel:
    if not (np.all(np.isfinite(cam.K)) and np.all(np.isfinite(cam.dist))):
        raise CameraFileError(f"{p}: the calibrated camera is not finite")
    if not (cam.K[0, 0] > 0 and cam.K[1, 1] > 0 and min(cam.image_size) > 0):
        raise CameraFileError(f"{p}: the calibrated camera needs positive fx, fy and image size")
    return cam


@dataclass(init=False)
class CalibrationFailure(Failure):
    """A calibration that could not be done. Falsy (a :class:`~boresim.calib.failure.Failure`);
    ``reason`` says why in one line. Built as ``CalibrationFailure(method, reason,
    observations, options)``."""

    method: str = ""
    observations: Observations | None = None
    options: dict[str, Any] = field(default_factory=dict)

    def __init__(
        self,
        method: str,
        reason: str,
        observations: Observations | None = None,
        options: dict[str, Any] | None = None,
    ) -> None:
        super().__init__(reason)
        self.method = method
        self.observations = observations
        self.options = {} if options is None else options

    def to_dict(self, include_observations: bool = False) -> dict[str, Any]:
        d: dict[str, Any] = {
            "ok": False,
            "method": self.method,
            "reason": self.reason,
            "options": self.options,
        }
        if include_observations and self.observations is not None:
            d["observations"] = self.observations.to_dict()
        return d


Calibration = CalibrationResult | CalibrationFailure


def write_json_atomic(path: str | os.PathLike[str], payload: Any) -> Path:
    """Write JSON to ``path`` atomically and durably (the dataset's writer: a temporary
    file in the same folder, fsync, rename)."""
    from boresim.dataset import atomic_write_bytes

    path = Path(path)
    atomic_write_bytes(path, (json.dumps(payload, indent=1, allow_nan=True) + "\n").encode())
    return path


def write_opencv_yaml(path: str | os.PathLike[str], result: CalibrationResult) -> Path:
    """Export ``camera_matrix``, ``distortion_coefficients``, ``image_width``/``height``
    (and the RMS) as an OpenCV FileStorage YAML file, written atomically."""
    import cv2

    from boresim.dataset import atomic_write_bytes

    path = Path(path)
    # written in memory (the format from the suffix), then through the one atomic writer
    fs = cv2.FileStorage(
        f"camera{path.suffix or '.yaml'}", cv2.FILE_STORAGE_WRITE | cv2.FILE_STORAGE_MEMORY
    )
    fs.write("image_width", int(result.camera.image_size[0]))
    fs.write("image_height", int(result.camera.image_size[1]))
    fs.write("camera_matrix", np.asarray(result.camera.K, dtype=np.float64))
    fs.write("distortion_coefficients", result.camera.dist.reshape(1, 5).astype(np.float64))
    fs.write("avg_reprojection_error", float(result.rms_px))
    fs.write("calibration_method", result.method)
    atomic_write_bytes(path, fs.releaseAndGetString().encode())
    return path


def read_opencv_yaml(path: str | os.PathLike[str]) -> CameraModel:
    """Read a camera back from :func:`write_opencv_yaml`'s format."""
    import cv2

    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    try:
        K = fs.getNode("camera_matrix").mat()
        dist = fs.getNode("distortion_coefficients").mat().reshape(-1)
        w = int(fs.getNode("image_width").real())
        h = int(fs.getNode("image_height").real())
    finally:
        fs.release()
    d = np.zeros(5)
    d[: min(5, dist.size)] = dist[:5]
    return CameraModel((w, h), np.asarray(K, dtype=np.float64), d)
