"""No import cycles among the project's modules: the layers stay one-way (docs/architecture.md).

Every module under ``placement/``, ``solvers/`` and ``studies/`` is parsed with :mod:`ast`
(nothing is imported), and every import of a project module is an edge: module-level ones and
those inside functions alike, since a function-level import that closes a loop only hides the
cycle until the function runs. A cycle is a strongly connected component of that graph with
more than one module.
"""

from __future__ import annotations

import ast
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("placement", "solvers", "studies")
MAPPED = ("solvers", "studies")  # source folders installed as placement.solvers, .studies


def module_name(path: Path, root: Path) -> str:
    """Dotted name of a source file (``pkg/__init__.py`` is ``pkg``)."""
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    if parts and parts[0] in MAPPED:  # installed under placement (pyproject's package-dir)
        parts.insert(0, "placement")
    return ".".join(parts)


def project_modules(root: Path, packages=PACKAGES) -> dict[str, Path]:
    """Every module of the given top-level packages, by dotted name."""
    out = {}
    for pkg in packages:
        for path in sorted((root / pkg).rglob("*.py")):
            out[module_name(path, root)] = path
    return out


def _resolve(node: ast.ImportFrom, name: str, is_package: bool) -> str:
    # the package a relative import counts from: the module's own for __init__, else its parent
    if node.level == 0:
        return node.module or ""
    base = name.split(".") if is_package else name.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def import_graph(root: Path, packages=PACKAGES) -> dict[str, set[str]]:
    """``module -> modules of the project it imports``, anywhere in its body."""
    modules = project_modules(root, packages)
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for name, path in modules.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        is_package = path.name == "__init__.py"
        for node in ast.walk(tree):
            targets = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                src = _resolve(node, name, is_package)
                for a in node.names:
                    # `from pkg import mod` imports the module pkg.mod; `from mod import f`, mod
                    sub = f"{src}.{a.name}"
                    targets.append(sub if sub in modules else src)
            for t in targets:
                # `import a.b.c` binds the deepest project module named
                while t and t not in modules:
                    t = t.rpartition(".")[0]
                if t and t != name:
                    graph[name].add(t)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[set[str]]:
    """Strongly connected components with more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    found = []
    counter = 0
    for start in sorted(graph):
        if start in index:
            continue
        work = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = counter
        counter += 1
        stack.append(start)
        on_stack.add(start)
        while work:
            v, it = work[-1]
            for w in it:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                    break
                if w in on_stack:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = set()
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        comp.add(w)
                        if w == v:
                            break
                    if len(comp) > 1:
                        found.append(comp)
    return found


def _describe(comp: set[str], graph: dict[str, set[str]]) -> str:
    edges = sorted(f"{a} -> {b}" for a in comp for b in graph[a] if b in comp)
    return "{" + ", ".join(sorted(comp)) + "}: " + "; ".join(edges)


# ---------------------------------------------------------------------- the project
def test_no_import_cycles_in_the_project():
    # no allowance: every edge counts, function-level imports included
    graph = import_graph(ROOT)
    found = cycles(graph)
    assert not found, "import cycles:\n" + "\n".join(_describe(c, graph) for c in found)


def reaches(graph: dict[str, set[str]], start: str) -> set[str]:
    """Every module ``start`` imports, directly or through others (``start`` excluded)."""
    seen: set[str] = set()
    todo = [start]
    while todo:
        for w in graph[todo.pop()]:
            if w not in seen:
                seen.add(w)
                todo.append(w)
    seen.discard(start)
    return seen


# The scenario modules, lowest first (docs/architecture.md): the rules read the types without
# importing them, the types call the rules, the DXF reader builds the types' obstacles, the
# file reader builds on all three, and placement.scenario, the public face, gathers them.
SCENARIO_FLOORS = (
    "placement.scenario_rules",
    "placement.scenario_types",
    "placement.dxf",
    "placement.scenario_io",
    "placement.scenario",
)


def test_the_scenario_modules_stand_one_above_another():
    # where the one loop of the project used to be: each module imports the ones below it
    # (so the test sees the real edges) and nothing it reaches, at any depth, is above it
    graph = import_graph(ROOT)
    for i, name in enumerate(SCENARIO_FLOORS):
        above = set(SCENARIO_FLOORS[i + 1 :])
        assert not reaches(graph, name) & above, (name, sorted(reaches(graph, name) & above))
    assert "placement.scenario_rules" in graph["placement.scenario_types"]
    assert "placement.scenario_types" in graph["placement.dxf"]
    assert {"placement.scenario_types", "placement.scenario_rules", "placement.dxf"} <= graph[
        "placement.scenario_io"
    ]
    assert "placement.scenario_io" in graph["placement.scenario"]


def test_reaches_follows_paths_not_just_edges():
    graph = {"a": {"b"}, "b": {"c"}, "c": set(), "d": {"a"}}
    assert reaches(graph, "a") == {"b", "c"}
    assert reaches(graph, "c") == set()
    assert reaches({"a": {"b"}, "b": {"a"}}, "a") == {"b"}


def test_the_graph_sees_the_project():
    # guards against a walker that silently finds no edges (and so no cycles)
    graph = import_graph(ROOT)
    assert "placement.hj.oum" in graph["placement.hj.randers"]
    assert "placement.hj.characteristics" in graph["placement.hj.oum"]
    assert "placement.hj.nearfront" in graph["placement.hj.characteristics"]
    assert "placement.studies.report" in graph["placement.studies.runner"]  # a function-level import
    assert "placement.hj.graph" in graph["placement.hj"]  # a lazy one inside a function
    assert "placement.studies.figures" not in graph["placement.studies.tables"]
    assert "placement.studies.runner" not in graph["placement.studies.figures"]


# ---------------------------------------------------------------------- the walker itself
def _write(root: Path, files: dict[str, str]) -> None:
    for rel, text in files.items():
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(textwrap.dedent(text), encoding="utf-8")


def test_walker_finds_a_cycle_hidden_in_a_function(tmp_path):
    _write(
        tmp_path,
        {
            "pkg/__init__.py": "",
            "pkg/a.py": "from .b import g\n",
            "pkg/b.py": """
                def g():
                    from pkg.a import f  # closes the loop only when g runs
                    return f
            """,
            "pkg/c.py": "import pkg.a\n",
        },
    )
    graph = import_graph(tmp_path, ("pkg",))
    assert graph == {"pkg": set(), "pkg.a": {"pkg.b"}, "pkg.b": {"pkg.a"}, "pkg.c": {"pkg.a"}}
    assert cycles(graph) == [{"pkg.a", "pkg.b"}]


def test_walker_resolves_relative_imports(tmp_path):
    _write(
        tmp_path,
        {
            "pkg/__init__.py": "from . import sub\nfrom .sub import leaf\n",
            "pkg/top.py": "x = 1\n",
            "pkg/sub/__init__.py": "from .leaf import y\n",
            "pkg/sub/leaf.py": "from ..top import x\nfrom .. import top\ny = x\n",
            "pkg/sub/other.py": "import pkg.top\nfrom . import leaf as lf\n",
        },
    )
    graph = import_graph(tmp_path, ("pkg",))
    assert graph["pkg"] == {"pkg.sub", "pkg.sub.leaf"}
    assert graph["pkg.sub"] == {"pkg.sub.leaf"}
    assert graph["pkg.sub.leaf"] == {"pkg.top"}
    assert graph["pkg.sub.other"] == {"pkg.top", "pkg.sub.leaf"}
    assert cycles(graph) == []


@pytest.mark.parametrize("n", [2, 3, 5])
def test_cycles_of_a_ring_and_a_tail(n):
    # a ring of n modules with a tail hanging off it: exactly the ring is a cycle
    ring = {f"m{i}": {f"m{(i + 1) % n}"} for i in range(n)}
    graph = {**ring, "tail": {"m0"}, "leaf": set()}
    graph["m0"] = graph["m0"] | {"leaf"}
    assert cycles(graph) == [{f"m{i}" for i in range(n)}]
