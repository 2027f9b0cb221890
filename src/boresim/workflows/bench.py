"""The ``bench`` chain: run the seeded regression suite, compare it with the baselines (and
store this run as the baselines when asked), measure the speed ratios of the full suite.

docs/benchmarks.md describes the suites, the metrics and their tolerances.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from boresim.bench.regression import Comparison, PerfFigure


@dataclass(frozen=True)
class BenchOptions:
    """Which suite (``fast`` or ``full``), which baselines file (None: the default one) and
    whether this run's values become the baselines."""

    suite: str = "fast"
    baselines: str | Path | None = None
    update_baselines: bool = False


@dataclass(frozen=True)
class BenchReport:
    """What :func:`run_bench` found: each metric against its baseline, the speed ratios
    (``full`` only) and the metrics of the cases that were skipped."""

    suite: str
    baselines: Path
    comparisons: list[Comparison]
    perf: list[PerfFigure] = field(default_factory=list)
    skipped_metrics: set[str] = field(default_factory=set)
    #: the number of metric values stored as baselines (None: the baselines were not updated)
    n_updated: int | None = None

    @property
    def regressed(self) -> list[str]:
        """The metrics past their tolerance."""
        return [c.name for c in self.comparisons if c.status == "REGRESSION"]

    @property
    def new(self) -> list[str]:
        """The metrics that have no baseline yet."""
        return [c.name for c in self.comparisons if c.status == "new"]


def run_bench(
    options: BenchOptions, on_case: Callable[[str, float], None] | None = None
) -> BenchReport:
    """Run the suite of ``options`` and compare it with the baselines; ``on_case(name,
    seconds)`` is told as each case finishes."""
    from boresim.bench import regression as R

    path = Path(options.baselines) if options.baselines else R.DEFAULT_BASELINES / "baselines.json"
    values, defs, skipped = R.run_suite(options.suite, on_case=on_case)
    skipped_metrics = {m.name for c in R.cases() if c.name in skipped for m in c.metrics}
    n_updated: int | None = None
    if options.update_baselines:
        R.update_baselines(path, values, defs, options.suite)
        n_updated = len(values)
    comps = R.compare(values, defs, R.load_baselines(path), skipped_metrics)
    perf = R.perf_figures() if options.suite == "full" else []
    return BenchReport(options.suite, path, comps, perf, skipped_metrics, n_updated)
