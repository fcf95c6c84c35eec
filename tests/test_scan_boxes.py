"""The boxes an annealing step confines its work to: scope boxes, the coverage swap in them,
the A* solver's changed-cell scan in them, and the evaluator that promises them."""

from __future__ import annotations

import copy
import gc
import math
import pickle
from dataclasses import replace

import numpy as np
import pytest

from placement.camera import Camera
from placement.coverage import Coverage
from placement.errors import PlacementInputError, UnreachableError
from placement.grid import Grid
from placement.hj.graph import MAX_BOXES, GoalSolver, GraphPlan, dijkstra_grid
from placement.objective import _MAX_DIRTY, Evaluator, _dirty_add
from placement.visibility import ScopeCache, mask_box
from tests.test_goal_directed import _camera, _plan


def _box_by_cells(mask):
    cells = np.argwhere(mask)
    if cells.size == 0:
        return (0, 0, 0, 0)
    (r0, c0), (r1, c1) = cells.min(axis=0), cells.max(axis=0)
    return (int(r0), int(r1) + 1, int(c0), int(c1) + 1)


def test_mask_box_is_the_bounding_box_of_the_set_cells():
    rng = np.random.default_rng(0)
    masks = [np.zeros((5, 7), bool), np.ones((5, 7), bool)]
    one = np.zeros((5, 7), bool)
    one[4, 0] = True
    masks.append(one)
    for _ in range(200):
        ny, nx = (int(a) for a in rng.integers(1, 12, 2))
        masks.append(rng.random((ny, nx)) < rng.uniform(0.0, 0.3))
    for m in masks:
        assert mask_box(m) == _box_by_cells(m)


def _cache_case(rng, ny, nx, h=0.5):
    grid = Grid.from_extent(0.0, nx * h, 0.0, ny * h, h)
    blocked = np.zeros((ny, nx), bool)
    for _ in range(int(rng.integers(0, 6))):
        y, x = rng.integers(0, ny), rng.integers(0, nx)
        blocked[y : y + int(rng.integers(1, 4)), x : x + int(rng.integers(1, 4))] = True
    return grid, blocked


def test_scope_cache_boxes_are_the_masks_tight_boxes_stored_or_evicted():
    # cameras of every kind (narrow and full circle, short and unlimited range, on an edge
    # cell): the box the fill reports is the mask's own; the scope of a camera the cache let
    # go of is measured instead; clear() forgets the boxes; a copy of the cache keeps them
    rng = np.random.default_rng(1)
    for _ in range(30):
        ny, nx = (int(a) for a in rng.integers(4, 30, 2))
        grid, blocked = _cache_case(rng, ny, nx)
        cache = ScopeCache(grid, blocked, ~blocked, maxsize=3)
        held = []
        for _ in range(12):
            cam = _camera(rng, grid, blocked)
            if rng.random() < 0.3:
                cam = Camera(cam.x, cam.y, cam.heading, cam.aperture, float("inf"))
            m = cache.stored(cam)
            assert cache.box(cam, m) == _box_by_cells(m)
            held.append((cam, m))
        assert len(cache._boxes) == len(cache) == 3  # evicted scopes left no box behind
        for cam, m in held:
            assert cache.box(cam, m) == _box_by_cells(m)
        twin = pickle.loads(pickle.dumps(cache))
        for cam, m in held[-3:]:
            assert twin.box(cam, twin.stored(cam)) == _box_by_cells(m)
        cache.clear()
        assert not cache._boxes
        assert cache.box(*held[-1]) == _box_by_cells(held[-1][1])


def test_replace_in_equals_replace_trusted_over_many_swaps():
    # scopes of real cameras, swapped in and out, overlapping or disjoint, the same scope
    # twice: counts and union those of the full pass, cell for cell
    rng = np.random.default_rng(2)
    grid, blocked = _cache_case(rng, 23, 31)
    cache = ScopeCache(grid, blocked, ~blocked)
    cams = [_camera(rng, grid, blocked) for _ in range(15)]
    pool = [(c, cache.stored(c)) for c in cams]
    # an empty scope (a camera the cache has not seen: its mask is measured)
    pool.append((Camera(0.1, 0.1, 0.0, 10.0, 0.01), np.zeros(grid.shape, bool)))
    slots = [pool[i] for i in rng.choice(len(pool), 4, replace=False)]
    a = Coverage.from_masks([m for _, m in slots], grid.shape)
    b = Coverage.from_masks([m for _, m in slots], grid.shape)
    for _ in range(300):
        i = int(rng.integers(len(slots)))
        new = pool[int(rng.integers(len(pool)))]
        a.replace_trusted(slots[i][1], new[1])
        b.replace_in(slots[i][1], new[1], cache.box(*slots[i]), cache.box(*new))
        slots[i] = new
        assert np.array_equal(a.counts, b.counts)
        assert np.array_equal(a.union, b.union)
    assert np.array_equal(b.counts, Coverage.from_masks([m for _, m in slots], grid.shape).counts)


def test_dirty_boxes_merge_past_the_most_the_solver_takes():
    assert _MAX_DIRTY == MAX_BOXES
    d = ()
    boxes = [(0, 2, 0, 2), (5, 6, 1, 9), (0, 0, 3, 4), (3, 4, 3, 3), (1, 3, 7, 8), (9, 10, 0, 1)]
    for b in boxes[:2]:
        d = _dirty_add(d, b)
    assert d == ((0, 2, 0, 2), (5, 6, 1, 9))
    d = _dirty_add(_dirty_add(d, boxes[2]), boxes[3])  # empty boxes add nothing
    assert d == ((0, 2, 0, 2), (5, 6, 1, 9))
    d = _dirty_add(_dirty_add(d, boxes[4]), (2, 3, 2, 3))
    assert len(d) == 4
    d = _dirty_add(d, boxes[5])  # a fifth: one box holding all
    assert d == ((0, 10, 0, 9),)
    assert _dirty_add(None, (0, 1, 0, 1)) is None


@pytest.mark.parametrize("backend", ["dijkstra4", "dijkstra8", "dijkstra16"])
def test_goal_solver_scanning_boxes_equals_scanning_the_plan(backend):
    # camera-like changes (blocks of cells gaining or losing their view, one to three per
    # call, sometimes none); one solver is told the changed blocks' boxes, one scans the
    # plan: values, paths and kept searches the same, and the full solve's
    rng = np.random.default_rng({"dijkstra4": 3, "dijkstra8": 4, "dijkstra16": 5}[backend])
    for _ in range(6):
        ny, nx = (int(a) for a in rng.integers(20, 45, 2))
        free = rng.random((ny, nx)) > 0.15
        fc = np.argwhere(free)
        sel = fc[rng.choice(len(fc), size=5, replace=False)]
        groups = [(tuple(sel[0]), [tuple(sel[1]), tuple(sel[2])]), (tuple(sel[3]), [tuple(sel[4])])]
        plan = GraphPlan(free, backend, 0.5)
        boxed, plain = GoalSolver(plan, groups, 2.0), GoalSolver(plan, groups, 2.0)
        v = np.zeros((ny, nx), bool)
        first = True
        for _ in range(40):
            boxes = []
            for _ in range(int(rng.integers(0, 4))):
                y, x = int(rng.integers(0, ny)), int(rng.integers(0, nx))
                hy, hx = (int(a) for a in rng.integers(1, 8, 2))
                v[y : y + hy, x : x + hx] = rng.random() < 0.6
                boxes.append((y, min(ny, y + hy), x, min(nx, x + hx)))
            v &= free
            a = boxed.solve(v, boxes=None if first else boxes)
            b = plain.solve(v)
            first = False
            for x, y in zip(a, b, strict=True):
                assert np.array_equal(x, y)
            refs = {t: dijkstra_grid(free, v, 2.0, 0.5, t, backend)[0] for t, _ in groups}
            assert np.array_equal(a[0], [refs[t][s] for t, ss in groups for s in ss])
        assert (boxed.searches, boxed.reuses) == (plain.searches, plain.reuses)
        assert boxed.reuses > 0


def test_goal_solver_refuses_boxes_off_the_plan_or_too_many():
    plan = GraphPlan(np.ones((6, 8), bool), "dijkstra8", 1.0)
    solver = GoalSolver(plan, [((0, 0), [(5, 7)])], 1.0)
    v = np.zeros((6, 8), bool)
    solver.solve(v)
    for bad in [(0, 7, 0, 8), (0, 6, 0, 9), (3, 2, 0, 8), (-1, 2, 0, 8)]:
        with pytest.raises(ValueError, match="not within"):
            solver.solve(v, boxes=[bad])
    with pytest.raises(TypeError):  # not truncated to a box that misses cells
        solver.solve(v, boxes=[(0.0, 0.9, 0.5, 8)])
    with pytest.raises(ValueError, match="at most"):
        solver.solve(v, boxes=[(0, 1, 0, 1)] * (MAX_BOXES + 1))
    values, _, _ = solver.solve(v, boxes=[])  # nothing changed: a promise kept
    assert values[0] == dijkstra_grid(np.ones((6, 8), bool), v, 1.0, 1.0, (0, 0))[0][5, 7]


def _any_camera(rng, ev, sc):
    """A camera the plan allows: often a wall mount on a cell corner or edge (the own-cell
    rule puts its cell in the scope), or with unlimited range, or with optics."""
    g = sc.grid
    while True:
        r = rng.random()
        c = _camera(rng, g, sc.blocked)
        if r < 0.25:
            ny, nx = g.shape
            x = g.xmin + int(rng.integers(0, nx + 1)) * g.h + (0.5 * g.h if rng.random() < 0.3 else 0.0)
            y = g.ymin + int(rng.integers(0, ny + 1)) * g.h
            c = Camera(x, y, float(rng.uniform(0, 360)), float(rng.uniform(5, 120)),
                       float(rng.uniform(0.3, 8)) * g.h)  # fmt: skip
        elif r < 0.35:
            c = replace(c, range=math.inf)
        elif r < 0.45:
            c = replace(c, height=float(rng.uniform(2.0, 4.0)), tilt=float(rng.uniform(20, 70)),
                        vertical_aperture=float(rng.uniform(20, 60)))  # fmt: skip
        try:
            ev.scope(c)
        except PlacementInputError:
            continue
        return c


def _same(e, ref):
    return np.array_equal(e.values, ref.values) and all(
        np.array_equal(p, q) for p, q in zip(e.path_cells(), ref.path_cells(), strict=True)
    )


@pytest.mark.parametrize("cache_size", [4096, 3])
def test_evaluator_on_the_boxes_equals_a_fresh_evaluator_whatever_comes_between(cache_size):
    # the A* evaluator (plans above the prefix solver's size are searched so; forced here)
    # through every kind of call an optimiser or a user makes: one or two cameras moved,
    # cameras added, dropped, permuted or replaced by an equal pose; and between steps calls
    # that solve other coverages on the same solver (evaluate_coverage, with and without the
    # fixed cameras' coverage), change the coverage without a solve (coverage_mask,
    # view_counts), empty the scope cache, or copy and pickle the evaluator. Every value and
    # path is that of a new evaluator seeing the layout once; a cache of three scopes makes
    # the boxes of evicted scopes be measured again
    rng = np.random.default_rng(6 + cache_size)
    plans = checked = 0
    while plans < 4:
        ny, nx = (int(a) for a in rng.integers(18, 40, 2))
        backend = str(rng.choice(["dijkstra4", "dijkstra8", "dijkstra16"]))
        sc = _plan(rng, ny, nx, 0.5, backend, float(rng.uniform(0.5, 4.0)),
                   n_pairs=int(rng.integers(2, 6)), n_fixed=int(rng.integers(0, 3)))  # fmt: skip
        ev = Evaluator(sc, search="astar", cache_size=cache_size)
        try:
            ev.J0  # noqa: B018 - a pair cut off makes a new plan
        except UnreachableError:
            continue
        plans += 1
        layout = [_any_camera(rng, ev, sc) for _ in range(int(rng.integers(1, 5)))]
        for _ in range(90):
            op = rng.random()
            if op < 0.45 or len(layout) < 2:
                k = int(rng.integers(1, 3)) if len(layout) > 1 else 1
                for i in rng.choice(len(layout), size=k, replace=False):
                    layout[int(i)] = _any_camera(rng, ev, sc)
            elif op < 0.53:
                layout.append(_any_camera(rng, ev, sc))
            elif op < 0.61:
                layout.pop(int(rng.integers(len(layout))))
            elif op < 0.64:
                rng.shuffle(layout)
            elif op < 0.67:
                layout[int(rng.integers(len(layout)))] = replace(layout[0])
            else:
                q = rng.random()
                if q < 0.15:
                    ev.evaluate_coverage((rng.random(sc.grid.shape) < 0.4) | ev.fixed_mask)
                elif q < 0.25:
                    ev.evaluate_coverage(rng.random(sc.grid.shape) < 0.4)
                elif q < 0.4:
                    ev.coverage_mask(tuple(_any_camera(rng, ev, sc) for _ in range(2)))
                elif q < 0.5:
                    ev.view_counts(tuple(layout[: int(rng.integers(0, len(layout) + 1))]))
                elif q < 0.6:
                    ev.scope_cache.clear()
                elif q < 0.7:
                    ev.evaluate(list(layout))
                elif q < 0.8:
                    ev = pickle.loads(pickle.dumps(ev))
                    gc.collect()
                elif q < 0.9:
                    ev = copy.deepcopy(ev)
                    gc.collect()
                else:
                    ev.evaluate(())
            lay = tuple(layout)
            try:
                e = ev.evaluate(lay)
            except UnreachableError:
                continue
            assert _same(e, Evaluator(sc, search="astar").evaluate(lay))
            checked += 1
    assert checked > 250


def test_copied_evaluators_keep_exact_boxes():
    # a deep copy and a pickle of an evaluator (the original let go, so that the copy's
    # scopes may take the addresses of the original's), then one camera moved: the values
    # of a new evaluator, also when the copy's small cache evicts the copied scopes
    rng = np.random.default_rng(8)
    sc = _plan(rng, 30, 36, 0.5, "dijkstra8", 2.0, n_pairs=3, n_fixed=1)
    for cache_size in (4096, 4):
        for how in ("deepcopy", "pickle"):
            ev = Evaluator(sc, search="astar", cache_size=cache_size)
            for _ in range(15):
                layout = tuple(_camera(rng, sc.grid, sc.blocked) for _ in range(3))
                ev.evaluate(layout)
                ev = copy.deepcopy(ev) if how == "deepcopy" else pickle.loads(pickle.dumps(ev))
                gc.collect()
                for _ in range(2):
                    layout = (_camera(rng, sc.grid, sc.blocked), *layout[1:])
                    fresh = Evaluator(sc, search="astar").evaluate(layout)
                    assert _same(ev.evaluate(layout), fresh)


def test_an_evaluator_given_another_coverage_scans_the_whole_plan():
    # a caller that swaps in a coverage of its own (benchmarks/bench_sa.py's scratch
    # baseline does) is not taken for the coverage the boxes were counted on
    from placement.coverage import Coverage

    rng = np.random.default_rng(9)
    sc = _plan(rng, 28, 34, 0.5, "dijkstra8", 2.0, n_pairs=3, n_fixed=1)
    ev = Evaluator(sc, search="astar")
    for _ in range(30):
        layout = tuple(_camera(rng, sc.grid, sc.blocked) for _ in range(3))
        cov = Coverage(sc.grid.shape)
        for c in ev.fixed:
            cov.add(ev.scope(c))
        ev._cov, ev._last, ev._masks = cov, (), []
        assert _same(ev.evaluate(layout), Evaluator(sc, search="astar").evaluate(layout))
