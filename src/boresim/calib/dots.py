"""The feature dots of seed 1's step target found in a light-plane image alone (no truth).

:func:`find_step_target_dots` replaces the truth pixels that seeded
:func:`detect_dots`: a real rig knows the target's design and an
approximate camera, nothing about where the dots are. Chain:

1. **Candidates.** The darkness fraction ``f = 1 − I/b`` of a grey closing ``b`` (the
   normalisation of ``detect_dots``), on the image reduced to a short side of ≈ 300 px
   (lightly smoothed for the segmentation), kept where ``f ≥ DOT_DARK_FRACTION`` and the
   background is lit (``b`` above three times the noise, and above 3 DN for images of
   digital numbers). Connected components are dots when their area is plausible for a dot
   whose whole layout fits the image, they are ellipses (area equal to that of their moment
   ellipse, axis ratio ≥ ``MIN_AXIS_RATIO``) and a ring around them is lit background inside
   the image: noise specks, discs cut by the image edge, the black outside the mirror
   aperture and the filled concave corners of the target's silhouette all fail one of these.
2. **Rows.** The dots lie in ``n_steps`` rows of ``n_points`` collinear, equally spaced
   points. Candidate rows are sets of ``n_points`` candidates of similar size on a straight
   line of the undistorted image, their positions along it a 1D projective image of equal
   spacing.
3. **Hypotheses.** Every assignment of disjoint candidate rows (of similar dot size) to row
   indices and directions (the row directions agreeing in the image: the rows are parallel)
   is solved by PnP with the given camera (IPPE's two solutions when the layout is planar,
   else SQPnP); the layout is reprojected, the other candidates matched to it and the pose
   solved again. A hypothesis is valid when its reprojection RMS is at most ``max_rms_px``
   and every dot's face (normal ``face_normal``) faces the camera. With fewer complete rows
   than steps, the hypotheses of fewer rows are tried (at least two rows).
4. **Symmetry.** Seed 1's rows are equally stepped (row k at ``y = k·r, z = −k·h``), so its
   twelve dots are *coplanar*: a rectangular lattice whose four symmetric labellings (row
   order, point order, both reversed) fit the dots exactly equally well. The two
   reflections turn the faces away from the camera (rejected above); the 180° rotation about
   the lattice normal is told apart by the dots' shapes: the image ellipse of each dot
   predicted from the pose (a disc on a face of normal ``face_normal``) against the blob's
   second moments. The hypotheses with the most matched dots and an RMS tied with the best
   are ranked by that shape score; when two labellings stay within ``SHAPE_MARGIN`` (a view
   along the lattice normal, or a missing end row: rows (0, 1) and (1, 2) are the same pair
   shifted by one row) the answer is an ambiguity failure, never a guess.
5. **Refinement.** Each matched dot is refined by ``detect_dots`` around its reprojected
   pixel on a patch around the row (the patch margin is the closing's reach, so the result
   is that of the whole image, to float rounding); a refined centroid farther than a dot
   radius from its blob is dropped. The pose (LM) and the RMS are solved from the refined
   centroids.

The truth is not read here; tests score the result against it.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from boresim.calib.failure import Failure
from boresim.calib.laser import tolerances as ltol
from boresim.camera import CameraModel, undistort_normalized
from boresim.transforms import apply, make_T

Array = NDArray[np.float64]

#: Candidates are searched in the image reduced by the integer factor that brings its short
#: side nearest this (px): the dots of a full 1392×1040 frame (≈ 24 px across) become ≈ 8 px.
WORK_SIDE_PX = 300
#: Gaussian smoothing (px of the reduced image) of the image the candidates are segmented in:
#: noise specks of dim faces would otherwise break the dots' outlines (their centroids and
#: shapes are measured unsmoothed, the refinement is not smoothed).
SMOOTH_SIGMA_PX = 0.8
#: Smallest dot radius (px of the reduced image) a candidate may have.
MIN_DOT_RADIUS_PX = 1.5
#: Largest dot diameter, as a multiple of the one for which the layout just spans the image's
#: short side (the layout may be foreshortened, its dots less so).
MAX_DOT_SIZE_FACTOR = 2.0
#: Background floor of images of digital numbers (DN): three quantisation steps.
MIN_BACKGROUND_DN = 3.0
#: A candidate's area over that of its moment ellipse, ``4π√det Σ`` (1 for an ellipse).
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
#: A candidate lies on a row's line within this fraction of its radius (at least 1 px).
LINE_TOL_FRACTION = 0.3
#: Neighbouring dots of a row differ in area by at most this factor.
ROW_AREA_RATIO = 2.5
#: The rows of one hypothesis differ in mean dot radius by at most this factor (the target's
#: depth range and foreshortening; noise specks are smaller than dots).
ROW_SET_RADIUS_RATIO = 1.6
#: Most candidate rows and row assignments examined (more: a failure, not a slow answer).
MAX_ROWS = 40
MAX_HYPOTHESES = 2000
#: A reprojected dot matches a candidate within this fraction of the median candidate
#: radius (at least 2 px).
MATCH_TOL_FRACTION = 0.5
#: Hypotheses whose RMS is within ``TIE_RMS_FACTOR·best + TIE_RMS_PX`` tie on geometry.
TIE_RMS_FACTOR = 2.0
TIE_RMS_PX = 0.2
#: Labellings that tie on geometry are told apart when their dot-shape scores (median
#: distance of predicted and measured ellipse shapes, :func:`shape_distance`) differ by this
#: much. Seed 1's nine frames at full, half and quarter size, true and nominal camera: the
#: right labelling scores ≤ 0.15, the 180°-rotated one ≥ 0.36.
SHAPE_MARGIN = 0.15
#: Default plausibility limit of the reprojection RMS (px).
MAX_RMS_PX = 2.0


@dataclass
class DotCandidates:
    """Dark blobs that may be dots, in pixels of the full image.

    Attributes
    ----------
    centre_px : (M, 2) float64 — centroids, (0, 0) = centre of the top-left pixel.
    area_px : (M,) float64 — areas (px²).
    cov_px2 : (M, 2, 2) float64 — second moments of the blobs' pixels (px²).
    scale : reduction factor of the image they were found in.
    """

    centre_px: Array
    area_px: Array
    cov_px2: Array
    scale: int

    @property
    def radius_px(self) -> Array:
        """(M,) float64 — equivalent radii ``√(area/π)`` (px)."""
        r: Array = np.sqrt(self.area_px / math.pi)
        return r

    def __len__(self) -> int:
        return len(self.centre_px)


@dataclass
class DotResult:
    """Dots of one step-target view, in the order of the target's object points.

    Attributes
    ----------
    points_px : (n_steps, n_points, 2) float64 — pixels; NaN where not found.
    found : (n_steps, n_points) bool.
    T_cam_target : (4, 4) float64 — PnP pose of the found dots (mm).
    rms_px : reprojection RMS of the found dots (px, ``√mean |Δq|²`` per point).
    info : ``n_candidates``, ``scale`` (reduction of the candidate image), ``n_rows``
        (candidate rows), ``n_hypotheses`` (row assignments tried), ``shape_score`` and
        ``runner_up_shape_score`` (best of another labelling that tied on geometry; inf when
        none), ``candidate_rms_px`` (RMS of the unrefined blobs), ``radius_px`` (dot radius
        from the pose).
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


def detect_dots(
    image: ArrayLike, expected_px: ArrayLike, radius_px: float, noise_dn: float = 0.0
) -> Array:
    """Blob centroids (px) of dark feature points near their expected pixels.

    The background ``b`` is a grey closing of the image (removes dark spots smaller than the
    kernel); a pixel's darkness is the *fraction* ``f = 1 − I/b`` of the background it
    lacks, kept where ``f ≥ DOT_DARK_FRACTION`` and ``b > 3·noise_dn``. Normalising by the
    local background makes the disc uniform under shading: the absolute darkness ``b − I``
    pulled centroids 0.3–0.6 px towards the brighter side on treads shaded by the next
    step's riser (measured on rendered frames). The centroid is ``f``-weighted within
    ``2·radius_px`` of each expected point (correspondence by proximity: a real rig would
    use coded marks or a coarse pose).

    Parameters
    ----------
    image : (H, W) — digital numbers.
    expected_px : (N, 2) float64 — approximate pixels of the points.
    radius_px : disc radius in the image (px).
    noise_dn : image noise std (DN); darker backgrounds are ignored.

    Returns
    -------
    (N, 2) float64 — pixels, (0, 0) = centre of the top-left pixel; NaN where none.
    """
    import cv2

    img = np.asarray(image, dtype=np.float32)
    k = int(2 * math.ceil(2.5 * radius_px) + 1)
    bg = cv2.morphologyEx(
        img, cv2.MORPH_CLOSE, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))
    )
    ok_bg = bg > max(3.0 * float(noise_dn), 1e-6)
    frac = np.zeros_like(img)
    np.divide(bg - img, bg, out=frac, where=ok_bg)
    frac = np.clip(frac, 0.0, 1.0)
    frac[frac < ltol.DOT_DARK_FRACTION] = 0.0
    q = np.asarray(expected_px, dtype=np.float64).reshape(-1, 2)
    out = np.full_like(q, np.nan)
    h, w = img.shape
    win = math.ceil(2 * radius_px)
    yy, xx = np.mgrid[-win : win + 1, -win : win + 1]
    for i, (u, v) in enumerate(q):
        if not (np.isfinite(u) and win <= u < w - win and win <= v < h - win):
            continue
        u0, v0 = round(u), round(v)
        patch = frac[v0 - win : v0 + win + 1, u0 - win : u0 + win + 1]
        s = patch.sum()
        if s <= 0:
            continue
        out[i] = (u0 + (xx * patch).sum() / s, v0 + (yy * patch).sum() / s)
    return out


def _digital_numbers(image: NDArray[Any]) -> bool:
    """Whether ``image`` holds digital numbers: an integer dtype, or integral float values
    reaching a few DN (``ds.image(f).astype(float)``), judged on a strided sample."""
    if np.issubdtype(image.dtype, np.integer):
        return True
    a = image[::7, ::7]
    return bool(a.size and np.all(np.isfinite(a)) and np.all(a == np.rint(a)) and a.max() >= 8)


def darkness_fraction(
    image: NDArray[np.float32], kernel_px: int, floor_dn: float
) -> tuple[NDArray[np.float32], NDArray[np.bool_]]:
    """Darkness fraction ``f = 1 − I/b`` and the lit mask ``b > floor_dn``; ``b`` is the grey
    closing of the image with an elliptic kernel (removes dark spots smaller than it).

    Parameters
    ----------
    image : (H, W) float32 — DN. kernel_px : kernel size (px, made odd), above a dot's size.
    floor_dn : background floor (DN).

    Returns
    -------
    f : (H, W) float32 in [0, 1], 0 where not lit. lit : (H, W) bool.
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


def _moments(mask: NDArray[np.bool_]) -> tuple[Array, Array]:
    """Centroid (2,) and second moments (2, 2) of a mask's pixels (x, y; px, px²); pixels
    are squares, not points (+1/12 per axis)."""
    yy, xx = np.nonzero(mask)
    xy = np.stack([xx, yy], axis=1).astype(np.float64)
    C: Array = np.cov(xy.T, bias=True) + np.eye(2) / 12.0
    return xy.mean(axis=0), C


def find_dot_candidates(
    image: ArrayLike, noise_dn: float = 0.0, *, max_diameter_fraction: float
) -> DotCandidates:
    """Dark elliptic blobs surrounded by lit background (module docstring, step 1).

    Parameters
    ----------
    image : (H, W) — digital numbers.
    noise_dn : image noise std (DN); the image's own estimate when larger.
    max_diameter_fraction : largest dot diameter as a fraction of the image's short side.

    Returns
    -------
    DotCandidates (possibly empty), largest integrated darkness first.
    """
    import cv2

    from boresim.calib.stripe import estimate_noise

    raw = np.asarray(image)
    img: NDArray[np.float32] = np.asarray(raw, dtype=np.float32)
    h, w = img.shape
    s = max(1, round(min(h, w) / WORK_SIDE_PX))
    if s > 1:
        hs, ws = h // s, w // s
        img = np.asarray(
            cv2.resize(img[: hs * s, : ws * s], (ws, hs), interpolation=cv2.INTER_AREA),
            dtype=np.float32,
        )
    sigma = max(float(noise_dn) / s, estimate_noise(img))
    floor = max(3.0 * sigma, MIN_BACKGROUND_DN if _digital_numbers(raw) else 0.0, 1e-6)
    hs, ws = img.shape
    d_max = max(2.0 * MIN_DOT_RADIUS_PX + 2.0, max_diameter_fraction * min(hs, ws))
    kernel = math.ceil(d_max) + 2
    # components on the smoothed image, shapes and centroids from the unsmoothed one:
    # smoothing rounds dots a few pixels across, and their shapes tell the lattice's
    # symmetric labellings apart
    f_raw = darkness_fraction(img, kernel, floor)[0]
    smooth = np.asarray(cv2.GaussianBlur(img, (0, 0), SMOOTH_SIGMA_PX), dtype=np.float32)
    f, lit = darkness_fraction(smooth, kernel, floor)
    near = cv2.getStructuringElement(cv2.MORPH_RECT, (3, 3))
    dark = ((f >= ltol.DOT_DARK_FRACTION) & lit).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(dark, connectivity=8)
    a_min, a_max = math.pi * MIN_DOT_RADIUS_PX**2, math.pi * (0.5 * d_max) ** 2
    cents, areas, covs, weight = [], [], [], []
    for i in range(1, n):
        x0, y0, bw, bh, area = (int(v) for v in stats[i])
        if not a_min <= area <= a_max:
            continue
        pad = max(2, math.ceil(RING_FRACTION * math.sqrt(area / math.pi)))
        if x0 < pad or y0 < pad or x0 + bw + pad > ws or y0 + bh + pad > hs:
            continue  # at the image edge: maybe a cut disc
        sl = (slice(y0 - pad, y0 + bh + pad), slice(x0 - pad, x0 + bw + pad))
        m = labels[sl] == i
        disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * pad + 1, 2 * pad + 1))
        ring = cv2.dilate(m.astype(np.uint8), disc).astype(bool) & ~m
        if not lit[sl][ring].all() or float(f[sl][m].max()) < MIN_PEAK_DARKNESS:
            continue
        C = _moments(m)[1]
        ev = np.linalg.eigvalsh(C)
        fill = area / (4.0 * math.pi * math.sqrt(max(ev[0] * ev[1], 1e-12)))
        if not FILL_RATIO_RANGE[0] <= fill <= FILL_RATIO_RANGE[1]:
            continue
        if math.sqrt(max(ev[0], 0.0) / ev[1]) < MIN_AXIS_RATIO:
            continue
        m_raw = f_raw[sl] >= ltol.DOT_DARK_FRACTION
        m_raw &= cv2.dilate(m.astype(np.uint8), near).astype(bool)
        c, C = _moments(m_raw if m_raw.sum() >= a_min else m)
        cents.append((c + (x0 - pad, y0 - pad) + 0.5) * s - 0.5)
        areas.append(area * s * s)
        covs.append(C * s * s)
        weight.append(float(f[sl][m].sum()))
    order = np.argsort(-np.asarray(weight), kind="stable")[:MAX_CANDIDATES]
    return DotCandidates(
        np.asarray(cents, dtype=np.float64).reshape(-1, 2)[order],
        np.asarray(areas, dtype=np.float64)[order],
        np.asarray(covs, dtype=np.float64).reshape(-1, 2, 2)[order],
        s,
    )


# --------------------------------------------------------------------------- rows


def _normalised(camera: CameraModel, q_px: Array) -> Array:
    """(N, 2) undistorted normalised coordinates of pixels (lines are straight)."""
    return undistort_normalized(camera.pixels_to_normalized(q_px), camera.dist)


def _fits_spacing(t: Array, tol: float) -> bool:
    """Positions ``t`` (sorted, px) along a line are the image of equally spaced points: a 1D
    projective map ``t = (αj + β)/(γj + 1)`` fits them within ``tol`` (exactly for three)."""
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
    p : (M, 2) float64 — undistorted candidate positions (px: normalised × focal length).
    radius : (M,) float64 — candidate radii (px).
    n_points : dots per row.

    Returns
    -------
    Index tuples (direction arbitrary), straightest first; more than :data:`MAX_ROWS` means
    the search stopped there.
    """
    rows: dict[frozenset[int], tuple[tuple[int, ...], float]] = {}
    for a, b in itertools.combinations(range(len(p)), 2):
        d = p[b] - p[a]
        L = float(np.hypot(d[0], d[1]))
        if L <= 0:
            continue
        u = d / L
        dist = np.abs((p - p[a]) @ np.array([-u[1], u[0]]))
        tol = max(1.0, LINE_TOL_FRACTION * 0.5 * float(radius[a] + radius[b]))
        on = np.nonzero(dist <= tol)[0]
        if len(on) < n_points:
            continue
        t_on = (p[on] - p[a]) @ u
        srt = np.argsort(t_on)
        on, t_on = on[srt], t_on[srt]
        for sub in itertools.combinations(range(len(on)), n_points):
            idx, t = on[list(sub)], t_on[list(sub)]
            key = frozenset(int(i) for i in idx)
            if key in rows:
                continue
            r = radius[idx]
            if np.max(np.maximum(r[1:] / r[:-1], r[:-1] / r[1:])) ** 2 > ROW_AREA_RATIO:
                continue
            if np.any(np.diff(t) < 1.5 * (r[1:] + r[:-1])):  # a row's dots are apart
                continue
            if not _fits_spacing(t, tol):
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
    """Poses (4×4) fitting object points ``X`` (N, 3) to undistorted normalised points ``xy``
    (N, 2): IPPE's two solutions for a planar ``X``, SQPnP's one otherwise (within the noise
    of the least-squares pose; :func:`_refine_lm` polishes the one kept)."""
    import cv2

    Xc = np.ascontiguousarray(X, dtype=np.float64)
    q = np.ascontiguousarray(xy, dtype=np.float64)
    flag = cv2.SOLVEPNP_IPPE if _is_planar(X) else cv2.SOLVEPNP_SQPNP
    try:
        n, rvecs, tvecs, _ = cv2.solvePnPGeneric(Xc, q, np.eye(3), None, flags=flag)
    except cv2.error:
        return []
    return [
        make_T(cv2.Rodrigues(rv)[0], tv.ravel())
        for rv, tv in zip(rvecs[:n], tvecs[:n], strict=True)
    ]


def _refine_lm(T0: Array, X: Array, xy: Array) -> Array:
    """Levenberg–Marquardt refinement of pose ``T0`` on undistorted normalised points."""
    import cv2

    rv = np.asarray(cv2.Rodrigues(np.ascontiguousarray(T0[:3, :3]))[0], dtype=np.float64)
    tv = np.ascontiguousarray(T0[:3, 3], dtype=np.float64).reshape(3, 1).copy()
    Xc = np.ascontiguousarray(X, dtype=np.float64)
    rv2, tv2 = cv2.solvePnPRefineLM(Xc, np.ascontiguousarray(xy), np.eye(3), None, rv, tv)
    return make_T(cv2.Rodrigues(rv2)[0], np.asarray(tv2).ravel())


def _rms(d: Array) -> float:
    return float(np.sqrt(np.mean(np.sum(d**2, axis=-1)))) if len(d) else math.inf


def _faces_camera(T: Array, X: Array, normal: Array) -> bool:
    """Every point in front of the camera on a face (``normal``, target frame) seen from the
    front."""
    p = apply(T, X)
    return bool(np.all(p[:, 2] > 0) and np.all(p @ (T[:3, :3] @ normal) < 0))


def _tangent_basis(n: Array) -> tuple[Array, Array]:
    a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(n, a)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(n, e1)


def predicted_dot_cov(
    camera: CameraModel, T: Array, X: Array, normal: Array, radius_mm: float
) -> Array:
    """Second moments of the images of discs, to first order.

    Parameters
    ----------
    camera : intrinsics. T : (4, 4) T_cam_target.
    X : (N, 3) float64 — disc centres (mm, target frame).
    normal : (3,) unit face normal (target frame). radius_mm : disc radius (mm).

    Returns
    -------
    (N, 2, 2) float64 — ``(ρ²/4)·J·Jᵀ`` (px²), J the image Jacobian along two in-face axes.
    """
    e1, e2 = _tangent_basis(normal)
    h = 0.05 * radius_mm
    J = np.empty((len(X), 2, 2))
    for c, e in enumerate((e1, e2)):
        J[:, :, c] = (camera.project(apply(T, X + h * e)) - camera.project(apply(T, X - h * e))) / (
            2 * h
        )
    out: Array = 0.25 * radius_mm**2 * J @ J.transpose(0, 2, 1)
    return out


def shape_distance(C_a: Array, C_b: Array) -> Array:
    """(N,) distance of the *shapes* of two sets of (N, 2, 2) covariances (sizes ignored):
    ``log(λ_max/λ_min)/√2`` of ``C_a⁻¹·C_b``, the affine-invariant distance of the two
    matrices scaled to unit determinant; inf for degenerate ones."""
    M = np.linalg.solve(C_a, C_b)
    tr = M[:, 0, 0] + M[:, 1, 1]
    det = np.linalg.det(M)
    disc = np.sqrt(np.clip(0.25 * tr**2 - det, 0.0, None))
    lmax, lmin = 0.5 * tr + disc, 0.5 * tr - disc
    with np.errstate(divide="ignore", invalid="ignore"):
        d = np.log(lmax / lmin) / math.sqrt(2.0)
    out: Array = np.where(np.isfinite(d) & (lmin > 0), d, np.inf)
    return out


# --------------------------------------------------------------------------- hypotheses


@dataclass
class _Hypothesis:
    label: NDArray[np.int64]  # (n_steps·n_points,) candidate index per dot; −1 where none
    T: Array
    rms_px: float
    shape: float = math.inf

    @property
    def n_matched(self) -> int:
        return int((self.label >= 0).sum())


def _match(q_pred: Array, cand: Array, tol_px: float) -> NDArray[np.int64]:
    """One-to-one nearest matches of predicted pixels (N, 2) to candidates (M, 2) within
    ``tol_px``; −1 where none."""
    D = np.linalg.norm(q_pred[:, None, :] - cand[None, :, :], axis=-1)
    D[~np.isfinite(D)] = np.inf
    lab = np.full(len(q_pred), -1, dtype=np.int64)
    used: set[int] = set()
    for flat in np.argsort(D, axis=None):
        i, j = divmod(int(flat), D.shape[1])
        if not D[i, j] <= tol_px:
            break
        if lab[i] < 0 and j not in used:
            lab[i] = j
            used.add(j)
    return lab


@dataclass
class _Problem:
    """What every hypothesis of one image shares."""

    X: Array  # (n_steps, n_points, 3)
    cand: DotCandidates
    xy: Array  # (M, 2) undistorted normalised candidate positions
    camera: CameraModel
    normal: Array
    max_rms_px: float
    tol_px: float

    def evaluate(self, T: Array, Xh: Array, idx: list[int]) -> _Hypothesis | None:
        """A pose of a row assignment (object points ``Xh``, candidates ``idx``): checked,
        the other candidates matched to the reprojected layout, solved again."""
        cam, q = self.camera, self.cand.centre_px
        if not _faces_camera(T, Xh, self.normal):
            return None
        if _rms(cam.project(apply(T, Xh)) - q[idx]) > self.max_rms_px:
            return None
        Xf = self.X.reshape(-1, 3)
        lab = _match(cam.project(apply(T, Xf)), q, self.tol_px)
        ok = lab >= 0
        if ok.sum() > len(idx):
            sols = [
                S for S in _pnp(Xf[ok], self.xy[lab[ok]]) if _faces_camera(S, Xf[ok], self.normal)
            ]
            if not sols:
                return None
            T = min(sols, key=lambda S: _rms(cam.project(apply(S, Xf[ok])) - q[lab[ok]]))
        rms = _rms(cam.project(apply(T, Xf[ok])) - q[lab[ok]])
        return _Hypothesis(lab, T, rms) if rms <= self.max_rms_px else None


def _hypotheses(pb: _Problem, rows: list[tuple[int, ...]]) -> tuple[list[_Hypothesis], int]:
    """Valid hypotheses of the most complete rows (≥ 2) that give any, and the number of row
    assignments tried (more than :data:`MAX_HYPOTHESES`: stopped)."""
    n_steps = pb.X.shape[0]
    q = pb.cand.centre_px
    dirs = [q[r[-1]] - q[r[0]] for r in rows]
    row_r = [float(np.mean(pb.cand.radius_px[list(r)])) for r in rows]
    n_tried = 0
    for n_rows in range(min(n_steps, len(rows)), 1, -1):
        out: list[_Hypothesis] = []
        for combo in itertools.combinations(range(len(rows)), n_rows):
            members = [i for c in combo for i in rows[c]]
            rr = [row_r[c] for c in combo]
            if len(set(members)) != len(members) or max(rr) > ROW_SET_RADIUS_RATIO * min(rr):
                continue
            # parallel rows: image directions agree in sense (both tried where the image
            # lines are far from parallel)
            d0 = dirs[combo[0]]
            senses: list[list[bool]] = []
            for c in combo[1:]:
                cos = float(d0 @ dirs[c]) / float(np.linalg.norm(d0) * np.linalg.norm(dirs[c]))
                senses.append([cos < 0] if abs(cos) > 0.5 else [False, True])
            for ks in itertools.permutations(range(n_steps), n_rows):
                for flip0, rest in itertools.product((False, True), itertools.product(*senses)):
                    n_tried += 1
                    if n_tried > MAX_HYPOTHESES:
                        return out, n_tried
                    flips = [flip0, *(flip0 ^ r for r in rest)]
                    idx: list[int] = []
                    for c, fl in zip(combo, flips, strict=True):
                        idx.extend(rows[c][::-1] if fl else rows[c])
                    Xh = pb.X[list(ks)].reshape(-1, 3)
                    for T in _pnp(Xh, pb.xy[idx]):
                        h = pb.evaluate(T, Xh, idx)
                        if h is not None:
                            out.append(h)
        if out:
            return out, n_tried
    return [], n_tried


def _choose(
    pb: _Problem, hyps: list[_Hypothesis], radius_mm: float
) -> tuple[_Hypothesis, _Hypothesis | None]:
    """The best hypothesis (most matched dots; RMS tied with the best; best dot shapes; per
    labelling its lowest-RMS pose) and the best of another labelling that ties with it on
    geometry (None when none)."""
    n_max = max(h.n_matched for h in hyps)
    per_label: dict[bytes, _Hypothesis] = {}
    for h in hyps:
        key = h.label.tobytes()
        if h.n_matched == n_max and (key not in per_label or h.rms_px < per_label[key].rms_px):
            per_label[key] = h
    rms_min = min(h.rms_px for h in per_label.values())
    tied = [h for h in per_label.values() if h.rms_px <= TIE_RMS_FACTOR * rms_min + TIE_RMS_PX]
    Xf = pb.X.reshape(-1, 3)
    for h in tied:
        ok = h.label >= 0
        C = predicted_dot_cov(pb.camera, h.T, Xf[ok], pb.normal, radius_mm)
        h.shape = float(np.median(shape_distance(C, pb.cand.cov_px2[h.label[ok]])))
    tied.sort(key=lambda h: h.shape)
    return tied[0], (tied[1] if len(tied) > 1 else None)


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
    """Find the step target's dark dots in one light-plane image and order them by the
    target's layout, from the image alone (module docstring).

    Parameters
    ----------
    image : (H, W) — digital numbers (uint16, or float).
    object_points_mm : (n_steps, n_points, 3) float64 — design dot centres, target frame
        (:func:`boresim.geometry.targets.step_target_points`).
    camera : intrinsics; approximate ones do (no distortion, principal point at the image
        centre, focal length within ≈ 1 %): they enter the rows' straightness and the PnP.
    noise_dn : image noise std (DN); the image's own estimate when larger.
    dot_diameter_mm : dot diameter (mm).
    face_normal : (3,) normal of the faces carrying the dots, out of the target (target
        frame; boresim's step target: −z, towards the camera).
    max_rms_px : largest plausible reprojection RMS (px); worse is a failure.

    Returns
    -------
    :class:`DotResult` (``points_px`` in the order of ``object_points_mm``, NaN where a dot
    was not found), or a falsy :class:`DotFailure` whose reason names what is missing: dot
    candidates, complete rows, an assignment within ``max_rms_px``, an unambiguous
    labelling, refined dots.
    """
    X = np.asarray(object_points_mm, dtype=np.float64)
    if X.ndim != 3 or X.shape[2] != 3 or X.shape[1] < 3:
        return DotFailure(f"object_points_mm must be (n_steps, n_points ≥ 3, 3), got {X.shape}")
    img = np.asarray(image)
    if img.ndim != 2:
        return DotFailure(f"image must be (H, W), got shape {img.shape}")
    n_points = X.shape[1]
    Xf = X.reshape(-1, 3)
    normal = np.asarray(face_normal, dtype=np.float64)
    normal = normal / np.linalg.norm(normal)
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
    xy = _normalised(camera, cand.centre_px)
    rows = candidate_rows(xy * 0.5 * (camera.fx + camera.fy), cand.radius_px, n_points)
    info["n_rows"] = len(rows)
    if len(rows) > MAX_ROWS:
        return DotFailure(f"more than {MAX_ROWS} candidate rows: too cluttered to assign", info)
    if len(rows) < 2:
        return DotFailure(f"{len(rows)} complete rows of {n_points} collinear dots found", info)
    tol = max(2.0, MATCH_TOL_FRACTION * float(np.median(cand.radius_px)))
    pb = _Problem(X, cand, xy, camera, normal, max_rms_px, tol)
    hyps, n_tried = _hypotheses(pb, rows)
    info["n_hypotheses"] = n_tried
    if n_tried > MAX_HYPOTHESES:
        return DotFailure(f"more than {MAX_HYPOTHESES} row assignments: too cluttered", info)
    if not hyps:
        return DotFailure(
            f"no assignment of the {len(rows)} candidate rows fits the layout within "
            f"{max_rms_px:g} px with the faces towards the camera",
            info,
        )
    best, runner = _choose(pb, hyps, 0.5 * dot_diameter_mm)
    info["shape_score"] = best.shape
    info["runner_up_shape_score"] = runner.shape if runner is not None else math.inf
    info["candidate_rms_px"] = best.rms_px
    if runner is not None and runner.shape < best.shape + SHAPE_MARGIN:
        return DotFailure(
            f"ambiguous layout: two labellings of {best.n_matched} dots fit equally (RMS "
            f"{best.rms_px:.2f} / {runner.rms_px:.2f} px, dot-shape scores {best.shape:.2f} / "
            f"{runner.shape:.2f})",
            info,
        )
    return _refine(img, pb, best, noise_dn, dot_diameter_mm, info)


def _refine(
    img: NDArray[Any],
    pb: _Problem,
    best: _Hypothesis,
    noise_dn: float,
    dot_diameter_mm: float,
    info: dict[str, Any],
) -> DotResult | DotFailure:
    """Matched dots refined by ``detect_dots`` around their reprojections; the final pose."""
    n_steps, n_points = pb.X.shape[:2]
    Xf = pb.X.reshape(-1, 3)
    cam = pb.camera
    ok = best.label >= 0
    Pc = apply(best.T, Xf)
    q_pred = cam.project(Pc)
    r = max(float(np.median(0.25 * dot_diameter_mm * (cam.fx + cam.fy) / Pc[ok, 2])), 1.5)
    info["radius_px"] = r
    h, w = img.shape
    k = int(2 * math.ceil(2.5 * r) + 1)  # detect_dots' closing kernel
    pad = math.ceil(2 * r) + k + 1  # its window plus the closing's reach
    q = np.full((len(Xf), 2), np.nan)
    for row in np.arange(len(Xf)).reshape(n_steps, n_points):
        idx = row[ok[row]]
        if not len(idx):
            continue
        c = np.rint(q_pred[idx]).astype(np.int64)
        lo, hi = np.maximum(c - pad, 0), np.minimum(c + pad + 1, (w, h))
        span = hi.max(axis=0) - lo.min(axis=0)
        # one patch for the row where it is smaller than the dots' patches together
        groups = (
            [(idx, lo.min(axis=0), hi.max(axis=0))]
            if span[0] * span[1] <= np.prod(hi - lo, axis=1).sum()
            else [(idx[i : i + 1], lo[i], hi[i]) for i in range(len(idx))]
        )
        for gi, a, b in groups:
            patch = img[a[1] : b[1], a[0] : b[0]]
            q[gi] = detect_dots(patch, q_pred[gi] - a, r, noise_dn) + a
    # a centroid farther than a radius from its blob took in another dark feature
    far = ~(np.linalg.norm(q - pb.cand.centre_px[np.maximum(best.label, 0)], axis=1) <= r)
    q[far | ~ok] = np.nan
    found = np.all(np.isfinite(q), axis=1)
    n_min = max(6, 2 * n_points)
    if found.sum() < n_min:
        return DotFailure(f"{int(found.sum())} dots refined, need ≥ {n_min}", info)
    T = _refine_lm(best.T, Xf[found], _normalised(cam, q[found]))
    rms = _rms(cam.project(apply(T, Xf[found])) - q[found])
    if rms > pb.max_rms_px:
        return DotFailure(
            f"reprojection RMS {rms:.2f} px of the refined dots > {pb.max_rms_px:g}", info
        )
    return DotResult(
        q.reshape(n_steps, n_points, 2), found.reshape(n_steps, n_points), T, rms, info
    )
