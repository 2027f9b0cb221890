"""Resource estimates checked before work starts.

A scene that would need more memory than the machine has is refused with the knob to turn,
before any file is written, instead of dying half way (a segfault, the out-of-memory
killer, or a Dr.Jit error with nothing above it). The estimates are measured, not derived:
docs/decisions.md gives the runs they come from.

``BORESIM_MEMORY_GB`` sets the memory budget (default: what the machine has available,
capped by the process's address-space limit and its cgroup's ``memory.max``).
"""

from __future__ import annotations

import os
import resource
from pathlib import Path
from typing import Any

#: the renderer's resident memory: a fixed part (Python, Mitsuba, Dr.Jit's LLVM back end)
#: and a part per film sample (image pixels × oversample²); measured on the checkerboard
#: preset at 0.25, 0.5, 1 and 2× size (185, 254, 538, 1631 MB): ≈ 62 B per film sample,
#: independent of spp (Mitsuba renders the samples of a pixel in passes)
RENDER_FIXED_BYTES = 250e6
RENDER_BYTES_PER_FILM_SAMPLE = 75.0
#: a fringe frame's projector texture (DMD pixels × 2² texels, ``render.fringe``): 796 MB
#: and 9.6 GB peak for a 1024×768 and a 4096×3072 DMD (one pose, quarter-size camera):
#: ≈ 186 B per texel
PROJECTOR_TEXTURE_OVERSAMPLE = 2
RENDER_BYTES_PER_TEXEL = 190.0
#: share of the budget a run may plan to use (the rest: the writer's copies, the OS)
BUDGET_SHARE = 0.8

ENV_MEMORY = "BORESIM_MEMORY_GB"


def _meminfo_available() -> float | None:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return float(line.split()[1]) * 1024.0
    except OSError:
        pass
    return None


def _cgroup_limit() -> float | None:
    for p in ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"):
        try:
            text = Path(p).read_text().strip()
        except OSError:
            continue
        if text.isdigit() and int(text) < 2**60:
            return float(text)
    return None


def memory_budget_bytes() -> float:
    """The memory a run may use: ``BORESIM_MEMORY_GB`` or the smallest of what the machine
    has available, the address-space limit and the cgroup limit."""
    env = os.environ.get(ENV_MEMORY)
    if env:
        try:
            return float(env) * 2**30
        except ValueError:
            pass
    limits = [v for v in (_meminfo_available(), _cgroup_limit()) if v]
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft not in (resource.RLIM_INFINITY, -1):
        limits.append(float(soft))
    return min(limits) if limits else float("inf")


def _texture_bytes(scene: Any) -> float:
    """Peak memory of a fringe frame's projector texture (0 without a projector)."""
    if scene.projector is None:
        return 0.0
    pw, ph = scene.projector.resolution
    return RENDER_BYTES_PER_TEXEL * pw * ph * PROJECTOR_TEXTURE_OVERSAMPLE**2


def render_memory_bytes(scene: Any) -> float:
    """Estimated peak memory of rendering one frame of ``scene`` (bytes)."""
    w, h = scene.camera.image_size
    os_ = scene.render.oversample
    film = RENDER_BYTES_PER_FILM_SAMPLE * w * h * os_ * os_
    return RENDER_FIXED_BYTES + film + _texture_bytes(scene)


def _gib(x: float) -> str:
    return f"{x / 2**30:.1f} GiB"


def check_render(scene: Any) -> None:
    """Refuse (:class:`~boresim.scene.SceneError` naming the field to change, the larger
    of the camera film and the projector texture) a scene whose render would not fit in
    memory."""
    from boresim.scene import SceneError

    need = render_memory_bytes(scene)
    budget = memory_budget_bytes()
    if need <= BUDGET_SHARE * budget:
        return
    texture = _texture_bytes(scene)
    larger = f"(or set {ENV_MEMORY} on a larger machine)"
    if texture > need / 2:
        field, value = "projector.resolution", list(scene.projector.resolution)
        why = (
            f"a fringe frame needs about {_gib(need)} of memory (the projector's texture "
            f"{_gib(texture)}), {_gib(budget)} is available: lower projector.resolution " + larger
        )
    else:
        field, value = "camera.image_size", list(scene.camera.image_size)
        why = (
            f"a frame at render.oversample = {scene.render.oversample} needs about "
            f"{_gib(need)} of memory, {_gib(budget)} is available: lower camera.image_size "
            "or render.oversample " + larger
        )
    raise SceneError([(field, value, why)])
