"""The light entry points stay light: heavy back ends load only when used (docs/architecture.md)."""

from __future__ import annotations

import subprocess
import sys

import pytest

HEAVY = ("matplotlib", "casadi", "cvxpy", "dask", "ezdxf", "jinja2")


def _loaded_after_import(module: str, watch=HEAVY, then: str = "") -> list[str]:
    # a fresh interpreter: this test process has imported plenty already; ``then`` runs
    # after the import
    code = (
        f"import sys, {module}\n{then}\n"
        f"print(' '.join(m for m in {tuple(watch)!r} if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return out.stdout.split()


@pytest.mark.parametrize(
    "module", ["placement.objective", "placement.scenario", "placement.studies.cli", "placement.solvers.registry"]
)
def test_import_pulls_no_heavy_back_end(module):
    assert _loaded_after_import(module) == []


@pytest.mark.parametrize("name", ["milp", "pathbb", "coverage", "exactpolish"])
def test_creating_an_exact_solver_pulls_no_mip_back_end(name):
    # the registry imports every solver module on first lookup and the exact ones build
    # their options: neither may load cvxpy or highspy before a model is solved
    then = f"import placement.solvers.registry as r; r.create({name!r})"
    assert _loaded_after_import("placement.solvers.registry", (*HEAVY, "highspy"), then) == []


def test_the_check_sees_a_heavy_import():
    # the same probe on a module that does pull matplotlib, so an empty answer above means
    # something (and not a probe that never finds anything)
    assert _loaded_after_import("placement.plot", ("matplotlib", "cvxpy")) == ["matplotlib"]


def test_the_check_sees_a_mip_back_end_once_a_cvxpy_solver_is_checked():
    # asking for a cvxpy MIP solver by name does load cvxpy: the probe above can see it
    then = "import placement.solvers.registry as r; r.create('milp', mip_solver='cvxpy:HIGHS')"
    assert _loaded_after_import("placement.solvers.registry", ("cvxpy",), then) == ["cvxpy"]
