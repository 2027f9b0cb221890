"""Choose and set the Mitsuba variant (docs/rendering.md, "CPU back end").

Order of preference: ``cuda_ad_mono`` where a GPU works, ``llvm_ad_mono`` where a probe
render in a *subprocess* succeeds, else a ``scalar_*`` variant with a logged warning. The
probe must run in a subprocess: drjit 1.5.0 emits ``llvm.minimum``, which libLLVM 15 cannot
select, and the resulting abort kills the process (it cannot be caught). ``DRJIT_LIBLLVM_PATH``
is pointed at libLLVM 19 when that library exists and the variable is unset.

Overrides, strongest first: the ``BORESIM_VARIANT`` environment variable, then
``scene.render.variant`` when it is not ``"auto"``.

The probe result is cached per process and in a small JSON file keyed by the mitsuba and
drjit versions, the LLVM library and the Python interpreter
(``$XDG_CACHE_HOME/boresim/variant-probe.json``; ``BORESIM_NO_PROBE_CACHE=1`` disables it).
Nothing here imports mitsuba at module level.
"""

from __future__ import annotations

import glob
import json
import logging
import os
import shutil
import subprocess
import sys
from importlib import metadata
from pathlib import Path
from typing import Any

log = logging.getLogger(__name__)

#: Preference order per back end. There is no ``scalar_mono`` build in the mitsuba wheel;
#: ``scalar_rgb`` with grey materials gives the same numbers in each channel.
CANDIDATES: tuple[str, ...] = ("cuda_ad_mono", "llvm_ad_mono", "scalar_mono", "scalar_rgb")

_LLVM19_GLOBS = (
    "/usr/lib/x86_64-linux-gnu/libLLVM-19.so",
    "/usr/lib/x86_64-linux-gnu/libLLVM.so.19*",
    "/usr/lib/llvm-19/lib/libLLVM*.so*",
    "/usr/lib/aarch64-linux-gnu/libLLVM-19.so",
)

# A tiny render that exercises the JIT back end end-to-end (kernel compile + launch).
_PROBE = r"""
import sys
import mitsuba as mi
mi.set_variant(sys.argv[1])
s = mi.load_dict({"type": "scene", "integrator": {"type": "path", "max_depth": 2},
    "sensor": {"type": "perspective", "film": {"type": "hdrfilm", "width": 4, "height": 4,
               "rfilter": {"type": "box"}}, "sampler": {"type": "independent"}},
    "e": {"type": "constant"}, "r": {"type": "rectangle"}})
img = mi.render(s, spp=2)
import numpy as np
v = float(np.asarray(img).mean())
assert v == v and v >= 0.0
print("BORESIM_PROBE_OK")
"""

_process_cache: dict[str, bool] = {}
_chosen: dict[str, str] = {}


def llvm_library() -> str | None:
    """Path of a libLLVM 19 shared object, or None when there is none."""
    for pattern in _LLVM19_GLOBS:
        hits = sorted(glob.glob(pattern))
        if hits:
            return hits[0]
    return None


def configure_llvm_path() -> str | None:
    """Set ``DRJIT_LIBLLVM_PATH`` to libLLVM 19 when it exists and the variable is unset.

    Returns the value in effect (None: Dr.Jit picks a library itself).
    """
    if not os.environ.get("DRJIT_LIBLLVM_PATH"):
        lib = llvm_library()
        if lib is not None:
            os.environ["DRJIT_LIBLLVM_PATH"] = lib
    return os.environ.get("DRJIT_LIBLLVM_PATH")


def _pkg_version(name: str) -> str | None:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def _cache_file() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "boresim" / "variant-probe.json"


def _cache_key(variant: str) -> str:
    return "|".join(
        [
            variant,
            str(_pkg_version("mitsuba")),
            str(_pkg_version("drjit")),
            str(os.environ.get("DRJIT_LIBLLVM_PATH")),
            sys.executable,
        ]
    )


def _file_cache_get(key: str) -> bool | None:
    if os.environ.get("BORESIM_NO_PROBE_CACHE"):
        return None
    try:
        data = json.loads(_cache_file().read_text())
        v = data.get(key)
        return v if isinstance(v, bool) else None
    except (OSError, ValueError):
        return None


def _file_cache_put(key: str, ok: bool) -> None:
    if os.environ.get("BORESIM_NO_PROBE_CACHE"):
        return
    path = _cache_file()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        try:
            data = json.loads(path.read_text())
        except (OSError, ValueError):
            data = {}
        data[key] = ok
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        tmp.write_text(json.dumps(data, indent=1))
        tmp.replace(path)
    except OSError as err:  # a read-only home is not an error, only a slower next start
        log.debug("variant probe cache not written: %s", err)


def available_variants() -> list[str]:
    """Variants compiled into the installed mitsuba (empty when mitsuba is missing)."""
    try:
        import mitsuba as mi
    except ImportError:
        return []
    return list(mi.variants())


def probe_variant(variant: str, timeout_s: float = 180.0, use_cache: bool = True) -> bool:
    """Render a 4×4 scene with ``variant`` in a subprocess; True if it succeeded.

    A crash of the back end (an LLVM abort, a missing CUDA driver) only ends the child.
    """
    configure_llvm_path()
    key = _cache_key(variant)
    if use_cache:
        if key in _process_cache:
            return _process_cache[key]
        cached = _file_cache_get(key)
        if cached is not None:
            _process_cache[key] = cached
            return cached
    if variant.startswith("cuda") and not (
        shutil.which("nvidia-smi") or os.path.exists("/dev/nvidia0")
    ):
        ok = False
        detail = "no NVIDIA device"
    else:
        try:
            r = subprocess.run(
                [sys.executable, "-c", _PROBE, variant],
                capture_output=True,
                text=True,
                timeout=timeout_s,
                env=dict(os.environ),
                check=False,
            )
            ok = r.returncode == 0 and "BORESIM_PROBE_OK" in r.stdout
            detail = f"exit {r.returncode}: {r.stderr.strip()[-300:]}"
        except subprocess.TimeoutExpired:
            ok, detail = False, f"timed out after {timeout_s} s"
    if not ok:
        log.info("mitsuba variant %s does not run here (%s)", variant, detail)
    _process_cache[key] = ok
    if use_cache:
        _file_cache_put(key, ok)
    return ok


def choose_variant(requested: str = "auto") -> str:
    """The variant to render with.

    Parameters
    ----------
    requested : ``"auto"`` or a variant name (``scene.render.variant``). The environment
        variable ``BORESIM_VARIANT`` overrides both.

    Raises
    ------
    RuntimeError
        If mitsuba is not installed or no variant runs.
    """
    forced = os.environ.get("BORESIM_VARIANT") or (requested if requested != "auto" else "")
    configure_llvm_path()
    have = available_variants()
    if not have:
        raise RuntimeError(
            "rendering needs Mitsuba 3: pip install 'boresim[render]' (mitsuba==3.9.1)"
        )
    if forced:
        if forced not in have:
            raise RuntimeError(f"mitsuba variant {forced!r} is not installed (have {have})")
        return forced
    if "auto" in _chosen:
        return _chosen["auto"]
    for v in CANDIDATES:
        if v not in have:
            continue
        if v.startswith("scalar"):
            log.warning(
                "no JIT back end of mitsuba runs here (CUDA or LLVM); falling back to %s, "
                "which is about 4-5x slower (and much slower with boresim's Python camera). "
                "Install libLLVM 19 (Debian: apt-get install libllvm19) or set "
                "DRJIT_LIBLLVM_PATH.",
                v,
            )
            _chosen["auto"] = v
            return v
        if probe_variant(v):
            _chosen["auto"] = v
            return v
    raise RuntimeError(f"no usable mitsuba variant among {have}")


def set_variant(variant: str) -> Any:
    """Import mitsuba, set ``variant`` and return the ``mitsuba`` module."""
    configure_llvm_path()
    import mitsuba as mi

    if mi.variant() != variant:
        mi.set_variant(variant)
    return mi


def is_mono(variant: str) -> bool:
    return "mono" in variant


def versions(variant: str | None = None) -> dict[str, Any]:
    """Versions for the dataset header: mitsuba, drjit, the LLVM library, the variant."""
    llvm = os.environ.get("DRJIT_LIBLLVM_PATH") or llvm_library()
    return {
        "mitsuba": _pkg_version("mitsuba"),
        "drjit": _pkg_version("drjit"),
        "llvm_library": (os.path.realpath(llvm) if llvm else None),
        "variant": variant,
    }
