"""The perspective bias of circle centres, and a calibration that corrects it.

A circle grid's detector measures the centroid of each circle's image (a blob). Under
perspective (and lens distortion) the image of a circle is not centred on the image of the
circle's centre: the nearer half of the disc is magnified more, so the blob centroid is
shifted towards it. At strong tilt with large circles the shift reaches tenths of a pixel and
biases the calibration. :func:`centroid_shift_px` computes the shift exactly for a known
camera and pose: the disc is sampled uniformly in the target plane, each sample is projected
through the full camera model and weighted by the area its neighbourhood covers in the image
(the Jacobian of target → image), and the weighted image centroid is compared with the
projection of the centre. :func:`calibrate_correcting_centres` calibrates, predicts every
centroid's shift from that calibration, subtracts it from the observations and calibrates
again (two rounds converge: the shift depends on the camera only weakly).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from boresim.calib.camera.observations import Observations
from boresim.calib.camera.result import Calibration, CalibrationResult
from boresim.camera import CameraModel
from boresim.transforms import apply

Array = NDArray[np.float64]

#: Rings and samples per ring of the disc quadrature (midpoint rule in r², uniform in angle).
RINGS, SPOKES = 12, 48
#: Step of the finite-difference Jacobian, as a fraction of the radius.
JACOBIAN_STEP = 1e-3


def _disc_samples(radius_mm: float) -> Array:
    """(RINGS·SPOKES, 2) points uniform in area on a disc of ``radius_mm`` about 0."""
    r = radius_mm * np.sqrt((np.arange(RINGS) + 0.5) / RINGS)
    a = 2.0 * np.pi * (np.arange(SPOKES) + 0.5) / SPOKES
    rr, aa = np.meshgrid(r, a, indexing="ij")
    return np.stack([rr * np.cos(aa), rr * np.sin(aa)], axis=-1).reshape(-1, 2)


def centroid_shift_px(
    camera: CameraModel, T_cam_target: ArrayLike, centres_mm: ArrayLike, radius_mm: float
) -> Array:
    """(N, 2) image centroid of each circle minus the projection of its centre, px.

    ``centres_mm`` (N, 3) are the circles' centres in the target frame (z = 0).
    """
    T = np.asarray(T_cam_target, dtype=np.float64)
    C = np.asarray(centres_mm, dtype=np.float64)[:, :2]
    d = _disc_samples(radius_mm)
    h = JACOBIAN_STEP * radius_mm

    def image(xy: Array) -> Array:
        p = np.concatenate([xy, np.zeros((*xy.shape[:-1], 1))], axis=-1)
        return camera.project(apply(T, p.reshape(-1, 3))).reshape(*xy.shape[:-1], 2)

    pts = C[:, None, :] + d[None, :, :]  # (N, S, 2) target plane
    q = image(pts)
    ex, ey = np.array([h, 0.0]), np.array([0.0, h])
    qx = (image(pts + ex) - image(pts - ex)) / (2 * h)
    qy = (image(pts + ey) - image(pts - ey)) / (2 * h)
    w = np.abs(qx[..., 0] * qy[..., 1] - qx[..., 1] * qy[..., 0])  # image area per target area
    centroid = np.sum(q * w[..., None], axis=1) / np.sum(w, axis=1)[:, None]
    centre = image(C)
    return np.asarray(centroid - centre)


def corrected_observations(
    obs: Observations, result: CalibrationResult, radius_mm: float
) -> Observations:
    """``obs`` with each view's centroids moved by minus their shift predicted by ``result``
    (its camera and its pose of that view)."""
    pts = [
        q - centroid_shift_px(result.camera, T, X, radius_mm)
        for X, q, T in zip(obs.object_points, obs.image_points, result.T_cam_target, strict=True)
    ]
    source = {
        **obs.source,
        "circle_centres": f"corrected for perspective (radius {radius_mm:g} mm)",
    }
    return Observations(obs.image_size, list(obs.object_points), pts, list(obs.view_ids), source)


def calibrate_correcting_centres(
    obs: Observations,
    calibrate: Callable[[Observations], Calibration],
    radius_mm: float,
    rounds: int = 2,
) -> Calibration:
    """Calibrate on circle centroids with their perspective shift removed (module docstring).

    The result's ``info`` records the largest shift removed (px) and the rounds made.
    """
    res = calibrate(obs)
    largest = 0.0
    for k in range(rounds):
        if not isinstance(res, CalibrationResult):
            return res
        fixed = corrected_observations(obs, res, radius_mm)
        largest = max(
            float(np.max(np.linalg.norm(a - b, axis=1)))
            for a, b in zip(obs.image_points, fixed.image_points, strict=True)
        )
        res = calibrate(fixed)
        if isinstance(res, CalibrationResult):
            res.info["circle_centre_shift_max_px"] = largest
            res.info["circle_centre_rounds"] = k + 1
    return res
