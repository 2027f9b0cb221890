"""Shared test set-up. Paths are resolved from the repository so tests run from anywhere."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
SCENES = REPO / "scenes"

# Helper modules shared by the tests (synthetic images, small renders, small sweeps) live in
# tests/support; pytest's importlib import mode puts no test folder on sys.path, so it is
# put there once, here.
SUPPORT = Path(__file__).resolve().parent / "support"
if str(SUPPORT) not in sys.path:
    sys.path.insert(0, str(SUPPORT))


@pytest.fixture(scope="session")
def scenes_dir() -> Path:
    return SCENES


@pytest.fixture(scope="session")
def variant() -> str:
    """The Mitsuba variant the renders use (skip only if no Mitsuba variant runs)."""
    from boresim.render.variant import choose_variant, set_variant

    try:
        v = choose_variant()
    except RuntimeError as err:
        pytest.skip(f"no Mitsuba variant runs here: {err}")
    set_variant(v)
    return v


#: The real camera images (read-only) the real-data tests run on: the folder the
#: ``BORESIM_REALDATA`` environment variable names, by default ``shared/realdata`` beside the
#: checkout (where CI puts it).
REALDATA = Path(os.environ.get("BORESIM_REALDATA", REPO.parent / "shared" / "realdata"))


@pytest.fixture(scope="session")
def realdata() -> Path:
    """The real-image folder; a clear failure (not a skip) when it is not there."""
    if not REALDATA.is_dir():
        pytest.fail(f"no real images at {REALDATA}: set BORESIM_REALDATA to the realdata folder")
    return REALDATA
