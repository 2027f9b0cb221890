"""A calibrated camera in the formats other tools read, and readers written to their
specifications: mrcal's ``.cameramodel`` and COLMAP's ``cameras.txt`` (the OpenCV YAML is
:func:`boresim.calib.camera.result.write_opencv_yaml`).

- **mrcal** (``LENSMODEL_OPENCV5``: ``fx fy cx cy k1 k2 p1 p2 k3``; a Python-literal dict
  with ``lensmodel``, ``intrinsics``, ``extrinsics`` (``rt_cam_ref``, zero: the camera is the
  reference) and ``imagersize``). mrcal's pixel coordinates are OpenCV's ((0, 0) is the centre
  of the top-left pixel), so the numbers are written as they are.
- **COLMAP** (``OPENCV``: ``fx fy cx cy k1 k2 p1 p2``, or ``FULL_OPENCV`` with k3 …
  k6 when k3 ≠ 0). COLMAP puts the centre of the top-left pixel at (0.5, 0.5): its principal
  point is OpenCV's plus half a pixel.

Neither model has a skew term: a camera with skew is refused rather than written wrong.
"""

from __future__ import annotations

import ast
import os
from pathlib import Path

import numpy as np

from boresim.atomic import atomic_write_bytes
from boresim.camera import CameraModel

#: Largest |skew| (px) written as zero.
SKEW_TOL_PX = 1e-9


class ExportError(ValueError):
    """A camera the format cannot hold, or a file that is not of the format."""


def _no_skew(camera: CameraModel, fmt: str) -> None:
    if abs(camera.skew) > SKEW_TOL_PX:
        raise ExportError(f"{fmt} has no skew term; this camera's skew is {camera.skew:g} px")


def mrcal_cameramodel_text(camera: CameraModel, comment: str = "") -> str:
    """The ``.cameramodel`` text of ``camera`` (LENSMODEL_OPENCV5)."""
    _no_skew(camera, "mrcal's LENSMODEL_OPENCV5")
    d = camera.dist
    intr = [camera.fx, camera.fy, camera.cx, camera.cy, d[0], d[1], d[2], d[3], d[4]]
    head = "".join(f"# {line}\n" for line in comment.splitlines())
    return (
        f"{head}{{\n"
        "    'lensmodel': 'LENSMODEL_OPENCV5',\n"
        f"    'intrinsics': [ {', '.join(repr(float(v)) for v in intr)} ],\n"
        "    'extrinsics': [ 0.0, 0.0, 0.0, 0.0, 0.0, 0.0 ],\n"
        f"    'imagersize': [ {int(camera.image_size[0])}, {int(camera.image_size[1])} ],\n"
        "}\n"
    )


def write_mrcal_cameramodel(
    path: str | os.PathLike[str], camera: CameraModel, comment: str = ""
) -> Path:
    """Write ``camera`` as an mrcal ``.cameramodel`` file (atomically)."""
    p = Path(path)
    atomic_write_bytes(p, mrcal_cameramodel_text(camera, comment).encode())
    return p


def read_mrcal_cameramodel(path: str | os.PathLike[str]) -> CameraModel:
    """A camera from an mrcal ``.cameramodel`` file (LENSMODEL_OPENCV4/5/8 or PINHOLE)."""
    text = "\n".join(line.split("#", 1)[0] for line in Path(path).read_text().splitlines())
    try:
        d = ast.literal_eval(text.strip())
    except (ValueError, SyntaxError) as err:
        raise ExportError(f"{path}: not a .cameramodel ({err})") from None
    if not isinstance(d, dict) or not {"lensmodel", "intrinsics", "imagersize"} <= set(d):
        raise ExportError(f"{path}: a .cameramodel needs lensmodel, intrinsics and imagersize")
    model, intr = str(d["lensmodel"]), [float(v) for v in d["intrinsics"]]
    n_dist = {"LENSMODEL_PINHOLE": 0, "LENSMODEL_OPENCV4": 4, "LENSMODEL_OPENCV5": 5}
    if model not in n_dist or len(intr) != 4 + n_dist[model]:
        raise ExportError(f"{path}: lens model {model} with {len(intr)} intrinsics not read here")
    dist = np.zeros(5)
    dist[: n_dist[model]] = intr[4:]
    w, h = (int(v) for v in d["imagersize"])
    return CameraModel.from_params((w, h), intr[0], intr[1], intr[2], intr[3], dist=dist)


def colmap_cameras_text(camera: CameraModel, camera_id: int = 1) -> str:
    """COLMAP's ``cameras.txt`` holding ``camera`` (OPENCV, or FULL_OPENCV when k3 ≠ 0)."""
    _no_skew(camera, "COLMAP's OPENCV model")
    d = camera.dist
    w, h = (int(v) for v in camera.image_size)
    pp = [camera.fx, camera.fy, camera.cx + 0.5, camera.cy + 0.5, d[0], d[1], d[2], d[3]]
    model = "OPENCV"
    if d[4] != 0.0:
        model, pp = "FULL_OPENCV", [*pp, d[4], 0.0, 0.0, 0.0]
    params = " ".join(repr(float(v)) for v in pp)
    return (
        "# Camera list with one line of data per camera:\n"
        "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
        "# Number of cameras: 1\n"
        f"{camera_id} {model} {w} {h} {params}\n"
    )


def write_colmap_cameras(path: str | os.PathLike[str], camera: CameraModel) -> Path:
    """Write ``camera`` as COLMAP's ``cameras.txt`` (atomically)."""
    p = Path(path)
    atomic_write_bytes(p, colmap_cameras_text(camera).encode())
    return p


def read_colmap_cameras(path: str | os.PathLike[str]) -> dict[int, CameraModel]:
    """The cameras of a COLMAP ``cameras.txt`` (PINHOLE, OPENCV and FULL_OPENCV with
    k4 = k5 = k6 = 0), by camera id, in OpenCV's pixel convention."""
    out: dict[int, CameraModel] = {}
    for k, line in enumerate(Path(path).read_text().splitlines(), 1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        f = line.split()
        try:
            cid, model, w, h = int(f[0]), f[1], int(f[2]), int(f[3])
            p = [float(v) for v in f[4:]]
        except (IndexError, ValueError):
            raise ExportError(f"{path}:{k}: not a camera line") from None
        want = {"PINHOLE": 4, "OPENCV": 8, "FULL_OPENCV": 12}
        if model not in want or len(p) != want[model]:
            raise ExportError(f"{path}:{k}: model {model} with {len(p)} parameters not read here")
        if model == "FULL_OPENCV" and any(p[9:12]):
            raise ExportError(f"{path}:{k}: k4..k6 (the rational terms) are not read here")
        dist = np.zeros(5)
        if model != "PINHOLE":
            dist[:4] = p[4:8]
            dist[4] = p[8] if model == "FULL_OPENCV" else 0.0
        out[cid] = CameraModel.from_params((w, h), p[0], p[1], p[2] - 0.5, p[3] - 0.5, dist=dist)
    return out
