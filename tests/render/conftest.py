"""Render-test set-up: render_helpers importable (the variant fixture is in tests/conftest.py)."""

from __future__ import annotations

import sys
from pathlib import Path

# render_helpers.py sits beside this file; make it importable whatever pytest's import mode.
sys.path.insert(0, str(Path(__file__).resolve().parent))
