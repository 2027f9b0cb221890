"""Fixtures of the bench tests; bench_helpers.py (beside this file) holds small sweeps."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))


@pytest.fixture(scope="session")
def variant() -> str:
    from boresim.render.variant import choose_variant

    try:
        return choose_variant()
    except RuntimeError as err:
        pytest.skip(f"no Mitsuba variant runs here: {err}")
