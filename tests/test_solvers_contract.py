"""Contract tests run over every registered solver: determinism, budget, fresh objective, fields."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pandas as pd
import pytest

from placement.camera import Camera
from placement.errors import PlacementInputError
from placement.solvers import HISTORY_COLUMNS, Problem, Solver, SolverResult, Status, registry
from placement.solvers.base import Outcome
from tests import cases

# The solvers the package ships (test modules may register fakes of their own, e.g. the
# study runner's tests; those live outside the ``solvers`` package and are not the subject).
NAMES = [n for n in registry.names() if registry.get(n).__module__.startswith("placement.solvers.")]
BUDGET = 60


@pytest.fixture(scope="module")
def problem():
    return Problem.from_scenario(cases.scenario("room"), space="candidates")


def run(problem, name, seed, budget=BUDGET, callback=None):
    return registry.create(name).solve(
        problem, budget=budget, rng=np.random.default_rng(seed), callback=callback
    )


def test_registry_lists_the_builtin_solvers():
    for name in ("sa", "tdsa", "random", "greedy", "hillclimb"):
        assert name in NAMES
    assert NAMES == sorted(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_result_fields_all_present_and_json_ready(problem, name):
    r = run(problem, name, 0)
    assert isinstance(r, SolverResult)
    for f in dataclasses.fields(SolverResult):
        assert hasattr(r, f.name)
    assert r.solver == name
    assert isinstance(r.status, Status) and r.status is not Status.ERROR, r.message
    assert isinstance(r.layout, tuple) and all(isinstance(c, Camera) for c in r.layout)
    assert all(not c.fixed for c in r.layout)
    assert isinstance(r.final_layout, tuple)
    assert isinstance(r.history, pd.DataFrame)
    assert set(HISTORY_COLUMNS[:7]) <= set(r.history.columns)
    assert isinstance(r.bound, float) and isinstance(r.gap, float)
    assert isinstance(r.extra, dict)
    assert r.wall_time_s >= 0.0
    d = r.to_dict(history=True)
    json.dumps(d, allow_nan=False)  # strict JSON: no NaN/inf leaks
    assert d["status"] == r.status.value and d["solver"] == name
    cls = registry.get(name)
    if not cls.varies_count:
        assert len(r.layout) == problem.count
        assert r.score == r.objective
    if not cls.is_exact:
        assert math.isnan(r.bound) and math.isnan(r.gap)


@pytest.mark.parametrize("name", NAMES)
def test_objective_is_a_fresh_evaluation_of_the_layout(problem, name):
    r = run(problem, name, 1)
    fresh = problem.evaluator.evaluate(r.layout)
    assert r.objective == fresh.objective
    assert r.gain == fresh.gain


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("budget", [1, 7, BUDGET])
def test_budget_is_never_exceeded(problem, name, budget):
    before = problem.evaluator.n_evaluations
    r = run(problem, name, 2, budget=budget)
    used = problem.evaluator.n_evaluations - before
    assert r.n_evaluations <= budget
    # the fresh re-evaluation of the returned layout is not counted by the evaluator either
    assert used == r.n_evaluations  # the fresh re-evaluation is not counted
    if len(r.history):
        assert len(r.history) == r.n_evaluations
        assert list(r.history["evaluation"]) == list(range(1, r.n_evaluations + 1))


@pytest.mark.parametrize("name", NAMES)
def test_same_seed_same_result(problem, name):
    a, b = run(problem, name, 3), run(problem, name, 3)
    assert a.layout == b.layout
    assert a.final_layout == b.final_layout
    assert a.objective == b.objective and a.status == b.status
    assert a.n_evaluations == b.n_evaluations
    pd.testing.assert_frame_equal(a.history, b.history)


@pytest.mark.parametrize("name", NAMES)
def test_different_seeds_differ_exactly_for_stochastic_solvers(problem, name):
    a, b = run(problem, name, 4), run(problem, name, 5)
    same = a.history.equals(b.history) and a.layout == b.layout
    if registry.get(name).is_stochastic:
        assert not same
    else:
        assert same  # deterministic solvers ignore rng


@pytest.mark.parametrize("name", [n for n in NAMES if registry.get(n).is_stochastic])
def test_stochastic_solvers_require_a_generator(problem, name):
    with pytest.raises(PlacementInputError, match="rng"):
        registry.create(name).solve(problem, budget=5, rng=None)


@pytest.mark.parametrize("name", NAMES)
def test_history_best_is_monotone_and_best_layout_matches(problem, name):
    r = run(problem, name, 6)
    h = r.history
    if len(h):
        assert np.all(np.diff(h["best"].to_numpy()) >= 0)
        assert h["best"].iloc[-1] == pytest.approx(h["proposal"].max())
        if not registry.get(name).is_exact:
            # the returned layout is the best one seen
            assert r.score == pytest.approx(h["best"].iloc[-1], abs=1e-12)


@pytest.mark.parametrize("name", NAMES)
def test_callback_sees_every_row_and_can_stop(problem, name):
    rows = []
    r = run(problem, name, 7, callback=rows.append)
    assert len(rows) == r.n_evaluations
    seen = []

    def stop_after_three(row):
        seen.append(row["evaluation"])
        return len(seen) >= 3

    r = run(problem, name, 7, callback=stop_after_three)
    assert r.n_evaluations <= 3
    assert r.status is not Status.ERROR


@pytest.mark.parametrize("name", NAMES)
def test_unknown_option_raises_listing_the_valid_ones(name):
    with pytest.raises(PlacementInputError, match="valid options") as info:
        registry.create(name, no_such_option=1)
    for f in dataclasses.fields(registry.get(name).Options):
        assert f.name in str(info.value)


def test_options_are_frozen_and_keyword_only():
    sa = registry.create("sa", t0=0.5)
    with pytest.raises(dataclasses.FrozenInstanceError):
        sa.options.t0 = 1.0
    with pytest.raises(TypeError):
        registry.get("sa").Options(0.5)


def test_unknown_solver_lists_names():
    with pytest.raises(PlacementInputError, match="valid: .*sa"):
        registry.get("no-such-solver")


def test_duplicate_registration_is_an_error():
    cls = registry.get("sa")

    class Impostor(Solver):
        name = "sa"

        def _run(self, problem, budget, rng, recorder):
            return Outcome()

    with pytest.raises(ValueError, match="already registered"):
        registry.register(Impostor)
    assert registry.get("sa") is cls
    registry.register(cls)  # re-registering the same class is harmless


def test_describe_lists_capabilities_and_defaults():
    d = {
        e["name"]: e
        for e in registry.describe()
        if e["name"] in NAMES or registry.get(e["name"]).__module__.startswith("placement.solvers.")
    }
    assert set(d) == set(NAMES)
    assert d["greedy"]["is_stochastic"] is False and d["greedy"]["needs_candidates"] is True
    assert d["tdsa"]["varies_count"] is True
    # the tuned defaults (the paper's algorithm is schedule="linear", move="resample")
    assert d["sa"]["options"]["schedule"]["default"] == "geometric"
    assert d["sa"]["options"]["move"]["default"] == "mixed"
    json.dumps(d)


@pytest.mark.parametrize("budget", [-1, 2.5, "10", True])
def test_bad_budget_raises(problem, budget):
    with pytest.raises(PlacementInputError, match="budget"):
        registry.create("random").solve(problem, budget=budget, rng=np.random.default_rng(0))


def test_impossible_problems_raise():
    sc = cases.scenario("two-routes")
    from placement.objective import Evaluator

    ev = Evaluator(sc)
    with pytest.raises(PlacementInputError, match="only 4 candidates"):
        Problem(ev, count=5, space="candidates")
    with pytest.raises(PlacementInputError, match=">= 0"):
        Problem(ev, count=-1)
    with pytest.raises(PlacementInputError, match="mount positions"):
        Problem(ev, count=10_000, space="continuous")
    with pytest.raises(PlacementInputError, match="valid: continuous, candidates"):
        Problem(ev, count=1, space="grid")


def test_a_crashing_solver_returns_an_error_value(problem):
    class Broken(Solver):
        name = "broken-test-only"

        def _run(self, problem, budget, rng, recorder):
            recorder.evaluate(problem.space.sample_layout(problem.count, rng))
            raise RuntimeError("boom")

    r = Broken().solve(problem, budget=5, rng=np.random.default_rng(0))
    assert r.status is Status.ERROR and "boom" in r.message
    assert len(r.layout) == problem.count  # the best layout seen so far is still returned
    assert r.objective == problem.evaluator.evaluate(r.layout).objective
