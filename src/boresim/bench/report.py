"""Plots and a one-page Markdown report of a finished sweep.

For every swept parameter (a grid axis with more than one value) one figure: the error of
each algorithm against the parameter, averaged over the replicate seeds, one panel per
reported quantity, with the Cramér–Rao bound dashed where the kind has one. Other swept
parameters give one line each (at most :data:`MAX_SERIES`, the rest are listed as left out).
"""

from __future__ import annotations

import json
import logging
import math
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from boresim.bench.spec import SweepSpec

log = logging.getLogger(__name__)

#: per kind: panels (metric column, bound column or None, panel title)
PANELS: dict[str, list[tuple[str, str | None, str]]] = {
    "calib_points": [
        ("fx_rmse", "fx_crlb", "fx RMSE (px)"),
        ("fy_rmse", "fy_crlb", "fy RMSE (px)"),
        ("cx_rmse", "cx_crlb", "cx RMSE (px)"),
        ("cy_rmse", "cy_crlb", "cy RMSE (px)"),
    ],
    "stripe_synthetic": [
        ("std_px", "crlb_px", "centre std (px)"),
        ("bias_px", None, "centre bias (px)"),
    ],
    "stripe_render": [
        ("std_px", "crlb_px", "centre std (px)"),
        ("bias_px", None, "centre bias (px)"),
    ],
}
MAX_SERIES = 4


def _mean(values: list[Any]) -> float:
    v = np.array([x for x in values if x is not None], dtype=np.float64)
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else math.nan


def aggregate(spec: SweepSpec, rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Mean over replicate seeds of every numeric column, per (point, algorithm)."""
    groups: dict[tuple[int, str], list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        groups[(int(r["point"]), str(r["algorithm"]))].append(r)
    points = {p.index: p for p in spec.points()}
    out = []
    order = {a: i for i, a in enumerate(spec.algorithms)}
    for (pi, algo), rs in sorted(
        groups.items(), key=lambda kv: (kv[0][0], order.get(kv[0][1], 99))
    ):
        agg: dict[str, Any] = {"point": pi, "algorithm": algo, "params": points[pi].params}
        agg["n_seeds"] = len(rs)
        agg["n_ok"] = sum(bool(r.get("ok")) for r in rs)
        for k in rs[0]:
            if k.startswith("param.") or k in ("point", "seed", "point_seed"):
                continue
            vals = [r.get(k) for r in rs]
            if all(isinstance(v, int | float) and not isinstance(v, bool) for v in vals):
                agg[k] = _mean(vals)
        out.append(agg)
    return out


def summary_table(spec: SweepSpec, rows: list[dict[str, Any]]) -> tuple[list[str], list[list[str]]]:
    """Header and string rows: the first panel's metric, its bound and their ratio per point
    and algorithm (mean over seeds)."""
    metric, bound, title = PANELS[spec.kind][0]
    keys = list(spec.grid)
    header = [*keys, "algorithm", "ok", title, "CRLB" if bound else "", "ratio" if bound else ""]
    out = []
    for a in aggregate(spec, rows):
        m = a.get(metric, math.nan)
        b = a.get(bound, math.nan) if bound else math.nan
        ratio = m / b if bound and b and math.isfinite(b) else math.nan
        out.append(
            [
                *(_fmt(a["params"][k]) for k in keys),
                a["algorithm"],
                f"{a['n_ok']}/{a['n_seeds']}",
                _fmt(m),
                _fmt(b) if bound else "",
                _fmt(ratio) if bound else "",
            ]
        )
    return header, out


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        if not math.isfinite(v):
            return "—"
        return f"{v:.4g}"
    return str(v)


def make_plots(spec: SweepSpec, rows: list[dict[str, Any]], out_dir: Path) -> list[Path]:
    """One PNG per swept parameter in ``out_dir`` (returns their paths)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    agg = aggregate(spec, rows)
    panels = PANELS[spec.kind]
    swept = spec.swept()
    paths = []
    for x in swept:
        others = [k for k in swept if k != x]
        series: dict[tuple[Any, ...], None] = {}
        for a in agg:
            series.setdefault(tuple(a["params"][k] for k in others))
        combos = list(series)[:MAX_SERIES]
        n = len(panels)
        ncol = 2 if n > 1 else 1
        nrow = math.ceil(n / ncol)
        fig, axes = plt.subplots(nrow, ncol, figsize=(5.2 * ncol, 3.6 * nrow), squeeze=False)
        xs_all = [float(v) for v in spec.grid[x] if isinstance(v, int | float)]
        logx = bool(xs_all) and min(xs_all) > 0 and max(xs_all) / min(xs_all) >= 10
        for ax, (metric, bound, title) in zip(axes.flat, panels, strict=False):
            for ci, combo in enumerate(combos):
                label_o = ", ".join(f"{k}={_fmt(v)}" for k, v in zip(others, combo, strict=True))
                sel = [a for a in agg if tuple(a["params"][k] for k in others) == combo]
                for algo_i, algo in enumerate(spec.algorithms):
                    pts = sorted(
                        (float(a["params"][x]), a.get(metric, math.nan))
                        for a in sel
                        if a["algorithm"] == algo
                    )
                    if not pts:
                        continue
                    xv, yv = zip(*pts, strict=True)
                    ax.plot(
                        xv,
                        yv,
                        marker="o",
                        color=f"C{algo_i}",
                        linestyle=("-", "--", ":", "-.")[ci % 4] if len(combos) > 1 else "-",
                        label=algo + (f" ({label_o})" if label_o else ""),
                    )
                if bound:
                    # the bound of the first algorithm (the same model for most kinds)
                    bpts = sorted(
                        (float(a["params"][x]), a.get(bound, math.nan))
                        for a in sel
                        if a["algorithm"] == spec.algorithms[0]
                    )
                    if bpts and any(math.isfinite(b) for _, b in bpts):
                        bx, by = zip(*bpts, strict=True)
                        ax.plot(
                            bx,
                            by,
                            color="k",
                            linestyle="--",
                            linewidth=1,
                            label="CRLB" + (f" ({label_o})" if label_o else ""),
                        )
            ax.set_title(title)
            ax.set_xlabel(x)
            if logx:
                ax.set_xscale("log")
            if metric != "bias_px" and logx:
                ax.set_yscale("log")
            ax.grid(True, alpha=0.3)
        for ax in list(axes.flat)[n:]:
            ax.set_visible(False)
        axes.flat[0].legend(fontsize=7)
        fig.suptitle(f"{spec.name}: error vs {x}", fontsize=10)
        fig.tight_layout()
        path = out_dir / f"{_safe(x)}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        if len(series) > MAX_SERIES:
            log.info("plot %s: %d series, %d shown", path.name, len(series), MAX_SERIES)
        paths.append(path)
    return paths


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in name)


def write_report(
    spec: SweepSpec, rows: list[dict[str, Any]], out_dir: str | Path, *, plots: bool = True
) -> Path:
    """Plots under ``out_dir/plots`` and ``out_dir/report.md`` (one page); returns the report."""
    out = Path(out_dir)
    pngs = make_plots(spec, rows, out / "plots") if plots and spec.swept() else []
    header, body = summary_table(spec, rows)
    header = [h for h in header if h]
    body = [r[: len(header)] for r in body]
    first = rows[0] if rows else {}
    versions = json.loads(first.get("versions") or "{}") if first else {}
    lines = [
        f"# Sweep `{spec.name}` ({spec.kind})",
        "",
        spec.description,
        "",
        f"- {len(spec.points())} points × {len(spec.seeds)} seeds × "
        f"{len(spec.algorithms)} algorithms = {len(rows)} rows (`results.parquet`)",
        f"- sweep hash `{spec.hash}`, sweep seed {spec.seed}",
        f"- boresim {first.get('boresim_version', '?')}, git `{first.get('git_sha') or '?'}`",
        "- " + ", ".join(f"{k} {v}" for k, v in versions.items() if k != "boresim"),
    ]
    variants = sorted({str(r.get("variant")) for r in rows if r.get("variant")})
    if variants:
        lines.append(f"- Mitsuba variant {', '.join(variants)}")
    failures = sorted({str(r["failure"]) for r in rows if r.get("failure")})
    lines += ["", "## Plots", ""]
    lines += [f"![{p.stem}](plots/{p.name})" for p in pngs] or ["(no swept parameter)"]
    lines += ["", "## Summary (mean over seeds)", ""]
    lines.append("| " + " | ".join(header) + " |")
    lines.append("|" + "---|" * len(header))
    lines += ["| " + " | ".join(r) + " |" for r in body]
    if failures:
        lines += ["", "## Failures", ""] + [f"- {f}" for f in failures[:20]]
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path
