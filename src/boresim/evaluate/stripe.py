"""Score stripe centres against the truth centrelines: the error of each centre along its
scan line."""

from __future__ import annotations

from typing import Any

import numpy as np

from boresim.calib.stripe.result import Array, StripeCentres


def centre_errors(result: StripeCentres, truth: Any) -> Array:
    """Errors (L, K) px of the centres against truth centrelines, along the scan line.

    Parameters
    ----------
    result : the extraction.
    truth : for each stripe a (M, 2) float64 polyline of ``(u, v)`` pixels (the dataset's
        ``stripe_px``), or a (L, K) array of true positions per scan line. A polyline is
        interpolated at each scan-line coordinate; outside its range the error is NaN.
    """
    if (
        isinstance(truth, np.ndarray)
        and truth.ndim == 2
        and truth.shape == result.position_px.shape
    ):
        return result.position_px - truth
    if isinstance(truth, np.ndarray) and truth.ndim == 2:
        lines = [np.asarray(truth, dtype=np.float64)]
    elif isinstance(truth, np.ndarray):
        lines = [np.asarray(t, dtype=np.float64) for t in truth]
    else:
        lines = [np.asarray(t, dtype=np.float64) for t in truth]
    out = np.full(result.position_px.shape, np.nan)
    for k, poly in enumerate(lines[: result.n_lines]):
        poly = poly[np.all(np.isfinite(poly), axis=1)]
        if poly.shape[0] < 2:
            continue
        along = poly[:, 1] if result.scan == "rows" else poly[:, 0]
        across = poly[:, 0] if result.scan == "rows" else poly[:, 1]
        order = np.argsort(along)
        along, across = along[order], across[order]
        t = np.interp(result.line_px, along, across, left=np.nan, right=np.nan)
        # no truth across gaps (shadows): only within 1 px of a truth sample
        j = np.clip(np.searchsorted(along, result.line_px), 1, len(along) - 1)
        near = np.minimum(np.abs(along[j] - result.line_px), np.abs(along[j - 1] - result.line_px))
        t = np.where(near <= 1.0, t, np.nan)
        out[:, k] = result.position_px[:, k] - t
    return out
