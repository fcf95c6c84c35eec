"""The boxes an annealing step confines its work to: scope boxes, the coverage swap in them,
the A* solver's changed-cell scan in them, and the evaluator that promises them."""

from __future__ import annotations

import numpy as np
import pytest

from placement.camera import Camera
from placement.coverage import Coverage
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
    # cell): the box the fill reports is the mask's own; a mask the cache let go of, a view
    # of a stored mask and a foreign array are measured instead; clear() forgets the boxes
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
            assert cache.box(m) == _box_by_cells(m)
            held.append(m)
        assert len(cache._boxes) == len(cache) == 3  # evicted masks left no box behind
        for m in held:
            assert cache.box(m) == _box_by_cells(m)
            assert cache.box(m.view()) == _box_by_cells(m)
        cache.clear()
        assert not cache._boxes
        assert cache.box(held[-1]) == _box_by_cells(held[-1])


def test_replace_in_equals_replace_trusted_over_many_swaps():
    # scopes of real cameras, swapped in and out, overlapping or disjoint, the same scope
    # twice: counts and union those of the full pass, cell for cell
    rng = np.random.default_rng(2)
    grid, blocked = _cache_case(rng, 23, 31)
    cache = ScopeCache(grid, blocked, ~blocked)
    pool = [cache.stored(_camera(rng, grid, blocked)) for _ in range(15)]
    pool.append(np.zeros(grid.shape, bool))  # an empty scope
    slots = [pool[i] for i in rng.choice(len(pool), 4, replace=False)]
    a, b = Coverage.from_masks(slots, grid.shape), Coverage.from_masks(slots, grid.shape)
    for _ in range(300):
        i = int(rng.integers(len(slots)))
        new = pool[int(rng.integers(len(pool)))]
        a.replace_trusted(slots[i], new)
        b.replace_in(slots[i], new, cache.box(slots[i]), cache.box(new))
        slots[i] = new
        assert np.array_equal(a.counts, b.counts)
        assert np.array_equal(a.union, b.union)
    assert np.array_equal(b.counts, Coverage.from_masks(slots, grid.shape).counts)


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
    with pytest.raises(ValueError, match="at most"):
        solver.solve(v, boxes=[(0, 1, 0, 1)] * (MAX_BOXES + 1))
    values, _, _ = solver.solve(v, boxes=[])  # nothing changed: a promise kept
    assert values[0] == dijkstra_grid(np.ones((6, 8), bool), v, 1.0, 1.0, (0, 0))[0][5, 7]


def test_evaluator_on_the_boxes_equals_a_fresh_evaluator_whatever_comes_between():
    # the A* evaluator (plans above the prefix solver's size are searched so; forced here):
    # one or two cameras moved per step, a camera added or dropped, and between steps
    # calls that solve other coverages on the same solver (evaluate_coverage, the bounds of a
    # copy) or change the coverage without a solve (coverage_mask): every value is that of
    # a new evaluator seeing the layout once, so no promise outlives a foreign solve
    rng = np.random.default_rng(6)
    for _ in range(4):
        sc = _plan(rng, 26, 34, 0.5, "dijkstra8", 2.0, n_fixed=1)
        ev = Evaluator(sc, search="astar")
        try:
            ev.J0  # noqa: B018 - a pair cut off makes a new plan
        except Exception:  # noqa: BLE001
            continue
        layout = [_camera(rng, sc.grid, sc.blocked) for _ in range(3)]
        for step in range(80):
            r = rng.random()
            if r < 0.75 or len(layout) < 2:
                k = int(rng.integers(1, 3)) if len(layout) > 1 else 1
                for i in rng.choice(len(layout), size=k, replace=False):
                    layout[int(i)] = _camera(rng, sc.grid, sc.blocked)
            elif r < 0.85:
                layout.append(_camera(rng, sc.grid, sc.blocked))
            else:
                layout.pop(int(rng.integers(len(layout))))
            e = ev.evaluate(tuple(layout))
            ref = Evaluator(sc, search="astar").evaluate(tuple(layout))
            assert np.array_equal(e.values, ref.values), step
            for pa, pb in zip(e.path_cells(), ref.path_cells(), strict=True):
                assert np.array_equal(pa, pb)
            q = rng.random()
            if q < 0.15:
                # another coverage solved in between: the solver's last coverage is not ours
                seen = (rng.random(sc.grid.shape) < 0.5) | ev.fixed_mask
                other = ev.evaluate_coverage(seen)
                assert np.isfinite(other.objective)
            elif q < 0.25:
                ev.coverage_mask(tuple(_camera(rng, sc.grid, sc.blocked) for _ in range(2)))
        assert ev.goal_solver.reuses > 0
