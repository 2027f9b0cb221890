"""The render stage: frame sources → sensor model → dataset on disk (docs/chain.md).

:func:`render` picks the sources for a scene (:func:`default_sources`), lists their frame
specs, skips frames already complete on disk, renders each remaining frame (noise-free
photons), applies the EMVA sensor model with a per-frame generator and writes image, truth
and frames.json entry atomically through :class:`boresim.dataset.DatasetWriter`. An
interrupted run leaves only complete frames; re-running resumes.

Seeds: each frame gets a :class:`numpy.random.SeedSequence` from ``scene.seed`` and a hash of
its id, split into the renderer's sampler seed and the sensor-noise generator, so a dataset
is bit-for-bit reproducible and independent of the order or subset of frames rendered.

Frames are rendered one after another in this process (one render per process,
docs/rendering.md); Dr.Jit uses all cores for each frame. A writer thread applies the sensor
noise to frame n
and writes it while frame n + 1 renders (Mitsuba runs with the GIL released).
"""

from __future__ import annotations

import hashlib
import logging
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import boresim
from boresim.camera import camera_json
from boresim.dataset import Dataset, DatasetWriter, open_dataset
from boresim.provenance import git_sha
from boresim.render import profile
from boresim.render.frames import FrameSource, FrameSpec
from boresim.render.noise import apply_sensor_noise, noise_free_dn
from boresim.scene import Checkerboard, Scene, StepTarget, scene_to_dict

log = logging.getLogger(__name__)

#: ``progress(done, total, frame_id, status)`` with status "rendered" or "skipped".
ProgressCallback = Callable[[int, int, str, str], None]


@dataclass
class RenderReport:
    """What one :func:`render_dataset` call did."""

    rendered: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    variant: str = ""


def frame_seeds(scene_seed: int, frame_id: str) -> tuple[int, np.random.Generator]:
    """The sampler seed (uint32) and sensor-noise generator of one frame."""
    digest = hashlib.sha256(frame_id.encode()).digest()
    key = tuple(int.from_bytes(digest[i : i + 4], "little") for i in range(0, 16, 4))
    ss = np.random.SeedSequence(entropy=int(scene_seed), spawn_key=key)
    render_ss, noise_ss = ss.spawn(2)
    render_seed = int(render_ss.generate_state(1, dtype=np.uint32)[0])
    return render_seed, np.random.default_rng(noise_ss)


SourceFactory = Callable[[Scene, Any], list[FrameSource]]


def _stripe_sources(scene: Scene, geometry: Any) -> list[FrameSource]:
    from boresim.render.stripe import StripeSource

    return [StripeSource(geometry=geometry)]


def _fringe_sources(scene: Scene, geometry: Any) -> list[FrameSource]:
    from boresim.render.fringe import FringeSource

    return [FringeSource(geometry=geometry)]


def _step_target_sources(scene: Scene, geometry: Any) -> list[FrameSource]:
    from boresim.render.steptarget import sources

    return list(sources(scene, geometry))


#: frame kind → (the render module that images it, the factory of its sources). Each module
#: is imported only when a scene calls for its frames.
SOURCES: dict[str, tuple[str, SourceFactory]] = {
    "stripe": ("stripe", _stripe_sources),
    "fringe": ("fringe", _fringe_sources),
    "light_plane": ("steptarget", _step_target_sources),
}


def _optional_source(kind: str, scene: Scene, geometry: Any) -> list[FrameSource]:
    """The sources of frame ``kind`` (:data:`SOURCES`); none, with a warning, when its
    render module is not installed."""
    module, make = SOURCES[kind]
    try:
        return make(scene, geometry)
    except ModuleNotFoundError as err:
        if err.name != f"boresim.render.{module}":
            raise
        log.warning("scene has %s frames but boresim.render.%s is not available", module, module)
        return []


def default_sources(scene: Scene, geometry: Any = None) -> list[FrameSource]:
    """The frame sources a scene calls for.

    - ``target`` a checkerboard and ``trajectory.target_poses`` → checkerboard frames;
    - ``part`` + ``probe`` + ``laser`` → stripe frames (``boresim.render.stripe``, if present);
    - ``projector`` → fringe frames (``boresim.render.fringe``, if present).

    The stripe, fringe and step-target sources come from :data:`SOURCES` (frame kind →
    render module and factory).
    """
    from boresim.render.checkerboard import CheckerboardSource

    out: list[FrameSource] = []
    if isinstance(scene.target, Checkerboard) and scene.trajectory.target_poses:
        out.append(CheckerboardSource(geometry=geometry))
    if scene.part is not None and scene.probe is not None and scene.laser is not None:
        out += _optional_source("stripe", scene, geometry)
    if scene.projector is not None:
        out += _optional_source("fringe", scene, geometry)
    if isinstance(scene.target, StepTarget) and scene.trajectory.target_poses:
        out += _optional_source("light_plane", scene, geometry)
    return out


def dataset_header(scene: Scene, variant: str) -> dict[str, Any]:
    from boresim.render.variant import versions

    return {
        "units": {
            "length": "mm",
            "angle": "rad",
            "image": "px",
            "time": "s",
            "image_values": "DN (digital numbers)",
        },
        "generator": {
            "name": "boresim",
            "version": boresim.__version__,
            "git_sha": git_sha() or None,
            **versions(variant),
        },
        "name": scene.name,
        "description": scene.description,
    }


#: frames.json keys: what a rig records with an image (the rest of a source's metadata,
#: true poses, planes and render settings, goes to truth/truth.json).
OBSERVED_KEYS = (
    "kind",
    "exposure_s",
    "pattern",
    "pose",
    "pose_index",
    "set_index",
    "station",
    "stage",
    "level_index",
    "repeat",
)


def split_meta(
    scene: Scene, spec: FrameSpec, meta: dict[str, Any]
) -> tuple[dict[str, Any], dict[str, Any]]:
    """(frames.json entry, truth metadata) of one frame. A stripe frame's entry gets the
    commanded stage position of its station (``stage``: z_mm, roll_deg); the pose the
    probe really had stays in the truth."""
    from boresim.rig import commanded_station

    observed = {k: meta[k] for k in OBSERVED_KEYS if k in meta}
    for k in ("pose_index", "set_index"):
        if k in spec.params and k not in observed:
            observed[k] = spec.params[k]
    if "station" in meta:
        observed["stage"] = commanded_station(scene, int(meta["station"]))
    truth = {k: v for k, v in meta.items() if k not in observed}
    return observed, truth


def render_dataset(
    scene: Scene,
    out_dir: str | Path,
    sources: Sequence[FrameSource] | None = None,
    geometry: Any = None,
    progress: ProgressCallback | None = None,
    variant: str | None = None,
) -> RenderReport:
    """Render every frame of ``scene`` into ``out_dir`` (resuming), and report what was done.

    Parameters
    ----------
    scene : the resolved scene.
    out_dir : dataset folder (created; an existing dataset of the same scene is resumed).
    sources : frame sources (default :func:`default_sources`).
    geometry : ``boresim.geometry.Geometry`` for sources that need meshes.
    progress : called after each frame.
    variant : Mitsuba variant (default: :func:`boresim.render.variant.choose_variant`).
    """
    from boresim.render.variant import choose_variant
    from boresim.resources import check_render
    from boresim.rig import as_built, nominal_rig

    check_render(scene)  # before anything is written
    scene = as_built(scene)

    srcs = list(sources) if sources is not None else default_sources(scene, geometry)
    if not srcs:
        raise ValueError(
            "the scene has nothing to render: give a checkerboard target with target_poses, "
            "a part + probe + laser, or a projector"
        )
    specs: list[tuple[FrameSource, FrameSpec]] = [(s, sp) for s in srcs for sp in s.specs(scene)]
    ids = [sp.id for _, sp in specs]
    if len(set(ids)) != len(ids):
        raise ValueError("frame sources produced duplicate frame ids")
    variant = variant or choose_variant(scene.render.variant)
    sensor = scene.camera.sensor
    writer = DatasetWriter.create(
        out_dir,
        dataset_header(scene, variant),
        nominal_rig(scene),
        {
            "scene": scene_to_dict(scene),
            "camera": camera_json(scene.camera.model(), sensor.model_dump(mode="json")),
        },
    )
    report = RenderReport(variant=variant)
    total = len(specs)

    def finish(frame: Any, spec: FrameSpec, rng: np.random.Generator) -> None:
        """Sensor noise and the atomic write of one rendered frame (in the writer thread)."""
        exposure_s = float(frame.meta.get("exposure_s", scene.camera.exposure_s))
        with profile.stage("noise"):
            if scene.render.sensor_noise:
                image = apply_sensor_noise(frame.photons, sensor, exposure_s, rng)
            else:
                image = noise_free_dn(frame.photons, sensor, exposure_s)
        meta = {
            "kind": spec.kind,
            **frame.meta,
            "exposure_s": exposure_s,
            "render_seed": int(spec.params["render_seed"]),
            "variant": variant,
        }
        observed, true_meta = split_meta(scene, spec, meta)
        with profile.stage("write"):
            writer.write_frame(spec.id, image, frame.truth, observed, true_meta)

    # Noise and writing of frame n overlap the render of frame n + 1 in one writer thread.
    # Frames are written in order and at most one is in flight; a frame is reported (and
    # counted as rendered) only once its files are on disk, a failed write surfaces before
    # the next render starts, and an interrupt still lets the pending frame finish whole.
    pending: tuple[Future[None], int, str] | None = None

    def settle() -> None:
        nonlocal pending
        if pending is None:
            return
        fut, n_done, fid = pending
        pending = None
        fut.result()
        report.rendered.append(fid)
        if progress:
            progress(n_done, total, fid, "rendered")

    try:
        with ThreadPoolExecutor(max_workers=1, thread_name_prefix="boresim-write") as pool:
            try:
                for n, (src, spec) in enumerate(specs, start=1):
                    if pending is not None and pending[0].done():
                        settle()
                    if writer.has_frame(spec.id):
                        report.skipped.append(spec.id)
                        if progress:
                            progress(n, total, spec.id, "skipped")
                        continue
                    render_seed, rng = frame_seeds(scene.seed, spec.id)
                    spec.params.setdefault("render_seed", render_seed)
                    log.info("rendering %s (%d/%d)", spec.id, n, total)
                    frame = src.render(scene, spec, variant)
                    settle()
                    pending = (pool.submit(finish, frame, spec, rng), n, spec.id)
                settle()
            except BaseException:
                if pending is not None:  # the error in hand wins; the write's is logged
                    try:
                        pending[0].result()
                    except Exception:
                        log.exception("writing frame %s failed as well", pending[2])
                raise
    finally:
        writer.close()  # the folder's lock
    return report


def render(
    scene: Scene,
    out_dir: str | Path,
    geometry: Any = None,
    progress: ProgressCallback | None = None,
    sources: Sequence[FrameSource] | None = None,
) -> Dataset:
    """Render ``scene`` to a dataset in ``out_dir`` and open it (see :func:`render_dataset`)."""
    render_dataset(scene, out_dir, sources=sources, geometry=geometry, progress=progress)
    return open_dataset(out_dir)
