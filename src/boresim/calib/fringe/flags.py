"""Reason bits of rejected fringe pixels: every invalid pixel of a decode carries one."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

FLAG_SATURATED = 1
FLAG_DARK = 2
FLAG_LOW_MODULATION = 4
FLAG_GRAY_DISAGREES = 8
FLAG_TEMPORAL_DISAGREES = 16
FLAG_PERIOD_JUMP = 32
FLAG_NO_DATA = 64
FLAG_ISOLATED = 128
FLAG_EDGE = 256
FLAG_NAMES = {
    FLAG_SATURATED: "saturated",
    FLAG_DARK: "dark",
    FLAG_LOW_MODULATION: "low modulation",
    FLAG_GRAY_DISAGREES: "Gray/phase disagreement",
    FLAG_TEMPORAL_DISAGREES: "coarse/fine period disagreement",
    FLAG_PERIOD_JUMP: "period jump vs neighbours",
    FLAG_NO_DATA: "no data (outside the other axis's mask)",
    FLAG_ISOLATED: "isolated region (order differs from its surroundings)",
    FLAG_EDGE: "edge of the valid region (mixed pixel)",
}


def flag_counts(flags: NDArray[Any]) -> dict[str, int]:
    """Number of pixels carrying each flag, by name."""
    f = np.asarray(flags)
    return {name: int(np.count_nonzero(f & bit)) for bit, name in FLAG_NAMES.items()}
