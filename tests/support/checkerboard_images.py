"""Synthetic checkerboard images and datasets for the camera-calibration tests.

:func:`draw_checkerboard` renders a board through the *true* CameraModel exactly: every
pixel is supersampled (ss × ss sub-pixel rays from ``CameraModel.rays``, i.e. the exact
inverse of the distortion), each ray is intersected with the board plane and the colour of
the square it hits is averaged (area coverage). :func:`write_checkerboard_dataset` adds
Gaussian sensor noise, quantises to 12 bits and writes the dataset layout of docs/chain.md
with the analytic truth (projected corners), through ``boresim.dataset.DatasetWriter``.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from boresim.calib.camera.observations import board_points
from boresim.camera import CameraModel, camera_json
from boresim.dataset import DatasetWriter
from boresim.transforms import apply

Array = NDArray[np.float64]


@cache
def _subpixel_rays(camera_key: tuple[float, ...], ss: int) -> Array:
    size = (int(camera_key[0]), int(camera_key[1]))
    cam = CameraModel.from_params(size, *camera_key[2:7], dist=camera_key[7:12])
    w, h = size
    off = (np.arange(ss) + 0.5) / ss - 0.5
    u = (np.arange(w)[:, None] + off[None, :]).ravel()
    v = (np.arange(h)[:, None] + off[None, :]).ravel()
    uu, vv = np.meshgrid(u, v)  # (h*ss, w*ss)
    d = cam.rays(np.stack([uu.ravel(), vv.ravel()], axis=1))
    return d.reshape(h * ss, w * ss, 3)


def _key(camera: CameraModel) -> tuple[float, ...]:
    return (
        *camera.image_size,
        camera.fx,
        camera.fy,
        camera.cx,
        camera.cy,
        camera.skew,
        *camera.dist.tolist(),
    )


def draw_checkerboard(
    camera: CameraModel,
    T_cam_target: Array,
    inner_corners: tuple[int, int],
    square_mm: float,
    *,
    ss: int = 4,
    dark: float = 0.08,
    light: float = 0.9,
    background: float = 0.35,
) -> Array:
    """Noise-free (H, W) image in [0, 1] of a board with one white square of border."""
    d = _subpixel_rays(_key(camera), ss)
    R, t = T_cam_target[:3, :3], T_cam_target[:3, 3]
    n = R[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (n @ t) / (d @ n)
    P = d * s[..., None] - t
    xy = P @ R[:, :2]  # target-frame x, y of each ray's hit
    nx, ny = inner_corners
    a = np.floor(xy[..., 0] / square_mm)
    b = np.floor(xy[..., 1] / square_mm)
    on_squares = (a >= -1) & (a <= nx - 1) & (b >= -1) & (b <= ny - 1)
    on_board = (a >= -2) & (a <= nx) & (b >= -2) & (b <= ny) & (s > 0)
    val = np.where(on_board, light, background)
    val = np.where(on_squares & ((a + b) % 2 == 0), dark, val)
    h, w = camera.image_size[1], camera.image_size[0]
    out: Array = val.reshape(h, ss, w, ss).mean(axis=(1, 3))
    return out


def write_checkerboard_dataset(
    root: Path,
    camera: CameraModel,
    poses: list[Array],
    inner_corners: tuple[int, int],
    square_mm: float,
    rng: np.random.Generator,
    *,
    full_scale_dn: float = 3000.0,
    noise_dn: float = 8.0,
    offset_dn: float = 64.0,
    ss: int = 4,
    blank_frames: int = 0,
) -> Path:
    """A §6 dataset of checkerboard frames (12-bit DN in 16-bit PNGs) with analytic truth.

    ``blank_frames`` adds dark noisy frames without a board (kind checkerboard), which the
    detector must report as not found.
    """
    w = make_writer(
        root,
        camera,
        {"bit_depth": 12, "pixel_pitch_um": 4.65, "read_noise_dn": noise_dn},
        {"name": "test-checkerboard"},
    )
    X = board_points(inner_corners, square_mm)
    frames = [*poses, *([None] * blank_frames)]
    for i, T in enumerate(frames):
        if T is None:
            img = np.full((camera.image_size[1], camera.image_size[0]), 0.01)
            truth = {"corners_px": np.full((len(X), 2), np.nan), "object_points_mm": X}
            T_list = np.eye(4)
        else:
            img = draw_checkerboard(camera, T, inner_corners, square_mm, ss=ss)
            truth = {
                "corners_px": camera.project(apply(T, X)),
                "object_points_mm": X,
                "visible": np.ones(len(X), bool),
            }
            T_list = T
        dn = offset_dn + full_scale_dn * img + noise_dn * rng.standard_normal(img.shape)
        dn = np.clip(np.round(dn), 0, 4095).astype(np.uint16)
        w.write_frame(
            f"cb{i:03d}",
            dn,
            {**truth, "inner_corners": np.asarray(inner_corners)},
            {
                "kind": "checkerboard",
                "pattern": {"inner_corners": list(inner_corners), "square_mm": square_mm},
            },
            {"T_cam_target": T_list},
        )
    return root


def make_writer(
    root: Path,
    camera: CameraModel,
    sensor: dict[str, Any],
    scene: dict[str, Any],
    rig: dict[str, Any] | None = None,
) -> DatasetWriter:
    """A dataset writer for tests: the rig's nominal camera (the true focal length rounded,
    principal point at the centre, no distortion) in rig.json, the true one in truth/."""
    w_, h_ = camera.image_size
    f = round(float(camera.K[0, 0]))
    nominal = CameraModel.from_params((w_, h_), f, f, (w_ - 1) / 2, (h_ - 1) / 2)
    return DatasetWriter.create(
        root,
        {"name": scene.get("name", "test"), "generator": {"name": "tests"}},
        {"camera": camera_json(nominal, sensor), **(rig or {})},
        {"scene": scene, "camera": camera_json(camera, sensor)},
    )


#: A small camera for image tests (fast to draw): 640×480, moderate barrel distortion.
IMAGE_CAMERA = CameraModel.from_params(
    (640, 480), 820.0, 818.0, 322.4, 236.9, dist=(-0.12, 0.09, 0.0008, -0.0005, 0.0)
)


def draw_circle_grid(
    camera: CameraModel,
    T_cam_target: Array,
    target: Any,
    radius_mm: float,
    *,
    ss: int = 3,
    dark: float = 0.08,
    light: float = 0.9,
    background: float = 0.35,
    margin_mm: float = 15.0,
) -> Array:
    """Noise-free (H, W) image in [0, 1] of a circle grid (a ``TargetSpec`` of circles or
    asym-circles; radius below half the spacing) on a light board reaching ``margin_mm``
    beyond the circles, exact through the camera model."""
    d = _subpixel_rays(_key(camera), ss)
    R, t = T_cam_target[:3, :3], T_cam_target[:3, 3]
    n = R[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (n @ t) / (d @ n)
    xy = (d * s[..., None] - t) @ R[:, :2]
    X = target.object_points()
    lo = X[:, :2].min(axis=0) - margin_mm
    hi = X[:, :2].max(axis=0) + margin_mm
    on_board = np.all((xy >= lo) & (xy <= hi), axis=-1) & (s > 0)
    # the only circle a point can be in: its row's (radius < spacing / 2), then its column's
    sp = target.spacing_mm
    asym = target.kind == "asym-circles"
    with np.errstate(invalid="ignore"):
        i = np.round(xy[..., 1] / sp)
        shift = (np.mod(i, 2) * sp) if asym else 0.0
        step = 2.0 * sp if asym else sp
        j = np.round((xy[..., 0] - shift) / step)
        cx, cy = j * step + shift, i * sp
        inside = (i >= 0) & (i < target.rows) & (j >= 0) & (j < target.cols)
        in_circle = inside & ((xy[..., 0] - cx) ** 2 + (xy[..., 1] - cy) ** 2 <= radius_mm**2)
    val = np.where(on_board, np.where(in_circle, dark, light), background)
    h, w = camera.image_size[1], camera.image_size[0]
    out: Array = val.reshape(h, ss, w, ss).mean(axis=(1, 3))
    return out
