"""What stripe-centre extraction returns: the centres per scan line with their flags
(:class:`StripeCentres`), or a falsy :class:`StripeFailure`; the flag bits and method names.

Conventions (docs/conventions.md): pixel (0, 0) is the centre of the top-left pixel; a
point is ``(u, v)`` = (column, row).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from boresim.calib.failure import Failure

Array = NDArray[np.float64]

Method = Literal["steger", "steger_full", "centroid", "gauss3", "gauss_fit"]
Scan = Literal["rows", "cols"]
METHODS: tuple[str, ...] = ("steger", "steger_full", "centroid", "gauss3", "gauss_fit")

# Flags (bit field, uint8). A centre is usable when it is finite; NEAR_BORDER and SATURATED
# keep the value and warn; the others come with NaN.
OK = 0
NO_STRIPE = 1  #: no peak above the threshold: gap, shadow, or the stripe left the image
NEAR_BORDER = 2  #: the filter support crosses the image border (value kept, may be biased)
SATURATED = 4  #: the peak reaches the saturation level (value kept)
NOT_RIDGE = 8  #: the Hessian shows no bright ridge across the scan line (NaN)
NOT_CONVERGED = 16  #: no zero crossing within the band / fit diverged (NaN)
FLAG_NAMES = {
    NO_STRIPE: "no stripe",
    NEAR_BORDER: "near border",
    SATURATED: "saturated",
    NOT_RIDGE: "not a ridge",
    NOT_CONVERGED: "not converged",
}


# --------------------------------------------------------------------------- results


@dataclass
class StripeCentres:
    """Stripe centres found on every scan line.

    Attributes
    ----------
    method : the method used (:data:`METHODS`).
    scan : "rows" (one centre per image row, the centre is a column u) or "cols".
    line_px : (L,) float64 — the scan-line coordinate: row v for "rows", column u for "cols".
    position_px : (L, K) float64 — sub-pixel centre along each scan line (u for "rows", v for
        "cols"), K = ``n_lines``, lines ordered by position; NaN where none.
    flags : (L, K) uint8 — bit field of :data:`FLAG_NAMES` (0 = OK).
    normal : (L, K, 2) float64 — unit stripe normal (u, v) from the Hessian (Steger), or the
        scan direction for the other methods; NaN where no centre.
    peak_dn : (L, K) float64 — peak of the smoothed profile above the background (DN).
    width_px : (L, K) float64 — estimated stripe std along its normal (Steger, Gaussian
        fit) or along the scan line (centroid, 3-point), px.
    background_dn : (L,) float64 — background level of each scan line (DN).
    noise_dn : float — estimated white-noise std of the image (DN).
    sigma_px : float — Gaussian-derivative / smoothing scale σ_f used (px).
    image_size : (width, height) of the image.
    options : dict — the parameters of the run (for audit).
    """

    method: str
    scan: str
    line_px: Array
    position_px: Array
    flags: NDArray[np.uint8]
    normal: Array
    peak_dn: Array
    width_px: Array
    background_dn: Array
    noise_dn: float
    sigma_px: float
    image_size: tuple[int, int]
    options: dict[str, Any] = field(default_factory=dict)

    def __bool__(self) -> bool:
        return True

    @property
    def n_lines(self) -> int:
        return int(self.position_px.shape[1])

    @property
    def valid(self) -> NDArray[np.bool_]:
        """(L, K) bool — a centre was found (finite)."""
        return np.isfinite(self.position_px)

    @property
    def good(self) -> NDArray[np.bool_]:
        """(L, K) bool — a centre was found and carries no warning flag."""
        return self.valid & (self.flags == OK)

    def points_px(self, line: int = 0, *, good_only: bool = False) -> Array:
        """(M, 2) float64 — ``(u, v)`` pixels of the centres of stripe ``line`` (finite only).

        Pixel coordinates, (0, 0) = centre of the top-left pixel.
        """
        mask = self.good[:, line] if good_only else self.valid[:, line]
        pos = self.position_px[mask, line]
        ln = self.line_px[mask]
        if self.scan == "rows":
            return np.stack([pos, ln], axis=1)
        return np.stack([ln, pos], axis=1)

    def flag_counts(self) -> dict[str, int]:
        """How many (line, stripe) slots carry each flag."""
        return {name: int(np.count_nonzero(self.flags & bit)) for bit, name in FLAG_NAMES.items()}


@dataclass
class StripeFailure(Failure):
    """Stripe extraction could not run or found nothing. Falsy (a :class:`Failure`);
    ``reason`` says why, ``method`` and ``options`` are the run's."""

    method: str = ""
    options: dict[str, Any] = field(default_factory=dict)


StripeExtraction = StripeCentres | StripeFailure
