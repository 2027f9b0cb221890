"""The full camera model inside Mitsuba: a Python-registered sensor (docs/conventions.md, §4).

Mitsuba's ``perspective`` sensor has square pixels and no distortion. The ``boresim_camera``
sensor registered here shoots, for every film sample, the exact ray of
:class:`boresim.camera.CameraModel` (fx ≠ fy, skew, Brown k1 k2 p1 p2 k3):

1. film position ``p`` ∈ [0, 1]² → pixel ``u = p.x·W − 0.5``, ``v = p.y·H − 0.5`` (OpenCV:
   (0, 0) is the centre of the top-left pixel; with a box filter of radius 0.5 the pixel
   ``(i, j)`` integrates the square ``[i − 0.5, i + 0.5] × [j − 0.5, j + 0.5]``);
2. the inverse of the affine part of ``K`` gives distorted normalised coordinates;
3. Newton iterations in Dr.Jit invert the Brown model (the same equations as
   :func:`boresim.camera.undistort_normalized`);
4. the ray ``(x, y, 1)`` in the OpenCV camera frame (mm) is mapped by ``T_world_cam``.

``T_world_cam`` may be improper (det −1): the method of images renders the wall seen in a
mirror from the reflected camera ``reflection @ T_world_cam``. The sensor applies the 4×4
matrix itself to origin and direction, so a reflection is as valid as a rotation.

Optional thin lens: ``aperture_radius_mm > 0`` and ``focus_distance_mm`` (a plane
``z = focus`` in the camera frame) sample the aperture disc and aim each ray at the point
where the pinhole ray meets the focus plane.

Everything Mitsuba is imported inside functions; call :func:`register` (done by
:func:`sensor_dict`) after the variant is set.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from boresim.scene import Camera

PLUGIN = "boresim_camera"
NEWTON_ITERATIONS = 20

_registered: set[str] = set()
#: pixel lists handed to sensors being constructed (``pixel_list`` property = key).
_pixel_lists: dict[str, tuple[np.ndarray, np.ndarray]] = {}
_pixel_list_counter = [0]


def _opaque_maker(mi: Any, dr: Any) -> Any:
    """``x -> value`` usable in the sensor: an opaque Dr.Jit scalar in JIT variants (one
    kernel for all values), a Python float otherwise."""
    if dr.is_jit_v(mi.Float):
        return lambda x: dr.opaque(mi.Float, float(x))
    return lambda x: float(x)


def _matrix_to_str(T: np.ndarray) -> str:
    return " ".join(repr(float(x)) for x in np.asarray(T, dtype=np.float64).reshape(16))


def _make_class(mi: Any, dr: Any) -> type:
    class BoresimCamera(mi.Sensor):
        """Exact OpenCV/Bouguet camera (see the module docstring)."""

        def __init__(self, props: Any) -> None:
            mi.Sensor.__init__(self, props)
            self.dist = [float(props.get(k, 0.0)) for k in ("k1", "k2", "p1", "p2", "k3")]
            self.has_dist = any(self.dist)
            self.iterations = int(props.get("newton_iterations", NEWTON_ITERATIONS))
            self.aperture_on = float(props.get("aperture_radius_mm", 0.0)) > 0.0
            T = np.array([float(x) for x in str(props.get("T_world_cam")).split()]).reshape(4, 4)
            self.T = T
            self.centre_rays = bool(props.get("centre_rays", False))
            self.m_needs_sample_3 = self.aperture_on
            size = self.film().size()
            self.W, self.H = int(size[0]), int(size[1])
            key = str(props.get("pixel_list", ""))
            self.pixel_list = _pixel_lists.pop(key) if key else None
            # Per-frame values enter the kernel as opaque variables, not literals, so one
            # compiled kernel serves every frame and pose (docs/rendering.md, kernel cache).
            c = _opaque_maker(mi, dr)
            self.c_fx, self.c_fy = c(props.get("fx")), c(props.get("fy"))
            self.c_cx, self.c_cy = c(props.get("cx")), c(props.get("cy"))
            self.c_skew = c(props.get("skew", 0.0))
            self.c_dist = [c(k) for k in self.dist]
            self.c_aperture = c(props.get("aperture_radius_mm", 0.0))
            self.c_focus = c(props.get("focus_distance_mm", 1.0))
            self.c_T = [[c(T[i, j]) for j in range(4)] for i in range(3)]
            self.c_W, self.c_H = c(self.W), c(self.H)
            if self.pixel_list is not None:
                pu, pv = self.pixel_list
                self.jit = bool(dr.is_jit_v(mi.Float))
                if self.jit:
                    self.c_pu, self.c_pv = mi.Float(pu), mi.Float(pv)
                else:  # scalar variants: one sample per call
                    self.c_pu, self.c_pv = pu.tolist(), pv.tolist()
                self.c_n = len(pu)
                if self.c_n != self.W or self.H != 1:
                    raise ValueError("a pixel-list film must be (len(pixels), 1)")

        # -- the model --------------------------------------------------------------
        def _undistort(self, xd: Any, yd: Any) -> tuple[Any, Any]:
            k1, k2, p1, p2, k3 = self.c_dist
            x, y = mi.Float(xd), mi.Float(yd)
            if not self.has_dist:
                return x, y
            for _ in range(self.iterations):
                r2 = x * x + y * y
                radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
                drad = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2)
                fx_ = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x) - xd
                fy_ = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y - yd
                j00 = radial + 2.0 * x * x * drad + 2.0 * p1 * y + 6.0 * p2 * x
                j01 = 2.0 * x * y * drad + 2.0 * p1 * x + 2.0 * p2 * y
                j11 = radial + 2.0 * y * y * drad + 6.0 * p1 * y + 2.0 * p2 * x
                det = j00 * j11 - j01 * j01
                x = x - (j11 * fx_ - j01 * fy_) / det
                y = y - (j00 * fy_ - j01 * fx_) / det
            return x, y

        def _pixel(self, sample2: Any) -> tuple[Any, Any]:
            if self.pixel_list is not None:  # film pixel i ↔ image pixel (pu[i], pv[i])
                fx = sample2.x * self.c_n
                if not self.jit:
                    k = min(int(fx), self.c_n - 1)
                    return self.c_pu[k] + fx - k - 0.5, self.c_pv[k] + sample2.y - 0.5
                i = dr.minimum(mi.UInt32(fx), self.c_n - 1)
                frac = fx - mi.Float(i)
                u = dr.gather(mi.Float, self.c_pu, i) + frac - 0.5
                v = dr.gather(mi.Float, self.c_pv, i) + sample2.y - 0.5
                return u, v
            if self.centre_rays:  # truth buffers: the ray through the pixel centre
                return dr.floor(sample2.x * self.c_W), dr.floor(sample2.y * self.c_H)
            return sample2.x * self.c_W - 0.5, sample2.y * self.c_H - 0.5

        def _local_ray(self, sample2: Any, sample3: Any) -> tuple[Any, Any]:
            u, v = self._pixel(sample2)
            yd = (v - self.c_cy) / self.c_fy
            xd = (u - self.c_cx - self.c_skew * yd) / self.c_fx
            x, y = self._undistort(xd, yd)
            d = mi.Vector3f(x, y, 1.0)
            o = mi.Point3f(0.0, 0.0, 0.0)
            if self.aperture_on:
                a = mi.warp.square_to_uniform_disk_concentric(sample3) * self.c_aperture
                o = mi.Point3f(a.x, a.y, 0.0)
                f = self.c_focus
                d = mi.Vector3f(x * f - a.x, y * f - a.y, f)
            return o, dr.normalize(d)

        def _to_world(self, o: Any, d: Any) -> tuple[Any, Any]:
            T = self.c_T  # Python floats or opaque Dr.Jit scalars, never numpy scalars
            ow = mi.Point3f(
                o.x * T[0][0] + o.y * T[0][1] + o.z * T[0][2] + T[0][3],
                o.x * T[1][0] + o.y * T[1][1] + o.z * T[1][2] + T[1][3],
                o.x * T[2][0] + o.y * T[2][1] + o.z * T[2][2] + T[2][3],
            )
            dw = mi.Vector3f(
                d.x * T[0][0] + d.y * T[0][1] + d.z * T[0][2],
                d.x * T[1][0] + d.y * T[1][1] + d.z * T[1][2],
                d.x * T[2][0] + d.y * T[2][1] + d.z * T[2][2],
            )
            return ow, dr.normalize(dw)

        # -- Mitsuba interface --------------------------------------------------------
        def sample_ray(
            self, time: Any, sample1: Any, sample2: Any, sample3: Any, active: Any = True
        ) -> tuple[Any, Any]:
            o, d = self._to_world(*self._local_ray(sample2, sample3))
            ray = mi.Ray3f(o, d)
            ray.time = time
            return ray, mi.Spectrum(1.0)

        def sample_ray_differential(
            self, time: Any, sample1: Any, sample2: Any, sample3: Any, active: Any = True
        ) -> tuple[Any, Any]:
            ray, w = self.sample_ray(time, sample1, sample2, sample3, active)
            rd = mi.RayDifferential3f(ray)
            rd.has_differentials = False
            return rd, w

        def bbox(self) -> Any:
            p = mi.ScalarPoint3f(float(self.T[0, 3]), float(self.T[1, 3]), float(self.T[2, 3]))
            return mi.ScalarBoundingBox3f(p)

        def to_string(self) -> str:
            return (
                f"BoresimCamera[{self.W}x{self.H}, dist={self.dist}, "
                f"pixel_list={self.pixel_list is not None}]"
            )

    return BoresimCamera


def register() -> None:
    """Register the ``boresim_camera`` sensor for the current variant (idempotent)."""
    import drjit as dr
    import mitsuba as mi

    variant = str(mi.variant())
    if variant in _registered:
        return
    cls = _make_class(mi, dr)
    mi.register_sensor(PLUGIN, lambda props: cls(props))
    _registered.add(variant)


def film_dict(
    width: int, height: int, pixel_format: str = "luminance", **extra: Any
) -> dict[str, Any]:
    """An ``hdrfilm`` with a box filter (a pixel integrates its own area) and float32 data.

    ``hdrfilm`` stores float16 by default, which loses truth (docs/rendering.md).
    """
    return {
        "type": "hdrfilm",
        "width": int(width),
        "height": int(height),
        "pixel_format": pixel_format,
        "component_format": "float32",
        "rfilter": {"type": "box"},
        "sample_border": False,
        **extra,
    }


def sensor_dict(
    camera: Camera,
    T_world_cam: ArrayLike,
    spp: int,
    *,
    reflection: ArrayLike | None = None,
    seed: int = 0,
    sampler: str = "stratified",
    pixel_format: str | None = None,
    image_size: tuple[int, int] | None = None,
    centre_rays: bool = False,
    pixels: ArrayLike | None = None,
) -> dict[str, Any]:
    """A dict for ``mi.load_dict`` holding the exact camera of ``camera`` at ``T_world_cam``.

    Parameters
    ----------
    camera : scene camera (intrinsics, distortion, thin-lens settings).
    T_world_cam : (4, 4) float64 — camera (OpenCV frame, mm) → world (mm). May be improper.
    spp : samples per pixel.
    reflection : optional (4, 4) float64 — a mirror reflection applied after ``T_world_cam``
        (method of images): the sensor uses ``reflection @ T_world_cam``.
    seed : sampler seed (per frame, for reproducible render noise).
    sampler : Mitsuba sampler; ``stratified`` (jittered, ``spp`` rounded to a square) keeps
        edge anti-aliasing noise low.
    pixel_format : film pixel format; ``luminance`` for mono variants, ``rgb`` otherwise
        (default: chosen from the current variant).
    image_size : (width, height) override of ``camera.image_size`` (tests, benchmarks);
        intrinsics are used as given.
    centre_rays : shoot every sample through its pixel centre (for per-pixel truth buffers
        such as the ``position`` AOV; an image rendered so is aliased).
    pixels : optional (N, 2) integer (u, v) pixels: render only these (the film is N × 1;
        film pixel ``i`` integrates the square of image pixel ``pixels[i]``). Used for
        the high-spp second pass over edge pixels (:mod:`boresim.render.checkerboard`).

    Notes
    -----
    The current Mitsuba variant must be set; this registers the sensor plugin.
    """
    import mitsuba as mi

    register()
    T = np.asarray(T_world_cam, dtype=np.float64)
    if reflection is not None:
        T = np.asarray(reflection, dtype=np.float64) @ T
    if T.shape != (4, 4) or abs(abs(np.linalg.det(T[:3, :3])) - 1.0) > 1e-6:
        raise ValueError("T_world_cam must be a 4x4 rigid transform or a reflection of one")
    w, h = image_size or camera.image_size
    key = ""
    if pixels is not None:
        q = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        if len(q) == 0:
            raise ValueError("pixels must not be empty")
        _pixel_list_counter[0] += 1
        key = f"pixels-{_pixel_list_counter[0]}"
        _pixel_lists[key] = (
            np.ascontiguousarray(q[:, 0], np.float32),
            np.ascontiguousarray(q[:, 1], np.float32),
        )
        w, h = len(q), 1
    if pixel_format is None:
        pixel_format = "luminance" if "mono" in str(mi.variant()) else "rgb"
    k1, k2, p1, p2, k3 = (float(x) for x in camera.dist)
    d: dict[str, Any] = {
        "type": PLUGIN,
        "fx": float(camera.fx_px),
        "fy": float(camera.fy_px),
        "cx": float(camera.cx_px),
        "cy": float(camera.cy_px),
        "skew": float(camera.skew_px),
        "k1": k1,
        "k2": k2,
        "p1": p1,
        "p2": p2,
        "k3": k3,
        "T_world_cam": _matrix_to_str(T),
        "film": film_dict(w, h, pixel_format),
        "sampler": {"type": sampler, "sample_count": int(spp), "seed": int(seed)},
    }
    if centre_rays:
        d["centre_rays"] = True
    if key:
        d["pixel_list"] = key
    if camera.aperture_radius_mm > 0:
        d["aperture_radius_mm"] = float(camera.aperture_radius_mm)
        d["focus_distance_mm"] = float(camera.focus_distance_mm or 1.0)
    return d


def render_pixels(
    mi: Any,
    mscene: Any,
    camera: Camera,
    T_world_cam: ArrayLike,
    mask: Any,
    spp: int,
    *,
    seed: int,
    sampler: str,
) -> Any:
    """A second pass: the radiance of the ``mask`` pixels only, rendered at ``spp`` in the
    already loaded Mitsuba scene ``mscene`` through a pixel-list sensor.

    Parameters
    ----------
    mask : (H, W) bool — pixels to re-render (edge or stripe-band pixels).
    seed : the frame's render seed; the pass uses a decorrelated sampler seed.

    Returns
    -------
    (n,) float64 — radiance of the masked pixels in ``np.nonzero(mask)`` order.
    """
    v, u = np.nonzero(mask)
    sensor = mi.load_dict(
        sensor_dict(
            camera,
            T_world_cam,
            spp,
            seed=(int(seed) + 0x9E3779B9) % 2**32,
            sampler=sampler,
            pixels=np.stack([u, v], axis=1),
        )
    )
    vals = np.array(mi.render(mscene, sensor=sensor, spp=spp), dtype=np.float64)
    return np.asarray(vals.reshape(len(u), -1).mean(axis=1))
