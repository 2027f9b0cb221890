"""Step-target dots found and ordered from the image alone (:mod:`boresim.calib.laser.dots`).

Frames: ``scenes/shao2018_lightplane.toml`` (9 poses) at 1/4 scale (348×260, dots ≈ 3 px in
radius), rendered in memory by the step-target frame source with the pipeline's per-frame
seeds and sensor model (≈ 2.5 s; no dataset on disk). The truth pixels score the detector;
the detector never sees them. Tolerances:

* the refined pixels are those of ``dots.detect_dots`` seeded with the *truth* (the
  refiner the detector reuses): identical for ≥ 80 % of the dots (89 % here), within
  0.25 px for all (the refiner's window is centred on the rounded seed, and a noise pixel at
  its edge moves the centroid): finding the dots adds no error of its own;
* RMS ≤ 0.2 px (what the rendered light-plane test asks of the truth-seeded dots) and every
  dot within 0.5 px: the refiner's error on these frames is ≈ 0.12 px RMS, its worst dot
  ≈ 0.4 px; neighbouring dots are ≥ 20 px apart, so a wrong order cannot pass;
* reprojection RMS ≤ 0.3 px with the true camera (the dot error), ≤ 2 px with the nominal
  one (its 1 % focal error and missing distortion).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from boresim.calib.laser import dots as D
from boresim.calib.laser.dots import detect_dots
from boresim.camera import CameraModel

PRESET = Path(__file__).resolve().parents[3] / "scenes" / "shao2018_lightplane.toml"
SCALE = 0.25
#: Sensor read noise (DN) of the preset: 10 e⁻ at 0.064 DN/e⁻ (the dark-background floor).
READ_NOISE_DN = 0.64
RMS_TOL_PX = 0.2
MAX_TOL_PX = 0.5
#: Largest difference from the truth-seeded refiner (px): its window is centred on the
#: rounded seed, and a noise pixel at the window's edge moves the centroid by ≲ 0.2 px.
SEED_SHIFT_TOL_PX = 0.25
#: A dot this close to its own truth pixel is in order (neighbours are ≥ 20 px apart).
ORDER_TOL_PX = 5.0

Array = NDArray[np.float64]


@dataclass
class Frame:
    image: NDArray[np.uint16]
    truth_px: Array  # (n_steps, n_points, 2)
    object_mm: Array  # (n_steps, n_points, 3)
    photons: NDArray[np.float32]  # (H, W) at the preset's exposure


@dataclass
class Rendered:
    camera: CameraModel
    frames: tuple[Frame, ...]
    sensor: Any
    exposure_s: float

    def dimmed(self, i: int, factor: float, seed: int = 0) -> NDArray[np.uint16]:
        """Frame ``i`` exposed ``factor`` × as long (the same scene radiance)."""
        from boresim.render.noise import apply_sensor_noise

        t = self.exposure_s * factor
        ph = self.frames[i].photons * np.float32(factor)
        return apply_sensor_noise(ph, self.sensor, t, np.random.default_rng([seed, i]))

    def face_snr(self, factor: float) -> float:
        """Signal-to-noise ratio of the lit faces (median over the frames' face pixels,
        those above a third of the 95th percentile), from the sensor model."""
        from boresim.render.noise import expected_dn, temporal_noise_dn

        t = self.exposure_s * factor
        vals = []
        for fr in self.frames:
            ph = fr.photons * np.float32(factor)
            dn = expected_dn(ph, self.sensor, t)
            face = dn > np.percentile(dn, 95) / 3
            vals.append(np.median(dn[face] / temporal_noise_dn(ph, self.sensor, t)[face]))
        return float(np.median(vals))


@cache
def _render(variant: str) -> Rendered:
    from boresim.render.noise import apply_sensor_noise
    from boresim.render.pipeline import frame_seeds
    from boresim.render.steptarget import StepTargetSource
    from boresim.scene import load_scene, with_image_scale

    scene = with_image_scale(load_scene(PRESET), SCALE)
    src = StepTargetSource()
    sensor, t = scene.camera.sensor, scene.camera.exposure_s
    frames = []
    for spec in src.specs(scene):
        seed, rng = frame_seeds(scene.seed, spec.id)
        spec.params.setdefault("render_seed", seed)
        fr = src.render(scene, spec, variant)
        frames.append(
            Frame(
                apply_sensor_noise(fr.photons, sensor, t, rng),
                np.asarray(fr.truth["points_px"]),
                np.asarray(fr.truth["object_points_mm"]),
                fr.photons,
            )
        )
    return Rendered(scene.camera.model(), tuple(frames), sensor, t)


@pytest.fixture(scope="module")
def rendered(variant: str) -> tuple[CameraModel, tuple[Frame, ...]]:
    r = _render(variant)
    return r.camera, r.frames


def nominal_camera(cam: CameraModel) -> CameraModel:
    """A datasheet-like camera: fx = fy = 1.01·true fx, principal point at the image centre,
    no distortion."""
    w, h = cam.image_size
    f = 1.01 * cam.fx
    return CameraModel.from_params((w, h), f, f, (w - 1) / 2.0, (h - 1) / 2.0)


def _errors(res: D.DotResult, fr: Frame) -> Array:
    e: Array = np.linalg.norm(res.points_px - fr.truth_px, axis=-1)
    return e


@pytest.mark.parametrize("which", ["true", "nominal"])
def test_finds_and_orders_every_dot(rendered: Any, which: str) -> None:
    cam, frames = rendered
    c = cam if which == "true" else nominal_camera(cam)
    errs, shifts = [], []
    for i, fr in enumerate(frames):
        res = D.find_step_target_dots(fr.image, fr.object_mm, c, READ_NOISE_DN)
        assert isinstance(res, D.DotResult), (i, getattr(res, "reason", ""))
        assert res.found.all() and res.points_px.shape == fr.truth_px.shape, i
        e = _errors(res, fr)
        errs.append(e.ravel())
        # in order: each dot within a fraction of a pixel of its own truth pixel (the others
        # are ≥ 20 px away)
        assert np.all(e < MAX_TOL_PX), (i, e)
        # the refiner seeded with the truth gives the same pixels
        seeded = detect_dots(fr.image, fr.truth_px.reshape(-1, 2), res.info["radius_px"], 0.64)
        shifts.append(np.linalg.norm(res.points_px.reshape(-1, 2) - seeded, axis=-1))
        assert res.rms_px <= (0.3 if which == "true" else 2.0), (i, res.rms_px)
        # the 180°-rotated labelling of the coplanar lattice scores far worse on dot shapes
        assert res.info["runner_up_shape_score"] - res.info["shape_score"] > D.SHAPE_MARGIN
    e = np.concatenate(errs)
    assert math.sqrt(np.mean(e**2)) <= RMS_TOL_PX
    # identical where the windows (centred on the rounded seed) coincide: most dots; else a
    # noise pixel at the window's edge shifts the centroid a little
    d = np.concatenate(shifts)
    assert np.mean(d < 1e-6) >= 0.8 and np.all(d < SEED_SHIFT_TOL_PX), d


def test_pose_matches_truth(rendered: Any) -> None:
    """The PnP pose of the found dots reprojects the design layout onto the truth pixels."""
    from boresim.transforms import apply

    cam, frames = rendered
    for fr in frames:
        res = D.find_step_target_dots(fr.image, fr.object_mm, cam, READ_NOISE_DN)
        assert res
        q = cam.project(apply(res.T_cam_target, fr.object_mm.reshape(-1, 3)))
        assert np.max(np.linalg.norm(q - fr.truth_px.reshape(-1, 2), axis=-1)) < 0.3


def test_float_image_without_noise_level(rendered: Any) -> None:
    """``ds.image(f).astype(float)`` and no noise level: the 0-DN background must not turn
    into dot candidates (the integer floor of 3 DN applies to integral float images)."""
    cam, frames = rendered
    fr = frames[0]
    res = D.find_step_target_dots(fr.image.astype(np.float64), fr.object_mm, cam)
    assert res and res.found.all()
    assert res.info["n_candidates"] == fr.truth_px.shape[0] * fr.truth_px.shape[1]
    assert np.all(_errors(res, fr) < MAX_TOL_PX)


def test_blank_image_fails_with_reason(rendered: Any) -> None:
    cam, frames = rendered
    h, w = frames[0].image.shape
    rng = np.random.default_rng(3)
    for img in (
        np.zeros((h, w), np.uint16),
        np.clip(rng.normal(50.0, 2.0, (h, w)), 0, 1023).astype(np.uint16),
    ):
        res = D.find_step_target_dots(img, frames[0].object_mm, cam, READ_NOISE_DN)
        assert not res and isinstance(res, D.DotFailure)
        assert "candidates" in res.reason


def _paint(fr: Frame, dots: list[tuple[int, int]], margin_px: float = 6.0) -> NDArray[np.uint16]:
    """The image with ``dots`` ((row, point) pairs) painted over by the face level: dots
    the camera does not see (no candidates there)."""
    img = fr.image.copy()
    h, w = img.shape
    yy, xx = np.mgrid[0:h, 0:w]
    level = np.uint16(np.median(img[img > 20]))
    for k, j in dots:
        u, v = fr.truth_px[k, j]
        img[(xx - u) ** 2 + (yy - v) ** 2 <= margin_px**2] = level
    return img


def _row(fr: Frame, k: int) -> list[tuple[int, int]]:
    return [(k, j) for j in range(fr.truth_px.shape[1])]


def test_middle_row_missing_the_rest_in_order(rendered: Any) -> None:
    """Rows 0 and 2 are twice the row pitch apart: no other pair of rows fits them."""
    cam, frames = rendered
    for fr in frames:
        res = D.find_step_target_dots(_paint(fr, _row(fr, 1)), fr.object_mm, cam, READ_NOISE_DN)
        assert res, res.reason
        assert not res.found[1].any() and res.found[[0, 2]].all()
        assert np.all(_errors(res, fr)[[0, 2]] < MAX_TOL_PX)


def test_end_row_missing_is_ambiguous_never_wrong(rendered: Any) -> None:
    """Rows (0, 1) and (1, 2) of an equally stepped target are the same pair shifted by one
    row: a missing end row leaves a failure naming the ambiguity, never a shifted order."""
    cam, frames = rendered
    for fr in frames:
        for k in (0, 2):
            res = D.find_step_target_dots(_paint(fr, _row(fr, k)), fr.object_mm, cam, READ_NOISE_DN)
            assert not res and "ambiguous" in res.reason, getattr(res, "reason", res)


def test_end_row_partly_seen_resolves_the_shift(rendered: Any) -> None:
    """Three of row 0's dots (the fourth painted over): the two complete rows fix the lattice
    up to a one-row shift; the partial row's dots decide it."""
    cam, frames = rendered
    for fr in frames:
        res = D.find_step_target_dots(_paint(fr, [(0, 0)]), fr.object_mm, cam, READ_NOISE_DN)
        assert res, res.reason
        assert not res.found[0, 0] and res.found.sum() == 11
        assert np.all(_errors(res, fr)[res.found] < MAX_TOL_PX)


def _crop(cam: CameraModel, img: NDArray[Any], x0: int, y0: int, x1: int, y1: int) -> Any:
    """The image crop ``[y0:y1, x0:x1]`` and its camera (principal point shifted)."""
    c = CameraModel.from_params(
        (x1 - x0, y1 - y0), cam.fx, cam.fy, cam.cx - x0, cam.cy - y0, cam.skew, cam.dist
    )
    return img[y0:y1, x0:x1], c


def test_cropped_image(rendered: Any) -> None:
    """Frame 8 (rows along the image rows) cropped: through the first dot of every row (half
    discs at the edge are no dots: no complete row, a failure), between rows 0 and 1 (row 0
    gone: ambiguous), and just outside the dots (all found, in the crop's pixels)."""
    cam, frames = rendered
    fr = frames[8]
    h, w = fr.image.shape
    q = fr.truth_px
    u_cut = round(float(q[:, 0, 0].mean()))
    v_cut = round(float(0.5 * (q[0, :, 1].mean() + q[1, :, 1].mean())))
    for box, why in (((u_cut, 0, w, h), "complete rows"), ((0, v_cut, w, h), "ambiguous")):
        img, c = _crop(cam, fr.image, *box)
        res = D.find_step_target_dots(img, fr.object_mm, c, READ_NOISE_DN)
        assert not res and why in res.reason, (why, getattr(res, "reason", res))
    lo = np.floor(q.reshape(-1, 2).min(axis=0)).astype(int) - 12
    hi = np.ceil(q.reshape(-1, 2).max(axis=0)).astype(int) + 12
    img, c = _crop(cam, fr.image, lo[0], lo[1], hi[0], hi[1])
    res = D.find_step_target_dots(img, fr.object_mm, c, READ_NOISE_DN)
    assert res and res.found.all(), getattr(res, "reason", "")
    assert np.all(np.linalg.norm(res.points_px + lo - q, axis=-1) < MAX_TOL_PX)


def test_speckle_and_aperture_are_no_dots(rendered: Any) -> None:
    """Noise specks on the faces and the black outside an elliptical aperture that cuts the
    target's faces add no candidates; the dots are still found in order."""
    cam, frames = rendered
    fr = frames[8]
    img = fr.image.astype(np.float64)
    h, w = img.shape
    rng = np.random.default_rng(5)
    specks = rng.integers(0, [h, w], size=(300, 2))
    img[specks[:, 0], specks[:, 1]] = 0.0  # single dark pixels
    q = fr.truth_px.reshape(-1, 2)
    c = 0.5 * (q.min(axis=0) + q.max(axis=0))
    half = 0.5 * (q.max(axis=0) - q.min(axis=0)) * 1.6 + 8.0  # dots inside, faces cut
    yy, xx = np.mgrid[0:h, 0:w]
    img[((xx - c[0]) / half[0]) ** 2 + ((yy - c[1]) / half[1]) ** 2 > 1.0] = 0.0
    res = D.find_step_target_dots(img, fr.object_mm, cam, READ_NOISE_DN)
    assert res and res.found.all(), getattr(res, "reason", "")
    assert res.info["n_candidates"] == 12
    assert np.all(_errors(res, fr) < MAX_TOL_PX)


def test_bad_layout_input_is_a_failure(rendered: Any) -> None:
    cam, frames = rendered
    res = D.find_step_target_dots(frames[0].image, np.zeros((3, 4)), cam)
    assert not res and "object_points_mm" in res.reason


@pytest.mark.parametrize("factor", [0.2, 0.1])
def test_dim_frames(variant: str, factor: float) -> None:
    """Shorter exposures (faces ≈ 11 and ≈ 5.5 DN): the dots are still found in order, their
    error grows as the faces' SNR falls (bound: the full-SNR RMS bound × SNR ratio)."""
    r = _render(variant)
    bound = RMS_TOL_PX * r.face_snr(1.0) / r.face_snr(factor)
    errs, n_ok = [], 0
    for i, fr in enumerate(r.frames):
        res = D.find_step_target_dots(r.dimmed(i, factor), fr.object_mm, r.camera, READ_NOISE_DN)
        if not res:
            continue  # a failure is allowed; a wrong order is not
        n_ok += 1
        e = _errors(res, fr)[res.found]
        assert np.all(e < ORDER_TOL_PX), (i, e)
        errs.append(e)
    assert n_ok >= len(r.frames) - 1
    assert math.sqrt(np.mean(np.concatenate(errs) ** 2)) <= bound
