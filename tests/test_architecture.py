"""The shape of the code: one namespace, one-way floors, no cycles, no reaching into privates.

The source tree keeps the three top-level folders (`placement/`, `solvers/`, `studies/`), and
pyproject maps them onto one installed namespace (`placement`, `placement.solvers`,
`placement.studies`). import-linter reads packages from disk, so the contract in
pyproject.toml is checked on that installed layout, assembled in a temporary folder.
"""

from __future__ import annotations

import ast
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
PACKAGE_DIR = PYPROJECT["tool"]["setuptools"]["package-dir"]
PACKAGES = PYPROJECT["tool"]["setuptools"]["packages"]

# Third-party back ends that are slow to import or optional. A project module that pulls
# one of them at import time (directly, or through the project modules it imports at its
# top) may itself be imported inside the function that needs it, so that `placement
# evaluate` does not pay for what it does not use. Every other project import goes at the
# top of its file.
HEAVY = {
    "numba", "cvxpy", "casadi", "matplotlib", "dask", "distributed", "ezdxf", "jinja2",
    "nevergrad", "optuna", "cmaes", "highspy", "shapely", "skfmm",
}
# Modules whose job is to import: the study workers' warm-up imports the whole stack inside
# the function the fork server calls, so that importing the module itself stays cheap.
IMPORTS_ON_PURPOSE = {"placement.studies.warm", "placement.studies._forkserver_preload"}


def source_files() -> dict[str, Path]:
    """Installed module name -> source file, from pyproject's package-dir mapping."""
    found = {}
    for package in PACKAGES:
        folder = ROOT / PACKAGE_DIR.get(package, package.replace(".", "/"))
        if package not in PACKAGE_DIR:  # a subpackage inside a mapped folder
            parent = max((p for p in PACKAGE_DIR if package.startswith(p + ".")), key=len)
            folder = ROOT / PACKAGE_DIR[parent] / package[len(parent) + 1 :].replace(".", "/")
        for path in sorted(folder.glob("*.py")):
            name = package if path.stem == "__init__" else f"{package}.{path.stem}"
            found[name] = path
    return found


def assembled(tmp: Path) -> Path:
    """Copy the sources into the layout an installed wheel has."""
    for name, path in source_files().items():
        parts = name.split(".")
        target = tmp.joinpath(*parts[:-1], parts[-1] + ".py")
        if path.stem == "__init__":
            target = tmp.joinpath(*parts, "__init__.py")
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(path, target)
    shutil.copyfile(ROOT / "pyproject.toml", tmp / "pyproject.toml")
    return tmp


def test_one_top_level_name_and_every_package_listed():
    # PyPI has a distribution called `solvers`: ours must install nothing beside `placement`.
    assert all(p == "placement" or p.startswith("placement.") for p in PACKAGES)
    listed = set(PACKAGES)
    for package, folder in PACKAGE_DIR.items():
        for init in (ROOT / folder).rglob("__init__.py"):
            rel = init.parent.relative_to(ROOT / folder)
            name = ".".join([package, *rel.parts]) if rel.parts else package
            if "__pycache__" in name or "templates" in rel.parts:
                continue
            assert name in listed, f"{init.parent} is a package that pyproject does not install"


def test_import_linter_contracts_hold(tmp_path):
    pytest.importorskip("importlinter")
    tree = assembled(tmp_path)
    code = (
        "import sys; from importlinter.cli import lint_imports; "
        "sys.exit(lint_imports(config_filename='pyproject.toml', no_cache=True, no_logo=True))"
    )
    env = {"PYTHONPATH": str(tree), "PATH": "/usr/bin:/bin"}
    r = subprocess.run(
        [sys.executable, "-c", code], cwd=tree, env=env, capture_output=True, text=True
    )
    assert r.returncode == 0, r.stdout[-4000:] + r.stderr[-2000:]
    assert "BROKEN" not in r.stdout and "KEPT" in r.stdout


def _imports(tree: ast.Module):
    """(import node, is it a statement of the module's top level?) for every import."""
    top = set(map(id, tree.body))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import | ast.ImportFrom):
            yield node, id(node) in top


def _project_name(name: str) -> str | None:
    for old, new in (("solvers", "placement.solvers"), ("studies", "placement.studies")):
        if name == old or name.startswith(old + "."):
            return new + name[len(old) :]
    return name if name == "placement" or name.startswith("placement.") else None


def test_no_module_reaches_into_another_modules_private_names():
    offences = []
    for name, path in source_files().items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        package = name if path.stem == "__init__" else name.rpartition(".")[0]
        for node, _ in _imports(tree):
            if not isinstance(node, ast.ImportFrom):
                continue
            if node.level:
                parts = package.split(".")[: len(package.split(".")) - node.level + 1]
                source = ".".join([*parts, node.module] if node.module else parts)
            else:
                source = _project_name(node.module or "")
            if source is None or source == name:
                continue
            for alias in node.names:
                if alias.name.startswith("_") and not alias.name.startswith("__"):
                    offences.append(f"{path.relative_to(ROOT)}:{node.lineno} {alias.name}")
    assert not offences, offences


def _targets(name: str, path: Path, node) -> list[str]:
    package = name if path.stem == "__init__" else name.rpartition(".")[0]
    if isinstance(node, ast.ImportFrom):
        if node.level:
            parts = package.split(".")[: len(package.split(".")) - node.level + 1]
            base = ".".join([*parts, node.module] if node.module else parts)
        else:
            base = node.module or ""
        # `from package import module` imports the module too
        return [base] + [f"{base}.{a.name}" for a in node.names]
    return [a.name for a in node.names]


def heavy_modules() -> set[str]:
    """Project modules whose import pulls a HEAVY back end, through top-level imports."""
    files = source_files()
    direct: dict[str, set[str]] = {}
    heavy = set()
    for name, path in files.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        direct[name] = set()
        for node, at_top in _imports(tree):
            if not at_top:
                continue
            for target in _targets(name, path, node):
                project = _project_name(target)
                if project in files:
                    direct[name].add(project)
                elif project is None and target.split(".")[0] in HEAVY:
                    heavy.add(name)
    changed = True
    while changed:
        changed = False
        for name, deps in direct.items():
            if name not in heavy and deps & heavy:
                heavy.add(name)
                changed = True
    return heavy


def test_the_heavy_back_end_rule_sees_the_wrappers():
    heavy = heavy_modules()
    # matplotlib and numba wrappers are heavy; the scenario model and the CLI's module are not
    assert {"placement.plot", "placement.hj.graph"} <= heavy
    assert not {"placement.scenario", "placement.grid", "placement.studies.cli"} & heavy


def test_project_imports_are_at_the_top_unless_they_wrap_a_heavy_back_end():
    heavy = heavy_modules()
    files = source_files()
    offences = []
    for name, path in files.items():
        if name in IMPORTS_ON_PURPOSE:
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node, at_top in _imports(tree):
            if at_top:
                continue
            for target in _targets(name, path, node):
                project = _project_name(target)
                if project not in files or project in heavy:
                    continue
                offences.append(f"{path.relative_to(ROOT)}:{node.lineno} {project}")
    assert not offences, sorted(set(offences))


def test_nothing_imports_the_source_folders_as_top_level_packages():
    # From the repository root `import solvers` would load a second copy of the package
    # beside placement.solvers (two registries, two Status enums); code, tests, benchmarks
    # and docstring examples must all use the installed names.
    import re

    pattern = re.compile(r"^\s*(>>>\s*|\.\.\.\s*)?(from|import)\s+(solvers|studies)\b", re.M)
    offences = []
    for folder in ("placement", "solvers", "studies", "tests", "benchmarks", "docs"):
        for path in sorted((ROOT / folder).rglob("*")):
            if path.suffix not in (".py", ".md") or "__pycache__" in path.parts:
                continue
            for m in pattern.finditer(path.read_text(encoding="utf-8")):
                line = path.read_text(encoding="utf-8")[: m.start()].count("\n") + 1
                offences.append(f"{path.relative_to(ROOT)}:{line}")
    assert not offences, offences
