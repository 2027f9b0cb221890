"""The main job: ``boresim demo --fast`` runs the whole chain on the realistic Shao 2018 rig and
reports every section with figures, none failed."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from boresim.bench.demo import run_demo


def test_fast_demo_runs_the_chain_and_scores_it(
    tmp_path: Path, variant: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("BORESIM_CACHE_DIR", str(tmp_path / "cache"))  # a fresh CAD build
    sections = run_demo(tmp_path / "demo", fast=True)
    titles = [s.title for s in sections]
    assert len(sections) == 7, titles
    for s in sections:
        flat = " ".join(" ".join(r) for r in s.rows)
        assert s.rows and "failed" not in flat, (s.title, flat[:200])
    check = next(s for s in sections if "boresim check" in s.title)
    assert all(r[-1] == "ok" for r in check.rows), check.rows
    # the chain's files, as a user would have them
    out = tmp_path / "demo"
    for name in ("camera.json", "laser.json", "measure/measure.json", "laser.score.json"):
        assert (out / name).is_file(), name
    score = json.loads((out / "measure" / "measure.score.json").read_text())
    # the relative method on the realistic rig: within the machining tolerance (±5 µm)
    assert score["summary"]["relative_grooves"]["rms_um"] < 5.0, score["summary"]
    table2 = next(s for s in sections if "Table 2" in s.title)
    assert len(table2.rows) == 6  # AB … CD, each with the calibrated- and true-camera error
    assert "chain.log" in {p.name for p in out.iterdir()}
