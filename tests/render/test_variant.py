"""Variant choice: probe in a subprocess, overrides, cheap imports."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from boresim.render import variant as V


def test_chosen_variant_is_the_jit_one_and_renders(variant):
    """Where libLLVM 19 is installed (``make setup`` installs it) the JIT variant must be the
    one chosen: a silent fall-back to ``scalar_*`` (≈ 300× slower) fails here. The chosen
    variant renders, in a subprocess and in this process, the radiance it is given."""
    assert V.probe_variant(variant) is True, variant
    if V.llvm_library() is not None:
        assert variant.split("_")[0] in ("llvm", "cuda"), variant
    import mitsuba as mi
    import numpy as np

    scene = mi.load_dict(
        {
            "type": "scene",
            "integrator": {"type": "path", "max_depth": 2},
            "sensor": {
                "type": "perspective",
                "film": {"type": "hdrfilm", "width": 4, "height": 4, "rfilter": {"type": "box"}},
            },
            "sky": {"type": "constant", "radiance": {"type": "rgb", "value": 0.25}},
        }
    )
    img = np.asarray(mi.render(scene, spp=4))
    # a camera inside a constant environment of radiance 0.25 sees 0.25 in every pixel
    assert np.allclose(img, 0.25, rtol=1e-5), img.ravel()[:4]


def test_env_and_scene_overrides(monkeypatch, variant):
    monkeypatch.setenv("BORESIM_VARIANT", "scalar_rgb")
    assert V.choose_variant("auto") == "scalar_rgb"
    assert V.choose_variant(variant) == "scalar_rgb"  # the environment wins
    monkeypatch.delenv("BORESIM_VARIANT")
    assert V.choose_variant("scalar_rgb") == "scalar_rgb"
    with pytest.raises(RuntimeError, match="not installed"):
        V.choose_variant("llvm_ad_nonsense")


def test_probe_survives_a_crashing_back_end(monkeypatch, tmp_path):
    """An abort in the child (as libLLVM 15 does) is reported as False, not a crash."""
    monkeypatch.setenv("BORESIM_NO_PROBE_CACHE", "1")
    monkeypatch.setattr(V, "_PROBE", "import os; os.abort()")
    assert V.probe_variant("llvm_ad_mono", use_cache=False) is False


def test_llvm_path_and_versions(monkeypatch):
    monkeypatch.delenv("DRJIT_LIBLLVM_PATH", raising=False)
    path = V.configure_llvm_path()
    if V.llvm_library() is not None:
        assert path == V.llvm_library() and "19" in os.path.basename(os.path.realpath(path))
    v = V.versions("llvm_ad_mono")
    assert set(v) == {"mitsuba", "drjit", "llvm_library", "variant"}


def test_import_is_cheap():
    code = (
        "import sys, boresim.render, boresim.render.pipeline, boresim.render.checkerboard;"
        "print('mitsuba' in sys.modules or 'drjit' in sys.modules)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stdout.strip() == "False"
