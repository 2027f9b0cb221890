"""The wall: calibration and measurement cannot reach the truth reader.

The import graph of the package is read from the source (every ``import`` statement,
function-level ones included, so a lazy import cannot hide a dependency); from every
module of :mod:`boresim.calib` and from the dataset reader, :mod:`boresim.evaluate` (the
only code that opens ``truth/``) must be unreachable.
"""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = SRC / "boresim"


def _module_name(path: Path) -> str:
    rel = path.relative_to(SRC).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def import_graph() -> dict[str, set[str]]:
    """module → the boresim modules it imports (statically, anywhere in its source)."""
    modules = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        deps: set[str] = set()
        pkg = name if path.name == "__init__.py" else name.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text())):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                    base = ".".join([*up, base] if base else up)
                targets = [base] + [f"{base}.{a.name}" for a in node.names]
            for t in targets:
                # a module and every package above it (importing a.b.c runs a/__init__, a/b)
                parts = t.split(".")
                for i in range(1, len(parts) + 1):
                    m = ".".join(parts[:i])
                    if m in modules and m != name:
                        deps.add(m)
        graph[name] = deps
    return graph


def reachable(graph: dict[str, set[str]], start: str) -> dict[str, str]:
    """Every module reachable from ``start``, each with the module that imports it."""
    seen: dict[str, str] = {start: ""}
    todo = [start]
    while todo:
        m = todo.pop()
        for d in graph.get(m, ()):
            if d not in seen:
                seen[d] = m
                todo.append(d)
    return seen


def _path(seen: dict[str, str], end: str) -> list[str]:
    out = [end]
    while seen[out[-1]]:
        out.append(seen[out[-1]])
    return out[::-1]


def test_the_graph_sees_lazy_imports() -> None:
    g = import_graph()
    # evaluate.score imports evaluate.camera inside a function
    assert "boresim.evaluate.camera" in g["boresim.evaluate.score"]
    assert "boresim.evaluate.truth" in reachable(g, "boresim.commands.calibrate")


def test_calibration_cannot_reach_the_truth() -> None:
    g = import_graph()
    starts = [m for m in g if m == "boresim.calib" or m.startswith("boresim.calib.")]
    starts += ["boresim.dataset", "boresim.camera"]
    assert len(starts) > 20
    for s in starts:
        seen = reachable(g, s)
        bad = [m for m in seen if m == "boresim.evaluate" or m.startswith("boresim.evaluate.")]
        assert not bad, " → ".join(_path(seen, bad[0]))


def test_only_scoring_and_the_render_check_read_the_truth() -> None:
    g = import_graph()
    readers = {m for m, deps in g.items() if "boresim.evaluate.truth" in deps}
    allowed = ("boresim.evaluate", "boresim.check", "boresim.commands", "boresim.bench")
    assert readers and all(m.startswith(allowed) for m in readers), sorted(readers)
