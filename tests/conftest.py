"""Shared test set-up. Paths are resolved from the repository so tests run from anywhere."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
SCENES = REPO / "scenes"


@pytest.fixture(scope="session")
def scenes_dir() -> Path:
    return SCENES
