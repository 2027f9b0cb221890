"""Fixtures for the render tests: the variant (skip only if no Mitsuba variant runs)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

# render_helpers.py sits beside this file; make it importable whatever pytest's import mode.
sys.path.insert(0, str(Path(__file__).resolve().parent))


@pytest.fixture(scope="session")
def variant() -> str:
    from boresim.render.variant import choose_variant, set_variant

    try:
        v = choose_variant()
    except RuntimeError as err:
        pytest.skip(f"no Mitsuba variant runs here: {err}")
    set_variant(v)
    return v
