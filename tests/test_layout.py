"""The layout rules of docs/layout.md, checked on the source: module size, import cycles,
private names across modules, one failure base, thin commands, paper names, no reference
outside the repository."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SRC = REPO / "src"
PKG = SRC / "boresim"
MAX_LINES = 600
MAX_RUN_LINES = 40


def _modules() -> dict[str, Path]:
    out = {}
    for p in sorted(PKG.rglob("*.py")):
        name = ".".join(p.relative_to(SRC).with_suffix("").parts)
        out[name.removesuffix(".__init__")] = p
    return out


MODULES = _modules()


def _package(name: str, path: Path) -> str:
    return name if path.name == "__init__.py" else name.rsplit(".", 1)[0]


def _imports(name: str, path: Path) -> list[tuple[str, str, int]]:
    """(imported module, imported name or "", line) of every boresim import in a module,
    module level or inside functions."""
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = _package(name, path).split(".")[
                    : len(_package(name, path).split(".")) - node.level + 1
                ]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "boresim":
                continue
            for a in node.names:
                full = f"{target}.{a.name}"
                if full in MODULES:
                    out.append((full, "", node.lineno))
                else:
                    out.append((target, a.name, node.lineno))
        elif isinstance(node, ast.Import):
            out += [(a.name, "", node.lineno) for a in node.names if a.name.startswith("boresim")]
    return out


def test_no_module_is_over_the_limit() -> None:
    long = {n: len(p.read_text().splitlines()) for n, p in MODULES.items()}
    assert {n: k for n, k in long.items() if k > MAX_LINES} == {}


def test_no_import_cycle() -> None:
    edges = {
        n: {t for t, _, _ in _imports(n, p) if t in MODULES and t != n} for n, p in MODULES.items()
    }
    # Tarjan's strongly connected components
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    cycles: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in edges[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in MODULES:
        if v not in index:
            visit(v)
    assert cycles == []


def test_no_private_name_crosses_a_module() -> None:
    found = []
    for name, path in MODULES.items():
        for target, imported, line in _imports(name, path):
            if imported.startswith("_") and not imported.startswith("__") and target != name:
                found.append(f"{path.relative_to(REPO)}:{line} imports {target}.{imported}")
        aliases = {}
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("boresim"):
                for a in node.names:
                    if f"{node.module}.{a.name}" in MODULES:
                        aliases[a.asname or a.name] = f"{node.module}.{a.name}"
            elif isinstance(node, ast.Import):
                for a in node.names:
                    if a.name.startswith("boresim") and a.asname:
                        aliases[a.asname] = a.name
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.Attribute)
                and node.attr.startswith("_")
                and not node.attr.startswith("__")
                and isinstance(node.value, ast.Name)
                and node.value.id in aliases
            ):
                found.append(
                    f"{path.relative_to(REPO)}:{node.lineno} reads {node.value.id}.{node.attr}"
                )
    assert found == []


def test_every_falsy_failure_derives_from_the_one_base() -> None:
    import importlib

    from boresim.calib.failure import Failure

    own_bool = []
    for path in MODULES.values():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ClassDef) and node.name != "Failure":
                own_bool += [
                    f"{path.relative_to(REPO)}:{node.name}"
                    for item in node.body
                    if isinstance(item, ast.FunctionDef)
                    and item.name == "__bool__"
                    and "return False" in ast.unparse(item)
                ]
    assert own_bool == [], "a falsy class of its own instead of calib.failure.Failure"
    failures = set()
    for name in MODULES:
        if name.startswith(("boresim.calib", "boresim.workflows")):
            for obj in vars(importlib.import_module(name)).values():
                if isinstance(obj, type) and obj.__name__.endswith("Failure"):
                    failures.add(obj)
    assert len(failures) >= 8
    assert [f.__name__ for f in failures if not issubclass(f, Failure)] == []


def test_commands_are_thin() -> None:
    long = {}
    for path in sorted((PKG / "commands").glob("*.py")):
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.FunctionDef) and node.name == "run":
                n = node.end_lineno - node.lineno + 1  # type: ignore[operator]
                if n > MAX_RUN_LINES:
                    long[path.name] = n
    assert long == {}


def _text_files() -> list[Path]:
    roots = [
        PKG,
        REPO / "tests",
        REPO / "benchmarks",
        REPO / "docs",
        REPO / "scenes",
        REPO / "sweeps",
    ]
    files = [p for r in roots for p in r.rglob("*") if p.suffix in (".py", ".md", ".toml")]
    return [*files, REPO / "README.md", REPO / "Makefile"]


@pytest.mark.parametrize(
    ("pattern", "why"),
    [
        (r"(?i)\bseed[ _-]?[12]\b|seed[12]_", "papers are named by author-year or topic"),
        (r"\.\./shared|DESIGN\.md|STYLE\.md", "the repository stands alone"),
        (r"(?i)\bissue[s]? ?#?\d+\b", "no issue numbers"),
    ],
)
def test_no_forbidden_reference(pattern: str, why: str) -> None:
    rx = re.compile(pattern)
    me = Path(__file__).resolve()
    hits = [
        f"{p.relative_to(REPO)}:{i}"
        for p in _text_files()
        if p.resolve() != me
        for i, line in enumerate(p.read_text().splitlines(), 1)
        if rx.search(line)
    ]
    assert hits == [], why
