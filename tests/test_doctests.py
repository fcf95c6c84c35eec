"""The numpydoc ``Examples`` of the public entry points run as doctests, and none is missing."""

from __future__ import annotations

import doctest
import importlib

import pytest

# (module, dotted name inside it) of every public entry point that must carry an example
ENTRY_POINTS = (
    ("placement.objective", "Evaluator"),
    ("placement.paths", "polyline_pieces"),
    ("placement.paths", "segment_pieces"),
    # placement.scenario.load is this function (test_scenario_face checks it): its example
    # lives at its one home
    ("placement.scenario_io", "load_scenario"),
    ("placement.solvers.registry", "create"),
    ("placement.solvers.base", "Solver.solve"),
    ("placement.studies.runner", "run_study"),
)
MODULES = tuple(dict.fromkeys(m for m, _ in ENTRY_POINTS))
FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE


def _examples(module_name: str) -> dict[str, doctest.DocTest]:
    module = importlib.import_module(module_name)
    finder = doctest.DocTestFinder(exclude_empty=True)
    return {t.name: t for t in finder.find(module, module_name) if t.examples}


@pytest.mark.parametrize(("module", "name"), ENTRY_POINTS)
def test_entry_point_has_an_example(module, name):
    tests = _examples(module)
    assert f"{module}.{name}" in tests, f"{module}.{name} has no Examples section"
    # an Examples section that only imports shows nothing: at least one line with output
    assert any(ex.want.strip() for ex in tests[f"{module}.{name}"].examples)


@pytest.mark.parametrize("module", MODULES)
def test_examples_pass(module):
    runner = doctest.DocTestRunner(optionflags=FLAGS)
    tests = _examples(module)
    assert tests, f"{module} has no doctests"
    for test in tests.values():
        runner.run(test)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples failed in {module}"
