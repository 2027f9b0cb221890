"""``boresim sweep`` and ``boresim bench`` end to end (the fast suite runs here, < 30 s)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from boresim.cli import main


def test_sweep_command_writes_table_plots_and_report(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    f = tmp_path / "s.toml"
    f.write_text(
        'name = "cli"\nkind = "stripe_synthetic"\nseed = 2\nseeds = 2\n'
        'algorithms = ["steger", "gauss3"]\n[base]\n"image.rows" = 48\n'
        '[grid]\n"stripe.snr" = [20, 100]\n"stripe.width_px" = [1.5, 2.5]\n'
    )
    assert main(["sweep", str(f), "-o", str(tmp_path / "o"), "--workers", "0"]) == 0
    out = capsys.readouterr().out
    assert "steger" in out and "results.parquet (16 rows)" in out
    assert (tmp_path / "o" / "report.md").exists()
    assert len(list((tmp_path / "o" / "plots").glob("*.png"))) == 2


def test_sweep_command_bad_input_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    f = tmp_path / "bad.toml"
    f.write_text('kind = "calib_points"\n[grid]\n"camera.nope" = [1]\n')
    assert main(["sweep", str(f), "-o", str(tmp_path / "o")]) == 2
    assert "camera.nope" in capsys.readouterr().err
    assert main(["sweep", str(tmp_path / "missing.toml"), "-o", str(tmp_path / "o")]) == 2


def test_bench_fast_suite_passes_and_flags_a_regression(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    repo = Path(__file__).resolve().parents[2]
    base = json.loads((repo / "benchmarks" / "baselines" / "baselines.json").read_text())
    out = tmp_path / "cmp.json"
    assert main(["bench", "--suite", "fast", "-o", str(out)]) == 0
    res = json.loads(out.read_text())
    assert {m["status"] for m in res["metrics"]} <= {"ok", "skipped", "improved"}
    # tighten one baseline below today's value: the run must fail with exit code 1
    name = "stripe.w2.snr100.centroid.std_over_crlb"
    base["metrics"][name]["value"] *= 0.5
    tampered = tmp_path / "b.json"
    tampered.write_text(json.dumps(base))
    assert main(["bench", "--baselines", str(tampered)]) == 1
    assert name in capsys.readouterr().err
