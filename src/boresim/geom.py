"""Small exact geometry shared by the render sources, the calibration and the checks: the
one :class:`Plane`, the analytic surfaces (:class:`Sphere`, :class:`Cylinder`), ray hits and
mesh clipping.

Pure numpy; no renderer, no CAD kernel.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


# --------------------------------------------------------------------------- surfaces


class Surface(Protocol):
    """An analytic surface (mm) that rays can hit."""

    def intersect(self, origins: Array, dirs: Array) -> Array:
        """Ray parameter t ≥ 0 of the first hit (N,), NaN for a miss (dirs unit)."""
        ...

    def distance(self, points: Array) -> Array:
        """Signed distance (N,) of points to the surface, mm."""
        ...

    def normal(self, points: Array) -> Array:
        """Unit normals (N, 3) at points on the surface."""
        ...


@dataclass(frozen=True)
class Plane:
    """A plane ``n·X = d`` (n unit, d mm) in a named frame (default: the camera frame)."""

    n: Array
    d: float
    frame: str = "cam"

    def __post_init__(self) -> None:
        object.__setattr__(self, "n", np.asarray(self.n, dtype=np.float64).reshape(3))
        object.__setattr__(self, "d", float(self.d))

    @classmethod
    def from_list(cls, nd: ArrayLike, frame: str = "cam") -> Plane:
        """From ``[nx, ny, nz, d]`` (a result file's ``plane_cam``), normalised."""
        v = np.asarray(nd, dtype=np.float64).reshape(4)
        s = float(np.linalg.norm(v[:3]))
        return cls(v[:3] / s, float(v[3] / s), frame)

    @classmethod
    def from_pose(cls, T_cam_target: ArrayLike) -> Plane:
        """The z = 0 plane of a target frame, in the frame the pose maps into."""
        T = np.asarray(T_cam_target, dtype=np.float64)
        n = T[:3, 2]
        return cls(n, float(n @ T[:3, 3]))

    def as_list(self) -> list[float]:
        """``[nx, ny, nz, d]``."""
        return [*map(float, self.n), float(self.d)]

    def canonical(self) -> Plane:
        """The same plane with ``d ≥ 0`` (the sign convention results use)."""
        return self if self.d >= 0 else Plane(-self.n, -self.d, self.frame)

    def distance(self, points: ArrayLike) -> Array:
        """(N,) signed distance (mm) of points (N, 3) from the plane."""
        return np.asarray(np.asarray(points, dtype=np.float64) @ self.n - self.d)

    def normal(self, points: Array) -> Array:
        """The plane's normal at each of the points (N, 3)."""
        return np.broadcast_to(self.n, np.shape(points)).copy()

    def intersect(self, origins: Array, dirs: Array) -> Array:
        """(N,) ray parameter of the hit, NaN for rays parallel to the plane or behind."""
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (self.d - origins @ self.n) / (dirs @ self.n)
        return np.where(t > 0, t, np.nan)

    def intersect_rays(self, rays: ArrayLike, origin: ArrayLike = (0.0, 0.0, 0.0)) -> Array:
        """(N, 3) points where rays from ``origin`` along ``rays`` (N, 3) meet the plane (mm).

        NaN for rays parallel to the plane or meeting it behind the origin.
        """
        r = np.asarray(rays, dtype=np.float64)
        o = np.asarray(origin, dtype=np.float64)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (self.d - o @ self.n) / (r @ self.n)
        t = np.where(t > 0, t, np.nan)
        return np.asarray(o + t[:, None] * r)

    def transformed(self, T_a_b: ArrayLike, frame: str = "") -> Plane:
        """This plane (in frame b) in frame a; ``T_a_b`` may be improper (a mirror image)."""
        T_b_a = np.linalg.inv(np.asarray(T_a_b, dtype=np.float64))
        n_a = T_b_a[:3, :3].T @ self.n
        s = float(np.linalg.norm(n_a))
        return Plane(n_a / s, float((self.d - self.n @ T_b_a[:3, 3]) / s), frame or self.frame)


@dataclass(frozen=True)
class Sphere:
    """Sphere of ``radius_mm`` about ``centre`` (camera frame, mm); the near side is seen."""

    centre: tuple[float, float, float]
    radius_mm: float

    def intersect(self, origins: Array, dirs: Array) -> Array:
        oc = origins - np.asarray(self.centre)
        b = np.sum(oc * dirs, axis=-1)
        c = np.sum(oc * oc, axis=-1) - self.radius_mm**2
        disc = b * b - c
        with np.errstate(invalid="ignore"):
            t = -b - np.sqrt(disc)
        return np.where((disc >= 0) & (t > 0), t, np.nan)

    def distance(self, points: Array) -> Array:
        return np.asarray(
            np.linalg.norm(points - np.asarray(self.centre), axis=-1) - self.radius_mm
        )

    def normal(self, points: Array) -> Array:
        d = points - np.asarray(self.centre)
        return np.asarray(d / np.linalg.norm(d, axis=-1, keepdims=True))


@dataclass(frozen=True)
class Cylinder:
    """Cylinder of ``radius_mm`` about the line ``point + s·axis`` (camera frame), limited to
    ``|s| ≤ half_length_mm``; the outside (convex side) is seen."""

    point: tuple[float, float, float]
    axis: tuple[float, float, float]
    radius_mm: float
    half_length_mm: float = 1e9

    def unit_axis(self) -> Array:
        a = np.asarray(self.axis, dtype=np.float64)
        return np.asarray(a / np.linalg.norm(a))

    def intersect(self, origins: Array, dirs: Array) -> Array:
        a = self.unit_axis()
        oc = origins - np.asarray(self.point)
        dp = dirs - np.outer(dirs @ a, a)
        op = oc - np.outer(oc @ a, a)
        A = np.sum(dp * dp, axis=-1)
        B = np.sum(dp * op, axis=-1)
        C = np.sum(op * op, axis=-1) - self.radius_mm**2
        disc = B * B - A * C
        with np.errstate(invalid="ignore", divide="ignore"):
            t = (-B - np.sqrt(disc)) / A
            s = (oc + t[:, None] * dirs) @ a
            ok = (disc >= 0) & (t > 0) & (np.abs(s) <= self.half_length_mm)
        return np.where(ok, t, np.nan)

    def distance(self, points: Array) -> Array:
        a = self.unit_axis()
        d = points - np.asarray(self.point)
        perp = d - np.outer(d @ a, a)
        return np.asarray(np.linalg.norm(perp, axis=-1) - self.radius_mm)

    def normal(self, points: Array) -> Array:
        a = self.unit_axis()
        d = points - np.asarray(self.point)
        perp = d - np.outer(d @ a, a)
        return np.asarray(perp / np.linalg.norm(perp, axis=-1, keepdims=True))


def cylinder_exit(o: ArrayLike, d: ArrayLike, radius_mm: float) -> Array:
    """(N,) ray parameter where rays leave the cylinder ``x² + y² = R²`` (larger root): the
    wall a ray from inside a bore meets.

    Rays are in the cylinder's frame (axis = z); NaN where the ray misses it or exits
    behind the origin.
    """
    o = np.atleast_2d(np.asarray(o, dtype=np.float64))
    d = np.atleast_2d(np.asarray(d, dtype=np.float64))
    a = d[:, 0] ** 2 + d[:, 1] ** 2
    b = 2.0 * (o[:, 0] * d[:, 0] + o[:, 1] * d[:, 1])
    c = o[:, 0] ** 2 + o[:, 1] ** 2 - radius_mm**2
    disc = b * b - 4.0 * a * c
    with np.errstate(invalid="ignore", divide="ignore"):
        sq = np.sqrt(disc)
        # numerically stable larger root
        q = -0.5 * (b + np.copysign(sq, b))
        t1 = q / a
        t2 = c / q
    t = np.fmax(t1, t2)
    return np.asarray(np.where((disc >= 0) & (a > 0) & (t > 0), t, np.nan))


# --------------------------------------------------------------------------- meshes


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
