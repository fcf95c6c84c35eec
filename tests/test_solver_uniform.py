"""One behaviour for every solver: the search space it may be asked for, budget 0, stop signals."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import placement.solvers
from placement.errors import PlacementInputError
from placement.scenario import load
from placement.solvers import Problem, Solver, Status, registry
from placement.studies.cli import main
from placement.studies.spec import StudyError, parse_study
from tests import cases

SHIPPED = [n for n in registry.names() if registry.get(n).__module__.startswith("placement.solvers.")]
SPACES = ("continuous", "candidates")


@pytest.fixture(scope="module")
def scenario():
    return cases.scenario("room")


# ------------------------------------------------------------------ --space
@pytest.mark.parametrize("space", SPACES)
@pytest.mark.parametrize("name", SHIPPED)
def test_every_solver_uses_the_space_it_is_given_or_refuses_it(capsys, name, space):
    cls = registry.get(name)
    limit = ["--time-limit", "20"] if cls.is_exact else ["--budget", "12"]
    argv = ["optimise", "tiny-corridor", "--solver", name, "--space", space, *limit, "--json"]
    code = main(argv)
    out = capsys.readouterr()
    refused = cls.needs_candidates and space == "continuous"
    if refused:
        assert code == 2, out.err
        assert out.out == ""
        assert f"solver {name!r}" in out.err and "--space 'continuous'" in out.err
        assert "valid: candidates" in out.err
        return
    assert code == 0, out.err
    got = json.loads(out.out)
    assert got["solver"] == name
    if space == "candidates":
        # the candidate space really is searched: every placed camera is a candidate
        problem = Problem.from_scenario(load("tiny-corridor"), space="candidates")
        poses = {(c.x, c.y, c.heading) for c in problem.candidates}
        placed = [c for c in got["cameras"] if not c.get("fixed")]
        assert placed or cls.varies_count  # tdsa may buy no camera at all
        assert all((c["x"], c["y"], c["heading"]) in poses for c in placed)


@pytest.mark.parametrize("name", SHIPPED)
def test_supported_spaces_follow_the_capability_flag(name):
    cls = registry.get(name)
    want = ("candidates",) if cls.needs_candidates else SPACES
    assert cls.supported_spaces() == want
    for space in SPACES:
        if space in want:
            assert cls.check_space(space) == space
        else:
            with pytest.raises(PlacementInputError, match=f"solver '{name}' cannot use space"):
                cls.check_space(space)
    with pytest.raises(PlacementInputError, match="--space: unknown search space 'grid'"):
        cls.check_space("grid", key="--space")


def _study(solver: dict, budget: int = 10) -> dict:
    return {
        "name": "uniform",
        "scenarios": ["tiny-corridor"],
        "seeds": 1,
        "budget": budget,
        "solvers": [solver],
    }


@pytest.mark.parametrize("space", SPACES)
@pytest.mark.parametrize("name", SHIPPED)
def test_a_study_space_goes_through_the_same_check(name, space):
    cls = registry.get(name)
    entry = {"name": name, "space": space}
    if space in cls.supported_spaces():
        try:
            parse_study(_study(entry))
        except StudyError as e:  # a solver that has no `space` option at all says so
            assert e.key == "solvers[0].space" and "unknown option" in str(e)
            (desc,) = [d for d in registry.describe() if d["name"] == name]
            assert "space" not in desc["options"]
        return
    with pytest.raises(StudyError) as info:
        parse_study(_study(entry))
    assert info.value.key == "solvers[0].space"
    assert f"solver {name!r} cannot use space 'continuous'" in str(info.value)


# ------------------------------------------------------------------ budget 0
@pytest.mark.parametrize("name", SHIPPED)
def test_budget_0_is_bad_input_for_every_solver(scenario, name):
    problem = Problem.from_scenario(scenario, space="candidates")
    solver = registry.create(name)
    with pytest.raises(PlacementInputError, match=r"budget must be >= 1 evaluation, got 0"):
        solver.solve(problem, budget=0, rng=np.random.default_rng(0))
    # and 1 is a valid request: at most one counted evaluation, a layout of the right size
    r = solver.solve(problem, budget=1, rng=np.random.default_rng(0))
    assert r.n_evaluations <= 1
    assert r.status is not Status.ERROR, r.message
    if not registry.get(name).varies_count:
        assert r.count == problem.count
    assert r.objective == pytest.approx(problem.evaluator.evaluate(r.layout).objective)


@pytest.mark.parametrize("name", SHIPPED)
def test_budget_0_on_the_command_line_is_exit_2_naming_the_flag(capsys, name):
    code = main(["optimise", "tiny-corridor", "--solver", name, "--budget", "0", "--json"])
    out = capsys.readouterr()
    assert code == 2 and out.out == ""
    assert "--budget" in out.err and ">= 1" in out.err


def test_budget_0_in_a_study_is_a_spec_error():
    with pytest.raises(StudyError) as info:
        parse_study(_study({"name": "sa"}, budget=0))
    assert info.value.key == "budget"
    with pytest.raises(StudyError) as info:
        parse_study(_study({"name": "sa", "budget": [5, 0]}))
    assert info.value.key == "solvers[0].budget[1]"
    assert parse_study(_study({"name": "sa"}, budget=1)).budget == 1


# ------------------------------------------------------------------ stop signals
def test_the_stop_signals_are_public_and_shared():
    from placement.solvers import base

    for name in ("BudgetExhausted", "StopRequested", "TimeLimitReached"):
        assert getattr(placement.solvers, name) is getattr(base, name)
        assert name in placement.solvers.__all__ and name in base.__all__


class _Timed(Solver):
    """Evaluates its layouts in order, then reports that its time is up."""

    name = "timed-test-only"
    is_stochastic = False

    def __init__(self, layouts, limit_s, bound):
        super().__init__()
        self.layouts, self.limit_s, self.bound = layouts, limit_s, bound

    def _run(self, problem, budget, rng, recorder):
        for layout in self.layouts:
            recorder.evaluate(layout)
        raise placement.solvers.TimeLimitReached(self.limit_s, bound=self.bound)


def test_time_limit_reached_ends_with_the_best_layout_and_the_bound(scenario):
    problem = Problem.from_scenario(scenario, space="candidates")
    ev = problem.evaluator
    cands = problem.candidates
    layouts = [(cands[i], cands[j]) for i, j in ((0, 1), (3, 9), (5, 20))]
    js = [ev.evaluate(lay).objective for lay in layouts]
    best = int(np.argmax(js))
    high = max(js) + 0.5
    r = _Timed(layouts, 2.5, high).solve(problem, budget=None)
    assert r.status is Status.TIME_LIMIT
    assert r.message == "time limit 2.5 s reached"
    assert r.layout == layouts[best]
    assert r.n_evaluations == 3
    assert r.objective == pytest.approx(js[best])
    assert r.bound == pytest.approx(high)
    assert r.gap == pytest.approx((high - js[best]) / abs(high))
    # a bound below what was seen is no bound on J: the incumbent is
    r = _Timed(layouts, 2.5, min(js) - 1.0).solve(problem, budget=None)
    assert r.bound == pytest.approx(js[best]) and r.gap == pytest.approx(0.0)
    # no bound given: none reported, and no limit named
    r = _Timed(layouts, None, math.nan).solve(problem, budget=None)
    assert r.status is Status.TIME_LIMIT and r.message == "time limit reached"
    assert math.isnan(r.bound) and math.isnan(r.gap)


def test_time_limit_before_any_evaluation_is_an_error_value(scenario):
    problem = Problem.from_scenario(scenario, space="candidates")
    r = _Timed([], 1.0, 3.0).solve(problem, budget=None)
    assert r.status is Status.ERROR and "no layout was evaluated" in r.message
    assert r.layout == () and r.n_evaluations == 0
