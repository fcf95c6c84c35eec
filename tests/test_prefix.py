"""The prefix solver (Dial's search restarted from its unchanged prefix) against the full solve."""

from __future__ import annotations

import numpy as np
import pytest

from placement.camera import Camera
from placement.coverage import Coverage
from placement.errors import PlacementInputError, UnreachableError
from placement.grid import Grid
from placement.hj.graph import GoalSolver, GraphPlan, canonical_path, dijkstra_grid
from placement.hj.prefix import PrefixSolver
from placement.objective import PREFIX_MAX_CELLS, Evaluator
from placement.scenario import Model, Pair, PlacementRules, Scenario, validate
from tests.test_goal_directed import _camera, _plan

BACKENDS = ["dijkstra4", "dijkstra8", "dijkstra16"]


def _answers(solver, out):
    """``{(target, start): (value, path)}`` of one solve's outputs."""
    values, flat, ptr = out
    got, j = {}, 0
    for t, ss in solver.groups:
        for s in ss:
            got[(t, s)] = (values[j], flat[ptr[j] : ptr[j + 1]])
            j += 1
    return got


def _check(solver, out, free, v, eta, h, backend, plan):
    for (t, s), (value, path) in _answers(solver, out).items():
        ref, _ = dijkstra_grid(free, v, eta, h, t, backend)
        assert value == ref[s]  # bit for bit
        if np.isfinite(ref[s]):
            assert np.array_equal(path, canonical_path(ref, v, plan, eta, t, s))
        else:
            assert path.size == 0


@pytest.mark.parametrize("backend", BACKENDS)
def test_prefix_solver_equals_dijkstra_on_changing_coverage(backend):
    # random plans (unreachable starts included), several starts per target, a sequence of
    # camera-like changes: every value that of the full solve, every path the canonical one;
    # the searches kept whole, restarted from a prefix and from scratch all happen
    rng = np.random.default_rng({"dijkstra4": 61, "dijkstra8": 62, "dijkstra16": 63}[backend])
    kept = restarted = 0
    for _ in range(20):
        ny, nx = (int(a) for a in rng.integers(6, 26, 2))
        free = rng.random((ny, nx)) > rng.uniform(0.0, 0.35)
        fc = np.argwhere(free)
        if len(fc) < 6:
            continue
        eta = float(rng.choice([0.0, 0.8, 2.0, 6.0]))
        h = float(rng.choice([0.25, 0.5, 1.0]))
        sel = fc[rng.choice(len(fc), size=6, replace=False)]
        groups = [(tuple(sel[0]), [tuple(x) for x in sel[1:4]]), (tuple(sel[4]), [tuple(sel[5])])]
        plan = GraphPlan(free, backend, h)
        solver = PrefixSolver(plan, groups, eta)
        v = np.zeros((ny, nx), bool)
        for _ in range(15):
            y, x = rng.integers(0, ny), rng.integers(0, nx)
            size = int(rng.integers(1, 4))
            v[y : y + size, x : x + size] = rng.random() < 0.5
            v &= free
            _check(solver, solver.solve(v), free, v, eta, h, backend, plan)
        kept += solver.reuses
        restarted += solver.kept_cells
    assert kept > 20 and restarted > 200


def test_without_reuse_and_on_the_same_coverage_the_answers_do_not_change():
    rng = np.random.default_rng(64)
    free = rng.random((17, 23)) > 0.2
    fc = np.argwhere(free)
    groups = [(tuple(fc[0]), [tuple(fc[-1]), tuple(fc[len(fc) // 2])])]
    plan = GraphPlan(free, "dijkstra8", 0.5)
    a, b = PrefixSolver(plan, groups, 2.0), PrefixSolver(plan, groups, 2.0)
    v = np.zeros(free.shape, bool)
    for _ in range(30):
        y, x = rng.integers(0, 17), rng.integers(0, 23)
        v[y : y + 4, x : x + 4] = rng.random() < 0.5
        v &= free
        ra, rb = a.solve(v), b.solve(v, reuse=False)
        again = a.solve(v)  # nothing changed: kept whole
        for x1, x2, x3 in zip(ra, rb, again, strict=True):
            assert np.array_equal(x1, x2) and np.array_equal(x1, x3)
    assert b.reuses == 0 and b.kept_cells == 0
    assert a.reuses >= 30


def test_a_change_beyond_the_search_keeps_it_and_one_before_the_start_restarts_it():
    # an open corridor, target west, start east: a view far behind the target (never read:
    # the search stops at the start) keeps the search whole; one half-way along restarts
    # it from the cells nearer the target than the change
    ny, nx = 5, 40
    free = np.ones((ny, nx), bool)
    plan = GraphPlan(free, "dijkstra8", 0.5)
    target, start = (2, 5), (2, 20)
    solver = PrefixSolver(plan, [(target, [start])], 2.0)
    v = np.zeros((ny, nx), bool)
    solver.solve(v)
    assert (solver.searches, solver.reuses, solver.kept_cells) == (1, 0, 0)
    v[2, 38] = True  # beyond the start by far more than the target's distance
    out = solver.solve(v)
    assert (solver.searches, solver.reuses) == (1, 1)
    _check(solver, out, free, v, 2.0, 0.5, "dijkstra8", plan)
    v[:, 14] = True  # across the corridor, nearer the start than the target
    out = solver.solve(v)
    assert solver.searches == 2 and solver.kept_cells > 0
    _check(solver, out, free, v, 2.0, 0.5, "dijkstra8", plan)


def test_step_updates_the_coverage_as_replace_trusted_and_answers_as_solve():
    rng = np.random.default_rng(65)
    sc = _plan(rng, 16, 21, 0.5, "dijkstra8", 2.0, n_fixed=0)
    ev = Evaluator(sc, search="prefix")
    plan = ev._plan
    groups = [(t, [s]) for t, s in zip(ev.target_cells, ev.start_cells, strict=True)]
    fused, plain = PrefixSolver(plan, groups, 2.0), PrefixSolver(plan, groups, 2.0)
    cov, ref = Coverage(sc.grid.shape), Coverage(sc.grid.shape)
    cams = [_camera(rng, sc.grid, sc.blocked) for _ in range(2)]
    masks = [ev.scope(c) for c in cams]
    for m in masks:
        cov.add(m)
        ref.add(m)
    counts, union = cov.flat_views()
    for _ in range(40):
        i = int(rng.integers(2))
        new = ev.scope(_camera(rng, sc.grid, sc.blocked))
        got = fused.step(counts, union, masks[i], new)
        ref.replace_trusted(masks[i], new)
        masks[i] = new
        assert np.array_equal(cov.counts, ref.counts)
        assert np.array_equal(cov.union, ref.union)
        want = plain.solve(ref.union)
        for a, b in zip(got, want, strict=True):
            assert np.array_equal(a, b)


@pytest.mark.parametrize("backend", BACKENDS)
def test_prefix_and_astar_evaluators_equal_the_full_solve_on_random_moves(backend):
    # the evaluator's fused annealing step (one or two cameras moved per call, fixed cameras,
    # pairs sharing targets) against the full solve, and against the A* evaluator
    rng = np.random.default_rng({"dijkstra4": 71, "dijkstra8": 72, "dijkstra16": 73}[backend])
    moves = 0
    while moves < 300:
        ny, nx = (int(a) for a in rng.integers(10, 26, 2))
        eta = float(rng.choice([0.5, 2.0, 6.0]))
        sc = _plan(rng, ny, nx, 0.5, backend, eta, n_fixed=int(rng.integers(0, 3)))
        pre, ast = Evaluator(sc, search="prefix"), Evaluator(sc, search="astar")
        full = Evaluator(sc, full_fields=True)
        try:
            full.J0  # noqa: B018 - unreachable pairs make a new plan
        except UnreachableError:
            continue
        assert isinstance(pre.goal_solver, PrefixSolver)
        assert isinstance(ast.goal_solver, GoalSolver)
        layout = tuple(_camera(rng, sc.grid, sc.blocked) for _ in range(3))
        for _ in range(30):
            layout = list(layout)
            for i in rng.choice(3, size=int(rng.integers(1, 3)), replace=False):
                layout[int(i)] = _camera(rng, sc.grid, sc.blocked)
            layout = tuple(layout)  # a tuple of the same length: the fused step
            a, b, c = pre.evaluate(layout), ast.evaluate(layout), full.evaluate(layout)
            assert np.array_equal(a.values, c.values) and np.array_equal(b.values, c.values)
            assert a.objective == b.objective == c.objective
            assert a.gain == c.gain
            assert np.array_equal(a.coverage, c.coverage)
            assert np.array_equal(a.normalised, c.normalised)
            for pa, pb, pc in zip(a.path_cells(), b.path_cells(), c.path_cells(), strict=True):
                assert np.array_equal(pa, pc) and np.array_equal(pb, pc)
            moves += 1
        assert np.array_equal(pre.view_counts(layout), full.view_counts(layout))
        assert pre.goal_solver.searches > 0


def test_a_camera_that_raises_in_the_fused_step_changes_nothing():
    rng = np.random.default_rng(74)
    sc = _plan(rng, 14, 18, 0.5, "dijkstra8", 2.0, n_fixed=1)
    ev = Evaluator(sc)
    layout = tuple(_camera(rng, sc.grid, sc.blocked) for _ in range(3))
    first = ev.evaluate(layout)
    off = Camera(-5.0, -5.0, 0.0, 90.0, 1.0)  # off the plan
    with pytest.raises(PlacementInputError):
        ev.evaluate((layout[0], off, _camera(rng, sc.grid, sc.blocked)))
    again = ev.evaluate(layout)
    assert np.array_equal(again.coverage, first.coverage)
    assert np.array_equal(again.values, first.values)
    moved = (layout[0], _camera(rng, sc.grid, sc.blocked), layout[2])
    assert np.array_equal(ev.evaluate(moved).values, Evaluator(sc).evaluate(moved).values)


def test_a_copied_evaluator_steps_on_its_own_coverage():
    # the fused step writes the coverage's arrays through flat views; a deep copy's views
    # must be its own, not copies that no longer alias its coverage
    import copy

    rng = np.random.default_rng(76)
    sc = _plan(rng, 14, 18, 0.5, "dijkstra8", 2.0, n_fixed=1)
    ev = Evaluator(sc)
    layout = tuple(_camera(rng, sc.grid, sc.blocked) for _ in range(3))
    ev.evaluate(layout)
    twin = copy.deepcopy(ev)
    for _ in range(10):
        layout = (_camera(rng, sc.grid, sc.blocked),) + layout[1:]
        a, b = twin.evaluate(layout), Evaluator(sc).evaluate(layout)
        assert np.array_equal(a.coverage, b.coverage)
        assert np.array_equal(twin.coverage_mask(layout), b.coverage)
        assert np.array_equal(a.values, b.values)


@pytest.mark.parametrize("move", ["mixed", "resample"])
def test_annealing_is_the_same_bit_for_bit_with_prefix_astar_and_plain_searches(move):
    from placement.solvers import Problem, registry

    rng = np.random.default_rng(75)
    sc = _plan(rng, 18, 24, 0.5, "dijkstra8", 2.0, n_fixed=1)
    runs = []
    for kw in ({"search": "prefix"}, {"search": "astar"}, {"goal_directed": False}):
        ev = Evaluator(sc, **kw)
        sa = registry.create("sa", move=move)
        runs.append(sa.solve(Problem(ev, count=3), budget=150, rng=np.random.default_rng(6)))
    for r in runs[1:]:
        assert r.objective == runs[0].objective
        assert r.layout == runs[0].layout
        assert r.history.equals(runs[0].history)


def _open_scenario(ny, nx, eta):
    h = 0.5
    grid = Grid.from_extent(0.0, nx * h, 0.0, ny * h, h)
    blocked = np.zeros((ny, nx), bool)
    sc = Scenario(
        name="open",
        description="open plan",
        grid=grid,
        blocked=blocked,
        opaque=blocked.copy(),
        model=Model(kind="exposure", eta=eta, backend="dijkstra8"),
        pairs=(Pair(start=grid.centre(0, 0), target=grid.centre(ny - 1, nx - 1)),),
        placement=PlacementRules(count=1),
    )
    return validate(sc)


def test_auto_search_takes_the_prefix_solver_on_small_plans_only():
    small = _open_scenario(20, 20, 2.0)
    big = _open_scenario(101, PREFIX_MAX_CELLS // 100, 2.0)  # just over the limit
    steep = _open_scenario(20, 20, 500.0)  # arc costs too far apart for Dial's ring
    assert isinstance(Evaluator(small).goal_solver, PrefixSolver)
    assert isinstance(Evaluator(big).goal_solver, GoalSolver)
    assert isinstance(Evaluator(steep).goal_solver, GoalSolver)
    with pytest.raises(ValueError, match="MAX_BUCKET_SPAN|arc"):
        Evaluator(steep, search="prefix").goal_solver  # noqa: B018
    with pytest.raises(PlacementInputError, match="search"):
        Evaluator(small, search="dial")


def test_packed_step_output_reads_the_pairs_set_on_the_solver():
    # set_pairs: each pair's value is the start value of its slot, its normalised value the
    # NumPy division by its norm, bit for bit; the paths unpack to those of solve; bad slots
    # are refused
    rng = np.random.default_rng(81)
    sc = _open_scenario(12, 15, 2.0)
    plan = GraphPlan(~sc.blocked, "dijkstra8", sc.grid.h)
    groups = [((11, 14), [(0, 0), (5, 3)]), ((0, 14), [(11, 0)])]
    a, b = PrefixSolver(plan, groups, 2.0), PrefixSolver(plan, groups, 2.0)
    slots, norms = np.array([2, 0, 0, 1]), np.array([3.0, 7.1, 0.3, 11.0])
    b.set_pairs(slots, norms)
    empty = np.zeros(plan.shape, bool)
    for _ in range(20):
        mask = np.ascontiguousarray(rng.random(plan.shape) < 0.3)
        want_values, want_flat, want_ptr = a.solve(mask)
        # a coverage holding nothing gains the mask: the step solves on the mask
        counts = np.zeros(plan.shape[0] * plan.shape[1], np.int32)
        union = np.zeros(plan.shape, bool)
        out = b.step_packed(counts, union.reshape(-1).view(np.uint8), empty, mask)
        assert np.array_equal(union, mask)
        assert np.array_equal(out[2 : 2 + b.n_starts], want_values)
        vals = out[b.pairs_at : b.pairs_at + 4]
        assert np.array_equal(vals, want_values[slots])
        assert np.array_equal(out[b.pairs_at + 4 : b.pairs_at + 8], want_values[slots] / norms)
        flat, ptr = b.paths_of(out)
        assert np.array_equal(flat, want_flat) and np.array_equal(ptr, want_ptr)
    # the output is out_size long whatever the paths: its tail past the last path is not
    # part of them
    assert out.size == b.out_size and ptr[-1] < out.size - b.paths_at - b.n_starts - 1
    with pytest.raises(ValueError, match="slots"):
        b.set_pairs([0, 3], [1.0, 1.0])
    with pytest.raises(ValueError, match="one length"):
        b.set_pairs([0, 1], [1.0])


@pytest.mark.parametrize("backend", BACKENDS)
def test_the_output_holds_paths_through_every_reachable_cell(backend):
    # a serpentine corridor: the only path from one end to the other runs through every free
    # cell, the longest a path can be, and the packed output (allocated by the caller at
    # out_size) holds it; a second start shares the target, a third one is walled off
    rows = []
    for r in range(9):
        if r % 2 == 0:
            rows.append("." * 11)
        elif r % 4 == 1:
            rows.append("#" * 10 + ".")
        else:
            rows.append("." + "#" * 10)
    free = np.array([[ch == "." for ch in row] for row in rows])
    free = np.vstack([free, np.zeros((1, 11), bool), np.ones((1, 11), bool)])
    plan = GraphPlan(free, backend, 0.5)
    target, far, near, walled = (0, 0), (8, 10), (2, 10), (10, 5)
    solver = PrefixSolver(plan, [(target, [far, near]), (walled, [target])], 1.5)
    v = np.zeros(free.shape, bool)
    v[4:7, 3:9] = True
    values, flat, ptr = solver.solve(v)
    _check(solver, (values, flat, ptr), free, v, 1.5, 0.5, backend, plan)
    if backend == "dijkstra4":  # no diagonal shortcut at the bends: every corridor cell
        assert ptr[1] - ptr[0] == int(free[:9].sum())
    assert ptr[-1] - ptr[-2] == 0 and not np.isfinite(values[-1])
    counts = np.zeros(free.size, np.int32)
    union = np.zeros(free.shape, bool)
    nothing = np.zeros(free.shape, bool)  # a coverage holding nothing gains v
    out = solver.step_packed(counts, union.reshape(-1).view(np.uint8), nothing, v)
    assert out.size == solver.out_size and np.array_equal(union, v)
    got, got_ptr = solver.paths_of(out)
    assert np.array_equal(got, flat) and np.array_equal(got_ptr, ptr)
