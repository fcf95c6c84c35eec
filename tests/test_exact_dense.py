"""Exact solvers on dense heading-exact candidates: brute force, fast pruning, limits, polish."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import scipy.sparse as sp

from placement.objective import Evaluator
from placement.scenario import load
from placement.solvers import registry
from placement.solvers.base import Problem, Status
from placement.solvers.candidates import coverage_matrix, free_cells, prepare, prune, prune_fast
from placement.solvers.headings import heading_exact_candidates
from placement.solvers.space import generate_candidates
from tests.test_milp import random_scenario

_BRUTE: dict = {}


def _brute_force(ev, cands, count, key=None):
    if key is not None and key in _BRUTE:
        return _BRUTE[key]
    best = -math.inf
    for combo in itertools.combinations(cands, count):
        best = max(best, ev.evaluate(combo, count=False).objective)
    if key is not None:
        _BRUTE[key] = best
    return best


# (n, seed, pairs, fixed, count, aperture, range, mount): raw heading-exact sets of 30-140
DENSE_CASES = [
    (6, 0, 1, 0, 1, 90.0, 2.5, "free"),
    (6, 1, 1, 1, 2, 90.0, 2.5, "free"),
    (6, 0, 2, 1, 2, 120.0, 2.0, "free"),
    (6, 2, 3, 1, 2, 60.0, 2.0, "free"),
    (5, 3, 2, 0, 3, 180.0, 1.0, "free"),
    (6, 4, 2, 1, 2, 90.0, 2.0, "walls"),
]


def _dense(n, seed, pairs, fixed, aperture, rng_, mount):
    sc = random_scenario(
        n=n, seed=seed, pairs=pairs, fixed=fixed, aperture=aperture, rng_range=rng_
    )
    spacing = 1.0 if mount == "walls" else None
    return sc.with_placement(stride=1, headings="exact", mount=mount, wall_spacing=spacing)


@pytest.mark.parametrize("case", DENSE_CASES, ids=lambda c: "-".join(map(str, c)))
@pytest.mark.parametrize("solver", ["pathbb", "milp"])
def test_dense_exact_solvers_match_brute_force(case, solver):
    n, seed, pairs, fixed, count, aperture, rng_, mount = case
    sc = _dense(n, seed, pairs, fixed, aperture, rng_, mount)
    ev = Evaluator(sc)
    cands = generate_candidates(sc)
    assert 20 <= len(cands) <= 160  # big enough to matter, small enough to enumerate
    best = _brute_force(ev, cands, count, key=case)
    res = registry.create(solver, time_limit=120).solve(Problem(ev, count=count), budget=None)
    assert res.status is Status.OPTIMAL
    assert res.objective == pytest.approx(best, abs=1e-9)
    assert res.bound >= best - 1e-9
    # the candidates came from the heading-exact generator, scopes reused, every one kept
    assert res.extra["n_candidates"] == len(cands)
    assert res.extra["candidates_complete"] is True


def _random_matrix(rng, n, K):
    M = (rng.random((n, K)) < rng.random() * 0.5).astype(float)
    for _ in range(int(rng.integers(0, 12))):
        a, b = rng.integers(K, size=2)
        M[:, b] = M[:, a] if rng.random() < 0.5 else M[:, a] * (rng.random(n) < 0.7)
    return sp.csc_matrix(M)


@pytest.mark.parametrize("seed", range(40))
def test_fast_pruning_keeps_what_all_pairs_pruning_keeps(seed):
    rng = np.random.default_rng(seed)
    n, K = int(rng.integers(1, 30)), int(rng.integers(1, 70))
    M = _random_matrix(rng, n, K)
    fixed = (rng.random(n) < 0.2) if seed % 2 else None
    a, b = prune(M, fixed), prune_fast(M, fixed)
    assert np.array_equal(a.keep, b.keep)
    assert (a.n_empty, a.n_duplicate, a.n_dominated) == (b.n_empty, b.n_duplicate, b.n_dominated)
    assert b.complete


@pytest.mark.parametrize("seed", range(3))
def test_fast_pruning_on_heading_exact_coverage(seed):
    sc = _dense(8, seed, 2, 1, 90.0, 3.0, "free")
    ev = Evaluator(sc)
    hc = heading_exact_candidates(sc)
    M = coverage_matrix(ev, hc.cameras, hc.cells)
    # the reused scopes are the evaluator's own
    assert (M != coverage_matrix(ev, hc.cameras)).nnz == 0
    _, index = free_cells(ev.free)
    fixed = np.asarray(ev.fixed_mask).ravel()[index >= 0]
    a, b = prune(M, fixed), prune_fast(M, fixed)
    assert np.array_equal(a.keep, b.keep)
    assert a.n_removed == b.n_removed > 0


def test_pruning_past_the_deadline_keeps_everything():
    sc = _dense(6, 0, 1, 0, 90.0, 2.5, "free")
    ev = Evaluator(sc)
    cset = prepare(ev, generate_candidates(sc), deadline=-math.inf)
    # scopes of the first point only (the deadline passed at once), pruning skipped
    assert not cset.complete
    assert cset.pruning is not None and not cset.pruning.complete
    assert len(cset.cameras) == len(cset.original) >= 1
    assert len({(c.x, c.y) for c in cset.original}) == 1


@pytest.mark.parametrize("solver", ["pathbb", "milp"])
def test_tiny_time_limit_returns_the_incumbent(solver):
    # office at stride 2 with heading-exact candidates: preparation alone takes seconds
    sc = load("office").with_placement(stride=2, headings="exact")
    pb = Problem.from_scenario(sc)
    res = registry.create(solver, time_limit=0.2).solve(pb, budget=None)
    assert res.status is Status.TIME_LIMIT
    assert len(res.layout) == pb.count
    assert res.objective >= pb.evaluator.J0
    assert res.extra["candidates_complete"] is False
    assert math.isinf(res.bound)  # no bound over candidates never prepared


@pytest.mark.parametrize("solver", ["pathbb", "milp"])
def test_limit_after_preparation_reports_a_valid_bound(solver):
    sc = random_scenario(n=10, seed=5, pairs=2, fixed=1).with_placement(
        count=2, stride=1, headings="exact"
    )
    pb = Problem(Evaluator(sc), count=2)
    opts = {"node_limit": 1} if solver == "pathbb" else {"node_limit": 1, "method": "benders"}
    res = registry.create(solver, time_limit=300, **opts).solve(pb, budget=None)
    full = registry.create("pathbb", time_limit=300).solve(pb, budget=None)
    assert full.status is Status.OPTIMAL
    assert res.extra["candidates_complete"] is True
    # whatever the status, the bound is a true upper bound and the incumbent is feasible
    assert res.bound >= full.objective - 1e-9
    assert res.objective <= full.objective + 1e-9
    if res.status is Status.TIME_LIMIT:
        assert "limit" in res.message


def test_node_limit_is_deterministic():
    sc = random_scenario(n=12, seed=6, pairs=2, fixed=1).with_placement(
        count=3, stride=1, headings="exact"
    )
    runs = []
    for _ in range(2):
        pb = Problem(Evaluator(sc), count=3)
        r = registry.create("pathbb", time_limit=300, node_limit=7).solve(pb, budget=None)
        runs.append(r)
    a, b = runs
    assert a.status is Status.TIME_LIMIT and "node limit 7" in a.message
    assert a.extra["nodes"] == b.extra["nodes"] == 7
    assert [c.pose for c in a.layout] == [c.pose for c in b.layout]
    assert a.bound == b.bound and a.objective == b.objective


@pytest.mark.parametrize("seed", range(4))
def test_exact_then_polish_never_below_the_certificate_and_fresh(seed):
    sc = random_scenario(n=8, seed=seed, pairs=1 + seed % 2, fixed=seed % 2).with_placement(
        count=2, stride=2, headings=4
    )
    ev = Evaluator(sc)
    pb = Problem(ev, count=2)
    res = registry.create("exactpolish", time_limit=60).solve(pb, budget=None)
    exact = registry.create("pathbb", time_limit=60).solve(Problem(Evaluator(sc), count=2), budget=None)
    assert res.extra["certified_status"] == "optimal"
    assert res.extra["certified_value"] == pytest.approx(exact.objective, abs=1e-12)
    assert res.objective >= res.extra["certified_value"]
    assert res.extra["polished_gain"] == pytest.approx(
        res.objective - res.extra["certified_value"], abs=1e-12
    )
    # the reported objective is a fresh evaluation of the returned layout
    fresh = Evaluator(sc).evaluate(res.layout).objective
    assert res.objective == fresh
    assert res.status is Status.FEASIBLE and math.isnan(res.bound)


def test_polish_improves_where_the_lattice_is_coarse():
    # seeds 1-3 of the plans above gain from the polish (measured); at least one must
    gains = []
    for seed in (1, 2, 3):
        sc = random_scenario(n=8, seed=seed, pairs=1 + seed % 2, fixed=seed % 2).with_placement(
            count=2, stride=2, headings=4
        )
        res = registry.create("exactpolish", time_limit=60).solve(
            Problem(Evaluator(sc), count=2), budget=None
        )
        gains.append(res.extra["polished_gain"])
    assert max(gains) > 0.05


def test_polish_respects_its_evaluation_cap():
    sc = random_scenario(n=8, seed=1, pairs=1, fixed=1).with_placement(
        count=2, stride=2, headings=4
    )
    res = registry.create("exactpolish", time_limit=60, polish_evaluations=5).solve(
        Problem(Evaluator(sc), count=2), budget=None
    )
    assert res.extra["polish_evaluations"] <= 5
    assert res.objective >= res.extra["certified_value"]


def test_candidate_overrides_equal_the_scenario_keys():
    base = random_scenario(n=7, seed=2, pairs=2, fixed=1)
    dense = base.with_placement(stride=1, headings="exact", count=2)
    a = registry.create("pathbb", time_limit=120).solve(
        Problem(Evaluator(dense), count=2), budget=None
    )
    b = registry.create("pathbb", time_limit=120, headings="exact", stride=1).solve(
        Problem(Evaluator(base), count=2), budget=None
    )
    assert a.status is b.status is Status.OPTIMAL
    assert a.objective == b.objective
    assert a.extra["n_candidates"] == b.extra["n_candidates"] == len(generate_candidates(dense))


def test_bad_candidate_overrides_are_refused():
    from placement.errors import PlacementInputError

    for bad in ({"headings": "many"}, {"stride": 0}, {"wall_spacing": -1.0},
                {"max_scope_entries": 0}, {"node_limit": 0}):
        with pytest.raises(PlacementInputError):
            registry.create("pathbb", **bad)
        with pytest.raises(PlacementInputError):
            registry.create("milp", **bad)
