"""Score a camera calibration against the true camera (Shao 2018 Table 1), and a camera result
file against the dataset's truth.

:func:`evaluate` gives the error of every intrinsic (absolute, relative, and in units of the
reported standard deviation), the reprojection RMS (overall and per view) and, when a
held-out view is given, the Shao 2018 §4.1 check: solve that view's pose with the calibrated
intrinsics held fixed and report its reprojection RMS. :func:`table1_rows` lays it out as
Shao 2018 Table 1 (calibrated value, true value, error; α is the angle between the pixel axes
in degrees, Bouguet's ``90° − atan(skew/fx)``).

The result file (``boresim calibrate camera … -o RESULT.json``) holds each method's camera,
its standard deviations and its observations; the truth gives the as-built camera and the
board poses. :func:`score_camera` returns, per method, the Shao 2018 Table 1 figures: the
error of every intrinsic (absolute, relative, in reported standard deviations), the
reprojection RMS and the RMS the true camera itself reaches on the same observations.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, TypedDict

import numpy as np
from numpy.typing import NDArray

from boresim.calib.camera.holdout import solve_pose
from boresim.calib.camera.model import INTRINSIC_NAMES, intrinsics_vector, rms
from boresim.calib.camera.observations import Observations
from boresim.calib.camera.result import CalibrationResult
from boresim.camera import CameraModel
from boresim.evaluate.truth import Truth
from boresim.transforms import apply

Array = NDArray[np.float64]


def skew_angle_deg(camera: CameraModel) -> float:
    """Angle between the pixel axes, degrees (90 for zero skew; Bouguet's convention)."""
    return float(90.0 - np.degrees(np.arctan(camera.skew / camera.fx)))


@dataclass
class ParamError:
    """Error of one parameter: ``calibrated − true`` and in units of the reported std."""

    name: str
    calibrated: float
    true: float
    abs_error: float
    rel_error: float  # |abs_error| / |true| (nan when true = 0)
    std: float
    z: float  # abs_error / std (nan for fixed parameters)


class ModelBias(TypedDict):
    """Signs of a camera outside the method's model (see :func:`evaluate`): the largest
    parameter error in reported standard deviations, and σ̂ over the synthesis noise σ
    (nan when the observations do not record it)."""

    max_abs_z: float
    sigma_ratio: float


@dataclass
class Evaluation:
    """Errors of a calibration against the truth. See :func:`evaluate`."""

    method: str
    params: dict[str, ParamError]
    alpha_deg: ParamError
    rms_px: float
    rms_per_view_px: Array
    truth_rms_px: float
    holdout_rms_px: float | None = None
    holdout_view: str | None = None
    sigma_px: float = float("nan")
    noise_sigma_px: float | None = None
    model_bias: ModelBias = field(
        default_factory=lambda: ModelBias(max_abs_z=float("nan"), sigma_ratio=float("nan"))
    )

    def to_dict(self) -> dict[str, Any]:
        return {
            "method": self.method,
            "params": {k: v.__dict__ for k, v in self.params.items()},
            "alpha_deg": self.alpha_deg.__dict__,
            "rms_px": self.rms_px,
            "rms_per_view_px": self.rms_per_view_px.tolist(),
            "truth_rms_px": self.truth_rms_px,
            "holdout_rms_px": self.holdout_rms_px,
            "holdout_view": self.holdout_view,
            "sigma_px": self.sigma_px,
            "noise_sigma_px": self.noise_sigma_px,
            "model_bias": self.model_bias,
        }


def evaluate(
    truth: CameraModel,
    result: CalibrationResult,
    *,
    holdout: Observations | None = None,
    truth_poses: list[Array] | None = None,
) -> Evaluation:
    """Score ``result`` against the true camera.

    Parameters
    ----------
    truth : the true camera.
    result : a successful calibration.
    holdout : a view (or views) not used by the calibration: its pose is solved with the
        calibrated intrinsics and its reprojection RMS reported (Shao 2018 §4.1).
    truth_poses : true ``T_cam_target`` of the calibration views; when absent they are
        solved with the true intrinsics. They give ``truth_rms_px``, the RMS the true camera
        itself reaches on these observations (the "reference" RMS of Shao 2018 Table 1).

    Notes
    -----
    ``model_bias`` compares the residual σ̂ with the synthesis noise σ (when the
    observations record it): a ratio well above 1, or parameter errors many standard
    deviations large, means the camera is outside the method's model (Tsai on a lens with
    tangential distortion).
    """
    p = intrinsics_vector(result.camera)
    t = intrinsics_vector(truth)
    errs: dict[str, ParamError] = {}
    for i, n in enumerate(INTRINSIC_NAMES):
        e = float(p[i] - t[i])
        s = float(result.std[i])
        errs[n] = ParamError(
            n,
            float(p[i]),
            float(t[i]),
            e,
            abs(e) / abs(t[i]) if t[i] != 0 else float("nan"),
            s,
            e / s if result.free[i] and s > 0 else float("nan"),
        )
    a_c, a_t = skew_angle_deg(result.camera), skew_angle_deg(truth)
    s_a = float(np.degrees(result.std[4] / result.camera.fx))
    alpha = ParamError(
        "alpha_deg",
        a_c,
        a_t,
        a_c - a_t,
        abs(a_c - a_t) / a_t,
        s_a,
        (a_c - a_t) / s_a if s_a > 0 else float("nan"),
    )
    obs = result.observations
    tres = []
    for i, (X, q) in enumerate(zip(obs.object_points, obs.image_points, strict=True)):
        T0 = truth_poses[i] if truth_poses is not None else None
        if T0 is not None:
            tres.append(truth.project(apply(T0, X)) - q)
        else:
            tres.append(solve_pose(truth, X, q)[1])
    ho_rms: float | None = None
    ho_view: str | None = None
    if holdout is not None and holdout.n_views:
        r = [
            solve_pose(result.camera, X, q)[1]
            for X, q in zip(holdout.object_points, holdout.image_points, strict=True)
        ]
        ho_rms = rms(np.concatenate(r))
        ho_view = ",".join(holdout.view_ids)
    noise = obs.source.get("sigma_px")
    zs = np.array([v.z for v in errs.values() if np.isfinite(v.z)])
    bias: ModelBias = {
        "max_abs_z": float(np.max(np.abs(zs))) if zs.size else float("nan"),
        "sigma_ratio": (result.sigma_px / float(noise)) if noise else float("nan"),
    }
    return Evaluation(
        method=result.method,
        params=errs,
        alpha_deg=alpha,
        rms_px=result.rms_px,
        rms_per_view_px=result.rms_per_view_px,
        truth_rms_px=rms(np.concatenate(tres)),
        holdout_rms_px=ho_rms,
        holdout_view=ho_view,
        sigma_px=result.sigma_px,
        noise_sigma_px=float(noise) if noise is not None else None,
        model_bias=bias,
    )


def table1_rows(ev: Evaluation) -> list[tuple[str, ...]]:
    """Rows (name, calibrated, true, error, ±std) in the shape of Shao 2018 Table 1."""
    rows: list[tuple[str, ...]] = []
    label = {"fx": "fx / px", "fy": "fy / px", "cx": "u0 / px", "cy": "v0 / px"}
    for n in ("fx", "fy", "cx", "cy"):
        e = ev.params[n]
        rows.append(
            (
                label[n],
                f"{e.calibrated:.3f}",
                f"{e.true:.3f}",
                f"{100 * e.rel_error:.3f}%",
                f"{e.std:.3f}",
            )
        )
    a = ev.alpha_deg
    rows.append(
        (
            "α / deg",
            f"{a.calibrated:.3f}",
            f"{a.true:.3f}",
            f"{100 * a.rel_error:.4f}%",
            f"{a.std:.4f}",
        )
    )
    for n in ("k1", "k2", "p1", "p2"):
        e = ev.params[n]
        rel = f" ({100 * e.rel_error:.2f}%)" if np.isfinite(e.rel_error) else ""
        rows.append(
            (n, f"{e.calibrated:.5f}", f"{e.true:.5f}", f"{e.abs_error:+.5f}{rel}", f"{e.std:.5f}")
        )
    rows.append(
        (
            "RMS / px",
            f"{ev.rms_px:.4f}",
            f"{ev.truth_rms_px:.4f}",
            f"{ev.rms_px - ev.truth_rms_px:+.4f}",
            "",
        )
    )
    if ev.holdout_rms_px is not None:
        rows.append(
            (f"hold-out RMS / px ({ev.holdout_view})", f"{ev.holdout_rms_px:.4f}", "", "", "")
        )
    return rows


def format_table1(ev: Evaluation, paper: dict[str, dict[str, Any]] | None = None) -> str:
    """Plain-text Table 1 (for benchmarks and logs); ``paper`` adds the paper's own errors."""
    head = ("", "calibrated", "true", "error", "std")
    rows = [head, *table1_rows(ev)]
    if paper is not None:
        key = ["fx", "fy", "cx", "cy", "alpha_deg", "k1", "k2", None, None, "rms_px"]
        rows = [(*head, "paper error")] + [
            (*r, str(paper.get("error", {}).get(k, "")) if k else "")
            for r, k in zip(rows[1:], key + [None] * len(rows), strict=False)
        ]
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = [f"{ev.method}"]
    lines += ["  ".join(c.rjust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    return "\n".join(lines)


def result_evaluations(payload: dict[str, Any], truth: Truth) -> dict[str, Evaluation]:
    """:class:`Evaluation` of every successful method in a camera
    result payload (true poses from the truth where it has them)."""
    cam = truth.camera_model()
    out: dict[str, Evaluation] = {}
    held = payload.get("holdout")
    holdout = Observations.from_dict(held) if isinstance(held, dict) else None
    for m, d in (payload.get("results") or {}).items():
        if not d.get("ok") or "observations" not in d:
            continue
        res = CalibrationResult.from_dict(d)
        metas = [truth.frames.get(v, {}) for v in res.observations.view_ids]
        poses = (
            [np.asarray(meta["T_cam_target"], np.float64) for meta in metas]
            if all("T_cam_target" in meta for meta in metas)
            else None
        )
        out[m] = evaluate(cam, res, holdout=holdout, truth_poses=poses)
    return out


def score_camera(payload: dict[str, Any], truth: Truth) -> dict[str, Any]:
    """The ``score`` section of a camera result: per method, :meth:`Evaluation.to_dict`."""
    evals = result_evaluations(payload, truth)
    return {
        "kind": "camera",
        "true_camera": {
            "K": truth.camera_model().K.tolist(),
            "dist": truth.camera_model().dist.tolist(),
        },
        "methods": {m: e.to_dict() for m, e in evals.items()},
    }
