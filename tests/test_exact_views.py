"""The exact solvers under the view requirement of docs/model.md §3, against brute force.

Brute force enumerates every ``count``-subset of the (unpruned) candidates handed to the
solver and scores each with the ``Evaluator`` under the model; ``milp`` (both methods) and
``pathbb`` must reach that maximum to 1e-9 and say ``optimal``. The pruning rules of
docs/model.md §7 under ``min_views`` / ``min_angle`` are checked the same way.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import scipy.sparse as sp
from scipy import ndimage

from placement.camera import Camera
from placement.coverage import _distinct_views, distinct_pair, view_orientations
from placement.errors import PlacementInputError
from placement.grid import Grid
from placement.objective import Evaluator
from placement.scenario import CameraSpec, Model, Pair, PlacementRules, Scenario, load
from placement.solvers import registry
from placement.solvers.base import Problem, Status
from placement.solvers.candidates import coverage_matrix, free_cells, prepare, prune, prune_fast
from placement.solvers.space import generate_candidates

RULES = [(2, 0.0), (2, 30.0), (2, 60.0), (3, 0.0)]


def plan(ny, nx, seed, *, backend="dijkstra8", pairs=1, fixed=0, mount="free", k=2, a=0.0,
         headings=4, stride=2, eta=2.0, rng_range=6.0):  # fmt: skip
    """A random ``ny x nx`` plan (1 m cells), corners connected, with the view model."""
    rng = np.random.default_rng(seed)
    while True:
        blocked = rng.random((ny, nx)) < 0.18
        for iy, ix in ((0, 0), (ny - 1, nx - 1), (0, nx - 1), (ny - 1, 0)):
            blocked[iy, ix] = False
        lab, _ = ndimage.label(~blocked)
        if lab[0, 0] == lab[-1, -1] == lab[0, -1] == lab[-1, 0]:
            break
    ends = [
        ((0.5, 0.5), (nx - 0.5, ny - 0.5)),
        ((nx - 0.5, 0.5), (0.5, ny - 0.5)),
    ][:pairs]
    free = np.argwhere(~blocked)
    cams = []
    for _ in range(fixed):
        iy, ix = free[rng.integers(len(free))]
        cams.append(Camera(ix + 0.5, iy + 0.5, 45.0 * rng.integers(8), 90.0, rng_range,
                           fixed=True))  # fmt: skip
    return Scenario(
        name=f"views{seed}",
        description="",
        grid=Grid.from_extent(0, nx, 0, ny, 1.0),
        blocked=blocked,
        opaque=blocked.copy(),
        model=Model(kind="exposure", eta=eta, backend=backend, min_views=k, min_angle=a),
        pairs=tuple(Pair(s, t) for s, t in ends),
        camera_defaults=CameraSpec(aperture=90.0, range=rng_range),
        cameras=tuple(cams),
        placement=PlacementRules(count=2, stride=stride, headings=headings, mount=mount),
    )


def pick(sc, size, seed):
    """``size`` candidates of the docs/model.md §7 set, small enough for brute force."""
    all_c = generate_candidates(sc)
    idx = np.sort(np.random.default_rng(seed).choice(len(all_c), min(size, len(all_c)), False))
    return tuple(all_c[i] for i in idx)


def brute_force(ev, cands, count):
    best = -math.inf
    for S in itertools.combinations(range(len(cands)), count):
        best = max(best, ev.evaluate(tuple(cands[k] for k in S)).objective)
    return best


def run(name, ev, cands, count, **opts):
    solver = registry.create(name, **opts)
    return solver.solve(Problem(ev, count=count, candidates=cands), budget=None)


# (ny, nx, seed, backend, pairs, fixed, mount, count, candidates)
CASES = [
    (8, 12, 1, "dijkstra8", 1, 0, "free", 2, 26),
    (9, 12, 2, "dijkstra4", 2, 1, "walls", 2, 26),
    (10, 14, 3, "dijkstra16", 1, 2, "free", 2, 24),
    (12, 16, 4, "dijkstra8", 2, 0, "walls", 3, 16),
    (8, 12, 5, "dijkstra8", 1, 1, "free", 3, 16),
]
SOLVERS = [("milp", {"method": "monolithic"}), ("milp", {"method": "benders"}), ("pathbb", {})]


@pytest.mark.parametrize("k,a", RULES)
@pytest.mark.parametrize("case", CASES, ids=[f"case{c[2]}" for c in CASES])
def test_exact_solvers_equal_brute_force_under_k_views(case, k, a):
    ny, nx, seed, backend, pairs, fixed, mount, count, size = case
    sc = plan(ny, nx, seed, backend=backend, pairs=pairs, fixed=fixed, mount=mount, k=k, a=a)
    ev = Evaluator(sc)
    cands = pick(sc, size, seed)
    best = brute_force(ev, cands, count)
    for name, opts in SOLVERS:
        res = run(name, ev, cands, count, time_limit=120.0, **opts)
        assert res.status is Status.OPTIMAL, (name, opts, res.message)
        assert abs(res.objective - best) <= 1e-9, (name, opts, res.objective, best)
        assert res.bound >= best - 1e-9


def test_the_cases_are_not_trivial():
    # the k-view optima differ from the k = 1 optima and from J0 on most cases: a solver
    # that ignored the view rule would fail the test above
    differs = above = 0
    for ny, nx, seed, backend, pairs, fixed, mount, count, size in CASES:
        sc = plan(ny, nx, seed, backend=backend, pairs=pairs, fixed=fixed, mount=mount, k=2,
                  a=30.0)  # fmt: skip
        cands = pick(sc, size, seed)
        ev2, ev1 = Evaluator(sc), Evaluator(sc.with_model(min_views=1))
        b2 = brute_force(ev2, cands, count)
        above += b2 > ev2.J0 + 1e-9
        s1 = brute_force(ev1, cands, count)
        differs += abs(s1 - b2) > 1e-9
    assert above >= 4 and differs >= 4


@pytest.mark.parametrize("k,a", [(2, 0.0), (2, 30.0), (3, 0.0)])
def test_pruned_optimum_equals_the_unpruned_one(k, a):
    removed = 0
    for ny, nx, seed, backend, pairs, fixed, mount, count, size in CASES[:3]:
        sc = plan(ny, nx, seed + 10, backend=backend, pairs=pairs, fixed=fixed, mount=mount,
                  k=k, a=a, headings=8)  # fmt: skip
        ev = Evaluator(sc)
        cands = pick(sc, size, seed)
        cset = prepare(ev, cands)
        removed += len(cands) - len(cset.cameras)
        assert brute_force(ev, cset.cameras, count) == brute_force(ev, cands, count)
    assert removed > 0  # the rule did prune


def corridor(k, a=0.0):
    """A 1 x 8 corridor; two end cameras see all of it (one scope, two points), one sees half."""
    sc = Scenario(
        name="corridor",
        description="",
        grid=Grid.from_extent(0, 8, 0, 1, 1.0),
        blocked=np.zeros((1, 8), bool),
        opaque=np.zeros((1, 8), bool),
        model=Model(kind="exposure", eta=2.0, backend="dijkstra4", min_views=k, min_angle=a),
        pairs=(Pair((0.5, 0.5), (7.5, 0.5)),),
        camera_defaults=CameraSpec(aperture=90.0, range=math.inf),
        cameras=(),
        placement=PlacementRules(count=2, stride=1, headings=4),
    )
    cams = (Camera(0.0, 0.5, 0.0, 90.0, math.inf), Camera(8.0, 0.5, 180.0, 90.0, math.inf),
            Camera(3.5, 0.5, 0.0, 90.0, math.inf))  # fmt: skip
    return sc, cams


def test_k_rule_keeps_k_copies_of_identical_scopes():
    # three candidates with one scope, at different points: each is a distinct view
    M = sp.csc_matrix(np.array([[1, 1, 1, 1], [1, 1, 1, 0], [0, 0, 0, 0]], dtype=float))
    assert list(prune(M).keep) == [0]
    assert list(prune(M, min_views=2).keep) == [0, 1]
    assert list(prune(M, min_views=3).keep) == [0, 1, 2]
    assert list(prune(M, min_views=4).keep) == [0, 1, 2, 3]  # 3 superiors only
    # with an angle: dominance only within a point (groups); identical scopes at two points
    assert list(prune(M, groups=np.array([0, 0, 1, 1])).keep) == [0, 2]
    for kw in ({"min_views": 2}, {"min_views": 3}, {"groups": np.array([0, 1, 0, 1])}):
        assert list(prune_fast(M, **kw).keep) == list(prune(M, **kw).keep)


def _naive_k_rule(D, k):
    # definition: drop j with >= k superiors (contain it, larger or equal with smaller index)
    K = D.shape[1]
    out = []
    for j in range(K):
        if not D[:, j].any():
            continue
        sup = sum(
            1
            for d in range(K)
            if d != j
            and np.all(D[:, d] >= D[:, j])
            and (D[:, d].sum() > D[:, j].sum() or d < j)
        )
        if sup < k:
            out.append(j)
    return out


@pytest.mark.parametrize("seed", range(6))
def test_k_rule_fast_and_reference_match_the_definition(seed):
    rng = np.random.default_rng(seed)
    D = rng.random((14, 40)) < 0.3
    D[:, 5] = D[:, 3]  # identical columns
    D[:, 7] = D[:, 3]
    D[:, 9] = D[:, 3] & (rng.random(14) < 0.5)
    fixed = rng.random(14) < 0.15
    M = sp.csc_matrix(D.astype(float))
    Dm = D & ~fixed[:, None]
    for k in (2, 3):
        want = _naive_k_rule(Dm, k)
        assert list(prune(M, fixed, min_views=k).keep) == want
        assert list(prune_fast(M, fixed, min_views=k).keep) == want
    groups = rng.integers(0, 6, size=40)
    a, b = prune(M, fixed, groups=groups), prune_fast(M, fixed, groups=groups)
    assert list(a.keep) == list(b.keep)
    # within-group k = 1 rule by definition
    want = []
    for j in range(40):
        if not Dm[:, j].any():
            continue
        same = [d for d in range(40) if d != j and groups[d] == groups[j]]
        sup = [d for d in same if np.all(Dm[:, d] >= Dm[:, j])
               and (Dm[:, d].sum() > Dm[:, j].sum() or d < j)]  # fmt: skip
        if not sup:
            want.append(j)
    assert list(a.keep) == want


def test_distinct_pair_is_watched_mask_on_two_views():
    # the exact solvers' pair test against watched_mask's search, boundaries included
    rng = np.random.default_rng(3)
    t = np.concatenate([rng.random(400) * 180.0, [10.0, 40.0, 0.0, 150.0, 30.0, 60.0]])
    pairs = [(t[i], t[i + 1]) for i in range(0, 400, 2)]
    pairs += [(10.0, 40.0), (40.0, 10.0), (0.0, 150.0), (150.0, 0.0), (30.0, 60.0)]
    pairs += [(10.0, 39.999999), (0.0, 150.000001), (20.0, 20.0)]
    for a in (0.0, 30.0, 45.0, 60.0, 90.0):
        for t1, t2 in pairs:
            got = bool(distinct_pair(t1, t2, a))
            want = bool(_distinct_views(np.array([[t1, t2]]), np.ones((1, 2), bool), 2, a, 180.0)[0])
            assert got == want, (t1, t2, a)
    assert distinct_pair(10.0, 40.0, 30.0) and distinct_pair(0.0, 150.0, 30.0)
    assert not distinct_pair(10.0, 39.999999, 30.0) and not distinct_pair(20.0, 20.0, 30.0)
    # and the orientation helper is watched_mask's formula
    assert view_orientations(1.0, 1.0, 0.0, 0.0) == pytest.approx(45.0)
    assert view_orientations(-1.0, -1.0, 0.0, 0.0) == pytest.approx(45.0)


def test_doorway_views_solvers_agree_on_the_crossing_pair():
    # the shipped scenario's candidate-set optimum under min_views = 2, min_angle = 30 (a
    # brute force over all its pairs gave 1.4642859880916437, the pair crossing at the
    # doorway): pathbb proves it; a stride-4 set is checked against brute force
    sc = load("doorway-views")
    res = run("pathbb", Evaluator(sc), None, 2)
    assert res.status is Status.OPTIMAL
    assert res.objective == pytest.approx(1.4642859880916437, abs=1e-12)
    small = sc.with_placement(stride=4, headings=4)
    ev = Evaluator(small)
    cands = tuple(generate_candidates(small))
    best = brute_force(ev, cands, 2)
    assert best > ev.J0
    for name, opts in SOLVERS:
        r = run(name, ev, cands, 2, time_limit=120.0, **opts)
        assert r.status is Status.OPTIMAL and abs(r.objective - best) <= 1e-9, (name, opts)


def test_coverage_maximises_watched_cells():
    # the art-gallery IP under k views: its count of watched cells is the brute-force max
    for k, a in RULES:
        sc = plan(8, 12, 7, k=k, a=a, fixed=1)
        ev = Evaluator(sc)
        cands = pick(sc, 18, 7)
        _, index = free_cells(ev.free)
        best = max(
            int(np.count_nonzero(ev.coverage_mask(tuple(cands[j] for j in S)) & ev.free))
            for S in itertools.combinations(range(len(cands)), 2)
        )
        res = run("coverage", ev, cands, 2)
        got = int(np.count_nonzero(ev.coverage_mask(res.layout) & ev.free))
        assert got == best, (k, a)
        assert res.extra["covered"] == pytest.approx(best)


def test_k3_with_angle_refused_by_the_formulations_and_solved_by_pathbb():
    sc = plan(8, 12, 1, k=3, a=30.0)
    ev = Evaluator(sc)
    cands = pick(sc, 12, 1)
    for name in ("milp", "coverage"):
        with pytest.raises(PlacementInputError, match="model.min_views.*model.min_angle"):
            run(name, ev, cands, 3)
    with pytest.raises(PlacementInputError, match="model.min_angle"):
        run("exactpolish", ev, cands, 3, exact="milp")
    res = run("pathbb", ev, cands, 3)
    assert res.status is Status.OPTIMAL
    assert abs(res.objective - brute_force(ev, cands, 3)) <= 1e-9


def test_exactpolish_certifies_the_k_view_optimum():
    sc = plan(9, 12, 2, k=2, a=30.0, pairs=2, fixed=1, mount="walls")
    ev = Evaluator(sc)
    cands = pick(sc, 20, 2)
    best = brute_force(ev, cands, 2)
    for exact in ("pathbb", "milp"):
        res = run("exactpolish", ev, cands, 2, exact=exact, polish_evaluations=60)
        assert res.extra["certified_status"] == "optimal"
        assert abs(res.extra["certified_value"] - best) <= 1e-9
        assert res.objective >= res.extra["certified_value"] - 1e-12
        assert len(res.extra["certified_layout"]) == 2


def test_k1_pruning_would_lose_the_k2_optimum():
    # why the rules differ: the two end cameras of a corridor have one scope; the k = 1 rule
    # keeps one of them, and the k = 2 optimum needs both
    sc, cams = corridor(2)
    ev = Evaluator(sc)
    M = coverage_matrix(ev, cams)
    assert list(prune_fast(M).keep) == [0]  # the half-corridor camera is dominated too
    assert list(prepare(ev, cams).pruning.keep) == [0, 1]
    best = brute_force(ev, cams, 2)
    assert best == pytest.approx(3.0)  # the whole corridor watched: 7 m at cost 3 per m / 7
    assert brute_force(ev, cams[:1] + cams[2:], 2) < best - 1e-9
    for name, opts in SOLVERS:
        assert run(name, ev, cams, 2, **opts).objective == pytest.approx(best, abs=1e-12)
    # the two end cameras face each other across every cell (180 degrees): not distinct
    sc30, _ = corridor(2, 30.0)
    ev30 = Evaluator(sc30)
    assert brute_force(ev30, cams, 2) == ev30.J0
    assert run("milp", ev30, cams, 2).objective == ev30.J0


@pytest.mark.parametrize("a", [0.0, 30.0])
@pytest.mark.parametrize("seed", [21, 22, 23])
def test_greedy_pair_search_finds_the_best_pair(seed, a):
    # with no installed camera and k = 2 no single camera raises J, so greedy's first round
    # is the path-guided pair search, which is exact: it must equal brute force over pairs
    sc = plan(8, 12, seed, k=2, a=a, mount="walls" if seed % 2 else "free", pairs=2)
    ev = Evaluator(sc)
    cands = pick(sc, 30, seed)
    best = brute_force(ev, cands, 2)
    assert best > ev.J0
    res = registry.create("greedy").solve(Problem(ev, count=2, candidates=cands), budget=None)
    assert res.objective == pytest.approx(best, abs=1e-12)
    assert "best pair" in res.message
    # and it evaluated fewer layouts than brute force's pairs
    assert res.n_evaluations < len(cands) * (len(cands) - 1) // 2 + len(cands)


def test_greedy_finds_the_doorway_crossing_pair():
    sc = load("doorway-views")
    small = sc.with_placement(stride=4, headings=4)
    ev = Evaluator(small)
    cands = tuple(generate_candidates(small))
    best = brute_force(ev, cands, 2)
    res = registry.create("greedy").solve(Problem(ev, count=2, candidates=cands), budget=None)
    assert res.objective == pytest.approx(best, abs=1e-12)
    # the full set: the crossing pair that brute force over all its pairs found
    full = registry.create("greedy").solve(Problem.from_scenario(sc, space="candidates"),
                                           budget=None)  # fmt: skip
    assert full.objective == pytest.approx(1.4642859880916437, abs=1e-12)
    assert {(c.x, c.y, c.heading) for c in full.layout} == {(7.5, 4.5, 45.0), (8.5, 6.5, 270.0)}


def test_pair_form_refuses_a_set_too_large_to_build(monkeypatch):
    from placement.solvers.exact import views

    sc = plan(8, 12, 1, k=2, a=30.0)
    ev = Evaluator(sc)
    cands = pick(sc, 20, 1)
    monkeypatch.setattr(views, "MAX_PAIR_TESTS", 10)
    with pytest.raises(PlacementInputError, match="model.min_angle.*pathbb"):
        run("milp", ev, cands, 2)
    assert run("pathbb", ev, cands, 2).status is Status.OPTIMAL
