"""The compiled pooled-path bounds (``solvers/move_kernels.py``) against NumPy and brute force."""

from __future__ import annotations

import numpy as np
import pytest

from placement.solvers import Problem, registry
from placement.solvers.move_kernels import np_sum
from placement.solvers.moves import PathPool, _windows
from tests import cases


@pytest.fixture(scope="module")
def walls():
    return Problem.from_scenario(cases.scenario("walls"), space="continuous")


def test_np_sum_is_numpys_sum_to_the_bit():
    rng = np.random.default_rng(0)
    # below eight, the unrolled blocks up to 128, and the halving beyond (several levels)
    sizes = [*range(0, 300), 511, 512, 1000, 1024, 4099, 100_003]
    for n in sizes:
        for _ in range(4):
            a = rng.standard_normal(n) * 10.0 ** rng.uniform(-6, 6, n)
            padded = np.concatenate([a, rng.standard_normal(3)])  # only the first n count
            got = np_sum(padded, n)
            assert got == float(np.sum(a)), n
    assert np_sum(np.zeros(0), 0) == 0.0


def _pool_and_queries(problem, seed, n_eval=15, n_query=12):
    ev, space = problem.evaluator, problem.space
    rng = np.random.default_rng(seed)
    pool = PathPool(problem.scenario)
    for _ in range(n_eval):
        pool.add(ev.evaluate(space.sample_layout(2, rng)))
    queries = []
    while len(queries) < n_query:
        layout = space.sample_layout(2, rng)
        cam = layout[0] if layout[0].aperture < 360.0 else layout[0].moved(aperture=90.0)
        win = _windows(space, ev, cam)
        if win is None:
            continue
        covered = np.asarray(ev.coverage_mask(layout[1:])).ravel().copy()
        covered[win.own] = True
        queries.append((covered, win))
    return pool, queries


def _brute_force(pool, covered, win):
    # the definition: per window, per pair the cheapest pooled path's cost with the window's
    # cells covered too, normalised; the mean over pairs (sums in any order: approx only)
    total = np.zeros(win.start.size)
    for p, paths in enumerate(pool.paths):
        best = np.full(win.start.size, np.inf)
        for j in range(win.start.size):
            seen = covered.copy()
            seen[win.flat[np.arange(win.start[j], win.stop[j]) % win.n]] = True
            for cells, half, length in paths:
                best[j] = min(best[j], length + pool.eta * half[seen[cells]].sum())
        total += best / pool.norm[p]
    return total / len(pool.paths)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_compiled_bounds_are_numpys_to_the_bit_and_the_definition(walls, seed):
    pool, queries = _pool_and_queries(walls, seed)
    assert pool.ready and sum(len(p) for p in pool.paths) > 5
    for covered, win in queries:
        got = pool.bounds(covered, win)
        ref = pool.bounds_numpy(covered, win)
        assert np.array_equal(got, ref)
        np.testing.assert_allclose(got, _brute_force(pool, covered, win), rtol=1e-12)
    # the scratch index is left all -1 (the next query starts clean)
    assert pool._pos is not None and (pool._pos == -1).all()


def test_compiled_bounds_follow_the_pool_as_it_changes(walls):
    # paths dropped first-seen-first (size 3) and the pool's packs rebuilt: still equal
    ev, space = walls.evaluator, walls.space
    pool, queries = _pool_and_queries(walls, 5, n_eval=2, n_query=4)
    pool.size = 3
    rng = np.random.default_rng(9)
    for _ in range(6):
        pool.add(ev.evaluate(space.sample_layout(2, rng)))
        assert max(len(p) for p in pool.paths) <= 3
        for covered, win in queries:
            assert np.array_equal(pool.bounds(covered, win), pool.bounds_numpy(covered, win))


def test_annealing_runs_are_the_same_with_the_numpy_bounds(walls, monkeypatch):
    # the polish's relocation kernels rank poses by the bounds: any difference in a last
    # bit could change a ranking and so the run
    calls = []
    original = PathPool.bounds

    def counted(self, covered, windows):
        calls.append(1)
        return original(self, covered, windows)

    def run():
        problem = Problem.from_scenario(cases.scenario("walls"), space="continuous")
        result = registry.create("sa").solve(problem, budget=400, rng=np.random.default_rng(4))
        return result.objective, [c.pose for c in result.layout], [h for h in result.history]

    monkeypatch.setattr(PathPool, "bounds", counted)
    compiled = run()
    assert calls, "the run never asked for the pooled bounds"
    monkeypatch.setattr(PathPool, "bounds", PathPool.bounds_numpy)
    assert run() == compiled
