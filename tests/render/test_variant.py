"""Variant choice: probe in a subprocess, overrides, cheap imports."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from boresim.render import variant as V


def test_chosen_variant_renders(variant):
    # whatever was chosen (LLVM, or scalar where LLVM cannot run) must render
    assert V.probe_variant(variant) is True, variant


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
