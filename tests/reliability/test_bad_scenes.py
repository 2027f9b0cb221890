"""Bad scene input, as a hostile user gives it: every case exits 2 with a one-line-per-field
message naming the field (or the file), raises nothing, and writes nothing: the output
folder of the refused ``boresim render`` holds exactly what it held before.

Cases are ``(preset, override, field named in the message)``; the field is the override's
path unless the refusal is about another field it contradicts.
"""

from __future__ import annotations

import contextlib
import io
from pathlib import Path

import pytest

from boresim.cli import main

REPO = Path(__file__).resolve().parents[2]
SCENES = REPO / "scenes"

CYL, CB, PRJ, RB = (
    "shao2018_cylinder",
    "shao2018_checkerboard",
    "trapezoid_projector_camera",
    "rifled_bore_scan",
)
SCAN = "trajectory.probe_scan"

CASES: list[tuple[str, str, str]] = [
    # camera: types, signs, magnitudes, ranges
    (CYL, "camera.fx_px=true", "camera.fx_px"),
    (CYL, "camera.fx_px=1e308", "camera.fx_px"),
    (CYL, "camera.fx_px=-5", "camera.fx_px"),
    (CYL, "camera.fx_px=0", "camera.fx_px"),
    (CYL, "camera.fx_px='abc'", "camera.fx_px"),
    (CYL, "camera.fx_px=nan", "camera.fx_px"),
    (CYL, "camera.fy_px=inf", "camera.fy_px"),
    (CYL, "camera.image_size=[20000, 15000]", "camera.image_size"),
    (CYL, "camera.image_size=[0, 10]", "camera.image_size.0"),
    (CYL, "camera.image_size=[10]", "camera.image_size.1"),
    (CYL, "camera.image_size=[1.5, 2]", "camera.image_size.0"),
    (CYL, "camera.image_size='big'", "camera.image_size"),
    (CYL, "camera.exposure_s=1e9", "camera.exposure_s"),
    (CYL, "camera.exposure_s=7200", "camera.exposure_s"),
    (CYL, "camera.exposure_s=0", "camera.exposure_s"),
    (CYL, "camera.skew_px=1e300", "camera.skew_px"),
    (CYL, "camera.skew_px=nan", "camera.skew_px"),
    (CYL, "camera.dist=[1e30, 0, 0, 0, 0]", "camera.dist"),
    (CYL, "camera.dist=[0, 0]", "camera.dist"),
    (CYL, "camera.dist=[nan, 0, 0, 0, 0]", "camera.dist"),
    (CYL, "camera.dist=[true, 0, 0, 0, 0]", "camera.dist"),
    (CYL, "camera.cx_px=-1", "camera.cx_px"),
    (CYL, "camera.cy_px=5000", "camera.cy_px"),
    (CYL, "camera.f_number=0.01", "camera.f_number"),
    (CYL, "camera.f_number=1e6", "camera.f_number"),
    (CYL, "camera.aperture_radius_mm=5", "camera.focus_distance_mm"),
    (CYL, "camera.sensor.bit_depth=32", "camera.sensor.bit_depth"),
    (CYL, "camera.sensor.quantum_efficiency=2", "camera.sensor.quantum_efficiency"),
    (CYL, "camera.sensor.gain_dn_per_e=1e12", "camera.sensor.gain_dn_per_e"),
    (CYL, "camera.sensor.full_well_e=1e30", "camera.sensor.full_well_e"),
    (CYL, "camera.sensor.pixel_pitch_um=1e9", "camera.sensor.pixel_pitch_um"),
    (CYL, "camera.sensor.pixel_pitch_um=0.001", "camera.sensor.pixel_pitch_um"),
    (CYL, "camera.sensor.read_noise_e=-1", "camera.sensor.read_noise_e"),
    (CYL, "camera.unknown=1", "camera.unknown"),
    (CYL, "camera=5", "camera"),
    # laser
    (CYL, "laser.power_mw=1e30", "laser.power_mw"),
    (CYL, "laser.power_mw=true", "laser.power_mw"),
    (CYL, "laser.power_mw=inf", "laser.power_mw"),
    (CYL, "laser.wavelength_nm=5", "laser.wavelength_nm"),
    (CYL, "laser.thickness_mm=1e9", "laser.thickness_mm"),
    (CYL, "laser.fan_angle_deg=180", "laser.fan_angle_deg"),
    (CYL, "laser.n_sheets=1000", "laser.n_sheets"),
    (CYL, "laser.n_sheets=3", "laser.sheet_spacing_mm"),
    # part
    (CYL, "part.length_mm=1e30", "part.length_mm"),
    (CYL, "part.bore_diameter_mm=1e9", "part.bore_diameter_mm"),
    (CYL, "part.bore_diameter_mm=-1", "part.bore_diameter_mm"),
    (CYL, "part.outer_diameter_mm=50", "part.outer_diameter_mm"),
    (CYL, "part.sections.0.n_steps=1000", "part.sections.0.n_steps"),
    (CYL, "part.sections.0.step_depth_errors_mm=[0, nan, 0, 0]", "step_depth_errors_mm"),
    (CYL, "part.sections.0.bogus=1", "part.sections.0.bogus"),
    (CYL, "part.kind='sphere'", "part"),
    (CYL, "part.sections.9.n_steps=2", "part.sections.9"),
    # probe
    (CYL, "probe.camera_mirror.angle_deg=1e9", "probe.camera_mirror.angle_deg"),
    (CYL, "probe.camera_mirror.angle_deg=90", "probe.camera_mirror.angle_deg"),
    (CYL, "probe.camera_mirror.tilt_error_deg=[1e9, 0]", "probe.camera_mirror.tilt_error_deg"),
    (CYL, "probe.camera_mirror.tilt_error_deg=[nan, 0]", "probe.camera_mirror.tilt_error_deg"),
    (CYL, "probe.camera_mirror.reflectance=2", "probe.camera_mirror.reflectance"),
    (CYL, "probe.laser_z_mm=1e30", "probe.laser_z_mm"),
    (CYL, "probe.camera_mirror.z_mm=200", "probe.laser_mirror.z_mm"),
    (CYL, "probe.laser_offset_error_mm=[0, -inf]", "probe.laser_offset_error_mm"),
    # render, mesh, trajectory, tolerances, top level
    (CYL, "render.spp=1000000000", "render.spp"),
    (CYL, "render.spp=0", "render.spp"),
    (CYL, "render.max_depth=1000000", "render.max_depth"),
    (CYL, "render.oversample=100", "render.oversample"),
    (CYL, "render.variant='cuda_bogus'", "render.variant"),
    (CYL, "render.sensor_noise=3", "render.sensor_noise"),
    (CYL, "mesh.tolerance_mm=1e-7", "mesh.tolerance_mm"),
    (CYL, "mesh.tolerance_mm=1e9", "mesh.tolerance_mm"),
    (CYL, "mesh.angular_tolerance_deg=1e-9", "mesh.angular_tolerance_deg"),
    (CYL, f"{SCAN}={{z_start_mm = 10, z_step_mm = 1, count = 10000000}}", f"{SCAN}.count"),
    (CYL, f"{SCAN}={{z_start_mm = 10, z_step_mm = 1, count = 5, rolls_deg = []}}", SCAN),
    (CYL, f"{SCAN}={{z_start_mm = 10, z_step_mm = 100, count = 5}}", SCAN),
    (CYL, "trajectory.probe_poses.0.z_mm=-5", "trajectory.probe_poses.0.z_mm"),
    (CYL, "trajectory.probe_poses.0.roll_deg=nan", "trajectory.probe_poses.0.roll_deg"),
    (CYL, "tolerances.mirror_tilt_deg=1e9", "tolerances.mirror_tilt_deg"),
    (CYL, "tolerances.station_z_mm=1e6", "tolerances.station_z_mm"),
    (CYL, "tolerances.board_scale_rel=5", "tolerances.board_scale_rel"),
    (CYL, "tolerances.mirror_tilt_deg=-0.1", "tolerances.mirror_tilt_deg"),
    (CYL, "seed=-1", "seed"),
    (CYL, "seed=true", "seed"),
    (CYL, "schema_version=99", "schema_version"),
    (CYL, "name=''", "name"),
    (CYL, "unknown_key=1", "unknown_key"),
    (CYL, "camera.fx_px", "camera.fx_px"),  # an override without "="
    # targets
    (CB, "target.squares=[1000, 1000]", "target.squares.0"),
    (CB, "target.square_mm=1e9", "target.square_mm"),
    (CB, "target.square_mm=0", "target.square_mm"),
    (CB, "trajectory.target_poses.0.translation_mm=[0, 0, 1e30]", "target_poses.0.translation_mm"),
    (CB, "trajectory.target_poses.0.rotation_deg=[1e30, 0, 0]", "target_poses.0.rotation_deg"),
    (CB, "lighting.power_w=1e30", "lighting.power_w"),
    # projector
    (PRJ, "projector.resolution=[100000, 100000]", "projector.resolution.0"),
    (PRJ, "projector.fx_px=true", "projector.fx_px"),
    (PRJ, "projector.patterns.0.n_steps=1000", "projector.patterns.0.n_steps"),
    (PRJ, "projector.patterns.0.period_px=0", "projector.patterns.0.period_px"),
    (PRJ, "projector.patterns.0.period_px=1e9", "projector.patterns.0.period_px"),
    (PRJ, "projector.patterns.0.n_bits=64", "projector.patterns.0.n_bits"),
    # rifled bore
    (RB, "part.n_grooves=100000", "part.n_grooves"),
    (RB, "part.twist_calibers=0", "part.twist_calibers"),
    (RB, "part.defects.0.depth_mm=1e9", "part.defects.0.depth_mm"),
    (RB, "part.wear.z_mm=[0]", "part.wear.z_mm"),
    (RB, "part.caliber_mm=1e9", "part.caliber_mm"),
]


def run(*argv: str) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        rc = main(list(argv))
    return rc, err.getvalue()


def listing(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in root.rglob("*") if p.is_file()}


def test_there_are_more_than_sixty_distinct_cases() -> None:
    assert len({(p, o) for p, o, _ in CASES}) == len(CASES) >= 60


@pytest.mark.parametrize(("preset", "override", "field"), CASES, ids=[c[1] for c in CASES])
def test_a_bad_scene_field_is_refused_naming_it_and_nothing_is_written(
    preset: str, override: str, field: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("BORESIM_MEMORY_GB", "8")  # the memory refusal the same everywhere
    out = tmp_path / "out"
    out.mkdir()
    (out / "earlier.txt").write_text("an earlier result")
    before = listing(out)
    rc, err = run("render", str(SCENES / f"{preset}.toml"), "--set", override, "-o", str(out))
    assert rc == 2, err
    assert field in err, err
    assert "Traceback" not in err
    assert listing(out) == before


BAD_FILES: dict[str, bytes] = {
    "binary.toml": bytes(range(256)) * 4,
    "latin1.toml": 'name = "caf\xe9"\n'.encode("latin-1"),
    "nested.toml": b"a = " + b"[" * 5000 + b"]" * 5000 + b"\n",
    "syntax.toml": b'name = "x\n[camera\n',
    "empty.toml": b"",
    "list.json": b"[1, 2, 3]",
    "syntax.json": b'{"name": ',
    "no_name.toml": b"[camera]\nfx_px = 1000.0\n",
    "table_as_value.toml": b'name = "x"\ncamera = "JAI"\n',
    "utf16.toml": 'name = "x"\n'.encode("utf-16"),
}


@pytest.mark.parametrize("name", sorted(BAD_FILES))
def test_a_bad_scene_file_is_refused_naming_the_file(name: str, tmp_path: Path) -> None:
    path = tmp_path / name
    path.write_bytes(BAD_FILES[name])
    out = tmp_path / "out"
    rc, err = run("render", str(path), "-o", str(out))
    assert rc == 2, err
    assert "Traceback" not in err
    assert name in err or "name" in err, err
    assert not out.exists()


def test_a_missing_scene_or_a_folder_is_refused(tmp_path: Path) -> None:
    for path in (tmp_path / "nope.toml", tmp_path):
        rc, err = run("scene", str(path))
        assert rc == 2 and str(path) in err, err
