"""Laser-stripe frames of the mirror probe (``kind = "stripe"``): one per probe station.

The wall is rendered from the *virtual* camera (the camera reflected across the camera
mirror), lit only by the *virtual* laser (the laser reflected across the laser mirror), a
Mitsuba ``projector`` whose texture is the light sheet (docs/rendering.md: mirrors are unfolded
by the method of images; the laser is the only emitter). See docs/rendering.md, "Stripe
frames", and :mod:`boresim.optics` for the frames.

The light sheet and its texture are in :mod:`boresim.render.laser_sheet`, the wall and its
mesh in :mod:`boresim.render.bore_surface`, the analytic centreline in
:mod:`boresim.render.stripe_truth`; this module assembles and renders the frames.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from boresim import optics as P
from boresim.geom import clip_halfspace
from boresim.render import profile
from boresim.render.bore_surface import bore_mesh, builtin_mesh_tolerance_mm, nominal_radius_mm
from boresim.render.common import RenderError
from boresim.render.frames import FrameSpec, RenderedFrame
from boresim.render.laser_sheet import LaserTexture, camera_coverage, laser_projector, laser_texture
from boresim.render.sensor import render_pixels
from boresim.render.stripe_truth import StationOptics, station_optics, stripe_truth, view_window
from boresim.scene import CalibrationCylinder, Laser, Probe, Scene
from boresim.transforms import Array, apply

KIND = "stripe"

#: Second render pass over the stripe band (docs/rendering.md, "Speed"): samples per
#: pixel, sampler, the fraction of the first pass's peak that marks a band pixel, and the
#: dilation (px) of the band.
BAND_SPP = 64
BAND_SAMPLER = "ldsampler"
BAND_THRESHOLD = 1e-3
BAND_HALF_WIDTH_PX = 3


def _check_probe_in_bore(part: Any, probe: Probe, Tb: Array) -> None:
    pts = {
        "camera": np.zeros(3),
        "camera mirror": P.camera_mirror(probe).point,
        "laser mirror": P.laser_mirror(probe).point,
        "laser": P.T_probe_laser(probe)[:3, 3],
    }
    R = nominal_radius_mm(part)
    for name, p in pts.items():
        pb = apply(Tb, p[None])[0]
        if math.hypot(pb[0], pb[1]) >= R:
            raise RenderError(
                f"the probe's {name} at r = {math.hypot(pb[0], pb[1]):.3f} mm is not inside "
                f"the bore (R = {R} mm)"
            )


@dataclass
class StripeSource:
    """Frame source of laser-stripe images: one frame per ``trajectory.probe_stations()``.

    Parameters
    ----------
    geometry : optional ``boresim.geometry.Geometry`` whose ``meshes["part"]`` (trimesh,
        bore frame) is rendered instead of the built-in heightfield mesh.
    albedo : diffuse reflectance of the wall.
    band_spp : samples per pixel of the second pass over the stripe band (pixels of the
        first pass above :data:`BAND_THRESHOLD` of its peak, and rows within
        :data:`BAND_HALF_WIDTH_PX` of the truth centreline, dilated by that much); the rest
        of the image (indirect light only) keeps ``spp``. None or ≤ ``spp``: one pass.
    max_depth : path depth (2 = direct light only); None: ``scene.render.max_depth``.
    mesh_tolerance_mm : chord error of the built-in mesh; None:
        :func:`builtin_mesh_tolerance_mm`.
    """

    geometry: Any = None
    albedo: float = 0.5
    max_depth: int | None = None
    mesh_tolerance_mm: float | None = None
    band_spp: int | None = BAND_SPP
    kind: str = field(default=KIND, init=False)

    @staticmethod
    def band_mask(
        radiance: NDArray[np.float64], stripe_px: NDArray[np.float64], coverage: Any
    ) -> NDArray[np.bool_]:
        """(H, W) bool: the pixels of the second pass (see ``band_spp``)."""
        h, w = radiance.shape
        peak = float(radiance.max())
        band = radiance > BAND_THRESHOLD * peak if peak > 0 else np.zeros((h, w), dtype=bool)
        v = stripe_px[..., 1].ravel()
        u = stripe_px[..., 0].ravel()
        ok = np.isfinite(v)
        if ok.any():
            band[np.clip(np.rint(v[ok]).astype(np.int64), 0, h - 1), u[ok].astype(np.int64)] = True
        k = BAND_HALF_WIDTH_PX
        pad = np.pad(band, k)
        grown = np.zeros_like(band)
        for dy in range(2 * k + 1):
            for dx in range(2 * k + 1):
                grown |= pad[dy : dy + h, dx : dx + w]
        return grown & (np.asarray(coverage) > 0)

    def _check(self, scene: Scene) -> tuple[Any, Probe, Laser]:
        missing = [n for n in ("part", "probe", "laser") if getattr(scene, n) is None]
        if missing:
            raise RenderError(f"stripe frames need scene.{', scene.'.join(missing)}")
        assert scene.part is not None and scene.probe is not None and scene.laser is not None
        return scene.part, scene.probe, scene.laser

    def specs(self, scene: Scene) -> list[FrameSpec]:
        part, probe, _ = self._check(scene)
        out = []
        for i, st in enumerate(scene.trajectory.probe_stations()):
            _check_probe_in_bore(part, probe, P.T_bore_probe(st.actual()))
            out.append(FrameSpec(id=f"{KIND}-{i:04d}", kind=KIND, params={"station": i}))
        if not out:
            raise RenderError("stripe frames need probe stations (trajectory.probe_poses/scan)")
        return out

    @property
    def has_cad_mesh(self) -> bool:
        """Whether frames render the given geometry's part mesh (defects included)."""
        return self.geometry is not None and "part" in getattr(self.geometry, "meshes", {})

    def part_mesh(self, scene: Scene, T_bore_probe: Array) -> Any:
        """The part mesh (trimesh, bore frame) for one station."""
        import trimesh

        if self.has_cad_mesh:
            return self.geometry.meshes["part"]
        assert scene.part is not None and scene.probe is not None
        R = nominal_radius_mm(scene.part)
        zr, tr = view_window(scene.probe, scene.camera.model(), T_bore_probe, R)
        tol = self.mesh_tolerance_mm or builtin_mesh_tolerance_mm(scene)
        V, F = bore_mesh(scene.part, zr, tr, tol)
        return trimesh.Trimesh(V, F, process=False)

    def render(self, scene: Scene, spec: FrameSpec, variant: str) -> RenderedFrame:
        from boresim.render.radiometry import radiance_to_photons
        from boresim.render.variant import set_variant

        part, probe, laser = self._check(scene)
        station = scene.trajectory.probe_stations()[int(spec.params["station"])].actual()
        Tb = P.T_bore_probe(station)
        _check_probe_in_bore(part, probe, Tb)
        optics = station_optics(probe, laser, part, Tb)
        with profile.stage("mesh"):
            mesh = self.part_mesh(scene, Tb)
        with profile.stage("truth"):
            truth = stripe_truth(scene, optics, mesh, defects=self.has_cad_mesh)
        n_pts = int(np.isfinite(truth["stripe_px"][..., 1]).sum())
        if n_pts == 0:
            raise RenderError(
                f"{spec.id}: the laser sheet meets the wall nowhere the camera sees "
                f"(station z = {station.z_mm} mm)"
            )
        with profile.stage("coverage"):
            coverage = camera_coverage(probe, scene.camera)
        truth["mask"] = coverage > 0.5
        spp = int(spec.params.get("spp", scene.render.spp))
        exposure_s = float(spec.params.get("exposure_s", scene.camera.exposure_s))
        mi = set_variant(variant)
        with profile.stage("texture"):
            tex = laser_texture(probe, laser, optics.working_distance_mm)
        with profile.stage("scene_dict"):
            d = self.scene_dict(scene, spec, mi, optics, mesh, tex, spp)
        with profile.stage("load_dict"):
            mscene = mi.load_dict(d)
        with profile.stage("kernel"):
            radiance = np.array(mi.render(mscene, spp=spp), dtype=np.float64)
        if radiance.ndim == 3:
            radiance = radiance.mean(axis=-1)
        band_spp = int(self.band_spp or 0)
        n_band = 0
        if band_spp > spp:
            with profile.stage("second_pass_mask"):
                band = self.band_mask(radiance, truth["stripe_px"], coverage)
            n_band = int(band.sum())
            if n_band:
                with profile.stage("second_pass"):
                    radiance[band] = render_pixels(
                        mi,
                        mscene,
                        scene.camera,
                        optics.T_bore_cam_v,
                        band,
                        band_spp,
                        seed=int(spec.params.get("render_seed", scene.seed)),
                        sampler=BAND_SAMPLER,
                    )
        radiance *= coverage * probe.camera_mirror.reflectance
        photons = radiance_to_photons(radiance, scene.camera, laser.wavelength_nm, exposure_s)
        meta = {
            "kind": KIND,
            "station": int(spec.params["station"]),
            "probe_pose": station.model_dump(mode="json"),
            **P.meta_block(probe, Tb),
            "laser": {
                "planes_cam": truth["planes_cam"].tolist(),
                "planes_bore": truth["planes_bore"].tolist(),
                "plane_convention": "n·p = d, n unit, mm; camera frame = virtual camera",
                "working_distance_mm": optics.working_distance_mm,
                "n_sheets": laser.n_sheets,
                "power_mw": laser.power_mw,
                "wavelength_nm": laser.wavelength_nm,
                "texture_size": [int(tex.data.shape[1]), int(tex.data.shape[0])],
            },
            "exposure_s": exposure_s,
            "spp": spp,
            "band_spp": band_spp if n_band else None,
            "band_pixels": n_band,
            "stripe_points": n_pts,
            "truth_defects": self.has_cad_mesh,
        }
        return RenderedFrame(photons=photons.astype(np.float32), truth=truth, meta=meta)

    def scene_dict(
        self,
        scene: Scene,
        spec: FrameSpec,
        mi: Any,
        optics: StationOptics,
        mesh: Any,
        tex: LaserTexture,
        spp: int,
    ) -> dict[str, Any]:
        """The unfolded Mitsuba scene of one frame (world = bore frame, mm)."""
        from boresim.render.common import diffuse, mitsuba_mesh, sampler_for
        from boresim.render.sensor import sensor_dict

        assert scene.probe is not None
        Tb = optics.T_bore_probe
        # Geometry behind a mirror can be seen/lit only through the virtual part of a ray
        # (method of images): clip the mesh to the half-space in front of both mirrors.
        # Triangles the planes cross are cut, not dropped: a CAD tessellation has triangles
        # as long as the part, and dropping those removed whole strips of the lit wall.
        V = np.asarray(mesh.vertices, np.float64)
        F = np.asarray(mesh.faces, np.int64)
        for m in (P.camera_mirror(scene.probe), P.laser_mirror(scene.probe)):
            V, F = clip_halfspace(V, F, Tb[:3, :3] @ m.normal, apply(Tb, m.point[None])[0])
        max_depth = self.max_depth if self.max_depth is not None else scene.render.max_depth
        return {
            "type": "scene",
            "integrator": {"type": "path", "max_depth": int(max_depth), "hide_emitters": True},
            "sensor": sensor_dict(
                scene.camera,
                optics.T_bore_cam_v,
                spp,
                seed=int(spec.params.get("render_seed", scene.seed)),
                sampler=sampler_for(spp),
            ),
            "laser": laser_projector(mi, tex, optics.T_bore_laser_v),
            "part": mitsuba_mesh(mi, "part", V, F, diffuse(self.albedo)),
        }


def benchmark_scene() -> Scene:
    """The default full-size stripe scene (1392×1040, calibration cylinder, smooth region)."""
    from boresim.scene import ProbePose, Trajectory

    return Scene(
        name="bench-stripe",
        part=CalibrationCylinder(),
        probe=Probe(),
        laser=Laser(),
        trajectory=Trajectory(probe_poses=[ProbePose(z_mm=50.0)]),
    )


def render_benchmark_frame(
    variant: str | None = None, spp: int = 16, scene: Scene | None = None
) -> RenderedFrame:
    """Render one full-size (1392×1040) stripe frame (for ``benchmarks/bench_render.py``)."""
    from boresim.render.variant import choose_variant

    scene = scene or benchmark_scene()
    v = variant or choose_variant(scene.render.variant)
    spec = StripeSource().specs(scene)[0]
    spec.params["spp"] = spp
    return StripeSource().render(scene, spec, v)
