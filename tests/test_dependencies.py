"""Every third-party import in the project comes from a package that pyproject.toml declares.

A package installed by hand on the developer's machine makes the suite pass there and fail on a
fresh one; this test walks the declared requirements (and the extras they ask for)
transitively through the installed metadata, and fails naming each import no declared
distribution provides.
"""

from __future__ import annotations

import ast
import re
import sys
import tomllib
from importlib import metadata
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CHECKED = ("placement", "solvers", "studies", "tests", "benchmarks")

# Import names that differ from their distribution's name and are not listed in the
# distribution's top_level metadata on every platform.
ALIASES = {"PIL": "pillow", "skfmm": "scikit-fmm", "distributed": "distributed"}


def _norm(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _parse(spec: str) -> tuple[str, tuple[str, ...]]:
    m = re.match(r"\s*([A-Za-z0-9_.\-]+)\s*(?:\[([^\]]*)\])?", spec)
    assert m, spec
    extras = tuple(e.strip() for e in (m.group(2) or "").split(",") if e.strip())
    return _norm(m.group(1)), extras


def _marker_extras(marker: str) -> set[str]:
    return {_norm(e) for e in re.findall(r"extra\s*==\s*['\"]([^'\"]+)['\"]", marker)}


def declared_closure() -> set[str]:
    """Distribution names reachable from the project's requirements and all its extras."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    specs = list(project.get("dependencies", []))
    for group in project.get("optional-dependencies", {}).values():
        specs.extend(group)
    seen: set[tuple[str, tuple[str, ...]]] = set()
    todo = [_parse(s) for s in specs]
    while todo:
        name, extras = todo.pop()
        if (name, extras) in seen:
            continue
        seen.add((name, extras))
        try:
            requires = metadata.requires(name) or []
        except metadata.PackageNotFoundError:
            continue
        for req in requires:
            body, _, marker = req.partition(";")
            wanted = _marker_extras(marker)
            if wanted and not wanted & {_norm(e) for e in extras}:
                continue
            todo.append(_parse(body))
    return {name for name, _ in seen} - {"placement"}


def third_party_imports() -> dict[str, set[str]]:
    """Top-level module names imported anywhere in the checked folders -> files."""
    # The project's own modules: top-level folders, and any file imported by its bare name
    # from its own folder (pytest puts a test file's folder on sys.path).
    local = {p.name for p in ROOT.iterdir() if p.is_dir()}
    local |= {p.stem for folder in CHECKED for p in (ROOT / folder).rglob("*.py")}
    found: dict[str, set[str]] = {}
    for folder in CHECKED:
        for path in (ROOT / folder).rglob("*.py"):
            tree = ast.parse(path.read_text(encoding="utf-8"))
            for node in ast.walk(tree):
                if isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    names = [node.module]
                else:
                    continue
                for name in names:
                    top = name.split(".")[0]
                    if top in sys.stdlib_module_names or top in local or top == "__future__":
                        continue
                    found.setdefault(top, set()).add(str(path.relative_to(ROOT)))
    return found


def test_declared_closure_sees_the_core_requirements():
    names = declared_closure()
    # Direct requirements and a transitive one (pandas -> python-dateutil) must all appear:
    # an empty or shallow closure would make the main test pass vacuously.
    for dist in ("numpy", "scipy", "pandas", "numba", "hypothesis", "python-dateutil"):
        assert dist in names, dist


def test_every_third_party_import_is_declared():
    declared = declared_closure()
    providers = metadata.packages_distributions()
    missing = {}
    for top, files in third_party_imports().items():
        dists = {_norm(d) for d in providers.get(top, [])}
        if not dists:
            dists = {_norm(ALIASES.get(top, top))}
        if not dists & declared:
            missing[top] = sorted(files)
    assert not missing, (
        "imports that no requirement in pyproject.toml provides (declare them, or the "
        f"README's commands fail on a fresh machine): {missing}"
    )
