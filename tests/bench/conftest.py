"""Fixtures of the bench tests; bench_helpers.py (beside this file) holds small sweeps."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
