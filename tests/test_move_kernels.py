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
    # the polish's relocation kernels rank sites by the prefilter's scores and poses by the
    # bounds: any difference in a last bit could change a ranking and so the run
    from placement.solvers.moves import RelocationSites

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
    monkeypatch.setattr(RelocationSites, "prefilter", RelocationSites.prefilter_numpy)
    assert run() == compiled


@pytest.mark.parametrize("name", ["walls", "room"])
def test_compiled_site_scores_are_numpys_to_the_bit(name):
    from placement.solvers.move_kernels import site_best
    from placement.solvers.moves import RelocationSites

    p = Problem.from_scenario(cases.scenario(name), space="continuous")
    space, ev = p.space, p.evaluator
    sites = RelocationSites(space)
    rng = np.random.default_rng(3)
    n = space.grid.ny * space.grid.nx
    for trial in range(6):
        cam = space.sample(rng)
        if cam.aperture >= 360.0:
            cam = cam.moved(aperture=120.0)
        got = sites._kind(space, ev, cam)
        # real weights, and weights from two values (the polish's: ties between sites)
        weights = rng.random(n) if trial % 2 else rng.choice([0.05, 1.0], size=n)
        c = np.concatenate([[0.0], np.cumsum(weights[got.flat])])
        want = np.full(len(sites.points), -np.inf)
        want[got.site] = np.maximum.reduceat(c[got.stop] - c[got.start], got.first)
        best = np.full(len(sites.points), -np.inf)
        site_best(weights, got.flat, got.start, got.stop, got.first, got.offset, got.size,
                  got.site, best)  # fmt: skip
        assert np.array_equal(best, want)
        for keep in (1, 5, len(sites.points)):
            assert np.array_equal(
                sites.prefilter(space, ev, cam, weights, keep),
                sites.prefilter_numpy(space, ev, cam, weights, keep),
            )


def test_compiled_bounds_take_windows_in_any_order(walls):
    # _windows gives rising starts and stops (the kernel merges along the path); in another
    # order the kernel searches, and the bounds are the same per window either way
    from placement.solvers.moves import Windows

    pool, queries = _pool_and_queries(walls, 7)
    rng = np.random.default_rng(11)
    merged = 0
    for covered, win in queries:
        assert (np.diff(win.start) >= 0).all() and (np.diff(win.stop) >= 0).all()
        merged += win.start.size > 1
        perm = rng.permutation(win.start.size)
        shuffled = Windows(win.headings[perm], win.flat, win.start[perm], win.stop[perm], win.own)
        want = pool.bounds_numpy(covered, win)
        assert np.array_equal(pool.bounds(covered, win), want)
        assert np.array_equal(pool.bounds(covered, shuffled), want[perm])
        assert np.array_equal(pool.bounds_numpy(covered, shuffled), want[perm])
    assert merged
