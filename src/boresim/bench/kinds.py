"""The kinds of sweep point: what one (point, replicate) task computes.

- ``calib_points``: camera calibration from synthetic point observations (the true camera
  projects the target, Gaussian noise σ per axis is added; no render). ``trials`` Monte
  Carlo draws per task; per algorithm the bias, std and RMSE of fx, fy, cx, cy over the
  trials and their Cramér–Rao bound σ²(JᵀJ)⁻¹ at the truth for that method's free
  parameters (:func:`boresim.calib.camera.crlb`).
- ``stripe_synthetic``: stripe centres on one exact synthetic stripe image
  (:func:`boresim.synth.stripe.synthetic_stripe_image`, white noise A/snr); statistics over
  its scan lines against the bound of a sampled Gaussian profile.
- ``stripe_render``: a stripe frame rendered once per *render key* (the scene with its
  noise-only fields normalised, :func:`render_key`), then for every point the EMVA sensor
  model applied to the cached noise-free photons; the photon budget (laser power ×
  exposure) scales the photons linearly (the render is linear in both). The bound per scan
  line is the Fisher information of a shift of the expected image under its per-pixel
  temporal noise (saturated lines excluded).

Each task function takes a JSON-able payload and returns rows (one per algorithm); all
randomness comes from the task's seed sequence (:func:`boresim.bench.spec.point_seed_sequence`).
"""

from __future__ import annotations

import logging
import math
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray

from boresim.bench.digest import stable_hash
from boresim.bench.spec import SweepError, SweepSpec

log = logging.getLogger(__name__)
Array = NDArray[np.float64]

CALIB_PARAMS = (
    "noise.sigma_px",
    "views.n",
    "views.max_tilt_deg",
    "camera.focal_scale",
    "camera.fx_px",
    "camera.fy_px",
    "camera.cx_px",
    "camera.cy_px",
    "camera.skew_px",
)
CALIB_BASE = ("preset", "trials", "flags", "tsai_principal_point", *CALIB_PARAMS)
STRIPE_PARAMS = (
    "stripe.snr",
    "stripe.amplitude",
    "stripe.width_px",
    "stripe.background",
    "stripe.slope",
    "stripe.offset_px",
    "image.rows",
    "image.cols",
)
RENDER_BASE = ("scene", "overrides", "spp", "max_depth", "variant", "station")
#: scene fields that change only the sensor model, not the render (a noise-only point
#: reuses the render). ``laser.power_mw`` and ``camera.exposure_s`` scale the photons.
NOISE_ONLY = (
    "camera.sensor.quantum_efficiency",
    "camera.sensor.gain_dn_per_e",
    "camera.sensor.read_noise_e",
    "camera.sensor.dark_current_e_per_s",
    "camera.sensor.full_well_e",
    "camera.sensor.bit_depth",
    "camera.sensor.black_level_dn",
    "camera.exposure_s",
    "laser.power_mw",
)
PRESETS = ("zhang2000", "shao2018", "trapezoid")
#: the parameters reported by ``calib_points`` (px)
CALIB_REPORTED = ("fx", "fy", "cx", "cy")


# --------------------------------------------------------------------------- validation


def validate(spec: SweepSpec) -> None:
    """Check the ``base`` and ``grid`` keys of a spec against its kind (raises SweepError)."""
    if spec.kind == "calib_points":
        _check_keys("base", spec.base, CALIB_BASE)
        _check_keys("grid", spec.grid, CALIB_PARAMS)
        if spec.base.get("preset", "zhang2000") not in PRESETS:
            raise SweepError(f"base.preset: one of {', '.join(PRESETS)}")
        if spec.base.get("tsai_principal_point", "true") not in ("true", "centre"):
            raise SweepError("base.tsai_principal_point: 'true' or 'centre'")
        from boresim.calib.camera import CalibrationFlags

        try:
            CalibrationFlags(**spec.base.get("flags", {}))
        except TypeError as err:
            raise SweepError(f"base.flags: {err}") from None
    elif spec.kind == "stripe_synthetic":
        _check_keys("base", spec.base, STRIPE_PARAMS)
        _check_keys("grid", spec.grid, STRIPE_PARAMS)
    elif spec.kind == "stripe_render":
        extra = set(spec.base) - set(RENDER_BASE)
        if extra:
            raise SweepError(f"base: unknown keys {sorted(extra)} (allowed: {RENDER_BASE})")
        if "scene" not in spec.base:
            raise SweepError("base.scene: a scene file (relative to the sweep) or a table")
        base_scene(spec)  # loads and validates
        for p in spec.points()[:1]:
            point_scene(spec, p.params)


def _check_keys(where: str, d: dict[str, Any], allowed: tuple[str, ...]) -> None:
    extra = sorted(set(d) - set(allowed))
    if extra:
        raise SweepError(f"{where}: unknown keys {extra} (allowed: {', '.join(allowed)})")


def _param(params: dict[str, Any], base: dict[str, Any], key: str, default: Any) -> Any:
    return params.get(key, base.get(key, default))


# --------------------------------------------------------------------------- calib_points


def calib_setup(
    params: dict[str, Any], base: dict[str, Any], rng: np.random.Generator
) -> tuple[Any, Array, list[Array], Any]:
    """The true camera, target points, true poses and flags of one calib point.

    ``camera.focal_scale`` multiplies fx and fy *and* the target distance, so the target
    covers the same part of the image with weaker perspective (a longer lens).
    """
    from boresim.calib.camera import CalibrationFlags
    from boresim.calib.camera.observations import board_points
    from boresim.camera import CameraModel
    from boresim.synth.camera import (
        SHAO2018_CAMERA,
        TRAPEZOID_CAMERA,
        random_board_poses,
        zhang2000_setup,
    )

    preset = base.get("preset", "zhang2000")
    scale = float(_param(params, base, "camera.focal_scale", 1.0))
    if preset == "zhang2000":
        s = zhang2000_setup()
        cam0, X = s.camera, s.object_points
        flags_default: dict[str, Any] = {"fix_skew": False, "fix_distortion": True}
    else:
        cam0 = SHAO2018_CAMERA if preset == "shao2018" else TRAPEZOID_CAMERA
        X = board_points((10, 7), 4.0) if preset == "shao2018" else board_points((9, 7), 20.0)
        flags_default = {}
    cam = CameraModel.from_params(
        cam0.image_size,
        float(_param(params, base, "camera.fx_px", cam0.fx)) * scale,
        float(_param(params, base, "camera.fy_px", cam0.fy)) * scale,
        float(_param(params, base, "camera.cx_px", cam0.cx)),
        float(_param(params, base, "camera.cy_px", cam0.cy)),
        float(_param(params, base, "camera.skew_px", cam0.skew)),
        tuple(float(v) for v in cam0.dist),
    )
    if preset == "zhang2000":
        n = int(_param(params, base, "views.n", 3))
        if not 1 <= n <= 3:
            raise ValueError("the zhang2000 preset has 3 views (views.n 1..3)")
        poses = []
        for T in s.T_cam_target[:n]:
            T = np.array(T, dtype=np.float64)
            T[:3, 3] *= scale
            poses.append(T)
    else:
        n = int(_param(params, base, "views.n", 15 if preset == "shao2018" else 20))
        d = (80.0, 110.0) if preset == "shao2018" else (350.0, 500.0)
        poses = random_board_poses(
            cam,
            X,
            n,
            rng,
            distance_mm=(d[0] * scale, d[1] * scale),
            max_tilt_deg=float(_param(params, base, "views.max_tilt_deg", 40.0)),
        )
    flags = CalibrationFlags(**{**flags_default, **base.get("flags", {})})
    return cam, X, poses, flags


def run_calib_points(task: dict[str, Any]) -> list[dict[str, Any]]:
    """Rows (one per algorithm) of a ``calib_points`` task: ``trials`` noisy syntheses."""
    from boresim.calib.camera import calibrate_camera, crlb
    from boresim.calib.camera.model import intrinsics_vector
    from boresim.synth.camera import synthesize

    params, base = task["params"], task["base"]
    rng = np.random.default_rng(np.random.SeedSequence(**task["seed_sequence"]))
    sigma = float(_param(params, base, "noise.sigma_px", 0.5))
    trials = int(base.get("trials", 20))
    algos: list[str] = task["algorithms"]
    common = {"variant": "", "scene_hash": stable_hash({"base": base, "params": params})[:16]}
    try:
        cam, X, poses, flags = calib_setup(params, base, rng)
    except ValueError as err:
        return [_failed_row(a, f"setup: {err}", common) for a in algos]
    truth = intrinsics_vector(cam)
    errs: dict[str, list[Array]] = {a: [] for a in algos}
    rms: dict[str, list[float]] = {a: [] for a in algos}
    fails: dict[str, list[str]] = {a: [] for a in algos}
    free: dict[str, Any] = {}
    secs = dict.fromkeys(algos, 0.0)
    opts: dict[str, Any] = {}
    if base.get("tsai_principal_point", "true") == "true":
        opts["principal_point"] = (cam.cx, cam.cy)
    for _ in range(trials):
        obs = synthesize(cam, X, poses, sigma, rng)
        for a in algos:
            t0 = time.perf_counter()
            r = calibrate_camera(obs, a, flags, **(opts if a == "tsai" else {}))
            secs[a] += time.perf_counter() - t0
            if not r:
                fails[a].append(getattr(r, "reason", "failed"))
                continue
            errs[a].append(intrinsics_vector(r.camera) - truth)  # type: ignore[union-attr]
            rms[a].append(float(r.rms_px))  # type: ignore[union-attr]
            free.setdefault(a, r.free)  # type: ignore[union-attr]
    rows = []
    for a in algos:
        row: dict[str, Any] = {
            "algorithm": a,
            "ok": bool(errs[a]),
            "failure": fails[a][0] if fails[a] else "",
            "n_trials": trials,
            "n_failed": len(fails[a]),
            "sigma_px": sigma,
            "n_views": len(poses),
            "rms_px": float(np.mean(rms[a])) if rms[a] else math.nan,
            "elapsed_s": secs[a],
            **common,
        }
        E = np.array(errs[a]) if errs[a] else np.full((1, 10), np.nan)
        fm = free.get(a, flags.free_mask())
        try:
            bound = np.sqrt(
                np.clip(np.diag(crlb(cam, [X] * len(poses), list[Any](poses), sigma, fm)), 0, None)
            )
        except np.linalg.LinAlgError:
            bound = np.full(10, np.nan)
        for i, name in enumerate(CALIB_REPORTED):
            e = E[:, i]
            std = float(np.std(e, ddof=1)) if len(e) > 1 else math.nan
            rmse = float(np.sqrt(np.mean(e * e)))
            b = float(bound[i]) if fm[i] else math.nan
            row[f"{name}_bias"] = float(np.mean(e))
            row[f"{name}_std"] = std
            row[f"{name}_rmse"] = rmse
            row[f"{name}_crlb"] = b
            row[f"{name}_rmse_over_crlb"] = rmse / b if b and math.isfinite(b) else math.nan
        row["fx_rel_rmse_pct"] = 100.0 * row["fx_rmse"] / float(truth[0])
        row["fy_rel_rmse_pct"] = 100.0 * row["fy_rmse"] / float(truth[1])
        rows.append(row)
    return rows


def _failed_row(algorithm: str, reason: str, common: dict[str, Any]) -> dict[str, Any]:
    return {"algorithm": algorithm, "ok": False, "failure": reason, **common}


# --------------------------------------------------------------------------- stripe_synthetic


def _stripe_stats(errors: Array, bound: float) -> dict[str, Any]:
    e = errors[np.isfinite(errors)]
    std = float(np.std(e, ddof=1)) if e.size > 1 else math.nan
    return {
        "ok": bool(e.size),
        "n_valid": int(e.size),
        "bias_px": float(np.mean(e)) if e.size else math.nan,
        "std_px": std,
        "rmse_px": float(np.sqrt(np.mean(e * e))) if e.size else math.nan,
        "crlb_px": bound,
        "std_over_crlb": std / bound if bound > 0 and math.isfinite(bound) else math.nan,
    }


def run_stripe_synthetic(task: dict[str, Any]) -> list[dict[str, Any]]:
    """Rows of a ``stripe_synthetic`` task: one synthetic image, every algorithm on it."""
    from boresim.calib import stripe as S
    from boresim.evaluate.stripe import centre_errors
    from boresim.synth.stripe import synthetic_stripe_image

    params, base = task["params"], task["base"]
    rng = np.random.default_rng(np.random.SeedSequence(**task["seed_sequence"]))
    amp = float(_param(params, base, "stripe.amplitude", 100.0))
    snr = float(_param(params, base, "stripe.snr", 100.0))
    w = float(_param(params, base, "stripe.width_px", 2.0))
    bg = float(_param(params, base, "stripe.background", 10.0))
    slope = float(_param(params, base, "stripe.slope", 0.0137))
    H = int(_param(params, base, "image.rows", 128))
    W = int(_param(params, base, "image.cols", 48))
    u0 = float(_param(params, base, "stripe.offset_px", 0.5 * W + 0.3))
    sigma_n = amp / snr
    img, truth = synthetic_stripe_image(
        (H, W),
        lambda v: u0 + slope * v,
        width_px=w,
        amplitude=amp,
        background=bg,
        noise_sigma=sigma_n,
        rng=rng,
    )
    bound = S.crlb_centre_sampled(w, amp, sigma_n)
    common = {
        "variant": "",
        "scene_hash": stable_hash({"base": base, "params": params})[:16],
        "snr": snr,
        "n_lines": H,
    }
    rows = []
    for a in task["algorithms"]:
        t0 = time.perf_counter()
        res = S.extract_stripe(img.astype(np.float32), a)
        dt = time.perf_counter() - t0
        if not res:
            rows.append({**_failed_row(a, getattr(res, "reason", "failed"), common)})
            continue
        e = centre_errors(res, truth)[:, 0]  # type: ignore[arg-type]
        e = np.where(res.good[:, 0], e, np.nan)  # type: ignore[union-attr]
        stats = _stripe_stats(e, bound)
        rows.append(
            {"algorithm": a, "failure": _why_none(res, stats), **stats, "elapsed_s": dt, **common}
        )
    return rows


# --------------------------------------------------------------------------- stripe_render


def base_scene(spec: SweepSpec) -> Any:
    """The sweep's scene before any grid override (``base.scene`` + ``base.overrides``)."""
    from boresim.scene import SceneError, apply_overrides, load_scene, scene_from_dict

    sc = spec.base["scene"]
    ovs = [str(o) for o in spec.base.get("overrides", [])]
    try:
        if isinstance(sc, dict):
            return scene_from_dict(apply_overrides(sc, ovs), "sweep base.scene")
        return load_scene(spec.resolve_path(str(sc)), ovs)
    except SceneError as err:
        raise SweepError(f"base.scene: {err}") from None


def _override(key: str, value: Any) -> str:
    import json

    return f"{key}={json.dumps(value)}" if not isinstance(value, str) else f"{key}='{value}'"


def point_scene(spec: SweepSpec, params: dict[str, Any]) -> Any:
    """The scene of one grid point (the base scene with the point's overrides)."""
    from boresim.scene import SceneError, apply_overrides, scene_from_dict, scene_to_dict

    data = scene_to_dict(base_scene(spec))
    try:
        return scene_from_dict(
            apply_overrides(data, [_override(k, v) for k, v in params.items()]), "sweep point"
        )
    except SceneError as err:
        raise SweepError(f"grid point {params}: {err}") from None


def render_scene_and_scale(spec: SweepSpec, params: dict[str, Any]) -> tuple[Any, float]:
    """The scene to render for a point (noise-only fields reset to the base scene's) and the
    factor its photons are scaled by (laser power × exposure relative to the render's)."""
    from boresim.scene import apply_overrides, scene_from_dict, scene_to_dict

    base = base_scene(spec)
    pt = point_scene(spec, params)
    noise_keys = [k for k in params if k in NOISE_ONLY]
    reset = []
    b = scene_to_dict(base)
    for k in noise_keys:
        node: Any = b
        for part in k.split("."):
            node = node[part]
        reset.append(_override(k, node))
    rs = scene_from_dict(apply_overrides(scene_to_dict(pt), reset), "render scene")
    scale = 1.0
    if pt.laser is not None and rs.laser is not None:
        scale *= pt.laser.power_mw / rs.laser.power_mw
    scale *= pt.camera.exposure_s / rs.camera.exposure_s
    return rs, scale


def render_key(spec: SweepSpec, render_scene: Any) -> str:
    """Cache key of a render: the render scene's hash and the render settings of the sweep."""
    from boresim.scene import scene_hash

    settings = {k: spec.base.get(k) for k in ("spp", "max_depth", "variant", "station")}
    return stable_hash({"scene": scene_hash(render_scene), "settings": settings})[:16]


def run_render(task: dict[str, Any]) -> dict[str, Any]:
    """Render the noise-free stripe frame of a render key (in a worker process)."""
    from boresim.render.pipeline import frame_seeds
    from boresim.render.stripe import StripeSource
    from boresim.render.variant import choose_variant, set_variant
    from boresim.scene import scene_from_dict

    scene = scene_from_dict(task["scene"], "render task")
    variant = choose_variant(task.get("variant") or scene.render.variant)
    dr_threads = int(task.get("threads") or 0)
    if dr_threads > 0:
        set_variant(variant)
        import drjit as dr

        dr.set_thread_count(dr_threads)
    src = StripeSource(max_depth=int(task.get("max_depth") or 2))
    spec = src.specs(scene)[int(task.get("station") or 0)]
    spec.params["spp"] = int(task.get("spp") or 4)
    spec.params["render_seed"] = frame_seeds(scene.seed, spec.id)[0]
    t0 = time.perf_counter()
    frame = src.render(scene, spec, variant)
    return {
        "type": "render",
        "key": task["key"],
        "photons": np.asarray(frame.photons, dtype=np.float32),
        "stripe_px": np.asarray(frame.truth["stripe_px"], dtype=np.float64),
        "exposure_s": float(frame.meta.get("exposure_s", scene.camera.exposure_s)),
        "variant": variant,
        "render_s": time.perf_counter() - t0,
    }


def render_crlb_per_line(
    expected_dn: Array, noise_dn: Array, scan: str, ok_line: NDArray[np.bool_]
) -> Array:
    """Bound (px) on the stripe position along each scan line from the expected image.

    The Fisher information of a shift of the line's expected profile along the scan line,
    ``Σ (∂e/∂x)² / σ_i²`` with σ_i the pixel's temporal noise (amplitude, width and
    background taken as known: a lower bound).
    """
    axis = 1 if scan == "rows" else 0
    g = np.gradient(expected_dn, axis=axis)
    info = np.sum(g * g / (noise_dn * noise_dn), axis=axis)
    with np.errstate(divide="ignore"):
        out = 1.0 / np.sqrt(info)
    return np.where(ok_line & (info > 0), out, np.nan)


def run_stripe_render(task: dict[str, Any]) -> list[dict[str, Any]]:
    """Rows of a ``stripe_render`` task: sensor noise on the cached photons, then every
    algorithm against the analytic centreline."""
    from boresim.calib import stripe as S
    from boresim.evaluate.stripe import centre_errors
    from boresim.render.noise import (
        apply_sensor_noise,
        expected_dn,
        mean_electrons,
        temporal_noise_dn,
    )
    from boresim.scene import scene_from_dict

    rng = np.random.default_rng(np.random.SeedSequence(**task["seed_sequence"]))
    scene = scene_from_dict(task["scene"], "sweep point")
    sensor = scene.camera.sensor
    r = task["render"]
    photons = np.asarray(r["photons"], dtype=np.float64) * float(task["photon_scale"])
    exposure = scene.camera.exposure_s  # the photons are already scaled to it
    image = apply_sensor_noise(photons, sensor, exposure, rng).astype(np.float32)
    truth = np.asarray(r["stripe_px"], dtype=np.float64)
    pts = truth.reshape(-1, 2)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    span = np.ptp(pts, axis=0) if len(pts) else np.zeros(2)
    scan = "cols" if span[0] >= span[1] else "rows"
    e_dn = expected_dn(photons, sensor, exposure)
    sat = mean_electrons(photons, sensor, exposure) >= sensor.full_well_e
    sat_line = sat.any(axis=1 if scan == "rows" else 0)
    bound_line = render_crlb_per_line(
        e_dn, temporal_noise_dn(photons, sensor, exposure), scan, np.asarray(~sat_line)
    )
    peak = float(np.nanmax(e_dn) - sensor.black_level_dn)
    common = {
        "variant": r["variant"],
        "scene_hash": task["scene_hash"],
        "render_key": task["render_key"],
        "photon_scale": float(task["photon_scale"]),
        "peak_dn": peak,
        "saturated_lines": int(sat_line.sum()),
        "n_lines": int(image.shape[0] if scan == "rows" else image.shape[1]),
    }
    rows = []
    for a in task["algorithms"]:
        t0 = time.perf_counter()
        res = S.extract_stripe(image, a, scan=scan, n_lines=truth.shape[0])
        dt = time.perf_counter() - t0
        if not res:
            rows.append(_failed_row(a, getattr(res, "reason", "failed"), common))
            continue
        err = centre_errors(res, list(truth))  # type: ignore[arg-type]
        good = res.good  # type: ignore[union-attr]
        e = np.where(good, err, np.nan)
        lines = np.isfinite(e).any(axis=1)
        b = bound_line[lines & np.isfinite(bound_line)]
        bound = float(np.sqrt(np.mean(b * b))) if b.size else math.nan
        stats = _stripe_stats(e, bound)
        rows.append(
            {"algorithm": a, "failure": _why_none(res, stats), **stats, "elapsed_s": dt, **common}
        )
    return rows


def _why_none(res: Any, stats: dict[str, Any]) -> str:
    """A failure reason when an extraction ran but left no usable centre."""
    if stats["ok"]:
        return ""
    counts = {k: v for k, v in res.flag_counts().items() if v}
    return "no usable centre (" + ", ".join(f"{k}: {v}" for k, v in counts.items()) + ")"


def run_task(task: dict[str, Any]) -> dict[str, Any]:
    """Entry point of a worker (process pool or Dask): dispatch on the task type/kind."""
    from boresim.provenance import package_versions

    if task["type"] == "render":
        return run_render(task)
    kind = task["kind"]
    fn = {
        "calib_points": run_calib_points,
        "stripe_synthetic": run_stripe_synthetic,
        "stripe_render": run_stripe_render,
    }[kind]
    try:
        rows = fn(task)
    except Exception as err:  # a point that cannot run is a failed row, not a dead sweep
        log.warning("point %s seed %s failed: %s", task["params"], task["seed"], err)
        rows = [_failed_row(a, f"{type(err).__name__}: {err}", {}) for a in task["algorithms"]]
    versions = package_versions()
    for row in rows:
        row.update(task["row_head"])
        row.setdefault("variant", "")
        row.setdefault("scene_hash", "")
        row["versions"] = versions
    return {"type": "point", "part": task["part"], "rows": rows}
