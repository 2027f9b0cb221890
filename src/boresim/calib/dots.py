"""The feature dots of seed 1's step target found in a light-plane image alone (no truth).

:func:`find_step_target_dots` replaces the truth pixels that seeded
:func:`boresim.calib.lightplane.detect_dots`: a real rig knows the target's design and an
approximate camera, nothing about where the dots are. Chain:

1. **Candidates.** The darkness fraction ``f = 1 − I/b`` of a grey closing ``b`` (the
   normalisation of ``detect_dots``, on an image reduced to ≈ 300–600 px for speed), kept
   where ``f ≥ DOT_DARK_FRACTION`` and the background is lit (``b`` above three times the
   noise, at least 3 DN for integer images). Connected components are dots when their area
   is plausible for a dot whose whole layout fits the image, they are ellipses (area equal to
   that of their moment ellipse, axis ratio ≥ ``MIN_AXIS_RATIO``) and their surroundings are
   all lit background inside the image: noise specks, the image edge, the black outside the
   mirror aperture and the filled concave corners of the target's silhouette all fail one.
2. **Rows.** The dots lie in ``n_steps`` rows of ``n_points`` collinear, equally spaced
   points. Candidate rows are sets of ``n_points`` candidates on a straight line in the
   undistorted image whose positions along it fit a 1D projective map of the design spacing.
3. **Hypotheses.** Every assignment of disjoint candidate rows to row indices and of each
   row's direction (row directions agreeing in the image) is solved by PnP with the given
   camera (IPPE's two solutions when the layout is planar, else SQPnP; LM refinement); the
   layout is reprojected and the other candidates matched to it. A hypothesis is valid when
   its reprojection RMS is at most ``max_rms_px`` and every dot's face (normal
   ``face_normal``) faces the camera.
4. **Symmetry.** Seed 1's rows are equally stepped (row k at ``y = k·r, z = −k·h``), so the
   twelve dots are *coplanar*: a rectangular lattice whose four symmetric labellings (row
   order and point order reversed) fit the dots exactly equally well. Two are rejected
   because they put the faces behind the target; the 180° rotation about the lattice normal
   is told apart by the dots' shapes: each dot's image ellipse predicted from the pose
   (disc of ``dot_diameter_mm`` on a face of normal ``face_normal``) against the measured
   second moments. Frames where that cannot decide (the view along the lattice normal, or a
   missing end row, whose neighbour rows fit shifted by one row) are an ambiguity failure,
   never a wrong order.
5. **Refinement.** Each matched dot is refined by ``detect_dots`` around its reprojected pixel
   (on a patch around it, which gives exactly the whole-image result); the final pose and
   RMS are solved from the refined centroids.

The truth is not read here; tests score the result against it.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from boresim.calib import laser_tolerances as ltol
from boresim.calib.failure import Failure
from boresim.calib.lightplane import detect_dots
from boresim.camera import CameraModel, undistort_normalized
from boresim.transforms import apply, make_T, rodrigues

Array = NDArray[np.float64]

#: Candidate detection runs on the image reduced by the integer factor that brings its short
#: side nearest this (px): dots of a full 1392×1040 frame (≈ 24 px across) become ≈ 8 px.
WORK_MIN_SIDE_PX = 300
#: Smallest dot radius (px of the reduced image) a candidate may have.
MIN_DOT_RADIUS_PX = 1.5
#: Largest dot diameter as a multiple of the diameter for which the whole layout just fits
#: the image's short side (foreshortening of the layout, not of the dots, allows more).
MAX_DOT_SIZE_FACTOR = 2.0
#: Background floor of integer images (DN): three quantisation steps.
MIN_BACKGROUND_DN = 3.0
#: A candidate's area over its moment ellipse's area ``4π√det Σ`` (1 for an ellipse).
FILL_RATIO_RANGE = (0.8, 1.2)
#: Smallest minor/major axis ratio of a candidate (a disc seen ≈ 70° off its normal).
MIN_AXIS_RATIO = 0.35
#: Smallest darkness fraction at a candidate's darkest pixel (the dots: ≈ 0.94).
MIN_PEAK_DARKNESS = 0.7
#: Width of the ring around a candidate that must be lit background, as a fraction of its
#: equivalent radius (at least 2 px of the reduced image).
RING_FRACTION = 0.5
#: Candidates kept (largest integrated darkness ``Σf`` first) when an image has more.
MAX_CANDIDATES = 60
#: A candidate lies on a row line within this fraction of its radius (≥ 1 px).
LINE_TOL_FRACTION = 0.3
#: Neighbour dots of a row differ in area by at most this factor.
ROW_AREA_RATIO = 2.5
#: Most candidate rows and hypotheses examined (more: a failure, not a slow answer).
MAX_ROWS = 40
MAX_HYPOTHESES = 5000
#: A reprojected dot matches a candidate within this fraction of the dot radius (≥ 2 px).
MATCH_TOL_FRACTION = 0.5
#: Hypotheses whose RMS is within ``TIE_RMS_FACTOR·best + TIE_RMS_PX`` tie on geometry.
TIE_RMS_FACTOR = 2.0
TIE_RMS_PX = 0.2
#: Two labellings that tie on geometry are told apart when their dot-shape scores (median
#: affine-invariant distance of predicted and measured ellipses) differ by this much: the
#: wrong one of seed 1's views scores ≈ 0.5–0.7, the right one ≈ 0.05.
SHAPE_MARGIN = 0.15
#: Default plausibility limit on the reprojection RMS (px).
MAX_RMS_PX = 2.0


@dataclass
class DotCandidates:
    """Dark blobs that may be dots (full-image pixels).

    Attributes
    ----------
    centre_px : (M, 2) float64 — centroids, (0, 0) = centre of the top-left pixel.
    area_px : (M,) float64 — areas (px² of the full image).
    cov_px2 : (M, 2, 2) float64 — second moments of the blob's pixels (px²).
    scale : reduction factor of the image they were found in.
    """

    centre_px: Array
    area_px: Array
    cov_px2: Array
    scale: int

    @property
    def radius_px(self) -> Array:
        """(M,) float64 — equivalent radius ``√(area/π)`` (px)."""
        r: Array = np.sqrt(self.area_px / math.pi)
        return r

    def __len__(self) -> int:
        return len(self.centre_px)


@dataclass
class DotResult:
    """Dots of one step-target view, ordered as the target's object points.

    Attributes
    ----------
    points_px : (n_steps, n_points, 2) float64 — pixels; NaN where not found.
    found : (n_steps, n_points) bool.
    T_cam_target : (4, 4) float64 — PnP pose from the found dots (mm).
    rms_px : reprojection RMS of the found dots (px, per point: √mean |Δq|²).
    info : ``n_candidates``, ``n_rows`` (candidate rows), ``n_hypotheses``, ``shape_score``
        and ``runner_up_shape_score`` (inf when no other labelling tied), ``radius_px``
        (median dot radius), ``scale`` (reduction of the candidate image).
    """

    points_px: Array
    found: NDArray[np.bool_]
    T_cam_target: Array
    rms_px: float
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def n_found(self) -> int:
        return int(self.found.sum())


class DotFailure(Failure):
    """No trustworthy dot layout in the image. Falsy; ``reason`` says why."""


# --------------------------------------------------------------------------- candidates


def _noise_floor(img: NDArray[np.float32], noise_dn: float, integer: bool) -> float:
    """Background floor (DN): 3× the noise (given, or estimated from the image), at least
    :data:`MIN_BACKGROUND_DN` for integer images (a 0-DN background estimates no noise)."""
    from boresim.calib.stripe import estimate_noise

    sigma = max(float(noise_dn), estimate_noise(img))
    return max(3.0 * sigma, MIN_BACKGROUND_DN if integer else 0.0, 1e-6)


def _integral(image: NDArray[Any]) -> bool:
    """Digital numbers (integer dtype, or integral float values spanning more than a few DN:
    ``ds.image(f).astype(float)``), judged on a strided sample."""
    if np.issubdtype(image.dtype, np.integer):
        return True
    a = image[::7, ::7]
    return bool(a.size and np.all(np.isfinite(a)) and np.all(a == np.rint(a)) and a.max() >= 8)


def darkness_fraction(
    image: NDArray[np.float32], kernel_px: int, floor_dn: float
) -> tuple[NDArray[np.float32], NDArray[np.bool_]]:
    """Darkness fraction ``f = 1 − I/b`` (0 where the background is not lit) and the lit
    mask ``b > floor_dn``; ``b`` is the grey closing with an elliptic kernel.

    Parameters
    ----------
    image : (H, W) float32 — DN. kernel_px : odd kernel size (px), above the dot diameter.
    floor_dn : background floor (DN).

    Returns
    -------
    f : (H, W) float32 in [0, 1]. lit : (H, W) bool.
    """
    import cv2

    k = int(kernel_px) | 1
    bg = cv2.morphologyEx(
        image, cv2.MORPH_CLOSE, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))
    )
    lit = bg > floor_dn
    f = np.zeros_like(image)
    np.divide(bg - image, bg, out=f, where=lit)
    np.clip(f, 0.0, 1.0, out=f)
    return f, lit


def find_dot_candidates(
    image: ArrayLike,
    noise_dn: float = 0.0,
    *,
    max_diameter_fraction: float,
) -> DotCandidates:
    """Dark elliptic blobs surrounded by lit background (module docstring, step 1).

    Parameters
    ----------
    image : (H, W) — digital numbers.
    noise_dn : image noise std (DN); 0: estimated from the image.
    max_diameter_fraction : largest dot diameter as a fraction of the image's short side.

    Returns
    -------
    DotCandidates (possibly empty), largest integrated darkness first.
    """
    import cv2

    raw = np.asarray(image)
    img = np.asarray(raw, dtype=np.float32)
    h, w = img.shape
    s = max(1, round(min(h, w) / WORK_MIN_SIDE_PX))
    if s > 1:
        hh, ww = h // s, w // s
        img = cv2.resize(img[: hh * s, : ww * s], (ww, hh), interpolation=cv2.INTER_AREA)
    floor = _noise_floor(img, float(noise_dn) / s, _integral(raw))
    hw, ww_ = img.shape
    d_max = max(2.0 * MIN_DOT_RADIUS_PX + 2.0, max_diameter_fraction * min(hw, ww_))
    f, lit = darkness_fraction(img, int(math.ceil(d_max)) + 2, floor)
    dark = ((f >= ltol.DOT_DARK_FRACTION) & lit).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(dark, connectivity=8)
    a_min = math.pi * MIN_DOT_RADIUS_PX**2
    a_max = math.pi * (0.5 * d_max) ** 2
    cents, areas, covs, quality = [], [], [], []
    for i in range(1, n):
        x0, y0, bw, bh, area = (int(v) for v in stats[i])
        if not a_min <= area <= a_max:
            continue
        r_eq = math.sqrt(area / math.pi)
        pad = max(2, math.ceil(RING_FRACTION * r_eq))
        if x0 - pad < 0 or y0 - pad < 0 or x0 + bw + pad > ww_ or y0 + bh + pad > hw:
            continue  # touches the image edge
        sl = (slice(y0 - pad, y0 + bh + pad), slice(x0 - pad, x0 + bw + pad))
        m = labels[sl] == i
        ring = cv2.dilate(
            m.astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * pad + 1,) * 2)
        ).astype(bool) & ~m
        if not lit[sl][ring].all() or float(f[sl][m].max()) < MIN_PEAK_DARKNESS:
            continue
        yy, xx = np.nonzero(m)
        xy = np.stack([xx, yy], axis=1).astype(np.float64)
        c = xy.mean(axis=0)
        C = np.cov(xy.T, bias=True) + np.eye(2) / 12.0  # pixels are squares, not points
        ev = np.linalg.eigvalsh(C)
        if ev[0] <= 0:
            continue
        fill = area / (4.0 * math.pi * math.sqrt(ev[0] * ev[1]))
        ratio = math.sqrt(ev[0] / ev[1])
        if not (FILL_RATIO_RANGE[0] <= fill <= FILL_RATIO_RANGE[1] and ratio >= MIN_AXIS_RATIO):
            continue
        cents.append((c + (x0 - pad, y0 - pad) + 0.5) * s - 0.5)
        areas.append(area * s * s)
        covs.append(C * s * s)
        quality.append(-float(f[sl][m].sum()))
    order = np.argsort(quality, kind="stable")[:MAX_CANDIDATES]
    return DotCandidates(
        np.asarray(cents, dtype=np.float64).reshape(-1, 2)[order],
        np.asarray(areas, dtype=np.float64)[order],
        np.asarray(covs, dtype=np.float64).reshape(-1, 2, 2)[order],
        s,
    )


# --------------------------------------------------------------------------- rows


def _undistorted(camera: CameraModel, q_px: Array) -> Array:
    """Undistorted image points in pixel units of the mean focal length (lines are straight)."""
    xy = undistort_normalized(camera.pixels_to_normalized(q_px), camera.dist)
    out: Array = xy * (0.5 * (camera.fx + camera.fy))
    return out


def _fits_spacing(t: Array, tol: float) -> bool:
    """Positions ``t`` (sorted, px) along a line are the image of equally spaced points:
    a 1D projective map ``t = (αj + β)/(γj + 1)`` fits within ``tol`` (exact for 3)."""
    n = len(t)
    if n <= 3:
        return True
    j = np.arange(n, dtype=np.float64)
    A = np.stack([j, np.ones(n), -j * t], axis=1)
    a, b, g = np.linalg.lstsq(A, t, rcond=None)[0]
    den = g * j + 1.0
    if np.any(den <= 0):
        return False
    return bool(np.max(np.abs((a * j + b) / den - t)) <= tol)


def candidate_rows(p: Array, radius: Array, n_points: int) -> list[tuple[int, ...]]:
    """Sets of ``n_points`` candidates along straight lines, ordered along the line.

    Parameters
    ----------
    p : (M, 2) float64 — undistorted candidate positions (px units).
    radius : (M,) float64 — candidate radii (px).
    n_points : dots per row.

    Returns
    -------
    Row index tuples (direction arbitrary), at most :data:`MAX_ROWS` + 1 (more: too many).
    """
    m = len(p)
    rows: dict[frozenset[int], tuple[tuple[int, ...], float]] = {}
    for a, b in itertools.combinations(range(m), 2):
        d = p[b] - p[a]
        L = float(np.hypot(*d))
        if L <= 0:
            continue
        u = d / L
        dist = np.abs((p - p[a]) @ np.array([-u[1], u[0]]))
        tol = max(1.0, LINE_TOL_FRACTION * 0.5 * float(radius[a] + radius[b]))
        on = np.nonzero(dist <= tol)[0]
        if len(on) < n_points:
            continue
        t = (p[on] - p[a]) @ u
        on, t = on[np.argsort(t)], np.sort(t)
        for sub in itertools.combinations(range(len(on)), n_points):
            idx = on[list(sub)]
            key = frozenset(int(i) for i in idx)
            if key in rows:
                continue
            r = radius[idx]
            if np.max(r[1:] / r[:-1]) ** 2 > ROW_AREA_RATIO:
                continue
            if np.max(r[:-1] / r[1:]) ** 2 > ROW_AREA_RATIO:
                continue
            gaps = np.diff(t[list(sub)])
            if np.any(gaps < 1.5 * (r[1:] + r[:-1])):  # dots of a row do not touch
                continue
            if not _fits_spacing(t[list(sub)], tol):
                continue
            rows[key] = (tuple(int(i) for i in idx), float(np.max(dist[idx])))
            if len(rows) > MAX_ROWS:
                return [v[0] for v in rows.values()]
    return [v[0] for v in sorted(rows.values(), key=lambda v: v[1])]


# --------------------------------------------------------------------------- pose


def _is_planar(X: Array) -> bool:
    sv = np.linalg.svd(X - X.mean(axis=0), compute_uv=False)
    return bool(sv[-1] <= 1e-9 * max(float(sv[0]), 1e-12))


def _pnp(X: Array, xy: Array) -> list[Array]:
    """Poses (4×4) fitting object points ``X`` (N, 3) to undistorted normalised points
    ``xy`` (N, 2): IPPE's two solutions for a planar ``X``, SQPnP's one otherwise (both
    within noise of the least-squares pose; :func:`_refine_lm` polishes the chosen one)."""
    import cv2

    K = np.eye(3)
    Xc = np.ascontiguousarray(X, dtype=np.float64)
    q = np.ascontiguousarray(xy, dtype=np.float64)
    flag = cv2.SOLVEPNP_IPPE if _is_planar(X) else cv2.SOLVEPNP_SQPNP
    try:
        n, rvecs, tvecs, _ = cv2.solvePnPGeneric(Xc, q, K, None, flags=flag)
    except cv2.error:
        return []
    return [
        make_T(rodrigues(rv.ravel()), tv.ravel())
        for rv, tv in zip(rvecs[:n], tvecs[:n], strict=True)
    ]


def _refine_lm(T0: Array, X: Array, xy: Array) -> Array:
    """LM refinement of pose ``T0`` on undistorted normalised points ``xy`` (N, 2)."""
    import cv2

    rv = cv2.Rodrigues(np.ascontiguousarray(T0[:3, :3]))[0]
    tv = np.ascontiguousarray(T0[:3, 3]).reshape(3, 1).copy()
    Xc = np.ascontiguousarray(X, dtype=np.float64)
    rv, tv = cv2.solvePnPRefineLM(Xc, np.ascontiguousarray(xy), np.eye(3), None, rv, tv)
    return make_T(rodrigues(rv.ravel()), tv.ravel())


def _tangent_basis(n: Array) -> tuple[Array, Array]:
    a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(n, a)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(n, e1)


def predicted_dot_cov(
    camera: CameraModel, T: Array, X: Array, normal: Array, radius_mm: float
) -> Array:
    """(N, 2, 2) second moments (px²) of the images of discs of ``radius_mm`` centred at
    ``X`` (N, 3, target frame) on faces of unit ``normal`` (target frame), to first order."""
    e1, e2 = _tangent_basis(normal)
    h = 0.05 * radius_mm
    J = np.empty((len(X), 2, 2))
    for c, e in enumerate((e1, e2)):
        qp = camera.project(apply(T, X + h * e))
        qm = camera.project(apply(T, X - h * e))
        J[:, :, c] = (qp - qm) / (2 * h)
    out: Array = 0.25 * radius_mm**2 * J @ J.transpose(0, 2, 1)
    return out


def shape_distance(C_pred: Array, C_meas: Array) -> Array:
    """(N,) affine-invariant distance of the *shapes* (determinant-normalised) of two sets of
    (N, 2, 2) covariances: ``log(λ_max/λ_min)/√2`` of ``C_pred⁻¹·C_meas``."""
    M = np.linalg.solve(C_pred, C_meas)
    tr = M[:, 0, 0] + M[:, 1, 1]
    det = np.linalg.det(M)
    disc = np.sqrt(np.clip(0.25 * tr**2 - det, 0.0, None))
    lmax, lmin = 0.5 * tr + disc, 0.5 * tr - disc
    with np.errstate(divide="ignore", invalid="ignore"):
        d = np.log(lmax / lmin) / math.sqrt(2.0)
    out: Array = np.where(np.isfinite(d) & (lmin > 0), d, np.inf)
    return out


@dataclass
class _Hypothesis:
    label: NDArray[np.int64]  # (n_steps·n_points,) candidate index per dot, −1 where none
    T: Array
    rms_px: float
    shape: float = math.inf

    @property
    def n_matched(self) -> int:
        return int((self.label >= 0).sum())


def _rms(d: Array) -> float:
    return float(np.sqrt(np.mean(np.sum(d**2, axis=-1)))) if len(d) else math.inf


def _match(q_pred: Array, cand: Array, tol: Array) -> NDArray[np.int64]:
    """One-to-one nearest matches of predicted pixels (N, 2) to candidates (M, 2) within
    ``tol`` (N,) px; −1 where none."""
    D = np.linalg.norm(q_pred[:, None, :] - cand[None, :, :], axis=-1)
    D[~np.isfinite(D)] = np.inf
    lab = np.full(len(q_pred), -1, dtype=np.int64)
    used: set[int] = set()
    for flat in np.argsort(D, axis=None):
        i, j = divmod(int(flat), D.shape[1])
        if not D[i, j] <= tol[i]:
            break
        if lab[i] >= 0 or j in used:
            continue
        lab[i] = j
        used.add(j)
    return lab


def _faces_camera(T: Array, X: Array, normal: Array) -> bool:
    n_c = T[:3, :3] @ normal
    p = apply(T, X)
    return bool(np.all(p[:, 2] > 0) and np.all(p @ n_c < 0))


# --------------------------------------------------------------------------- public


def find_step_target_dots(
    image: ArrayLike,
    object_points_mm: ArrayLike,
    camera: CameraModel,
    noise_dn: float = 0.0,
    *,
    dot_diameter_mm: float = 1.0,
    face_normal: ArrayLike = (0.0, 0.0, -1.0),
    max_rms_px: float = MAX_RMS_PX,
) -> DotResult | DotFailure:
    """Find and order the step target's dark dots in one light-plane image (module docstring).

    Parameters
    ----------
    image : (H, W) — digital numbers (uint16 or float).
    object_points_mm : (n_steps, n_points, 3) float64 — design dot centres, target frame
        (:func:`boresim.geometry.targets.step_target_points`).
    camera : intrinsics; approximate ones do (zero distortion, principal point at the image
        centre, focal length within ≈ 1 %): they only enter row straightness and PnP.
    noise_dn : image noise std (DN); 0: estimated from the image (integer images: ≥ 1 DN).
    dot_diameter_mm : dot diameter (mm).
    face_normal : (3,) normal of the faces carrying the dots, pointing out of the target
        (target frame; boresim's step target: −z, towards the camera side).
    max_rms_px : largest plausible reprojection RMS (px); worse is a failure.

    Returns
    -------
    :class:`DotResult` (``points_px`` in the order of ``object_points_mm``, NaN where a dot
    was not found), or a falsy :class:`DotFailure` with the reason: no or too few candidates,
    no complete rows, no layout within ``max_rms_px``, an ambiguous labelling.
    """
    X = np.asarray(object_points_mm, dtype=np.float64)
    if X.ndim != 3 or X.shape[2] != 3 or X.shape[1] < 3:
        return DotFailure(f"object_points_mm must be (n_steps, n_points ≥ 3, 3), got {X.shape}")
    n_steps, n_points = X.shape[:2]
    Xf = X.reshape(-1, 3)
    normal = np.asarray(face_normal, dtype=np.float64)
    normal = normal / np.linalg.norm(normal)
    img = np.asarray(image)
    if img.ndim != 2:
        return DotFailure(f"image must be (H, W), got {img.shape}")
    extent = float(np.max(np.linalg.norm(Xf[:, None] - Xf[None], axis=-1)))
    cand = find_dot_candidates(
        img, noise_dn, max_diameter_fraction=MAX_DOT_SIZE_FACTOR * dot_diameter_mm / extent
    )
    info: dict[str, Any] = {"n_candidates": len(cand), "scale": cand.scale}
    n_min = max(6, 2 * n_points)
    if len(cand) < n_min:
        return DotFailure(
            f"{len(cand)} dot candidates in the image, need ≥ {n_min} (two complete rows)", info
        )
    p = _undistorted(camera, cand.centre_px)
    rows = candidate_rows(p, cand.radius_px, n_points)
    info["n_rows"] = len(rows)
    if len(rows) > MAX_ROWS:
        return DotFailure(f"more than {MAX_ROWS} candidate rows: too cluttered to assign", info)
    if len(rows) < 2:
        return DotFailure(f"{len(rows)} complete rows of {n_points} collinear dots found", info)
    xy_c = p / (0.5 * (camera.fx + camera.fy))
    hyps, n_tried = _hypotheses(rows, cand, xy_c, X, camera, normal, max_rms_px)
    info["n_hypotheses"] = n_tried
    if n_tried > MAX_HYPOTHESES:
        return DotFailure(f"more than {MAX_HYPOTHESES} row assignments: too cluttered", info)
    if not hyps:
        return DotFailure(
            f"no assignment of the {len(rows)} candidate rows fits the layout within "
            f"{max_rms_px:g} px with the faces towards the camera",
            info,
        )
    best, runner = _choose(hyps, cand, Xf, camera, normal, 0.5 * dot_diameter_mm)
    info["shape_score"] = best.shape
    info["runner_up_shape_score"] = runner.shape if runner is not None else math.inf
    if runner is not None and runner.shape < best.shape + SHAPE_MARGIN:
        return DotFailure(
            f"ambiguous layout: two labellings fit equally ({best.n_matched} dots, RMS "
            f"{best.rms_px:.2f} / {runner.rms_px:.2f} px, dot-shape scores {best.shape:.2f} / "
            f"{runner.shape:.2f})",
            info,
        )
    return _refine(img, best, cand, X, camera, noise_dn, dot_diameter_mm, max_rms_px, info)


def _hypotheses(
    rows: list[tuple[int, ...]],
    cand: DotCandidates,
    xy_c: Array,
    X: Array,
    camera: CameraModel,
    normal: Array,
    max_rms_px: float,
) -> tuple[list[_Hypothesis], int]:
    """Valid hypotheses of the largest number of complete rows that has any, and the number
    of PnP problems tried."""
    n_steps, n_points = X.shape[:2]
    Xf = X.reshape(-1, 3)
    tol = np.maximum(2.0, MATCH_TOL_FRACTION * float(np.median(cand.radius_px)))
    tol_v = np.full(len(Xf), tol)
    dirs = [cand.centre_px[r[-1]] - cand.centre_px[r[0]] for r in rows]
    n_tried = 0
    for q in range(min(n_steps, len(rows)), 1, -1):
        out: list[_Hypothesis] = []
        for combo in itertools.combinations(range(len(rows)), q):
            members = [i for c in combo for i in rows[c]]
            if len(set(members)) != len(members):
                continue
            d0 = dirs[combo[0]]
            # rows are parallel in space: their image directions agree in sense (when the
            # lines are not far from parallel in the image, else both senses are tried)
            senses: list[list[bool]] = []
            for c in combo[1:]:
                cos = float(d0 @ dirs[c]) / (np.linalg.norm(d0) * np.linalg.norm(dirs[c]))
                senses.append([cos < 0] if abs(cos) > 0.5 else [False, True])
            for ks in itertools.permutations(range(n_steps), q):
                for flip0 in (False, True):
                    for rest in itertools.product(*senses):
                        n_tried += 1
                        if n_tried > MAX_HYPOTHESES:
                            return out, n_tried
                        flips = [flip0, *(flip0 ^ r for r in rest)]
                        obj, idx = [], []
                        for c, k, fl in zip(combo, ks, flips, strict=True):
                            r = rows[c][::-1] if fl else rows[c]
                            obj.append(X[k])
                            idx.extend(r)
                        Xh = np.concatenate(obj)
                        for T in _pnp(Xh, xy_c[idx]):
                            h = _evaluate(T, Xf, Xh, idx, cand, camera, normal, tol_v)
                            if h is not None and h.rms_px <= max_rms_px:
                                out.append(h)
        if out:
            return out, n_tried
    return [], n_tried


def _evaluate(
    T: Array,
    Xf: Array,
    Xh: Array,
    idx: list[int],
    cand: DotCandidates,
    camera: CameraModel,
    normal: Array,
    tol_v: Array,
) -> _Hypothesis | None:
    """Check a pose of a row assignment, match the other candidates, re-solve."""
    if not _faces_camera(T, Xh, normal):
        return None
    q0 = camera.project(apply(T, Xh))
    if _rms(q0 - cand.centre_px[idx]) > 4 * MAX_RMS_PX:
        return None
    lab = _match(camera.project(apply(T, Xf)), cand.centre_px, tol_v)
    ok = lab >= 0
    if ok.sum() > len(idx):
        xy = _undistorted(camera, cand.centre_px[lab[ok]]) / (0.5 * (camera.fx + camera.fy))
        sols = [S for S in _pnp(Xf[ok], xy) if _faces_camera(S, Xf[ok], normal)]
        if not sols:
            return None
        q_ok = cand.centre_px[lab[ok]]
        T = min(sols, key=lambda S: _rms(camera.project(apply(S, Xf[ok])) - q_ok))
    if not _faces_camera(T, Xf[ok], normal):
        return None
    rms = _rms(camera.project(apply(T, Xf[ok])) - cand.centre_px[lab[ok]])
    return _Hypothesis(lab, T, rms)


def _choose(
    hyps: list[_Hypothesis],
    cand: DotCandidates,
    Xf: Array,
    camera: CameraModel,
    normal: Array,
    radius_mm: float,
) -> tuple[_Hypothesis, _Hypothesis | None]:
    """The best hypothesis (most dots, geometry tie, best dot shapes; per labelling the
    lowest-RMS pose) and the best one of another labelling that ties with it (or None)."""
    n_max = max(h.n_matched for h in hyps)
    per_label: dict[bytes, _Hypothesis] = {}
    for h in hyps:
        if h.n_matched != n_max:
            continue
        key = h.label.tobytes()
        if key not in per_label or h.rms_px < per_label[key].rms_px:
            per_label[key] = h
    cands = list(per_label.values())
    rms_min = min(h.rms_px for h in cands)
    cands = [h for h in cands if h.rms_px <= TIE_RMS_FACTOR * rms_min + TIE_RMS_PX]
    for h in cands:
        ok = h.label >= 0
        C_pred = predicted_dot_cov(camera, h.T, Xf[ok], normal, radius_mm)
        h.shape = float(np.median(shape_distance(C_pred, cand.cov_px2[h.label[ok]])))
    cands.sort(key=lambda h: h.shape)
    return cands[0], (cands[1] if len(cands) > 1 else None)


def _refine(
    img: NDArray[Any],
    best: _Hypothesis,
    cand: DotCandidates,
    X: Array,
    camera: CameraModel,
    noise_dn: float,
    dot_diameter_mm: float,
    max_rms_px: float,
    info: dict[str, Any],
) -> DotResult | DotFailure:
    """Refine the matched dots with ``detect_dots`` around their reprojections; final pose."""
    n_steps, n_points = X.shape[:2]
    Xf = X.reshape(-1, 3)
    ok = best.label >= 0
    Pc = apply(best.T, Xf)
    q_pred = camera.project(Pc)
    r_px = 0.5 * dot_diameter_mm * 0.5 * (camera.fx + camera.fy) / Pc[:, 2]
    r = max(float(np.median(r_px[ok])), 1.5)
    info["radius_px"] = r
    h, w = img.shape
    k = int(2 * math.ceil(2.5 * r) + 1)  # detect_dots' closing kernel
    pad = math.ceil(2 * r) + k + 1
    q = np.full((len(Xf), 2), np.nan)
    for i in np.nonzero(ok)[0]:
        u0, v0 = round(float(q_pred[i, 0])), round(float(q_pred[i, 1]))
        x0, y0 = max(0, u0 - pad), max(0, v0 - pad)
        patch = img[y0 : min(h, v0 + pad + 1), x0 : min(w, u0 + pad + 1)]
        qi = detect_dots(patch, q_pred[i : i + 1] - (x0, y0), r, noise_dn)[0] + (x0, y0)
        if np.all(np.isfinite(qi)) and np.hypot(*(qi - cand.centre_px[best.label[i]])) <= r:
            q[i] = qi
    found = np.all(np.isfinite(q), axis=1)
    if found.sum() < max(6, 2 * n_points):
        return DotFailure(f"{int(found.sum())} dots refined, need ≥ {max(6, 2 * n_points)}", info)
    xy = _undistorted(camera, q[found]) / (0.5 * (camera.fx + camera.fy))
    T = _refine_lm(best.T, Xf[found], xy)
    rms = _rms(camera.project(apply(T, Xf[found])) - q[found])
    info["candidate_rms_px"] = best.rms_px
    if rms > max_rms_px:
        return DotFailure(f"reprojection RMS {rms:.2f} px of the refined dots > {max_rms_px:g}")
    return DotResult(
        q.reshape(n_steps, n_points, 2), found.reshape(n_steps, n_points), T, rms, info
    )
