"""Baselines: random search, greedy (including its honest zero-gain report), hill climbing."""

from __future__ import annotations

import numpy as np
import pytest

from placement.solvers import Problem, Status, registry
from placement.solvers.baselines import polish
from tests import cases


@pytest.fixture(scope="module")
def room():
    return Problem.from_scenario(cases.scenario("room"), space="candidates")


def test_greedy_reports_that_no_single_camera_helps():
    p = Problem.from_scenario(cases.scenario("two-routes"), count=1, space="candidates")
    r = registry.create("greedy").solve(p, budget=None)
    assert r.objective == pytest.approx(p.evaluator.J0)
    assert r.gain == pytest.approx(0.0)
    assert "no candidate improved J" in r.message
    assert r.status is Status.FEASIBLE and len(r.layout) == 1
    # ... although two cameras do help: greedy's blind spot, not an empty problem
    best, _ = cases.brute_force(p.evaluator, p.candidates, 2)
    assert best > p.evaluator.J0 + 0.5


def test_greedy_rounds_pick_the_best_marginal_gain(room):
    ev = room.evaluator
    r = registry.create("greedy").solve(room, budget=None)
    # round 1 is the brute-force best single candidate (ties: lowest index)
    singles = [ev.evaluate((c,)).objective for c in room.candidates]
    first = room.candidates[int(np.argmax(singles))]
    assert r.layout[0] == first
    seconds = [
        ev.evaluate((first, c)).objective if c != first else -np.inf for c in room.candidates
    ]
    assert r.objective == pytest.approx(max(seconds))
    assert r.n_evaluations == 28 + 27
    assert "no candidate improved" not in r.message


def test_greedy_is_budget_capped_and_says_so(room):
    r = registry.create("greedy").solve(room, budget=30)
    assert r.n_evaluations == 30
    assert "budget exhausted in round 2" in r.message
    assert len(r.layout) == 2  # the best of the partial second round is still taken
    r = registry.create("greedy").solve(room, budget=1)
    # the budget ends inside round 1: the count is still honoured, padded with unused
    # candidates (coverage is monotone, so padding never lowers J), and the message says so
    # (budget 0 is bad input for every solver: tests/test_solver_uniform.py)
    assert r.n_evaluations == 1
    assert len(r.layout) == room.count
    assert len(set(r.layout)) == room.count
    assert "round 1" in r.message and "padded without search" in r.message


def test_random_is_the_best_of_its_samples(room):
    r = registry.create("random").solve(room, budget=50, rng=np.random.default_rng(0))
    assert r.objective == pytest.approx(r.history["proposal"].max())
    assert r.n_evaluations == 50


def test_hillclimb_ends_at_a_swap_local_optimum(room):
    ev = room.evaluator
    for seed in range(3):
        r = registry.create("hillclimb").solve(room, budget=5000, rng=np.random.default_rng(seed))
        assert "local optimum" in r.message
        for i in range(len(r.layout)):
            for c in room.candidates:
                if c in r.layout:
                    continue
                trial = r.layout[:i] + (c,) + r.layout[i + 1 :]
                assert ev.evaluate(trial).objective <= r.objective + 1e-12


def test_hillclimb_from_greedy_is_at_least_greedy(room):
    g = registry.create("greedy").solve(room, budget=None)
    h = registry.create("hillclimb", start="greedy").solve(
        room, budget=500, rng=np.random.default_rng(0)
    )
    assert h.objective >= g.objective - 1e-12


def test_polish_improves_or_keeps_any_layout():
    p = Problem.from_scenario(cases.scenario("room"), space="continuous")
    rng = np.random.default_rng(3)
    start = p.space.sample_layout(2, rng)
    j0 = p.evaluator.evaluate(start).objective
    r = polish(p, start, budget=150, rng=rng, patience=50)
    assert r.objective >= j0
    assert r.solver == "hillclimb" and r.n_evaluations <= 150
    assert r.history["move"].iloc[0] == "polish:start"


def test_polish_on_candidates_uses_swaps(room):
    g = registry.create("greedy").solve(room, budget=None)
    r = polish(room, g.layout, budget=500, rng=np.random.default_rng(0))
    assert set(r.history["move"].iloc[1:]) == {"polish:swap"}
    assert r.objective >= g.objective
