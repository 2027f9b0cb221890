"""Half-space clipping of triangle meshes (the mirror planes of the unfolded probe)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from boresim.geom import clip_halfspace


def _areas(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    return 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)


def _normals(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**31),
    normal=st.tuples(*[st.floats(-1, 1)] * 3).filter(lambda n: np.linalg.norm(n) > 0.1),
    offset=st.floats(-0.8, 0.8),
)
def test_clip_keeps_exactly_the_half_space(
    seed: int, normal: tuple[float, float, float], offset: float
) -> None:
    rng = np.random.default_rng(seed)
    V = rng.uniform(-1, 1, (30, 3))
    F = rng.integers(0, 30, (20, 3))
    F = F[(F[:, 0] != F[:, 1]) & (F[:, 1] != F[:, 2]) & (F[:, 0] != F[:, 2])]
    F = F[_areas(V, F) > 1e-3]
    n = np.asarray(normal) / np.linalg.norm(normal)
    p = n * offset
    Va, Fa = clip_halfspace(V, F, n, p)
    Vb, Fb = clip_halfspace(V, F, -n, p)
    # the two sides add up to the whole surface
    assert np.isclose(_areas(Va, Fa).sum() + _areas(Vb, Fb).sum(), _areas(V, F).sum(), rtol=1e-12)
    # every kept vertex is on the kept side
    assert ((Va[np.unique(Fa)] - p) @ n >= -1e-12).all()
    assert ((Vb[np.unique(Fb)] - p) @ n <= 1e-12).all()


def test_clip_cuts_a_long_triangle_instead_of_dropping_it() -> None:
    """A CAD cylinder tessellation has triangles as long as the part."""
    V = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 300.0], [1.0, 0.0, 0.0]])
    F = np.array([[0, 1, 2]])
    V2, F2 = clip_halfspace(V, F, [0.0, 0.0, 1.0], [0.0, 0.0, 100.0])
    kept = _areas(V2, F2).sum()
    whole = _areas(V, F).sum()
    # the part above z = 100 of a triangle tapering to z = 300: (200/300)² of its area
    assert np.isclose(kept, whole * (2 / 3) ** 2, rtol=1e-12)
    # winding kept: the cut triangles face the same way as the original
    assert (_normals(V2, F2) @ _normals(V, F)[0] > 1 - 1e-12).all()


def test_clip_of_a_two_inside_triangle_keeps_the_quad() -> None:
    V = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 2.0, 0.0]])
    V2, F2 = clip_halfspace(V, np.array([[0, 1, 2]]), [-1.0, 0.0, 0.0], [1.0, 0.0, 0.0])
    assert len(F2) == 2
    assert np.isclose(_areas(V2, F2).sum(), 2.0 - 0.5, rtol=1e-12)
    assert (_normals(V2, F2)[:, 2] > 0).all()
