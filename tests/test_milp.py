"""Exact solvers (milp, pathbb) against brute force; pruning; time limits; the coverage baseline."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy import ndimage

from placement.camera import Camera
from placement.errors import PlacementInputError, UnreachableError
from placement.grid import Grid
from placement.objective import Evaluator
from placement.scenario import CameraSpec, Model, Pair, PlacementRules, Scenario
from placement.solvers import registry
from placement.solvers.base import Problem, Status
from placement.solvers.candidates import coverage_matrix, free_cells, prepare, prune
from placement.solvers.exact.coverage import CoverageIP
from placement.solvers.exact.milp import MILP
from placement.solvers.exact.pathbb import PathBB
from placement.solvers.space import generate_candidates

CORNERS = ((0.5, 0.5), (-0.5, -0.5), (-0.5, 0.5), (0.5, -0.5))  # offsets from the edges


def random_scenario(
    n=10,
    seed=0,
    backend="dijkstra8",
    pairs=1,
    fixed=0,
    eta=2.0,
    density=0.2,
    kind="exposure",
    aperture=90.0,
    rng_range=5.0,
):
    """A random ``n x n`` plan (1 m cells) whose four corners are connected."""
    rng = np.random.default_rng(seed)
    while True:
        blocked = rng.random((n, n)) < density
        for iy, ix in ((0, 0), (n - 1, n - 1), (0, n - 1), (n - 1, 0)):
            blocked[iy, ix] = False
        lab, _ = ndimage.label(~blocked)  # 4-connected, so every backend can walk it
        if lab[0, 0] == lab[-1, -1] == lab[0, -1] == lab[-1, 0]:
            break
    ends = [
        ((0.5, 0.5), (n - 0.5, n - 0.5)),
        ((n - 0.5, 0.5), (0.5, n - 0.5)),
        ((0.5, n - 0.5), (n - 0.5, n - 0.5)),
    ][:pairs]
    free = np.argwhere(~blocked)
    cams = []
    for _ in range(fixed):
        iy, ix = free[rng.integers(len(free))]
        cams.append(
            Camera(ix + 0.5, iy + 0.5, 45.0 * rng.integers(8), aperture, rng_range, fixed=True)
        )
    model = Model(kind=kind, eta=eta, backend=backend)
    return Scenario(
        name=f"random{seed}",
        description="",
        grid=Grid.from_extent(0, n, 0, n, 1.0),
        blocked=blocked,
        opaque=blocked.copy(),
        model=model,
        pairs=tuple(Pair(s, t) for s, t in ends),
        camera_defaults=CameraSpec(aperture=aperture, range=rng_range),
        cameras=tuple(cams),
        placement=PlacementRules(count=1, stride=2, headings=4),
    )


def some_candidates(sc, k, seed):
    """``k`` candidates drawn from the docs/model.md §7 set (small enough for brute force)."""
    all_c = generate_candidates(sc)
    rng = np.random.default_rng(seed)
    idx = np.sort(rng.choice(len(all_c), size=min(k, len(all_c)), replace=False))
    return tuple(all_c[i] for i in idx)


def brute_force(ev, cands, count):
    best, arg = -math.inf, None
    for S in itertools.combinations(range(len(cands)), count):
        v = ev.evaluate(tuple(cands[k] for k in S)).objective
        if v > best:
            best, arg = v, S
    return best, arg


def solve(solver, ev, cands, count):
    return solver.solve(Problem(ev, count=count, candidates=cands), budget=None)


# (n, seed, backend, pairs, fixed, count, k); the last four are instances where the
# path-guided greedy warm start is *not* optimal (checked below), so the search must work
CASES = [
    (8, 0, "dijkstra4", 1, 0, 1, 30),
    (8, 1, "dijkstra8", 2, 1, 2, 30),
    (9, 2, "dijkstra16", 1, 0, 2, 35),
    (10, 3, "dijkstra8", 3, 0, 2, 25),
    (11, 5, "dijkstra16", 3, 1, 3, 20),
    (12, 6, "dijkstra8", 1, 1, 3, 24),
    (10, 30, "dijkstra8", 1, 0, 3, 22),
    (10, 31, "dijkstra4", 2, 0, 3, 22),
    (10, 32, "dijkstra16", 1, 1, 3, 22),
    (10, 34, "dijkstra4", 1, 0, 2, 22),
]
HARD = CASES[-4:]


def greedy_value(ev, cands, count):
    from placement.solvers.base import Recorder
    from placement.solvers.exact.common import Tracker, greedy
    from placement.solvers.exact.network import Network

    cset = prepare(ev, cands)
    tr = Tracker(
        Recorder(Problem(ev, count=count, candidates=cands), None),
        cset.cameras,
        Network(ev, cset.matrix),
    )
    return tr.evaluate(greedy(tr, count))[0]


@pytest.mark.parametrize("n,seed,backend,pairs,fixed,count,k", CASES)
def test_exact_solvers_match_brute_force(n, seed, backend, pairs, fixed, count, k):
    sc = random_scenario(n, seed, backend, pairs, fixed)
    cands = some_candidates(sc, k, seed)
    ev = Evaluator(sc)
    best, _ = brute_force(ev, cands, count)
    if (n, seed, backend, pairs, fixed, count, k) in HARD:
        assert greedy_value(ev, cands, count) < best - 1e-9
    solvers = (
        MILP(method="monolithic"),
        MILP(method="benders"),
        MILP(method="monolithic", warm_start="none"),
        MILP(method="benders", warm_start="none", lp_phase=False),
        PathBB(),
    )
    for solver in solvers:
        r = solve(solver, ev, cands, count)
        assert r.status is Status.OPTIMAL, (solver, r.message)
        assert r.objective == pytest.approx(best, rel=1e-9, abs=0), solver
        assert r.bound >= r.objective
        assert r.bound == pytest.approx(best, rel=1e-6)
        assert len(r.layout) == count
        assert all(c in cands for c in r.layout)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_pruning_never_changes_the_optimum(seed):
    sc = random_scenario(9, 10 + seed, "dijkstra8", pairs=1 + seed % 2, fixed=seed % 2)
    cands = some_candidates(sc, 30, seed)
    ev = Evaluator(sc)
    cset = prepare(ev, cands)
    assert cset.pruning.n_removed > 0  # random poses overlap: something must go
    for count in (1, 2):
        full, _ = brute_force(ev, cands, count)
        kept, _ = brute_force(ev, cset.cameras, min(count, len(cset.cameras)))
        assert kept == pytest.approx(full, rel=1e-12)
        r = solve(MILP(prune=False), ev, cands, count)
        assert r.objective == pytest.approx(full, rel=1e-9)


def test_prune_matches_a_naive_subset_check():
    rng = np.random.default_rng(3)
    n, K = 25, 40
    dense = rng.random((n, K)) < 0.15
    dense[:, 5] = dense[:, 3]  # a duplicate
    dense[:, 7] = dense[:, 8] & dense[:, 9]  # likely a strict subset
    dense[:, 11] = False  # empty
    fixed = rng.random(n) < 0.1
    import scipy.sparse as sp

    p = prune(sp.csc_matrix(dense.astype(float)), fixed)
    eff = dense & ~fixed[:, None]
    expect = []
    for k in range(K):
        a = eff[:, k]
        if not a.any():
            continue
        dominated = False
        for j in range(K):
            if j == k:
                continue
            b = eff[:, j]
            if np.all(a <= b) and (b.sum() > a.sum() or j < k):
                dominated = True
                break
        if not dominated:
            expect.append(k)
    assert p.keep.tolist() == expect
    assert 5 not in p.keep and 11 not in p.keep


def test_coverage_matrix_rows_are_free_cells():
    sc = random_scenario(8, 1, fixed=1)
    ev = Evaluator(sc)
    cands = some_candidates(sc, 10, 0)
    A = coverage_matrix(ev, cands)
    cells, _ = free_cells(ev.free)
    assert A.shape == (cells.size, 10)
    for k, c in enumerate(cands):
        col = np.zeros(ev.free.size, dtype=bool)
        col[cells[A[:, k].indices]] = True
        assert np.array_equal(col.reshape(ev.free.shape), np.asarray(ev.scope(c)))


def test_cvxpy_interface_agrees():
    sc = random_scenario(9, 21, "dijkstra8", pairs=2, fixed=1)
    cands = some_candidates(sc, 25, 1)
    ev = Evaluator(sc)
    a = solve(MILP(method="monolithic"), ev, cands, 2)
    b = solve(MILP(method="monolithic", mip_solver="cvxpy:HIGHS"), ev, cands, 2)
    assert b.status is Status.OPTIMAL
    assert b.objective == pytest.approx(a.objective, rel=1e-9)
    assert b.bound >= b.objective


def _bigger():
    sc = random_scenario(24, 5, "dijkstra8", pairs=1, density=0.12, rng_range=8.0)
    return sc, generate_candidates(sc.with_placement(stride=2, headings=8))


@pytest.mark.parametrize(
    "solver",
    [
        MILP(method="monolithic", time_limit=0.5),
        MILP(method="benders", time_limit=0.5),
        PathBB(time_limit=0.2),
    ],
    ids=["mono", "benders", "pathbb"],
)
def test_time_limit_keeps_the_incumbent(solver):
    sc, cands = _bigger()
    ev = Evaluator(sc)
    # compile the scope and Dijkstra kernels first (a cold numba cache in a fresh clone
    # would otherwise spend the whole sub-second limit compiling, before any incumbent)
    ev.evaluate((cands[0],))
    r = solve(solver, ev, cands, 3)
    assert r.status is Status.TIME_LIMIT, r.message
    assert len(r.layout) == 3
    assert r.objective > ev.J0  # the greedy incumbent is never discarded
    assert r.bound >= r.objective
    assert 0 <= r.gap < 1 or math.isnan(r.gap) and math.isinf(r.bound)


def test_no_candidates_is_a_clear_error():
    sc = random_scenario(8, 0)
    ev = Evaluator(sc)
    with pytest.raises(PlacementInputError, match="candidate"):
        MILP().solve(Problem(ev, count=1, candidates=()), budget=None)


@pytest.mark.parametrize("solver", [MILP(), PathBB()], ids=["milp", "pathbb"])
def test_more_cameras_than_candidates_places_all(solver):
    sc = random_scenario(8, 2)
    cands = some_candidates(sc, 3, 0)
    ev = Evaluator(sc)
    r = solve(solver, ev, cands, 5)
    assert r.status is Status.OPTIMAL
    assert set(r.layout) == set(cands)
    assert r.objective == pytest.approx(ev.evaluate(cands).objective, rel=1e-12)
    z = solve(solver, ev, cands, 0)
    assert z.status is Status.OPTIMAL and z.layout == () and z.objective == ev.J0


def test_unreachable_pair_is_an_input_error():
    sc = random_scenario(8, 0)
    blocked = sc.blocked.copy()
    blocked[:, 4] = True  # a wall across the plan
    from dataclasses import replace

    sc = replace(sc, blocked=blocked, opaque=blocked.copy())
    ev = Evaluator(sc)
    cands = tuple(c for c in generate_candidates(sc))
    for solver in (MILP(), MILP(method="benders", warm_start="none"), PathBB()):
        with pytest.raises(UnreachableError):
            solve(solver, ev, cands, 1)


@pytest.mark.parametrize("backend,kind", [("fmm", "exposure"), ("oum", "headwind")])
def test_non_graph_models_are_rejected(backend, kind):
    sc = random_scenario(8, 0, backend=backend, kind=kind)
    ev = Evaluator(sc)
    for solver in (MILP(), PathBB(), CoverageIP()):
        with pytest.raises(PlacementInputError, match="graph backend"):
            solve(solver, ev, some_candidates(sc, 5, 0), 1)


def test_options_are_checked():
    with pytest.raises(PlacementInputError, match="method"):
        MILP(method="magic")
    with pytest.raises(PlacementInputError, match="mip_solver"):
        MILP(mip_solver="NOPE")
    with pytest.raises(PlacementInputError, match="valid options"):
        MILP(bogus=1)


def test_registry_flags():
    for name in ("milp",):
        cls = registry.get(name)
        assert cls.is_exact and not cls.is_stochastic and cls.needs_candidates
    assert PathBB.is_exact and not CoverageIP.is_exact


def test_coverage_baseline_is_the_best_coverage():
    sc = random_scenario(10, 4, fixed=1)
    cands = some_candidates(sc, 20, 2)
    ev = Evaluator(sc)
    fixed = np.asarray(ev.fixed_mask)
    best = max(
        int((fixed | np.logical_or.reduce([ev.scope(cands[k]) for k in S])).sum())
        for S in itertools.combinations(range(len(cands)), 2)
    )
    r = solve(CoverageIP(), ev, cands, 2)
    assert r.extra["covered"] == pytest.approx(best)
    assert r.objective == pytest.approx(ev.evaluate(r.layout).objective, rel=1e-12)
    opt = solve(MILP(), ev, cands, 2)
    assert r.objective <= opt.objective + 1e-12
    w = solve(CoverageIP(weights="routes"), ev, cands, 2)
    assert len(w.layout) == 2
