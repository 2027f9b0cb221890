"""Reduced-size renders of every preset, made once per session for the check tests."""

from __future__ import annotations

from pathlib import Path

import pytest
from check_helpers import PRESETS, render_preset


@pytest.fixture(scope="session")
def preset_datasets(tmp_path_factory: pytest.TempPathFactory, variant: str) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("presets")
    return {name: render_preset(name, root / name, variant, keep) for name, keep in PRESETS.items()}
