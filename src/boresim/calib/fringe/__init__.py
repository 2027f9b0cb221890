"""Fringe projection (trapezoid paper; docs/calibration.md): phase decoding, unwrapping, and the
camera pixel → projector coordinate correspondence. Pure numpy (scipy only for image
filters); never imports ``render``.

Submodules, by topic:

- :mod:`~boresim.calib.fringe.tolerances` — every default of the fringe and projector code;
- :mod:`~boresim.calib.fringe.flags` — the reason bits of rejected pixels;
- :mod:`~boresim.calib.fringe.phase` — wrapped phase of one pattern set (trapezoid ratio,
  N-step sinusoid) and the truncated Gray code;
- :mod:`~boresim.calib.fringe.unwrap` — Gray-code and temporal unwrapping, period-jump check;
- :mod:`~boresim.calib.fringe.correspondence` — both axes decoded and combined.

The patterns themselves are defined once in :mod:`boresim.patterns` (shared with the
renderer); synthetic fringe images with exact truth are :mod:`boresim.synth.fringe`.

Coordinates. ``x`` is a DMD coordinate in projector pixels, (0, 0) = centre of the first DMD
pixel: ``u_p`` for patterns along axis ``x`` (varying across columns), ``v_p`` for axis ``y``.

Unwrapping: Gray code (the truncated code names a cell of ``2^s ≤ T/2`` columns, the phase
picks the period), temporal multi-period (hierarchical: a period covering the DMD, then
finer ones), or none when the period already covers the DMD (trapezoid paper's six patterns).
Errors are flagged, not hidden: Gray/phase disagreement beyond the cell half-width plus a
guard, a coarse/fine disagreement of the temporal hierarchy, and a period-jump check against
the 8-neighbourhood. Every rejected pixel carries a reason bit in ``flags``.
"""

from __future__ import annotations

from boresim.calib.fringe.correspondence import (
    Correspondence,
    FrameStack,
    combine_axes,
    decode_axis,
    decode_correspondence,
)
from boresim.calib.fringe.flags import (
    FLAG_DARK,
    FLAG_EDGE,
    FLAG_GRAY_DISAGREES,
    FLAG_ISOLATED,
    FLAG_LOW_MODULATION,
    FLAG_NAMES,
    FLAG_NO_DATA,
    FLAG_PERIOD_JUMP,
    FLAG_SATURATED,
    FLAG_TEMPORAL_DISAGREES,
    flag_counts,
)
from boresim.calib.fringe.phase import (
    GrayDecode,
    WrappedPhase,
    decode_gray,
    decode_sinusoid,
    decode_trapezoid,
    gray_bits_for_period,
    sinusoid_crlb_rad,
)
from boresim.calib.fringe.unwrap import (
    AxisMap,
    FringeFailure,
    period_jump_check,
    unwrap_gray,
    unwrap_temporal,
)
from boresim.patterns import (
    PatternKind,
    PatternSpec,
    gray_bit,
    gray_bit_blurred,
    gray_code_patterns,
    sinusoid,
    sinusoid_blurred,
    sinusoid_patterns,
    trapezoid,
    trapezoid_blurred,
    trapezoid_patterns,
)

__all__ = [
    "FLAG_DARK",
    "FLAG_EDGE",
    "FLAG_GRAY_DISAGREES",
    "FLAG_ISOLATED",
    "FLAG_LOW_MODULATION",
    "FLAG_NAMES",
    "FLAG_NO_DATA",
    "FLAG_PERIOD_JUMP",
    "FLAG_SATURATED",
    "FLAG_TEMPORAL_DISAGREES",
    "AxisMap",
    "Correspondence",
    "FrameStack",
    "FringeFailure",
    "GrayDecode",
    "PatternKind",
    "PatternSpec",
    "WrappedPhase",
    "combine_axes",
    "decode_axis",
    "decode_correspondence",
    "decode_gray",
    "decode_sinusoid",
    "decode_trapezoid",
    "flag_counts",
    "gray_bit",
    "gray_bit_blurred",
    "gray_bits_for_period",
    "gray_code_patterns",
    "period_jump_check",
    "sinusoid",
    "sinusoid_blurred",
    "sinusoid_crlb_rad",
    "sinusoid_patterns",
    "trapezoid",
    "trapezoid_blurred",
    "trapezoid_patterns",
    "unwrap_gray",
    "unwrap_temporal",
]
