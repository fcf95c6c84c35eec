"""Goal-directed (A*) evaluations against the full solve: values bit for bit, canonical paths."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from placement.camera import Camera
from placement.errors import PlacementInputError, UnreachableError
from placement.grid import Grid
from placement.hj.graph import (
    GoalSolver,
    GraphPlan,
    canonical_path,
    dijkstra_grid,
)
from placement.hj.stencils import MOVES
from placement.objective import Evaluator
from placement.scenario import Model, Pair, PlacementRules, Scenario, validate

BACKENDS = ["dijkstra4", "dijkstra8", "dijkstra16"]


def _plan(rng, ny, nx, h, backend, eta, *, n_pairs=4, n_fixed=1, shared=True):
    """A random validated scenario: rectangles (some glass), shared targets, fixed cameras."""
    grid = Grid.from_extent(0.0, nx * h, 0.0, ny * h, h)
    blocked = np.zeros((ny, nx), bool)
    opaque = np.zeros((ny, nx), bool)
    while blocked.mean() < rng.uniform(0.05, 0.25):
        y, x = rng.integers(0, ny), rng.integers(0, nx)
        hy, hx = rng.integers(1, 4, 2)
        blocked[y : y + hy, x : x + hx] = True
        if rng.random() < 0.7:
            opaque[y : y + hy, x : x + hx] = True
    free = np.argwhere(~blocked)
    cells = free[rng.choice(len(free), size=2 * n_pairs, replace=False)]
    targets = [tuple(cells[i]) for i in range(n_pairs)]
    if shared:
        # half the pairs go to the first target (one search serves several starts)
        targets = [targets[0] if i % 2 == 0 else targets[i] for i in range(n_pairs)]
    pairs = tuple(
        Pair(start=grid.centre(*cells[n_pairs + i]), target=grid.centre(*targets[i]))
        for i in range(n_pairs)
    )
    fixed = tuple(_camera(rng, grid, blocked, fixed=True) for _ in range(n_fixed))
    sc = Scenario(
        name="random",
        description="random plan",
        grid=grid,
        blocked=blocked,
        opaque=opaque,
        model=Model(kind="exposure", eta=eta, backend=backend),
        pairs=pairs,
        cameras=fixed,
        placement=PlacementRules(count=3),
    )
    return validate(sc)


def _camera(rng, grid, blocked, *, fixed=False):
    free = np.argwhere(~blocked)
    iy, ix = free[rng.integers(len(free))]
    x, y = grid.centre(int(iy), int(ix))
    return Camera(
        x,
        y,
        float(rng.uniform(0.0, 360.0)),
        float(rng.uniform(40.0, 360.0)),
        float(rng.uniform(2.0, 8.0)) * grid.h,
        fixed=fixed,
    )


def _check_path(ev, e):
    """Each path is a chain of legal moves whose arc costs add up, in order, to the value."""
    plan = ev._plan
    eta = ev.model.eta
    v = e.coverage.reshape(-1).astype(np.float64)
    nx = ev.grid.nx
    moves = {(dy * nx + dx): (i, length) for i, (dx, dy, length, _) in enumerate(MOVES[ev.backend])}
    for cells, value, t in zip(e.path_cells(), e.values, ev.target_cells, strict=True):
        flat = cells[:, 0] * nx + cells[:, 1]
        assert tuple(cells[-1]) == t
        total = 0.0
        # the value is the sum from the target outward (the order the solve adds in)
        for a, b in zip(flat[::-1][:-1], flat[::-1][1:], strict=True):
            k, length = moves[b - a]
            assert (plan.legal[a] >> k) & 1
            total = total + length * ev.grid.h * (1.0 + eta * (v[a] + v[b]) / 2.0)
        assert total == value


@pytest.mark.parametrize("backend", BACKENDS)
def test_goal_directed_values_and_paths_equal_the_full_solve(backend):
    rng = np.random.default_rng({"dijkstra4": 1, "dijkstra8": 2, "dijkstra16": 3}[backend])
    for trial in range(12):
        ny, nx = (int(a) for a in rng.integers(8, 28, 2))
        h = float(rng.choice([0.1, 0.25, 0.5, 1.0]))
        eta = float(rng.choice([0.0, 0.7, 2.0, 9.5]))
        sc = _plan(rng, ny, nx, h, backend, eta, n_fixed=int(trial % 3))
        fast = Evaluator(sc)
        full = Evaluator(sc, full_fields=True)
        old = Evaluator(sc, goal_directed=False)
        assert fast._use_goal and not full._use_goal and not old._use_goal
        try:
            assert fast.J0 == full.J0 and fast.J1 == full.J1
        except UnreachableError:
            continue
        layout = [_camera(rng, sc.grid, sc.blocked) for _ in range(3)]
        for _ in range(15):
            layout[int(rng.integers(3))] = _camera(rng, sc.grid, sc.blocked)
            a, b, c = fast.evaluate(layout), full.evaluate(layout), old.evaluate(layout)
            assert np.array_equal(a.values, b.values) and np.array_equal(a.values, c.values)
            assert a.objective == b.objective == c.objective
            for pa, pb, pc in zip(a.path_cells(), b.path_cells(), c.path_cells(), strict=True):
                assert np.array_equal(pa, pb) and np.array_equal(pa, pc)
            for pa, pb in zip(a.paths(), b.paths(), strict=True):
                assert np.array_equal(pa, pb)
            _check_path(fast, a)


def test_goal_solver_equals_dijkstra_on_random_grids():
    # the kernel alone, with a random base coverage under v, several starts, unreachable ones
    rng = np.random.default_rng(7)
    checked = 0
    for trial in range(150):
        ny, nx = (int(a) for a in rng.integers(3, 30, 2))
        free = rng.random((ny, nx)) > rng.uniform(0.0, 0.45)
        v = (rng.random((ny, nx)) < rng.uniform(0.0, 0.8)) & free
        base = v & (rng.random((ny, nx)) < 0.5)
        backend = BACKENDS[trial % 3]
        eta = float(rng.choice([0.0, 0.5, 1.0, 2.0, 7.3]))
        h = float(rng.choice([0.1, 0.25, 0.37, 1.0]))
        fc = np.argwhere(free)
        if len(fc) < 3:
            continue
        sel = fc[rng.choice(len(fc), size=min(len(fc), 5), replace=False)]
        t, starts = tuple(sel[0]), [tuple(x) for x in sel[1:]]
        ref, _ = dijkstra_grid(free, v, eta, h, t, backend)
        plan = GraphPlan(free, backend, h)
        solver = GoalSolver(plan, [(t, starts)], eta, base)
        for _ in range(2):  # the workspace is reused: a second call gives the same answer
            values, flat, ptr = solver.solve(v)
            paths = [flat[ptr[j] : ptr[j + 1]] for j in range(len(starts))]
            assert np.array_equal(values, np.array([ref[s] for s in starts]))
            for s, p in zip(starts, paths, strict=True):
                if np.isfinite(ref[s]):
                    assert np.array_equal(p, canonical_path(ref, v, plan, eta, t, s))
                    checked += 1
                else:
                    assert p.size == 0
    assert checked > 200


def _corridors(backend):
    """Two corridors from west to east, 1 m apart by a wall: a camera can shut either."""
    h = 0.5
    ny, nx = 9, 30
    grid = Grid.from_extent(0.0, nx * h, 0.0, ny * h, h)
    blocked = np.ones((ny, nx), bool)
    blocked[1:3, :] = False  # south corridor
    blocked[6:8, :] = False  # north corridor
    blocked[:, :2] = False  # a hall at each end joins them
    blocked[:, -2:] = False
    sc = Scenario(
        name="corridors",
        description="two corridors",
        grid=grid,
        blocked=blocked,
        opaque=blocked.copy(),
        model=Model(kind="exposure", eta=3.0, backend=backend),
        pairs=(
            Pair(start=grid.centre(4, 0), target=grid.centre(4, nx - 1)),
            Pair(start=grid.centre(0, 0), target=grid.centre(4, nx - 1)),
            Pair(start=grid.centre(8, 1), target=grid.centre(0, nx - 1)),
        ),
        placement=PlacementRules(count=2),
    )
    sc = validate(sc)
    # a camera at a corridor's west mouth looking east sees the whole corridor
    south = Camera(0.5 * h, 2.0 * h, 0.0, 20.0, 100.0)
    north = Camera(0.5 * h, 7.0 * h, 0.0, 20.0, 100.0)
    away = Camera(0.5 * h, 4.5 * h, 90.0, 10.0, 0.6)
    return sc, south, north, away


@pytest.mark.parametrize("backend", BACKENDS)
def test_moves_that_close_and_open_a_whole_corridor(backend):
    sc, south, north, away = _corridors(backend)
    fast, full = Evaluator(sc), Evaluator(sc, full_fields=True)
    seq = [(away, away), (south, away), (south, north), (away, north), (away, away), (north, south)]
    seen = []
    for layout in seq * 2:
        a, b = fast.evaluate(layout), full.evaluate(layout)
        assert np.array_equal(a.values, b.values)
        for pa, pb in zip(a.path_cells(), b.path_cells(), strict=True):
            assert np.array_equal(pa, pb)
        # which corridor the first pair takes follows the cameras
        rows = set(a.path_cells()[0][:, 0].tolist())
        seen.append(bool(rows & {1, 2}))
        v = a.coverage
        assert v[1:3, 4:-4].all() == (south in layout)
        assert v[6:8, 4:-4].all() == (north in layout)
    assert True in seen and False in seen  # both corridors were used


def test_lazy_fields_match_the_evaluation_and_pickle():
    rng = np.random.default_rng(11)
    sc = _plan(rng, 16, 22, 0.5, "dijkstra8", 2.0, n_fixed=1)
    ev = Evaluator(sc)
    e = ev.evaluate([_camera(rng, sc.grid, sc.blocked) for _ in range(3)])
    assert len(e.fields) == len(sc.pairs)
    # pairs 0 and 2 share a target and so one field
    assert e.fields[0] is e.fields[2]
    paths = e.paths()
    for f, s, value, p in zip(e.fields, e.start_cells, e.values, paths, strict=True):
        assert f.values[s] == value
        assert np.array_equal(f.path(s), p)
    back = pickle.loads(pickle.dumps(e))
    assert np.array_equal(back.values, e.values)
    assert isinstance(back.fields, tuple)
    for pa, pb in zip(back.paths(), paths, strict=True):
        assert np.array_equal(pa, pb)


def test_evaluate_coverage_without_the_fixed_cameras_is_still_exact():
    # the A* heuristic assumes v contains the fixed cameras' scopes; a mask that does not
    # takes the early-exit Dijkstra instead
    rng = np.random.default_rng(3)
    sc = _plan(rng, 14, 20, 0.5, "dijkstra16", 4.0, n_fixed=3)
    fast, full = Evaluator(sc), Evaluator(sc, full_fields=True)
    assert fast.fixed_mask.any()
    for v in (np.zeros(sc.grid.shape, bool), ~fast.fixed_mask, fast.fixed_mask.copy()):
        a, b = fast.evaluate_coverage(v), full.evaluate_coverage(v)
        assert np.array_equal(a.values, b.values)
        for pa, pb in zip(a.path_cells(), b.path_cells(), strict=True):
            assert np.array_equal(pa, pb)


def test_hot_path_layout_updates_match_a_fresh_evaluator():
    # per-slot swaps, repeated poses, swapped slots, a change of length: coverage and values
    # equal those of a new evaluator that sees the layout once
    rng = np.random.default_rng(5)
    sc = _plan(rng, 15, 18, 0.5, "dijkstra8", 1.5, n_fixed=1)
    ev = Evaluator(sc)
    pool = [_camera(rng, sc.grid, sc.blocked) for _ in range(6)]
    layout = pool[:3]
    for step in range(60):
        r = rng.random()
        layout = list(layout)
        if r < 0.5:
            layout[int(rng.integers(len(layout)))] = pool[int(rng.integers(len(pool)))]
        elif r < 0.7 and len(layout) > 1:
            i, j = rng.choice(len(layout), 2, replace=False)
            layout[i], layout[j] = layout[j], layout[i]
        elif r < 0.85:
            layout.append(pool[int(rng.integers(len(pool)))])
        elif len(layout) > 1:
            layout.pop(int(rng.integers(len(layout))))
        # an equal camera that is not the same object
        if step % 7 == 0:
            c = layout[0]
            layout[0] = Camera(c.x, c.y, c.heading, c.aperture, c.range)
        e = ev.evaluate(layout)
        ref = Evaluator(sc).evaluate(layout)
        assert np.array_equal(e.coverage, ref.coverage)
        assert np.array_equal(e.values, ref.values)
        assert np.array_equal(ev.coverage_mask(layout), ref.coverage)


def test_goal_directed_must_be_a_bool():
    sc = _plan(np.random.default_rng(0), 8, 8, 0.5, "dijkstra8", 1.0)
    with pytest.raises(PlacementInputError, match="goal_directed"):
        Evaluator(sc, goal_directed="yes")


def test_annealing_is_the_same_bit_for_bit_with_and_without_goal_directed_solves():
    from placement.solvers import Problem, registry

    rng = np.random.default_rng(9)
    sc = _plan(rng, 18, 24, 0.5, "dijkstra8", 2.0, n_fixed=1)
    runs = []
    for goal in (True, False):
        ev = Evaluator(sc, goal_directed=goal)
        # the mixed move proposes path-guided moves, which read the paths
        sa = registry.create("sa", move="mixed")
        r = sa.solve(Problem(ev, count=3), budget=150, rng=np.random.default_rng(4))
        runs.append(r)
    a, b = runs
    assert a.objective == b.objective
    assert a.layout == b.layout
    assert a.history.equals(b.history)


# ---------------------------------------------------------------------- incremental
@pytest.mark.parametrize("backend", BACKENDS)
def test_incremental_values_equal_the_full_solve_on_a_thousand_random_moves(backend):
    # small plans, so that many of the moves leave some target's search untouched (kept)
    # and many do not; fixed cameras and pairs sharing targets throughout
    rng = np.random.default_rng({"dijkstra4": 21, "dijkstra8": 22, "dijkstra16": 23}[backend])
    moves = kept = 0
    while moves < 1000:
        ny, nx = (int(a) for a in rng.integers(10, 26, 2))
        eta = float(rng.choice([0.5, 2.0, 6.0]))
        sc = _plan(rng, ny, nx, 0.5, backend, eta, n_fixed=int(rng.integers(0, 3)))
        inc, full = Evaluator(sc), Evaluator(sc, full_fields=True)
        try:
            full.J0  # noqa: B018 - unreachable pairs make a new plan
        except UnreachableError:
            continue
        assert inc.incremental and inc.goal_solver is not None
        layout = [_camera(rng, sc.grid, sc.blocked) for _ in range(3)]
        for _ in range(50):
            k = int(rng.integers(1, 3))  # one or two cameras move
            for i in rng.choice(3, size=k, replace=False):
                layout[int(i)] = _camera(rng, sc.grid, sc.blocked)
            a, b = inc.evaluate(layout), full.evaluate(layout)
            assert np.array_equal(a.values, b.values)
            assert a.objective == b.objective
            for pa, pb in zip(a.path_cells(), b.path_cells(), strict=True):
                assert np.array_equal(pa, pb)
            moves += 1
        kept += inc.goal_solver.reuses
    assert kept > 50  # the incremental path was taken, often


@pytest.mark.parametrize("backend", BACKENDS)
def test_incremental_corridor_moves_and_revisits(backend):
    # shutting and opening a whole corridor, and going back to earlier layouts (an annealing
    # run's rejected proposals), through the incremental path
    sc, south, north, away = _corridors(backend)
    far = Camera(0.25, 0.25, 225.0, 10.0, 0.3)  # sees its own cell only, near no search
    inc, full = Evaluator(sc), Evaluator(sc, full_fields=True)
    seq = [(away, away), (south, away), (away, away), (south, north), (far, north),
           (away, north), (far, away), (away, far), (north, south), (north, far)]  # fmt: skip
    for layout in seq * 3:
        a, b = inc.evaluate(layout), full.evaluate(layout)
        assert np.array_equal(a.values, b.values)
        for pa, pb in zip(a.path_cells(), b.path_cells(), strict=True):
            assert np.array_equal(pa, pb)
    assert inc.goal_solver.reuses > 0 and inc.goal_solver.searches > 0


def test_a_kept_search_is_the_search_itself():
    # the reuse test against its reason: when a target's search is kept, searching again
    # (reuse off) on the same coverage gives the same values and paths
    rng = np.random.default_rng(31)
    sc = _plan(rng, 20, 26, 0.5, "dijkstra8", 2.0, n_fixed=1)
    ev = Evaluator(sc)
    fresh = Evaluator(sc, incremental=False)
    layout = [_camera(rng, sc.grid, sc.blocked) for _ in range(3)]
    for _ in range(80):
        layout[int(rng.integers(3))] = _camera(rng, sc.grid, sc.blocked)
        a, b = ev.evaluate(layout), fresh.evaluate(layout)
        assert np.array_equal(a.values, b.values)
        for pa, pb in zip(a.path_cells(), b.path_cells(), strict=True):
            assert np.array_equal(pa, pb)
    assert ev.goal_solver.reuses > 0
    assert fresh.goal_solver.reuses == 0


def test_incremental_must_be_a_bool():
    sc = _plan(np.random.default_rng(0), 8, 8, 0.5, "dijkstra8", 1.0)
    with pytest.raises(PlacementInputError, match="incremental"):
        Evaluator(sc, incremental=1)


@pytest.mark.parametrize("move", ["mixed", "resample"])
def test_annealing_is_the_same_bit_for_bit_with_and_without_the_incremental_path(move):
    from placement.solvers import Problem, registry

    rng = np.random.default_rng(12)
    sc = _plan(rng, 18, 24, 0.5, "dijkstra16", 1.5, n_fixed=2)
    runs = []
    for inc in (True, False):
        ev = Evaluator(sc, incremental=inc)
        sa = registry.create("sa", move=move)
        runs.append(sa.solve(Problem(ev, count=3), budget=150, rng=np.random.default_rng(8)))
        if inc:
            assert ev.goal_solver.reuses > 0
    a, b = runs
    assert a.objective == b.objective
    assert a.layout == b.layout
    assert a.history.equals(b.history)


@pytest.mark.parametrize("backend", BACKENDS)
def test_plan_move_table_is_the_arc_list(backend):
    # the legality bits, offsets and lengths give exactly stencils.arcs' directed arcs
    from placement.hj.stencils import arcs

    rng = np.random.default_rng(2)
    free = rng.random((13, 17)) > 0.3
    plan = GraphPlan(free, backend, 0.25)
    tail, head, length = arcs(free, backend, 0.25)
    want = sorted(zip(tail.tolist(), head.tolist(), length.tolist(), strict=True))
    got = []
    for u in range(free.size):
        for k in range(plan.offsets.size):
            if (int(plan.legal[u]) >> k) & 1:
                got.append((u, u + int(plan.offsets[k]), float(plan.lengths[k])))
    assert sorted(got) == want


# ---------------------------------------------------------------------- queues, second rule
@pytest.mark.parametrize("backend", BACKENDS)
def test_astar_dial_and_auto_searches_equal_dijkstra_on_changing_coverage(backend):
    # the three searches on the same sequence of coverages (incremental calls, several
    # starts per target, unreachable starts): values and paths those of the full solve;
    # ``auto`` must have used both queues somewhere
    from placement.hj.graph import SEARCHES

    rng = np.random.default_rng({"dijkstra4": 41, "dijkstra8": 42, "dijkstra16": 43}[backend])
    modes_seen = set()
    for _ in range(25):
        ny, nx = (int(a) for a in rng.integers(6, 24, 2))
        free = rng.random((ny, nx)) > rng.uniform(0.0, 0.35)
        fc = np.argwhere(free)
        if len(fc) < 6:
            continue
        eta = float(rng.choice([0.0, 0.8, 2.0, 6.0]))
        h = float(rng.choice([0.25, 0.5, 1.0]))
        sel = fc[rng.choice(len(fc), size=6, replace=False)]
        groups = [(tuple(sel[0]), [tuple(x) for x in sel[1:4]]), (tuple(sel[4]), [tuple(sel[5])])]
        base = (rng.random((ny, nx)) < 0.1) & free
        plan = GraphPlan(free, backend, h)
        solvers = {s: GoalSolver(plan, groups, eta, base, search=s) for s in SEARCHES}
        v = base.copy()
        for _ in range(12):
            # a camera-like change: a random block of cells gains or loses its view
            y, x = rng.integers(0, ny), rng.integers(0, nx)
            v[y : y + 3, x : x + 3] = rng.random() < 0.5
            v |= base
            v &= free
            refs = {t: dijkstra_grid(free, v, eta, h, t, backend)[0] for t, _ in groups}
            want = [refs[t][s] for t, ss in groups for s in ss]
            for name, solver in solvers.items():
                values, flat, ptr = solver.solve(v)
                assert np.array_equal(values, np.array(want)), name
                j = 0
                for t, ss in groups:
                    for s in ss:
                        p = flat[ptr[j] : ptr[j + 1]]
                        if np.isfinite(refs[t][s]):
                            assert np.array_equal(p, canonical_path(refs[t], v, plan, eta, t, s))
                        else:
                            assert p.size == 0
                        j += 1
                if name == "auto":
                    at = solver._mode_at
                    modes_seen.update(solver._ints[at : at + len(groups)].tolist())
    assert modes_seen == {0, 1}


def test_search_must_be_known():
    plan = GraphPlan(np.ones((4, 4), bool), "dijkstra8", 1.0)
    with pytest.raises(ValueError, match="search"):
        GoalSolver(plan, [((0, 0), [(3, 3)])], 1.0, search="bfs")


@pytest.mark.parametrize("search", ["astar", "dial"])
def test_a_gain_next_to_the_path_keeps_the_search_and_a_gain_on_it_does_not(search):
    # the second reuse rule: a cell next to the path (so read by the search: the first rule
    # cannot keep it) gains a view; the path and the values stay, and nothing is searched.
    # Back to the record's own coverage: kept. A gain on the path, or the loss of a view the
    # search read, searches again.
    ny, nx = 7, 16
    free = np.ones((ny, nx), bool)
    plan = GraphPlan(free, "dijkstra8", 0.5)
    target, start = (3, 0), (3, nx - 1)
    solver = GoalSolver(plan, [(target, [start])], 2.0, search=search)
    v = np.zeros((ny, nx), bool)
    v[0, :] = True  # a watched edge row
    steps = []
    for step in range(5):
        if step == 1:
            path = set(solver.solve(v)[1].tolist())
            # a cell beside the path: a neighbour of a path cell, not on it
            beside = next(
                (iy + 1, ix)
                for iy, ix in (divmod(p, nx) for p in sorted(path))
                if 0 < ix < nx - 1 and iy + 1 < ny and (iy + 1) * nx + ix not in path
            )
            v[beside] = True
        elif step == 2:
            v[beside] = False
        elif step == 3:
            v[target] = True  # the target is on every path
        elif step == 4:
            v[target] = False
        before = (solver.searches, solver.reuses)
        values, flat, _ = solver.solve(v)
        ref, _ = dijkstra_grid(free, v, 2.0, 0.5, target, "dijkstra8")
        assert values[0] == ref[start]
        assert np.array_equal(flat, canonical_path(ref, v, plan, 2.0, target, start))
        steps.append((solver.searches - before[0], solver.reuses - before[1]))
    assert steps == [(1, 0), (0, 1), (0, 1), (1, 0), (1, 0)]


def test_split_searches_starts_apart_by_their_distances_and_gives_the_same_answers():
    # an open 9 x 31 plan, the target in the middle: two starts to the west, 2 cells apart
    # (nearer each other than to the target: one search), one to the east (its own)
    from placement.hj.graph import SPLIT_RATIO

    ny, nx = 9, 31
    free = np.ones((ny, nx), bool)
    plan = GraphPlan(free, "dijkstra8", 0.5)
    target = (4, 15)
    starts = [(4, 0), (6, 1), (4, 30)]
    v = np.zeros((ny, nx), bool)
    v[2:7, 8:10] = True
    v[3:5, 20:23] = True
    whole = GoalSolver(plan, [(target, starts)], 2.0)
    parts = GoalSolver(plan, [(target, starts)], 2.0, split=SPLIT_RATIO)
    assert whole.groups == [(target, starts)]
    assert parts.groups == [(target, [(4, 0), (6, 1)]), (target, [(4, 30)])]
    ref, _ = dijkstra_grid(free, v, 2.0, 0.5, target, "dijkstra8")
    for solver in (whole, parts):
        values, flat, ptr = solver.solve(v)
        order = [s for _, ss in solver.groups for s in ss]
        assert np.array_equal(values, np.array([ref[s] for s in order]))
        for j, s in enumerate(order):
            assert np.array_equal(
                flat[ptr[j] : ptr[j + 1]], canonical_path(ref, v, plan, 2.0, target, s)
            )
    # ratio 0: every start alone
    alone = GoalSolver(plan, [(target, starts)], 2.0, split=0.0)
    assert [ss for _, ss in alone.groups] == [[s] for s in starts]
    with pytest.raises(ValueError, match="split"):
        GoalSolver(plan, [(target, starts)], 2.0, split=-1.0)


@pytest.mark.parametrize("backend", BACKENDS)
def test_long_runs_of_kept_records_stay_exact(backend):
    # single cells gain and lose their view at random, many calls in a row: records kept by
    # the second rule (not current) are compared through their dirty lists for many calls;
    # every answer must be the full solve's
    rng = np.random.default_rng({"dijkstra4": 51, "dijkstra8": 52, "dijkstra16": 53}[backend])
    ny, nx = 14, 40
    free = np.ones((ny, nx), bool)
    free[3:11, 12:14] = False
    free[0:9, 26:28] = False
    plan = GraphPlan(free, backend, 0.5)
    groups = [((7, 0), [(7, 39)]), ((0, 20), [(13, 20), (13, 5)])]
    solver = GoalSolver(plan, groups, 2.0, search="auto")
    v = np.zeros((ny, nx), bool)
    fc = np.argwhere(free)
    for _ in range(300):
        for _ in range(int(rng.integers(1, 4))):
            iy, ix = fc[rng.integers(len(fc))]
            v[iy, ix] = not v[iy, ix]
        values, flat, ptr = solver.solve(v)
        j = 0
        for t, ss in groups:
            ref, _ = dijkstra_grid(free, v, 2.0, 0.5, t, backend)
            for s in ss:
                assert values[j] == ref[s]
                assert np.array_equal(
                    flat[ptr[j] : ptr[j + 1]], canonical_path(ref, v, plan, 2.0, t, s)
                )
                j += 1
    assert solver.reuses > 100 and solver.searches > 100


def _ways(solver):
    """Per target ``(way, cost1, cost2)`` of a solver (way 1: two-way; costs -1: never)."""
    T, at = len(solver.groups), solver._way_at
    ints = solver._ints
    return [(int(ints[at + t]), int(ints[at + T + t]), int(ints[at + 2 * T + t])) for t in range(T)]


@pytest.mark.parametrize("backend", BACKENDS)
def test_twoway_search_equals_dijkstra_on_random_plans_and_moves(backend):
    # random plans and many random coverage changes: the two-way search (alone, and as auto
    # picks it) gives the full solve's values bit for bit and its canonical paths; the
    # targets are shared by several single-start groups and by one group of two starts, one
    # start is the target itself, and some plans wall a start off
    rng = np.random.default_rng({"dijkstra4": 71, "dijkstra8": 72, "dijkstra16": 73}[backend])
    ran = 0
    for _ in range(6):
        ny, nx = (int(a) for a in rng.integers(8, 26, 2))
        free = rng.random((ny, nx)) > 0.2
        if rng.random() < 0.3:
            free[:, nx // 2] = False  # a wall: some starts are cut off from their targets
        fc = np.argwhere(free)
        if len(fc) < 6:
            continue
        eta = float(rng.choice([0.0, 1.0, 2.0, 6.0]))
        h = float(rng.choice([0.25, 0.5, 1.0]))
        c = [tuple(int(a) for a in x) for x in fc[rng.choice(len(fc), size=6, replace=False)]]
        groups = [(c[0], [c[1]]), (c[0], [c[2]]), (c[3], [c[4], c[5]]), (c[4], [c[4]]),
                  (c[5], [c[0]])]  # fmt: skip
        base = (rng.random((ny, nx)) < 0.1) & free
        plan = GraphPlan(free, backend, h)
        solvers = {s: GoalSolver(plan, groups, eta, base, search=s) for s in ("twoway", "auto")}
        v = base.copy()
        for step in range(40):
            if step % 10 == 9:
                v[:, nx // 3] = not v[0, nx // 3]  # a whole corridor seen, then unseen
            else:
                y, x = rng.integers(0, ny), rng.integers(0, nx)
                v[y : y + 3, x : x + 3] = rng.random() < 0.5
            v |= base
            v &= free
            refs = {t: dijkstra_grid(free, v, eta, h, t, backend)[0] for t, _ in groups}
            want = np.array([refs[t][s] for t, ss in groups for s in ss])
            for name, solver in solvers.items():
                values, flat, ptr = solver.solve(v)
                assert np.array_equal(values, want), name
                j = 0
                for t, ss in groups:
                    for s in ss:
                        p = flat[ptr[j] : ptr[j + 1]]
                        if np.isfinite(refs[t][s]):
                            assert np.array_equal(p, canonical_path(refs[t], v, plan, eta, t, s))
                        else:
                            assert p.size == 0
                        j += 1
        # the two-way search really ran on the reachable single-start targets of both
        for name, solver in solvers.items():
            for (t, ss), (_, _, cost2) in zip(solver.groups, _ways(solver), strict=True):
                reachable = len(ss) == 1 and ss[0] != t and np.isfinite(refs[t][ss[0]])
                if reachable:
                    assert cost2 >= 0, name
                    ran += 1
                elif len(ss) > 1 or ss[0] == t:
                    assert cost2 == -1, name
    assert ran > 0


def test_twoway_search_is_chosen_where_the_cameras_guard_the_start():
    # an open 24 x 60 hall, the start at the east end inside a watched band, the target at
    # the west end: every route from the start pays for the band, so A* from the target
    # (whose heuristic knows no camera) settles every cell with a detour below that price,
    # most of the hall, while A* from the start finds most cells dearer than the price and
    # phase 2 settles the straight corridor. auto measures both and keeps the two-way search;
    # same answers as the full solve
    ny, nx = 24, 60
    free = np.ones((ny, nx), bool)
    plan = GraphPlan(free, "dijkstra8", 0.5)
    target, start = (12, 0), (12, nx - 1)
    v = np.zeros((ny, nx), bool)
    v[:, 45:] = True
    solvers = {s: GoalSolver(plan, [(target, [start])], 4.0, search=s)
               for s in ("astar", "twoway", "auto")}  # fmt: skip
    ref, _ = dijkstra_grid(free, v, 4.0, 0.5, target, "dijkstra8")
    path = canonical_path(ref, v, plan, 4.0, target, start)
    for _ in range(3):
        for solver in solvers.values():
            values, flat, _ = solver.solve(v, reuse=False)
            assert values[0] == ref[start]
            assert np.array_equal(flat, path)
    astar_cells = _ways(solvers["astar"])[0][1]
    twoway_cells = _ways(solvers["twoway"])[0][2]
    assert twoway_cells < astar_cells
    assert _ways(solvers["auto"])[0][0] == 1


def test_twoway_phase_two_settles_only_the_cheapest_corridor():
    # a 1-cell-wide corridor (dijkstra4, no cameras): every cell between the two ends is on
    # the only path, so phase 2 settles exactly those cells and nothing behind the target;
    # phase 1 pops the same cells, once each (its heuristic is exact on a corridor, and
    # nothing is improved after its pop): the weighted count is 55 per bucket pop
    ny, nx = 3, 20
    free = np.zeros((ny, nx), bool)
    free[1, :] = True
    plan = GraphPlan(free, "dijkstra4", 1.0)
    target, start = (1, 5), (1, 15)
    solver = GoalSolver(plan, [(target, [start])], 1.0, search="twoway")
    values, flat, _ = solver.solve(np.zeros((ny, nx), bool))
    assert values[0] == 10.0
    assert flat.tolist() == [1 * nx + x for x in range(15, 4, -1)]
    assert _ways(solver)[0][2] == 55 * (11 + 11)


@pytest.mark.parametrize("backend", BACKENDS)
def test_astar_in_buckets_equals_the_full_solve_with_several_starts(backend):
    # auto's A* keeps its queue in buckets of g + h and corrects labels inside a bucket;
    # with several starts per target (searched together: no split), large and small eta,
    # and random views every call, every value and path is the full solve's, the same as
    # the heap A*'s; and auto's searches ran in buckets (its one-way counts are weighted 55
    # per pop, the heap's 100)
    rng = np.random.default_rng({"dijkstra4": 81, "dijkstra8": 82, "dijkstra16": 83}[backend])
    for eta in (0.5, 8.0):
        ny, nx = 18, 30
        free = rng.random((ny, nx)) > 0.15
        fc = [tuple(int(a) for a in x) for x in np.argwhere(free)]
        pick = rng.choice(len(fc), size=7, replace=False)
        c = [fc[i] for i in pick]
        groups = [(c[0], [c[1], c[2], c[3]]), (c[4], [c[5], c[6]])]
        plan = GraphPlan(free, backend, 0.5)
        auto = GoalSolver(plan, groups, eta, search="auto")
        heap = GoalSolver(plan, groups, eta, search="astar")
        v = np.zeros((ny, nx), bool)
        for _ in range(25):
            v ^= (rng.random((ny, nx)) < 0.05) & free
            a = auto.solve(v, reuse=False)
            b = heap.solve(v, reuse=False)
            j = 0
            for t, ss in groups:
                ref, _ = dijkstra_grid(free, v, eta, 0.5, t, backend)
                for s in ss:
                    assert a[0][j] == ref[s] and b[0][j] == ref[s]
                    if np.isfinite(ref[s]):
                        want = canonical_path(ref, v, plan, eta, t, s)
                        assert np.array_equal(a[1][a[2][j] : a[2][j + 1]], want)
                        assert np.array_equal(b[1][b[2][j] : b[2][j + 1]], want)
                    j += 1
        for (_, c1, _), (_, h1, _) in zip(_ways(auto), _ways(heap), strict=True):
            assert c1 > 0 and c1 % 55 == 0 and h1 % 100 == 0


@pytest.mark.parametrize("search", ["auto", "twoway", "dial"])
def test_a_start_walled_off_from_its_target_ends_the_search_on_an_empty_queue(search):
    # a wall splits the plan: one start of the first target lies beyond it (the search never
    # reaches it, so the queue runs dry instead of the stop bound ending it), the second
    # target is on the far side with its only start; values and paths are the full solve's
    # (inf and none for the walled-off start) on every call, with and without reuse
    rng = np.random.default_rng(91)
    ny, nx = 16, 24
    free = rng.random((ny, nx)) > 0.1
    free[:, 11] = False
    left = [tuple(int(a) for a in x) for x in np.argwhere(free[:, :11])]
    right = [(int(a), int(b) + 12) for a, b in np.argwhere(free[:, 12:])]
    pl = rng.choice(len(left), size=3, replace=False)
    pr = rng.choice(len(right), size=3, replace=False)
    groups = [
        (left[pl[0]], [left[pl[1]], right[pr[0]], left[pl[2]]]),
        (right[pr[1]], [right[pr[2]]]),
    ]
    plan = GraphPlan(free, "dijkstra8", 0.5)
    solver = GoalSolver(plan, groups, 2.0, search=search)
    v = np.zeros((ny, nx), bool)
    for step in range(30):
        v ^= (rng.random((ny, nx)) < 0.06) & free
        values, paths, ptr = solver.solve(v, reuse=step % 3 != 0)
        j = 0
        for t, ss in groups:
            ref, _ = dijkstra_grid(free, v, 2.0, 0.5, t, "dijkstra8")
            for s in ss:
                assert values[j] == ref[s]
                if np.isfinite(ref[s]):
                    want = canonical_path(ref, v, plan, 2.0, t, s)
                    assert np.array_equal(paths[ptr[j] : ptr[j + 1]], want)
                else:
                    assert ptr[j + 1] == ptr[j]
                j += 1
