"""Small exact geometry on triangle meshes, shared by the render sources and the checks.

Pure numpy; no renderer, no CAD kernel.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


def clip_halfspace(
    V: ArrayLike, F: ArrayLike, normal: ArrayLike, point: ArrayLike
) -> tuple[Array, NDArray[np.int64]]:
    """Clip a triangle mesh to the half-space ``(p − point) · normal ≥ 0``.

    Triangles wholly inside are kept, triangles wholly outside dropped, and a triangle the
    plane crosses is cut along it: one or two triangles with the cut points on the plane,
    in the original triangle's plane and winding. The kept surface is exactly the part of
    the input surface in the half-space, whatever the triangle size (a CAD tessellation of a
    cylinder has triangles as long as the part, so dropping straddling triangles removes
    whole strips of wall).

    Parameters
    ----------
    V : (N, 3) float64 — vertices.
    F : (M, 3) int — triangles (indices into V).
    normal, point : (3,) — the plane, pointing into the kept side.

    Returns
    -------
    V2 : (N + K, 3) float64 — the input vertices followed by the cut points.
    F2 : (M', 3) int64 — the kept and cut triangles.
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64).reshape(-1, 3)
    n = np.asarray(normal, dtype=np.float64).reshape(3)
    s = (V - np.asarray(point, dtype=np.float64).reshape(3)) @ n
    inside = s[F] >= 0.0
    count = inside.sum(axis=1)
    kept = [F[count == 3]]
    new_v: list[Array] = []
    base = len(V)

    def cut(a: NDArray[np.int64], b: NDArray[np.int64]) -> NDArray[np.int64]:
        """Indices of new vertices where edge a→b meets the plane."""
        nonlocal base
        t = s[a] / (s[a] - s[b])
        new_v.append(V[a] + t[:, None] * (V[b] - V[a]))
        idx = np.arange(base, base + len(a))
        base += len(a)
        return idx

    for n_in in (1, 2):
        sel = F[count == n_in]
        if len(sel) == 0:
            continue
        # the odd vertex (the one inside for n_in = 1, outside for 2) goes first, keeping the
        # cyclic order and so the winding
        odd = inside[count == n_in] if n_in == 1 else ~inside[count == n_in]
        k = np.argmax(odd, axis=1)
        rows = np.arange(len(sel))[:, None]
        tri = sel[rows, (k[:, None] + np.arange(3)[None, :]) % 3]
        i0, i1, i2 = tri[:, 0], tri[:, 1], tri[:, 2]
        p01, p02 = cut(i0, i1), cut(i0, i2)
        if n_in == 1:
            kept.append(np.stack([i0, p01, p02], axis=1))
        else:
            kept.append(np.stack([p01, i1, i2], axis=1))
            kept.append(np.stack([p01, i2, p02], axis=1))
    V2 = np.concatenate([V, *new_v]) if new_v else V.copy()
    return V2, np.concatenate(kept).astype(np.int64)
