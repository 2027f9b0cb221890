"""Checkerboard frames: one per ``trajectory.target_poses`` entry (T_cam_target).

The board (``scene.target``, a :class:`~boresim.scene.Checkerboard`) is rendered as two
exact diffuse meshes, light and dark, built here from the board parameters (or taken from
``geometry.meshes["target_light"/"target_dark"]`` when a geometry is given; both in the
target frame, mm). Square ``(i, j)``, ``i < nx``, ``j < ny``, covers
``x ∈ [(i−1)·s, i·s]``, ``y ∈ [(j−1)·s, j·s]`` in the target frame, so inner corner 0 is
the bottom-right corner of square (0, 0), which is dark; squares with ``i + j`` even are
dark. The border is light.

Light: one uniform constant environment emitter of radiance ``radiance_w_m2_sr``; a
diffuse face of reflectance ρ then has radiance ρ·L. The integrator samples the BSDF only
(cosine-weighted), which for a constant environment over an unoccluded plane is an exact,
zero-variance estimator, so the render noise left is the anti-aliasing noise at edges.

Truth is analytic (docs/rendering.md): object points projected through the true camera model.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from boresim.camera import CameraModel
from boresim.render import profile
from boresim.render.common import diffuse, mitsuba_mesh, sampler_for
from boresim.render.frames import FrameSpec, RenderedFrame
from boresim.render.radiometry import radiance_to_photons
from boresim.render.sensor import render_pixels
from boresim.scene import Checkerboard, Lighting, Scene
from boresim.transforms import apply

log = logging.getLogger(__name__)

KIND = "checkerboard"
#: default samples per pixel of the second pass over edge pixels (docs/rendering.md).
EDGE_SPP = 256
#: coarse samples per board edge used to size the dense sampling of edge_pixel_mask.
N_COARSE = 257
#: sampler of the edge pass: measured best render noise per sample (docs/rendering.md).
EDGE_SAMPLER = "ldsampler"


class TargetNotVisibleError(ValueError):
    """A target pose shows no usable part of the board (out of view or behind the camera)."""


# --------------------------------------------------------------------------- truth


def _as_printed(board: Checkerboard, pts: NDArray[np.float64]) -> NDArray[np.float64]:
    """Points of the nominal board (target frame, ``(..., 3)``) on the board as printed:
    x and y scaled by ``board.print_scale`` about the first inner corner."""
    sx, sy = board.print_scale or (1.0, 1.0)
    out = np.array(pts, dtype=np.float64)
    out[..., 0] *= sx
    out[..., 1] *= sy
    return out


def object_points_mm(board: Checkerboard) -> NDArray[np.float64]:
    """Inner corners in the target frame, ``(N, 3)`` float64, mm; x varies fastest
    (OpenCV ``findChessboardCorners`` order for ``patternSize = inner_corners``)."""
    nx, ny = board.inner_corners
    x, y = np.meshgrid(np.arange(nx, dtype=np.float64), np.arange(ny, dtype=np.float64))
    s = board.square_mm
    return _as_printed(board, np.stack([x.ravel() * s, y.ravel() * s, np.zeros(nx * ny)], axis=-1))


def board_outline_mm(board: Checkerboard) -> NDArray[np.float64]:
    """The four corners of the board face (border included), ``(4, 3)``, target frame."""
    nx, ny = board.squares
    s, b = board.square_mm, board.border_mm
    x0, x1 = -s - b, (nx - 1) * s + b
    y0, y1 = -s - b, (ny - 1) * s + b
    return _as_printed(
        board, np.array([[x0, y0, 0.0], [x1, y0, 0.0], [x1, y1, 0.0], [x0, y1, 0.0]])
    )


def visible_mask(
    model: CameraModel, p_cam: NDArray[np.float64], margin_px: float = 0.0
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Project camera-frame points; a point is visible when it is in front of the camera,
    inside the image (shrunk by ``margin_px``) and its projection maps back to its own ray
    (outside the monotonic region of the distortion a far point can fold into the image).

    Returns
    -------
    q_px : (N, 2) float64 — projections (NaN behind the camera).
    visible : (N,) bool.
    """
    q = model.project(p_cam)
    w, h = model.image_size
    with np.errstate(invalid="ignore"):
        inside = (
            (p_cam[:, 2] > 0)
            & (q[:, 0] >= -0.5 + margin_px)
            & (q[:, 0] <= w - 0.5 - margin_px)
            & (q[:, 1] >= -0.5 + margin_px)
            & (q[:, 1] <= h - 0.5 - margin_px)
        )
    ok = inside.copy()
    if ok.any():
        d = model.rays(q[ok])
        p = p_cam[ok] / np.linalg.norm(p_cam[ok], axis=1, keepdims=True)
        ok[ok] = np.sum(d * p, axis=1) > math.cos(1e-6)
    return q, ok


def checkerboard_truth(
    board: Checkerboard, model: CameraModel, T_cam_target: NDArray[np.float64]
) -> dict[str, NDArray[Any]]:
    """Analytic truth of one checkerboard frame.

    Returns
    -------
    dict with
        ``corners_px`` (N, 2) float64 — projected inner corners, px (NaN behind the camera);
        ``object_points_mm`` (N, 3) float64 — the same corners in the target frame, as
        printed (``board.print_scale``);
        ``visible`` (N,) bool — corner in view (see :func:`visible_mask`);
        ``T_cam_target`` (4, 4) float64;
        ``inner_corners`` (2,) int64 — (nx−1, ny−1).
    """
    obj = object_points_mm(board)
    q, vis = visible_mask(model, apply(T_cam_target, obj))
    return {
        "corners_px": q,
        "object_points_mm": obj,
        "visible": vis,
        "T_cam_target": np.asarray(T_cam_target, dtype=np.float64),
        "inner_corners": np.asarray(board.inner_corners, dtype=np.int64),
    }


# --------------------------------------------------------------------------- meshes


def _quads(
    rects: list[tuple[float, float, float, float]],
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    V, F = [], []
    for k, (x0, y0, x1, y1) in enumerate(rects):
        V += [[x0, y0, 0.0], [x1, y0, 0.0], [x1, y1, 0.0], [x0, y1, 0.0]]
        b = 4 * k
        F += [[b, b + 1, b + 2], [b, b + 2, b + 3]]
    return np.asarray(V, dtype=np.float64), np.asarray(F, dtype=np.int64)


def board_meshes(board: Checkerboard) -> dict[str, tuple[NDArray[np.float64], NDArray[np.int64]]]:
    """Exact light and dark meshes of the printed face in the target frame (mm).

    Returns ``{"target_light": (V, F), "target_dark": (V, F)}`` with ``V`` (n, 3) float64
    and ``F`` (m, 3) int64 triangles. The border is part of the light mesh.
    """
    nx, ny = board.squares
    s, b = board.square_mm, board.border_mm
    light: list[tuple[float, float, float, float]] = []
    dark: list[tuple[float, float, float, float]] = []
    for j in range(ny):
        for i in range(nx):
            r = ((i - 1) * s, (j - 1) * s, i * s, j * s)
            (dark if (i + j) % 2 == 0 else light).append(r)
    if b > 0:
        x0, y0, x1, y1 = -s, -s, (nx - 1) * s, (ny - 1) * s
        light += [
            (x0 - b, y0 - b, x1 + b, y0),
            (x0 - b, y1, x1 + b, y1 + b),
            (x0 - b, y0, x0, y1),
            (x1, y0, x1 + b, y1),
        ]
    meshes = {"target_light": _quads(light), "target_dark": _quads(dark)}
    return {k: (_as_printed(board, V), F) for k, (V, F) in meshes.items()}


# --------------------------------------------------------------------------- edges


def edge_segments_mm(board: Checkerboard) -> NDArray[np.float64]:
    """Every straight edge of the printed face where the radiance may jump, target frame:
    the grid lines of the squares (the outer ones included) and the board outline.

    Returns
    -------
    (K, 2, 3) float64 — segment end points, mm.
    """
    nx, ny = board.squares
    s, b = board.square_mm, board.border_mm
    x0, x1, y0, y1 = -s, (nx - 1) * s, -s, (ny - 1) * s
    segs = [[[x0 + i * s, y0, 0.0], [x0 + i * s, y1, 0.0]] for i in range(nx + 1)]
    segs += [[[x0, y0 + j * s, 0.0], [x1, y0 + j * s, 0.0]] for j in range(ny + 1)]
    out = _as_printed(board, np.asarray(segs, dtype=np.float64))
    if b > 0:
        o = board_outline_mm(board)
        out = np.concatenate([out, np.asarray([[o[k], o[(k + 1) % 4]] for k in range(4)])])
    return out


def edge_pixel_mask(
    board: Checkerboard,
    model: CameraModel,
    T_cam_target: NDArray[np.float64],
    spacing_px: float = 0.1,
    margin_px: float = 0.06,
) -> NDArray[np.bool_]:
    """(H, W) bool: pixels whose square meets a projected board edge (analytic).

    Each edge is sampled in the target plane at about ``spacing_px`` in the image, and
    every pixel within ``margin_px`` (> ``spacing_px``/2) of a sample is marked, so a pixel
    the edge curve crosses is marked whatever the distortion and perspective. (The margin
    box, 2·margin < 1 px wide, meets a pixel only at one of its corners, so testing the four
    corners marks every pixel it meets. 0.1 px sampling halves the cost of 0.05 px and marks
    fewer pixels beyond the crossed ones; those are pure, exact at any spp.)
    """
    w, h = model.image_size
    mask = np.zeros((h, w), dtype=bool)
    R, t = T_cam_target[:3, :3], T_cam_target[:3, 3]
    for p0, p1 in edge_segments_mm(board):
        a = np.linspace(0.0, 1.0, N_COARSE)[:, None]
        pts = (p0 + a * (p1 - p0)) @ R.T + t
        front = pts[:, 2] > 1e-6
        if not front.any():
            continue
        q = model.project(pts[front])
        # coarse steps with an end near the image (a step longer than the margin would
        # need a segment hundreds of images long)
        pad = float(max(w, h))
        near = (q[:, 0] > -pad) & (q[:, 0] < w + pad) & (q[:, 1] > -pad) & (q[:, 1] < h + pad)
        step = np.linalg.norm(np.diff(q, axis=0), axis=1)
        step = step[(near[:-1] | near[1:]) & np.isfinite(step)]
        if len(step) == 0:
            continue
        # the densest spacing needed: the longest coarse step, over the coarse step count
        n = int(min(4e6, math.ceil(step.max() * (N_COARSE - 1) / spacing_px) + 2))
        a = np.linspace(0.0, 1.0, n)[:, None]
        pts = (p0 + a * (p1 - p0)) @ R.T + t
        q = model.project(pts[pts[:, 2] > 1e-6])
        q = q[np.isfinite(q).all(axis=1)]
        q = q[(q[:, 0] > -1.5) & (q[:, 0] < w + 0.5) & (q[:, 1] > -1.5) & (q[:, 1] < h + 0.5)]
        for dx in (-margin_px, margin_px):
            for dy in (-margin_px, margin_px):
                iu = np.floor(q[:, 0] + dx + 0.5).astype(np.int64)
                iv = np.floor(q[:, 1] + dy + 0.5).astype(np.int64)
                ok = (iu >= 0) & (iu < w) & (iv >= 0) & (iv < h)
                mask[iv[ok], iu[ok]] = True
    return mask


# --------------------------------------------------------------------------- source


@dataclass
class CheckerboardSource:
    """Frame source for checkerboard calibration images.

    Parameters
    ----------
    geometry : optional ``boresim.geometry.Geometry``; its ``target_light``/``target_dark``
        meshes (target frame, mm) are used instead of the built-in exact meshes.
    radiance_w_m2_sr : radiance of the uniform environment light, W·m⁻²·sr⁻¹; None: the
        scene's ``lighting.radiance_w_m2_sr`` (default 5.0, which puts a light square of
        the default camera at f/8 and 10 ms near 66 % of full well).
    reflectance_light, reflectance_dark : diffuse reflectances of the print.
    wavelength_nm : photon energy used for the (white) light; None: the scene's
        ``lighting.wavelength_nm`` (default 550 nm).
    edge_spp : samples per pixel of the second pass over the pixels a board edge crosses
        (:func:`edge_pixel_mask`, plus any pixel of the first pass that is not one of the
        pure radiances). Every other pixel is exact at any ``spp`` (see the module
        docstring), so the first pass may use few samples. None or ≤ ``spp``: one pass.
    on_out_of_view : ``"error"``: :meth:`specs` raises :class:`TargetNotVisibleError` for a
        pose showing no corner; ``"flag"``: the frame is rendered and flagged
        (``target_in_view = false`` in frames.json).
    """

    geometry: Any = None
    radiance_w_m2_sr: float | None = None
    reflectance_light: float = 0.85
    reflectance_dark: float = 0.04
    wavelength_nm: float | None = None
    on_out_of_view: Literal["error", "flag"] = "error"
    edge_spp: int | None = EDGE_SPP
    kind: str = field(default=KIND, init=False)

    def light(self, scene: Scene) -> tuple[float, float]:
        """(radiance W·m⁻²·sr⁻¹, wavelength nm) of the environment light for ``scene``."""
        lit = scene.lighting or Lighting()
        radiance = lit.radiance_w_m2_sr if self.radiance_w_m2_sr is None else self.radiance_w_m2_sr
        wl = lit.wavelength_nm if self.wavelength_nm is None else self.wavelength_nm
        return float(radiance), float(wl)

    def _board(self, scene: Scene) -> Checkerboard:
        if not isinstance(scene.target, Checkerboard):
            raise ValueError("checkerboard frames need scene.target of kind 'checkerboard'")
        return scene.target

    def specs(self, scene: Scene) -> list[FrameSpec]:
        board = self._board(scene)
        model = scene.camera.model()
        out = []
        for i, pose in enumerate(scene.trajectory.target_poses):
            truth = checkerboard_truth(board, model, pose.matrix())
            n_vis = int(truth["visible"].sum())
            if n_vis == 0 and self.on_out_of_view == "error":
                behind = bool(np.all(apply(pose.matrix(), board_outline_mm(board))[:, 2] <= 0))
                why = "is behind the camera" if behind else "shows no corner in the image"
                raise TargetNotVisibleError(
                    f"trajectory.target_poses.{i}: the checkerboard {why} "
                    f"(T_cam_target translation {list(pose.translation_mm)} mm)"
                )
            out.append(FrameSpec(id=f"{KIND}-{i:04d}", kind=KIND, params={"pose_index": i}))
        return out

    def scene_dict(self, scene: Scene, spec: FrameSpec, mi: Any) -> dict[str, Any]:
        """The Mitsuba scene of one frame (world frame = camera frame, mm)."""
        from boresim.render.sensor import sensor_dict

        board = self._board(scene)
        T = scene.trajectory.target_poses[spec.params["pose_index"]].matrix()
        if self.geometry is not None and "target_light" in getattr(self.geometry, "meshes", {}):
            meshes = {
                k: (_as_printed(board, np.asarray(m.vertices)), np.asarray(m.faces, np.int64))
                for k, m in self.geometry.meshes.items()
                if k in ("target_light", "target_dark")
            }
        else:
            meshes = board_meshes(board)
        spp = int(spec.params.get("spp", scene.render.spp))
        d: dict[str, Any] = {
            "type": "scene",
            "integrator": {"type": "direct", "emitter_samples": 0, "bsdf_samples": 1},
            "sensor": sensor_dict(
                scene.camera,
                np.eye(4),
                spp,
                seed=int(spec.params.get("render_seed", 0)),
                sampler=sampler_for(spp),
            ),
            "light": {
                "type": "constant",
                "radiance": {"type": "uniform", "value": self.light(scene)[0]},
            },
        }
        for name, (V, F) in meshes.items():
            rho = self.reflectance_light if name == "target_light" else self.reflectance_dark
            d[name] = mitsuba_mesh(mi, name, apply(T, V), F, diffuse(rho))
        return d

    def render(self, scene: Scene, spec: FrameSpec, variant: str) -> RenderedFrame:
        from boresim.render.variant import set_variant

        mi = set_variant(variant)
        board = self._board(scene)
        pose = scene.trajectory.target_poses[spec.params["pose_index"]]
        T = pose.matrix()
        spp = int(spec.params.get("spp", scene.render.spp))
        exposure_s = float(spec.params.get("exposure_s", scene.camera.exposure_s))
        with profile.stage("truth"):
            truth = checkerboard_truth(board, scene.camera.model(), T)
        in_view = bool(truth["visible"].any())
        if not in_view:
            log.warning("%s: the checkerboard shows no corner in the image", spec.id)
        with profile.stage("scene_dict"):
            d = self.scene_dict(scene, spec, mi)
        with profile.stage("load_dict"):
            mscene = mi.load_dict(d)
        with profile.stage("kernel"):
            radiance = np.array(mi.render(mscene, spp=spp), dtype=np.float64)
        if radiance.ndim == 3:
            radiance = radiance.mean(axis=-1)
        n_edge = 0
        edge_spp = int(self.edge_spp or 0)
        if edge_spp > spp:
            with profile.stage("second_pass_mask"):
                edge = edge_pixel_mask(board, scene.camera.model(), T)
                edge |= ~self._pure(scene, radiance)
            n_edge = int(edge.sum())
            if n_edge:
                with profile.stage("second_pass"):
                    radiance[edge] = render_pixels(
                        mi,
                        mscene,
                        scene.camera,
                        np.eye(4),
                        edge,
                        edge_spp,
                        seed=int(spec.params.get("render_seed", 0)),
                        sampler=EDGE_SAMPLER,
                    )
        L_env, wavelength_nm = self.light(scene)
        photons = radiance_to_photons(radiance, scene.camera, wavelength_nm, exposure_s)
        meta = {
            "kind": KIND,
            "pattern": {
                "inner_corners": list(board.inner_corners),
                "square_mm": board.square_mm,
            },
            "T_cam_target": T.tolist(),
            "exposure_s": exposure_s,
            "spp": spp,
            "edge_spp": edge_spp if n_edge else None,
            "edge_pixels": n_edge,
            "target_in_view": in_view,
            "corners_visible": int(truth["visible"].sum()),
            "corners_total": len(truth["visible"]),
            "light": {
                "kind": "constant",
                "radiance_w_m2_sr": L_env,
                "wavelength_nm": wavelength_nm,
            },
        }
        return RenderedFrame(photons=photons, truth=truth, meta=meta)

    def _pure(self, scene: Scene, radiance: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Pixels holding exactly one of the radiances a pixel can have wholly on one face
        (light, dark, background)."""
        L = self.light(scene)[0]
        out = np.zeros(radiance.shape, dtype=bool)
        for level in (self.reflectance_light * L, self.reflectance_dark * L, L):
            out |= np.abs(radiance - level) <= 1e-5 * L
        return out
