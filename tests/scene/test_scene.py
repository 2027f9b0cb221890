"""The scene model: presets, lossless round-trips, overrides and errors that name the field."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from boresim.scene import (
    CalibrationCylinder,
    GrooveArray,
    Laser,
    RifledBore,
    Scene,
    SceneError,
    SteppedGroove,
    apply_overrides,
    dumps_json,
    dumps_toml,
    load_scene,
    loads_toml,
    scene_from_dict,
    scene_hash,
    scene_to_dict,
)

REPO = Path(__file__).resolve().parents[2]
SCENES = REPO / "scenes"

PRESETS = sorted(SCENES.glob("*.toml"))


def test_there_are_the_four_presets() -> None:
    names = {p.stem for p in PRESETS}
    assert {
        "shao2018_cylinder",
        "shao2018_checkerboard",
        "rifled_bore_scan",
        "trapezoid_projector_camera",
    } <= names


@pytest.mark.parametrize("path", PRESETS, ids=lambda p: p.stem)
def test_preset_loads_and_round_trips(path: Path, tmp_path: Path) -> None:
    scene = load_scene(path)
    assert loads_toml(dumps_toml(scene)) == scene
    assert scene_from_dict(json.loads(dumps_json(scene))) == scene
    out = tmp_path / "s.json"
    out.write_text(dumps_json(scene))
    assert load_scene(out) == scene
    assert scene_hash(load_scene(out)) == scene_hash(scene)


def test_shao2018_presets_match_the_papers() -> None:
    cb = load_scene(SCENES / "shao2018_checkerboard.toml")
    assert cb.camera.image_size == (1392, 1040)
    assert (cb.camera.fx_px, cb.camera.fy_px) == (1970.478, 1973.910)  # Shao 2018 Table 1
    assert len(cb.trajectory.target_poses) == 15  # Shao 2018 §4: 15 positions
    s2 = load_scene(SCENES / "trapezoid_projector_camera.toml")
    assert s2.camera.dist == (-0.44429, 0.48021, 0.00267, 0.00165, 0.0)  # trapezoid paper kc
    assert (s2.camera.fx_px, s2.camera.cy_px) == (1953.98628, 143.97243)  # trapezoid paper Eq. 4
    cyl = load_scene(SCENES / "shao2018_cylinder.toml")
    assert cyl.probe is not None and cyl.laser is not None
    assert (cyl.probe.camera_mirror.angle_deg, cyl.probe.laser_mirror.angle_deg) == (45.0, 22.5)
    assert cyl.laser.power_mw == 250.0
    assert isinstance(cyl.part, CalibrationCylinder)
    steps = [s.n_steps for s in cyl.part.sections if isinstance(s, SteppedGroove)]
    depths = [s.depth_mm for s in cyl.part.sections if isinstance(s, GrooveArray)]
    assert steps == [4, 5] and depths == [1.0, 2.0]


# ---------------------------------------------------------------- property round-trips

finite = st.floats(min_value=-1e3, max_value=1e3, allow_nan=False, allow_infinity=False)
positive = st.floats(min_value=1e-3, max_value=1e3, allow_nan=False, allow_infinity=False)


@st.composite
def scenes(draw: st.DrawFn) -> Scene:
    bore = draw(st.floats(min_value=20, max_value=200))
    wall = draw(st.floats(min_value=6, max_value=40))
    n_steps = draw(st.integers(1, 5))
    part = CalibrationCylinder(
        bore_diameter_mm=bore,
        outer_diameter_mm=bore + 2 * wall,
        length_mm=200.0,
        sections=[
            SteppedGroove(
                start_mm=10.0,
                length_mm=40.0,
                n_steps=n_steps,
                step_width_mm=draw(st.floats(1.0, 3.0)),
                azimuth_deg=draw(finite),
            ),
            GrooveArray(
                start_mm=60.0,
                length_mm=60.0,
                count=draw(st.integers(1, 5)),
                depth_mm=draw(st.floats(0.1, 5.0)),
                pitch_mm=10.0,
            ),
        ],
    )
    return Scene(
        name=draw(st.text(min_size=1, max_size=20)),
        description=draw(st.text(max_size=40)),
        seed=draw(st.integers(0, 2**32)),
        part=part,
        laser=draw(st.none() | st.builds(Laser, power_mw=positive)),
    )


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenes())
def test_round_trip_is_lossless(scene: Scene) -> None:
    assert loads_toml(dumps_toml(scene)) == scene
    assert scene_from_dict(json.loads(dumps_json(scene))) == scene
    assert scene_hash(loads_toml(dumps_toml(scene))) == scene_hash(scene)


@settings(max_examples=30, deadline=None)
@given(st.floats(min_value=1.0, max_value=5000.0, allow_nan=False))
def test_override_sets_the_field(fx: float) -> None:
    base = scene_to_dict(load_scene(SCENES / "shao2018_checkerboard.toml"))
    d = apply_overrides(base, [f"camera.fx_px={fx!r}"])
    assert scene_from_dict(d).camera.fx_px == fx
    assert base["camera"]["fx_px"] == 1970.478  # the input is not modified


def test_overrides_reach_lists_and_create_tables() -> None:
    s = load_scene(
        SCENES / "shao2018_cylinder.toml",
        [
            "part.sections.2.depth_mm=1.5",
            "laser.power_mw=100",
            "camera.name=Basler",
            "camera.dist=[0.1, 0, 0, 0, 0]",
        ],
    )
    assert isinstance(s.part, CalibrationCylinder)
    assert s.part.sections[2].depth_mm == 1.5  # type: ignore[union-attr]
    assert s.laser is not None and s.laser.power_mw == 100
    assert s.camera.name == "Basler" and s.camera.dist[0] == 0.1
    # A value that parses as a TOML number or boolean is still text for a text field.
    s = load_scene(SCENES / "shao2018_cylinder.toml", ["camera.name=2024", "description=true"])
    assert (s.camera.name, s.description) == ("2024", "true")
    s = load_scene(SCENES / "shao2018_checkerboard.toml", ["laser.power_mw=5"])
    assert s.laser is not None and s.laser.wavelength_nm == Laser().wavelength_nm


# ---------------------------------------------------------------- bad input

BASE = """
name = "bad"
[part]
kind = "calibration_cylinder"
"""

# (description, TOML or overrides on the cylinder preset, path the error must name)
BAD = [
    ("unknown key", BASE + "colour = 'red'\n", "part.colour"),
    ("unknown top-level key", 'name = "x"\nfoo = 1\n', "foo"),
    ("negative length", BASE + "length_mm = -5\n", "part.length_mm"),
    ("groove deeper than wall", ["part.sections.3.depth_mm=20"], "part.sections.3.depth_mm"),
    ("step count of 0", ["part.sections.0.n_steps=0"], "part.sections.0.n_steps"),
    ("mirror angle 90°", ["probe.camera_mirror.angle_deg=90"], "probe.camera_mirror.angle_deg"),
    (
        "mirror angle negative",
        ["probe.laser_mirror.angle_deg=-22.5"],
        "probe.laser_mirror.angle_deg",
    ),
    ("outer diameter below bore", ["part.outer_diameter_mm=90"], "part.outer_diameter_mm"),
    ("section past the end", ["part.sections.3.start_mm=290"], "part.sections.3.length_mm"),
    ("overlapping sections", ["part.sections.1.start_mm=60"], "part.sections.1.start_mm"),
    ("principal point outside", ["camera.cx_px=2000"], "camera.cx_px"),
    (
        "quantum efficiency > 1",
        ["camera.sensor.quantum_efficiency=1.5"],
        "camera.sensor.quantum_efficiency",
    ),
    ("bit depth 20", ["camera.sensor.bit_depth=20"], "camera.sensor.bit_depth"),
    ("wrong type", ["camera.fx_px='wide'"], "camera.fx_px"),
    ("distortion of 4 terms", ["camera.dist=[0, 0, 0, 0]"], "camera.dist"),
    ("projector distortion", ["projector.dist=[0]"], "projector.dist"),
    ("mirror order", ["probe.laser_mirror.z_mm=10"], "probe.laser_mirror.z_mm"),
    (
        "probe outside the part",
        ["trajectory.probe_poses.3.z_mm=500"],
        "trajectory.probe_poses.3.z_mm",
    ),
    ("laser grating without spacing", ["laser.n_sheets=3"], "laser.sheet_spacing_mm"),
    ("schema version", ["schema_version=7"], "schema_version"),
    ("unknown part kind", ["part.kind='sphere'"], "part"),
    ("missing name", "seed = 1\n", "name"),
    ("negative seed", ["seed=-1"], "seed"),
]


@pytest.mark.parametrize(("what", "spec", "path"), BAD, ids=[b[0] for b in BAD])
def test_bad_input_names_the_field(what: str, spec: str | list[str], path: str) -> None:
    with pytest.raises(SceneError) as info:
        if isinstance(spec, str):
            loads_toml(spec)
        else:
            load_scene(SCENES / "shao2018_cylinder.toml", spec)
    paths = [p for p, _, _ in info.value.problems]
    assert path in paths, (what, str(info.value))
    assert all(reason for _, _, reason in info.value.problems)


def test_rifled_bore_checks() -> None:
    with pytest.raises(SceneError, match="land_width_mm"):
        scene_from_dict({"name": "b", "part": {"kind": "rifled_bore", "land_width_mm": 9.0}})
    with pytest.raises(SceneError, match="groove_width_mm"):
        scene_from_dict({"name": "b", "part": {"kind": "rifled_bore", "groove_width_mm": 6.0}})
    with pytest.raises(SceneError, match="exactly one"):
        scene_from_dict(
            {
                "name": "b",
                "part": {"kind": "rifled_bore", "twist_angle_deg": 6.0, "twist_calibers": 25.0},
            }
        )
    # The helix angle alone is enough (twist_calibers' default steps aside), in TOML too,
    # and such a scene round-trips.
    s = loads_toml('name = "b"\n[part]\nkind = "rifled_bore"\ntwist_angle_deg = 6.0\n')
    assert isinstance(s.part, RifledBore) and s.part.twist_calibers is None
    assert loads_toml(dumps_toml(s)) == s
    b = RifledBore(twist_calibers=None, twist_angle_deg=6.0)
    assert b.helix_angle_rad == pytest.approx(0.10471975511965977)
    b = RifledBore(twist_calibers=25.0)
    assert b.twist_length_mm == pytest.approx(25.0 * 30.0, rel=1e-12)
    with pytest.raises(SceneError, match=r"defects\.0\.z_mm"):
        scene_from_dict(
            {
                "name": "b",
                "part": {
                    "kind": "rifled_bore",
                    "defects": [
                        {
                            "kind": "pit",
                            "id": "p",
                            "z_mm": 500,
                            "azimuth_deg": 0,
                            "diameter_mm": 1,
                            "depth_mm": 0.1,
                        }
                    ],
                },
            }
        )


def test_errors_from_files() -> None:
    with pytest.raises(SceneError, match="not valid TOML"):
        loads_toml("name = ")
    with pytest.raises(SceneError, match="No such file"):
        load_scene("/nonexistent/scene.toml")
    with pytest.raises(SceneError, match=r"path\.to\.field=value"):
        load_scene(SCENES / "shao2018_cylinder.toml", ["camera.fx_px"])
    with pytest.raises(SceneError, match="no item 9"):
        load_scene(SCENES / "shao2018_cylinder.toml", ["part.sections.9.depth_mm=1"])


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "boresim.cli", *args],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=60,
    )


def test_cli_bad_scene_exits_2_with_the_field_and_no_traceback() -> None:
    r = _cli("scene", "scenes/shao2018_cylinder.toml", "--set", "part.sections.0.n_steps=0")
    assert r.returncode == 2
    assert "part.sections.0.n_steps = 0" in r.stderr
    assert "Traceback" not in r.stderr


def test_cli_scene_prints_resolved_overridden_scene() -> None:
    r = _cli("scene", "scenes/shao2018_checkerboard.toml", "--json", "--set", "camera.fx_px=1960")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["camera"]["fx_px"] == 1960


def test_help_does_not_import_heavy_packages() -> None:
    code = (
        "import sys; from boresim.cli import _parser; _parser().format_help(); "
        "bad = [m for m in ('mitsuba', 'drjit', 'cadquery', 'OCP', 'cv2', 'trimesh') "
        "if m in sys.modules]; print(','.join(bad))"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == ""


def test_probe_scan_outside_the_part_names_the_scan() -> None:
    with pytest.raises(SceneError) as info:
        load_scene(SCENES / "rifled_bore_scan.toml", ["trajectory.probe_scan.z_step_mm=100"])
    assert [p for p, _, _ in info.value.problems] == ["trajectory.probe_scan"]


def test_with_image_scale_keeps_rays_on_scaled_pixels() -> None:
    import numpy as np

    from boresim.scene import with_image_scale

    scene = load_scene(SCENES / "trapezoid_projector_camera.toml")
    small = with_image_scale(scene, 0.25)
    assert small.camera.image_size == (324, 242)
    p = np.array([[10.0, -20.0, 400.0], [-60.0, 45.0, 380.0]])
    q_full = scene.camera.model().project(p)
    q_small = small.camera.model().project(p)
    np.testing.assert_allclose(q_small, (q_full + 0.5) * 0.25 - 0.5, atol=1e-9)
    with pytest.raises(SceneError, match="positive"):
        with_image_scale(scene, 0.0)


NON_FINITE = [
    "camera.skew_px=nan",
    "camera.dist=[nan, 0, 0, 0, 0]",
    "camera.fx_px=inf",
    "camera.exposure_s=inf",
    "laser.power_mw=inf",
    "probe.camera_mirror.tilt_error_deg=[nan, 0]",
    "probe.laser_offset_error_mm=[0, -inf]",
    "trajectory.probe_poses.0.roll_deg=nan",
    "trajectory.probe_poses.0.offset_mm=[nan, 0]",
    "part.sections.0.step_depth_errors_mm=[0, nan, 0, 0]",
    "tolerances.mirror_tilt_deg=nan",
]


@pytest.mark.parametrize("override", NON_FINITE)
def test_non_finite_values_are_refused_naming_the_field(override: str) -> None:
    field = override.partition("=")[0]
    with pytest.raises(SceneError, match="finite number") as err:
        load_scene(SCENES / "shao2018_cylinder.toml", [override])
    assert field in str(err.value)


def test_a_binary_or_deeply_nested_scene_file_is_a_scene_error(tmp_path: Path) -> None:
    p = tmp_path / "bad.toml"
    p.write_bytes(b"\xff\xfe\x00not text")
    with pytest.raises(SceneError, match="not UTF-8"):
        load_scene(p)
    with pytest.raises(SceneError, match="nested too deeply"):
        loads_toml("a = " + "[" * 5000 + "]" * 5000)
