"""Graph backends (docs/model.md §4): closed forms, a scipy solve, paths and path lengths."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from placement.errors import UnreachableError
from placement.grid import Grid
from placement.hj import GRAPH_BACKENDS, solve_exposure
from placement.hj.graph import dijkstra_grid
from placement.hj.stencils import arcs
from placement.paths import exposed_length, exposure_split, path_cost, polyline_length

RTOL = 1e-12


def grid_of(ny, nx, h=1.0):
    return Grid.from_extent(0.0, nx * h, 0.0, ny * h, h)


def scipy_values(free, v, eta, h, target, backend):
    """Independent reference: scipy csgraph on the arcs of ``stencils.arcs``."""
    ny, nx = free.shape
    tail, head, length = arcs(free, backend, h)
    vf = np.asarray(v, dtype=np.float64).ravel()
    w = length * (1.0 + eta * (vf[tail] + vf[head]) / 2.0)
    g = csr_matrix((w, (tail, head)), shape=(ny * nx, ny * nx))
    return dijkstra(g, directed=True, indices=target[0] * nx + target[1]).reshape(ny, nx)


def closed_form(dx, dy, backend):
    """Empty-plan distance in cells for a displacement, by the move set's convex hull."""
    a, b = max(abs(dx), abs(dy)), min(abs(dx), abs(dy))
    if backend == "dijkstra4":
        return float(a + b)
    if backend == "dijkstra8":
        return (a - b) + b * math.sqrt(2.0)
    # dijkstra16: the unit ball is the 16-gon with vertices (1,0), (2,1)/sqrt5, (1,1)/sqrt2;
    # both cones it spans are unimodular, so the integer optimum is the gauge
    if 2 * b <= a:
        return (a - 2 * b) + b * math.sqrt(5.0)
    return (a - b) * math.sqrt(5.0) + (2 * b - a) * math.sqrt(2.0)


def edge_cost(a, b, v, eta, h):
    dx, dy = abs(int(a[1]) - int(b[1])), abs(int(a[0]) - int(b[0]))
    length = {1: h, 2: h * math.sqrt(2.0), 3: h * math.sqrt(5.0)}[dx + dy]
    return length * (1.0 + eta * (v[tuple(a)] + v[tuple(b)]) / 2.0)


def random_plan(rng, ny, nx, p_block=0.25, p_seen=0.4):
    free = rng.random((ny, nx)) > p_block
    v = (rng.random((ny, nx)) < p_seen).astype(np.float64)
    target = tuple(int(c) for c in np.argwhere(free)[rng.integers(free.sum())])
    return free, v, target


# ---------------------------------------------------------------------- closed forms
@pytest.mark.parametrize("backend", GRAPH_BACKENDS)
@pytest.mark.parametrize("seen", [False, True])
def test_empty_plan_closed_form(backend, seen):
    ny, nx, h, eta = 23, 31, 0.37, 1.7
    grid = grid_of(ny, nx, h)
    free = np.ones((ny, nx), bool)
    v = np.full((ny, nx), 1.0 if seen else 0.0)
    target = (7, 12)
    f = solve_exposure(free, v, eta, grid, target, backend)
    iy, ix = np.mgrid[0:ny, 0:nx]
    expect = (
        np.vectorize(lambda dx, dy: closed_form(dx, dy, backend))(ix - target[1], iy - target[0])
        * h
    )
    if seen:
        expect = expect * (1.0 + eta)
    np.testing.assert_allclose(f.values, expect, rtol=RTOL, atol=0)


@pytest.mark.parametrize("backend", GRAPH_BACKENDS)
def test_empty_plan_matches_scipy(backend):
    ny, nx, h = 17, 13, 0.5
    free = np.ones((ny, nx), bool)
    v = np.zeros((ny, nx))
    d, _ = dijkstra_grid(free, v, 2.0, h, (3, 4), backend)
    np.testing.assert_allclose(d, scipy_values(free, v, 2.0, h, (3, 4), backend), rtol=RTOL)


def test_closed_form_sanity():
    # the 16-neighbour formula itself: (2,1) is one knight move, (3,3) three diagonals
    assert closed_form(2, 1, "dijkstra16") == math.sqrt(5.0)
    assert closed_form(3, 3, "dijkstra16") == pytest.approx(3 * math.sqrt(2.0))
    assert closed_form(3, 2, "dijkstra16") == pytest.approx(math.sqrt(5.0) + math.sqrt(2.0))


# ---------------------------------------------------------------------- independent solver
@pytest.mark.parametrize("backend", GRAPH_BACKENDS)
@pytest.mark.parametrize("seed", range(6))
def test_random_plans_match_scipy(backend, seed):
    rng = np.random.default_rng(seed)
    ny, nx = (int(n) for n in rng.integers(4, 45, 2))
    free, v, target = random_plan(rng, ny, nx)
    h = float(rng.uniform(0.05, 3.0))
    eta = float(rng.uniform(0.0, 6.0))
    d, pred = dijkstra_grid(free, v, eta, h, target, backend)
    ref = scipy_values(free, v, eta, h, target, backend)
    assert np.array_equal(np.isinf(d), np.isinf(ref))
    fin = np.isfinite(ref) & (ref > 0)
    np.testing.assert_allclose(d[fin], ref[fin], rtol=RTOL, atol=0)
    assert d[target] == 0.0
    # unreachable and blocked cells have no predecessor
    assert np.all(pred[np.isinf(d)] == -1)


# ---------------------------------------------------------------------- paths
@pytest.mark.parametrize("backend", GRAPH_BACKENDS)
def test_predecessor_path_cost_equals_value(backend):
    rng = np.random.default_rng(11)
    free, v, target = random_plan(rng, 30, 27, p_block=0.2)
    h, eta = 0.4, 3.0
    f = solve_exposure(free, v, eta, grid_of(30, 27, h), target, backend)
    reach = np.argwhere(np.isfinite(f.values))
    for s in reach[rng.choice(len(reach), 25, replace=False)]:
        cells = f.path_cells(tuple(s))
        assert tuple(cells[0]) == tuple(s) and tuple(cells[-1]) == target
        assert np.all(free[cells[:, 0], cells[:, 1]])
        cost = sum(edge_cost(a, b, v, eta, h) for a, b in zip(cells[:-1], cells[1:], strict=True))
        assert cost == pytest.approx(f.values[tuple(s)], rel=RTOL, abs=1e-14)
        pts = f.path(tuple(s))
        assert np.allclose(pts[0], f.grid.centre(*s)) and np.allclose(
            pts[-1], f.grid.centre(*target)
        )


def test_path_cost_of_graph_path_through_centres():
    # orthogonal and diagonal moves charge v half-half, exactly as the polyline does
    rng = np.random.default_rng(3)
    free, v, target = random_plan(rng, 25, 25, p_block=0.15)
    grid = grid_of(25, 25, 0.3)
    f = solve_exposure(free, v, 1.5, grid, target, "dijkstra8")
    for s in np.argwhere(np.isfinite(f.values))[::37]:
        pts = f.path(tuple(s))
        assert path_cost(pts, grid, v, 1.5) == pytest.approx(
            f.values[tuple(s)], rel=1e-12, abs=1e-12
        )


def test_path_from_target_is_one_point():
    grid = grid_of(5, 5)
    f = solve_exposure(np.ones((5, 5), bool), np.zeros((5, 5)), 1.0, grid, (2, 2))
    assert f.path((2, 2)).shape == (1, 2)
    assert f.path_cells((2, 2)).tolist() == [[2, 2]]


# ---------------------------------------------------------------------- geometry rules
def test_no_corner_cutting_diagonal():
    free = np.ones((2, 2), bool)
    free[0, 1] = free[1, 0] = False
    d, _ = dijkstra_grid(free, np.zeros((2, 2)), 1.0, 1.0, (0, 0), "dijkstra8")
    assert np.isinf(d[1, 1])
    # with one of the two free, the diagonal is still refused: the path goes around
    free[1, 0] = True
    d, _ = dijkstra_grid(free, np.zeros((2, 2)), 1.0, 1.0, (0, 0), "dijkstra8")
    assert d[1, 1] == 2.0


def test_knight_move_needs_both_guard_cells():
    # a (dx, dy) = (1, 2) move from (0,0) passes through (0,1) and (1,1) in (dx, dy) offsets
    free = np.ones((3, 2), bool)
    free[1, 0] = False  # (dx, dy) = (0, 1)
    d16, _ = dijkstra_grid(free, np.zeros((3, 2)), 0.0, 1.0, (0, 0), "dijkstra16")
    d8, _ = dijkstra_grid(free, np.zeros((3, 2)), 0.0, 1.0, (0, 0), "dijkstra8")
    assert d16[2, 1] == d8[2, 1] == 3.0  # right, up, up: no knight, no diagonal
    free[1, 0] = True
    d16, _ = dijkstra_grid(free, np.zeros((3, 2)), 0.0, 1.0, (0, 0), "dijkstra16")
    assert d16[2, 1] == math.sqrt(5.0)


@pytest.mark.parametrize("backend", GRAPH_BACKENDS)
def test_unreachable_is_inf(backend):
    free = np.ones((9, 9), bool)
    free[:, 4] = False  # a full wall
    f = solve_exposure(free, np.zeros((9, 9)), 1.0, grid_of(9, 9), (2, 1), backend)
    assert np.all(np.isinf(f.values[:, 4:]))
    assert np.all(np.isfinite(f.values[:, :4]))
    with pytest.raises(UnreachableError):
        f.path((2, 7))
    with pytest.raises(UnreachableError):
        f.path_cells((2, 4))


# ---------------------------------------------------------------------- structure
@pytest.mark.parametrize("backend", GRAPH_BACKENDS)
def test_mirror_symmetry(backend):
    rng = np.random.default_rng(5)
    free, v, target = random_plan(rng, 21, 26)
    s = tuple(int(c) for c in np.argwhere(free)[0])
    d, _ = dijkstra_grid(free, v, 2.5, 0.7, target, backend)
    m, _ = dijkstra_grid(free[:, ::-1], v[:, ::-1], 2.5, 0.7, (target[0], 25 - target[1]), backend)
    np.testing.assert_allclose(m[:, ::-1], d, rtol=RTOL)
    t, _ = dijkstra_grid(free[::-1].T, v[::-1].T, 2.5, 0.7, (target[1], 20 - target[0]), backend)
    np.testing.assert_allclose(t.T[::-1], d, rtol=RTOL)
    # and the pair reversed: undirected, so u(s -> t) = u(t -> s)
    r, _ = dijkstra_grid(free, v, 2.5, 0.7, s, backend)
    assert r[target] == pytest.approx(d[s], rel=RTOL)


@pytest.mark.parametrize("backend", GRAPH_BACKENDS)
def test_monotone_in_v(backend):
    rng = np.random.default_rng(8)
    free, v, target = random_plan(rng, 30, 30, p_seen=0.2)
    d, _ = dijkstra_grid(free, v, 2.0, 1.0, target, backend)
    for _ in range(5):
        v2 = np.maximum(v, rng.random(v.shape) < 0.15)
        d2, _ = dijkstra_grid(free, v2, 2.0, 1.0, target, backend)
        fin = np.isfinite(d)
        assert np.all(d2[fin] >= d[fin] * (1 - RTOL))
        assert np.any(d2[fin] > d[fin])
        v = v2
        d = d2


def test_stop_cells_early_exit():
    rng = np.random.default_rng(9)
    free, v, target = random_plan(rng, 40, 40, p_block=0.2)
    full, _ = dijkstra_grid(free, v, 1.0, 1.0, target)
    stops = [tuple(c) for c in np.argwhere(np.isfinite(full))[[3, 50]]]
    part, pred = dijkstra_grid(free, v, 1.0, 1.0, target, stop_cells=stops)
    for c in stops:
        assert part[c] == full[c]
    fin = np.isfinite(part)
    assert np.all(part[fin] >= full[fin])  # unsettled values are upper bounds
    assert np.isinf(part).sum() > np.isinf(full).sum()  # the search did stop early
    # a stop cell's chain is a real path
    f = solve_exposure(free, v, 1.0, grid_of(40, 40), target, stop_cells=stops)
    assert f.path_cells(stops[1])[-1].tolist() == list(target)


def test_bad_input():
    grid = grid_of(4, 4)
    free = np.ones((4, 4), bool)
    free[1, 1] = False
    with pytest.raises(ValueError, match="blocked"):
        solve_exposure(free, np.zeros((4, 4)), 1.0, grid, (1, 1))
    with pytest.raises(ValueError, match="backend"):
        solve_exposure(free, np.zeros((4, 4)), 1.0, grid, (0, 0), "dijkstra6")
    with pytest.raises(ValueError, match="eta"):
        solve_exposure(free, np.zeros((4, 4)), -1.0, grid, (0, 0))
    with pytest.raises(ValueError, match="outside"):
        solve_exposure(free, np.zeros((4, 4)), 1.0, grid, (0, 4))
    with pytest.raises(ValueError, match="v must"):
        solve_exposure(free, np.full((4, 4), -1.0), 1.0, grid, (0, 0))


def test_value_field_is_read_only():
    f = solve_exposure(np.ones((3, 3), bool), np.zeros((3, 3)), 1.0, grid_of(3, 3), (0, 0))
    with pytest.raises(ValueError):
        f.values[0, 0] = 5.0
    assert f.value_at((2, 2)) == pytest.approx(2 * math.sqrt(2.0))


def test_import_is_light():
    code = "import sys, placement.hj; print('numba' in sys.modules, 'skfmm' in sys.modules)"
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.split()
    assert out == ["False", "False"]


def test_solve_headwind_delegates_to_oum(monkeypatch):
    import types

    from placement import hj

    calls = []
    fake = types.ModuleType("placement.hj.oum")
    fake.solve_oum = lambda *args: calls.append(args) or "field"
    monkeypatch.setitem(sys.modules, "placement.hj.oum", fake)
    monkeypatch.setattr(hj, "oum", fake, raising=False)
    assert hj.solve_headwind("free", "drift", 1.5, "grid", (1, 2)) == "field"
    assert calls == [("free", "drift", 1.5, "grid", (1, 2))]


# ---------------------------------------------------------------------- paths.py
def test_polyline_length():
    assert polyline_length(np.array([[0.0, 0.0], [3.0, 4.0], [3.0, 5.0]])) == 6.0
    assert polyline_length(np.zeros((1, 2))) == 0.0


def test_exposed_length_exact_clipping():
    grid = grid_of(4, 4)  # unit cells on [0,4]^2
    v = np.zeros((4, 4))
    v[1, 2] = 1.0  # cell x in [2,3], y in [1,2]
    # a segment from (0, 0) to (4, 2) (y = x/2) lies in that cell for x in [2, 3]
    pts = np.array([[0.0, 0.0], [4.0, 2.0]])
    assert exposed_length(pts, grid, v) == pytest.approx(math.hypot(1.0, 0.5), rel=1e-14)
    exp, unexp = exposure_split(pts, grid, v)
    assert exp + unexp == pytest.approx(math.hypot(4.0, 2.0), rel=1e-14)
    assert path_cost(pts, grid, v, 2.0) == pytest.approx(math.hypot(4, 2) + 2 * math.hypot(1, 0.5))
    # a broken line crossing the cell corner-to-corner and then leaving
    pts = np.array([[2.0, 1.0], [3.0, 2.0], [3.5, 3.5]])
    assert exposed_length(pts, grid, v) == pytest.approx(math.sqrt(2.0), rel=1e-14)


def test_exposed_length_along_an_edge_takes_the_smaller_v():
    grid = grid_of(4, 4)
    v = np.zeros((4, 4))
    v[:, 2:] = 1.0  # seen for x > 2
    along = np.array([[2.0, 0.5], [2.0, 3.5]])  # on the boundary x = 2
    assert exposed_length(along, grid, v) == 0.0
    inside = np.array([[2.5, 0.5], [2.5, 3.5]])
    assert exposed_length(inside, grid, v) == pytest.approx(3.0)
    # the region's outer edge belongs to its one cell
    outer = np.array([[4.0, 0.0], [4.0, 4.0]])
    assert exposed_length(outer, grid, v) == pytest.approx(4.0)


def test_exposed_length_rejects_points_outside():
    with pytest.raises(ValueError):
        exposed_length(np.array([[0.0, 0.0], [5.0, 0.0]]), grid_of(4, 4), np.zeros((4, 4)))


@pytest.mark.parametrize("backend", ["dijkstra16", "fmm"])
def test_field_pickles(backend):
    import pickle

    grid = grid_of(12, 10, 0.5)
    free = np.ones((12, 10), bool)
    free[4:8, 5] = False
    f = solve_exposure(free, np.zeros((12, 10)), 1.0, grid, (1, 1), backend)
    before = f.path((10, 8))
    g = pickle.loads(pickle.dumps(f))
    np.testing.assert_array_equal(g.values, f.values)
    np.testing.assert_array_equal(g.path((10, 8)), before)
    assert not g.values.flags.writeable


def test_an_edge_beside_a_wall_takes_the_free_sides_visibility():
    """Walking along a wall inside scope is exposed: the wall is no unseen side."""
    from placement.grid import Grid
    from placement.paths import exposed_length

    g = Grid.from_extent(0.0, 4.0, 0.0, 2.0, 1.0)
    free = np.ones(g.shape, bool)
    free[0, :] = False  # a wall along the bottom row
    v = np.zeros(g.shape)
    v[1, :] = 1.0  # the row above it is seen
    pts = np.array([[0.5, 1.0], [3.5, 1.0]])  # along the shared edge y = 1
    assert exposed_length(pts, g, v) == 0.0  # lower envelope: the (blocked) bottom row
    assert exposed_length(pts, g, v, free=free) == pytest.approx(3.0)


# ---------------------------------------------------------------------- the two queues
def _step_costs_are_exact(d, pred, free, v, eta, h, target):
    """Every predecessor step reproduces the cell's value bit for bit: d[w] == d[p] + c(p, w)."""
    ny, nx = free.shape
    vf = np.asarray(v, dtype=np.float64)
    cells = np.argwhere(np.isfinite(d))
    for iy, ix in cells:
        p = pred[iy, ix]
        if (iy, ix) == tuple(target):
            assert p == -1
            continue
        py, px = divmod(int(p), nx)
        assert free[py, px]
        c = edge_cost((py, px), (iy, ix), vf, eta, h)
        assert d[py, px] + c == d[iy, ix]


def _heap_only(monkeypatch):
    import placement.hj.graph as graph

    monkeypatch.setattr(graph, "MAX_BUCKET_SPAN", -1.0)


@pytest.mark.parametrize("backend", GRAPH_BACKENDS)
@pytest.mark.parametrize("seed", range(4))
def test_bucket_and_heap_queues_give_bitwise_scipy_values(backend, seed, monkeypatch):
    rng = np.random.default_rng(100 + seed)
    ny, nx = (int(n) for n in rng.integers(5, 40, 2))
    free, v, target = random_plan(rng, ny, nx, p_block=0.2)
    h = float(rng.uniform(0.05, 3.0))
    eta = float(rng.uniform(0.0, 8.0))
    ref = scipy_values(free, v, eta, h, target, backend)
    vb = v.astype(bool)
    bucket_f, pred_f = dijkstra_grid(free, v, eta, h, target, backend)
    bucket_b, pred_b = dijkstra_grid(free, vb, eta, h, target, backend)
    with monkeypatch.context() as m:
        _heap_only(m)
        heap, pred_h = dijkstra_grid(free, v, eta, h, target, backend)
    # bit-identical: to scipy, and between the queues and the bool / float inputs
    for d in (bucket_f, bucket_b, heap):
        assert np.array_equal(d, ref)
    for d, pred in ((bucket_f, pred_f), (bucket_b, pred_b), (heap, pred_h)):
        _step_costs_are_exact(d, pred, free, v, eta, h, target)
        assert np.all(pred[np.isinf(d)] == -1)


@pytest.mark.parametrize("backend", GRAPH_BACKENDS)
def test_fractional_v_and_large_eta_match_scipy_bitwise(backend):
    rng = np.random.default_rng(7)
    free, _, target = random_plan(rng, 23, 31, p_block=0.15)
    v = rng.uniform(0.0, 3.0, free.shape) * (rng.random(free.shape) < 0.6)
    for eta in (0.0, 0.7, 40.0, 1e4):  # 1e4: the ring would be too long, the heap solves
        d, pred = dijkstra_grid(free, v, eta, 0.3, target, backend)
        assert np.array_equal(d, scipy_values(free, v, eta, 0.3, target, backend))
        _step_costs_are_exact(d, pred, free, v, eta, 0.3, target)


def test_bucket_early_exit_matches_full_solve_on_a_bool_mask():
    rng = np.random.default_rng(19)
    free, v, target = random_plan(rng, 50, 45, p_block=0.2)
    vb = v.astype(bool)
    full, _ = dijkstra_grid(free, vb, 2.0, 0.5, target, "dijkstra16")
    stops = [tuple(c) for c in np.argwhere(np.isfinite(full))[[5, 40, 41]]]
    part, pred = dijkstra_grid(free, vb, 2.0, 0.5, target, "dijkstra16", stop_cells=stops)
    for c in stops:
        assert part[c] == full[c]
    fin = np.isfinite(part)
    assert np.all(part[fin] >= full[fin])
    assert np.isinf(part).sum() > np.isinf(full).sum()
    # every finite value, settled or not, is the cost of its predecessor chain
    _step_costs_are_exact(part, pred, free, v, 2.0, 0.5, target)


def test_returned_arrays_survive_later_solves():
    # the kernels reuse scratch space per thread; what they return must never be part of it
    rng = np.random.default_rng(3)
    free, v, target = random_plan(rng, 20, 20)
    d1, p1 = dijkstra_grid(free, v.astype(bool), 1.0, 1.0, target)
    keep = d1.copy(), p1.copy()
    free2, v2, target2 = random_plan(rng, 20, 20)
    dijkstra_grid(free2, v2.astype(bool), 3.0, 1.0, target2)
    assert np.array_equal(d1, keep[0]) and np.array_equal(p1, keep[1])


def test_solves_in_threads_agree():
    from concurrent.futures import ThreadPoolExecutor

    rng = np.random.default_rng(4)
    plans = [random_plan(rng, 30, 30) for _ in range(6)]
    serial = [dijkstra_grid(f, v, 2.0, 1.0, t)[0] for f, v, t in plans]
    with ThreadPoolExecutor(3) as pool:
        threaded = list(pool.map(lambda p: dijkstra_grid(p[0], p[1], 2.0, 1.0, p[2])[0], plans))
    for a, b in zip(serial, threaded, strict=True):
        assert np.array_equal(a, b)


def test_bool_v_needs_no_validation_but_float_v_does():
    free = np.ones((4, 4), bool)
    d, _ = dijkstra_grid(free, np.ones((4, 4), bool), 1.0, 1.0, (0, 0))
    assert d[0, 3] == 3 * (1.0 + 1.0)
    for bad in (np.nan, np.inf, -0.5):
        v = np.zeros((4, 4))
        v[2, 2] = bad
        with pytest.raises(ValueError, match="v must"):
            dijkstra_grid(free, v, 1.0, 1.0, (0, 0))
