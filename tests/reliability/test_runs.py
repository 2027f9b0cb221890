"""Runs that collide, get killed or point at someone else's file:

- two renders into one folder: the second is refused with the first one's pid, and the
  dataset is the first one's alone;
- a sweep killed with SIGKILL leaves no worker behind; SIGTERM ends it as Ctrl-C does;
- a result path that is a symlink is replaced, its target never written;
- a scene too large for the memory is refused before anything is built or written.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from boresim.cli import main

REPO = Path(__file__).resolve().parents[2]
SCENES = REPO / "scenes"
BORESIM = [sys.executable, "-m", "boresim.cli"]


def run(*argv: object) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        rc = main([str(a) for a in argv])
    return rc, err.getvalue()


def _wait_for(cond: object, timeout_s: float, what: str) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        if cond():  # type: ignore[operator]
            return
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}")


def _children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid and fields[0] != "Z":
            out.append(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_a_second_render_into_a_folder_being_written_is_refused(
    tmp_path: Path, variant: str
) -> None:
    out = tmp_path / "ds"
    first = subprocess.Popen(
        [
            *BORESIM,
            "render",
            SCENES / "shao2018_checkerboard.toml",
            "--set",
            "render.spp=4",
            "-o",
            out,
            "--no-check",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "BORESIM_VARIANT": variant},
    )
    try:
        lock = out / ".lock"
        _wait_for(
            lambda: lock.is_file() and lock.read_text().strip() == str(first.pid),
            120,
            "the first render to hold its folder",
        )
        assert first.poll() is None, "the first render finished before the second started"
        rc, err = run("render", SCENES / "shao2018_checkerboard.toml", "--set", "seed=2", "-o", out)
        assert rc == 2, err
        assert f"pid {first.pid}" in err, err
        _, first_err = first.communicate(timeout=600)
    finally:
        if first.poll() is None:
            first.kill()
    assert first.returncode == 0, first_err
    truth = json.loads((out / "truth" / "truth.json").read_text())
    assert truth["scene"]["seed"] == 1
    rc, err = run("check", out)
    assert rc == 0, err


SWEEP = """
name = "killed"
kind = "calib_points"
seed = 1
seeds = 4
algorithms = ["zhang", "opencv"]

[base]
preset = "shao2018"
trials = 400
"noise.sigma_px" = 0.1

[grid]
"views.n" = [6, 10, 15, 20]
"""


def _start_sweep(tmp_path: Path) -> tuple[subprocess.Popen[str], list[int]]:
    spec = tmp_path / "sweep.toml"
    spec.write_text(SWEEP)
    proc = subprocess.Popen(
        [*BORESIM, "sweep", spec, "-o", tmp_path / "out", "--workers", "2", "--no-plots"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    _wait_for(
        lambda: len(_children(proc.pid)) >= 2 or proc.poll() is not None, 120, "the sweep's workers"
    )
    time.sleep(2.0)  # the workers past their start-up
    assert proc.poll() is None, "the sweep finished before it could be killed"
    kids = _children(proc.pid)
    assert len(kids) >= 2
    return proc, kids


def test_a_killed_sweep_leaves_no_worker_behind(tmp_path: Path) -> None:
    proc, kids = _start_sweep(tmp_path)
    proc.kill()  # SIGKILL: the parent runs no clean-up at all
    proc.communicate(timeout=30)
    try:
        _wait_for(lambda: not any(_alive(k) for k in kids), 15, "the workers to end")
    finally:
        for k in kids:
            with contextlib.suppress(ProcessLookupError):
                os.kill(k, signal.SIGKILL)


def test_a_terminated_sweep_stops_its_workers_and_says_so(tmp_path: Path) -> None:
    proc, kids = _start_sweep(tmp_path)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted" in err
    _wait_for(lambda: not any(_alive(k) for k in kids), 15, "the workers to end")


def test_a_symlinked_result_is_replaced_and_its_target_untouched(
    tmp_path: Path, variant: str
) -> None:
    from boresim.render.pipeline import render_dataset
    from boresim.scene import load_scene, with_image_scale

    ds = tmp_path / "cb"
    render_dataset(
        with_image_scale(load_scene(SCENES / "shao2018_checkerboard.toml"), 0.25),
        ds,
        variant=variant,
    )
    target = tmp_path / "elsewhere.json"
    target.write_text("not yours")
    link = tmp_path / "out" / "camera.json"
    link.parent.mkdir()
    link.symlink_to(target)
    rc, err = run("calibrate", "camera", ds, "-o", link)
    assert rc == 0, err
    assert target.read_text() == "not yours"
    assert not link.is_symlink()
    assert json.loads(link.read_text())["kind"] == "camera_calibration"


def test_a_scene_too_large_for_the_memory_is_refused_before_any_work(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("BORESIM_MEMORY_GB", "2")
    out = tmp_path / "ds"
    rc, err = run(
        "render",
        SCENES / "shao2018_cylinder.toml",
        "--set",
        "camera.image_size=[8000, 6000]",
        "--set",
        "camera.cx_px=4000",
        "--set",
        "camera.cy_px=3000",
        "-o",
        out,
    )
    assert rc == 2, err
    assert "camera.image_size" in err and "render.oversample" in err and "GiB" in err
    assert not out.exists()


HOLD = """
import sys, time
from boresim.lock import lock_folder
lock_folder(sys.argv[1])
print("held", flush=True)
time.sleep(float(sys.argv[2]))
"""


def _hold(out: Path, seconds: float) -> subprocess.Popen[str]:
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLD, str(out), str(seconds)], stdout=subprocess.PIPE, text=True
    )
    assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
    return holder


def test_a_sweep_into_a_folder_held_by_another_run_is_refused(tmp_path: Path) -> None:
    out = tmp_path / "out"
    holder = _hold(out, 60)
    try:
        spec = tmp_path / "sweep.toml"
        spec.write_text(SWEEP.replace("trials = 400", "trials = 2"))
        rc, err = run("sweep", spec, "-o", out, "--workers", "0", "--no-plots")
        assert rc == 2 and f"pid {holder.pid}" in err, err
        assert sorted(p.name for p in out.iterdir()) == [".lock"]
    finally:
        holder.kill()
        holder.communicate()


def test_the_writes_of_measure_wait_for_the_run_holding_the_folder(tmp_path: Path) -> None:
    """``measure`` takes the folder's lock with ``wait``: a second run's files come after
    the first one's, never mixed with them."""
    from boresim.lock import folder_lock

    out = tmp_path / "out"
    holder = _hold(out, 2.0)
    t0 = time.monotonic()
    with folder_lock(out, wait=True):
        waited = time.monotonic() - t0
    holder.communicate()
    assert waited > 1.0


def test_a_projector_too_large_for_the_memory_is_refused_naming_its_resolution(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("BORESIM_MEMORY_GB", "4")
    rc, err = run(
        "render",
        SCENES / "trapezoid_projector_camera.toml",
        "--set",
        "projector.resolution=[8192, 6144]",
        "-o",
        tmp_path / "ds",
    )
    assert rc == 2 and "projector.resolution" in err and "GiB" in err, err
    assert not (tmp_path / "ds").exists()
