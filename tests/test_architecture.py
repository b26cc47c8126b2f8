"""The engine's import graph: the study layer reads in one direction, packages form no cycle.

Every ``import`` counts, at module level or inside a function (a lazy import is still a
dependency); only imports under ``if TYPE_CHECKING:`` do not. See docs/architecture.md.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
ENGINE = ROOT / "engine"


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _is_type_checking(node: ast.If) -> bool:
    t = node.test
    return (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or (
        isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING"
    )


def _imports(tree: ast.AST, module: str, is_package: bool) -> set[str]:
    """Every module name ``tree`` imports (absolute; relative imports resolved)."""
    found: set[str] = set()

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and _is_type_checking(node):
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".")
                base = base[: len(base) - node.level + (1 if is_package else 0)]
                prefix = ".".join(base + ([node.module] if node.module else []))
            else:
                prefix = node.module or ""
            found.add(prefix)
            found.update(f"{prefix}.{alias.name}" for alias in node.names)
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    return found


def import_graph(root: Path = ENGINE) -> dict[str, set[str]]:
    """``{module: modules of the engine it imports}`` (names not of a module: their package)."""
    files = {_module_name(p): p for p in root.rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for name, path in files.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        targets = set()
        for imp in _imports(tree, name, path.name == "__init__.py"):
            while imp and imp not in files:
                imp = imp.rpartition(".")[0]
            if imp and imp != name:
                targets.add(imp)
        graph[name] = targets
    return graph


def cycles(graph: dict[str, set[str]]) -> list[set[str]]:
    """Strongly connected components with more than one node (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[set[str]] = []

    def strong(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(comp)

    for v in sorted(graph):
        if v not in index:
            strong(v)
    return out


def _package(module: str) -> str:
    """``engine.study.spec`` -> ``engine.study``; a top-level module is its own unit."""
    parts = module.split(".")
    return ".".join(parts[:2])


def test_the_cycle_finder_finds_a_cycle_and_a_lazy_import():
    tree = ast.parse(
        "import a\nfrom typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import hidden\n"
        "def f():\n    from b.c import d\n"
    )
    assert _imports(tree, "x", False) == {"a", "typing", "typing.TYPE_CHECKING", "b.c", "b.c.d"}
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [{"a", "b", "c"}]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_the_study_layer_and_the_report_import_nothing_that_imports_them_back():
    graph = import_graph()
    assert "engine.study.pipeline" in graph and "engine.report" in graph
    ours = {m for m in graph if m.startswith("engine.study")} | {"engine.report"}
    bad = [sorted(c) for c in cycles(graph) if c & ours]
    assert bad == [], f"import cycles through the study layer: {bad}"
    assert not any("engine.report" in graph[m] for m in graph if m.startswith("engine.study"))


def test_no_cycle_across_packages():
    graph = import_graph()
    packages: dict[str, set[str]] = {}
    for m, targets in graph.items():
        packages.setdefault(_package(m), set()).update(
            _package(t) for t in targets if _package(t) != _package(m)
        )
    assert cycles(packages) == [], "packages importing each other"


@pytest.mark.parametrize("module", ["engine.study.analysis", "engine.study.planning"])
def test_pure_layers_do_not_reach_execution_or_the_pipeline(module):
    graph = import_graph()
    for later in ("engine.study.execution", "engine.study.pipeline", "engine.study.search"):
        assert later not in graph[module]


#: the rows of docs/architecture.md, top (the edges) to bottom (the base)
LAYERS = [
    {"engine.cli", "engine.__main__"},
    {"engine.report", "engine.report_robust"},
    {"engine.study"},
    {"engine.compare", "engine.nlp", "engine.calibrate"},
    {"engine.figures"},
    {"engine.rsm", "engine.doe", "engine.sensitivity"},
    {"engine.characteristic", "engine.measured"},
    {"engine.simulate"},
    {"engine.solver"},
    {"engine.modes"},
    {"engine.physics", "engine.signal", "engine.excitation", "engine.valve_curve"},
    {
        "engine.params",
        "engine.errors",
        "engine.io",
        "engine.fingerprint",
        "engine.factors",
        "engine.formats",
        "engine.xlsx",
        "engine",
    },
]


def test_every_import_goes_down_the_documented_layers():
    row = {unit: i for i, units in enumerate(LAYERS) for unit in units}
    graph = import_graph()
    units = {_package(m) for m in graph}
    assert units <= set(row), f"packages missing from docs/architecture.md: {units - set(row)}"
    upward = sorted(
        (m, t)
        for m, targets in graph.items()
        for t in targets
        if row[_package(t)] < row[_package(m)]
    )
    assert upward == [], f"imports up the layers: {upward}"


def test_a_runs_compensation_is_applied_in_one_place():
    """Only RunRecord.effective_params puts a run's re-tuned value into its parameters."""
    import re

    pattern = re.compile(
        r"""\[["']parameter["']\](\]\s*=|\s*:)|compensate\.parameter\s*:|\.get\(["']values["']\)"""
    )
    hits = sorted(
        str(p.relative_to(ROOT))
        for folder in ("engine", "app")
        for p in (ROOT / folder).rglob("*.py")
        if pattern.search(p.read_text(encoding="utf-8"))
    )
    assert hits == ["engine/study/records.py"]
