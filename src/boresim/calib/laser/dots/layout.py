"""The step target's dots found and ordered from one image (:func:`find_step_target_dots`):
row-assignment hypotheses, the choice among symmetric labellings, the refinement (steps 3–5
of :mod:`boresim.calib.laser.dots`)."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from boresim.calib.failure import Failure
from boresim.calib.laser.dots.candidates import DotCandidates, detect_dots, find_dot_candidates
from boresim.calib.laser.dots.geometry import (
    candidate_rows,
    faces_camera,
    normalised,
    pnp,
    predicted_dot_cov,
    refine_lm,
    reprojection_rms,
    shape_distance,
)
from boresim.calib.laser.tolerances import (
    MATCH_TOL_FRACTION,
    MAX_DOT_SIZE_FACTOR,
    MAX_HYPOTHESES,
    MAX_RMS_PX,
    MAX_ROWS,
    ROW_SET_RADIUS_RATIO,
    SHAPE_MARGIN,
    TIE_RMS_FACTOR,
    TIE_RMS_PX,
)
from boresim.camera import CameraModel
from boresim.transforms import apply

Array = NDArray[np.float64]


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
        if not faces_camera(T, Xh, self.normal):
            return None
        if reprojection_rms(cam.project(apply(T, Xh)) - q[idx]) > self.max_rms_px:
            return None
        Xf = self.X.reshape(-1, 3)
        lab = _match(cam.project(apply(T, Xf)), q, self.tol_px)
        ok = lab >= 0
        if ok.sum() > len(idx):
            sols = [
                S for S in pnp(Xf[ok], self.xy[lab[ok]]) if faces_camera(S, Xf[ok], self.normal)
            ]
            if not sols:
                return None
            T = min(
                sols, key=lambda S: reprojection_rms(cam.project(apply(S, Xf[ok])) - q[lab[ok]])
            )
        rms = reprojection_rms(cam.project(apply(T, Xf[ok])) - q[lab[ok]])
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
                    for T in pnp(Xh, pb.xy[idx]):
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
    xy = normalised(camera, cand.centre_px)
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
    T = refine_lm(best.T, Xf[found], normalised(cam, q[found]))
    rms = reprojection_rms(cam.project(apply(T, Xf[found])) - q[found])
    if rms > pb.max_rms_px:
        return DotFailure(
            f"reprojection RMS {rms:.2f} px of the refined dots > {pb.max_rms_px:g}", info
        )
    return DotResult(
        q.reshape(n_steps, n_points, 2), found.reshape(n_steps, n_points), T, rms, info
    )
