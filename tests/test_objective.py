"""The evaluator: closed forms, J0/J1, gain, symmetry, monotonicity, incremental updates."""

from __future__ import annotations

import math

import numpy as np
import pytest

from placement.camera import Camera
from placement.objective import Evaluation, Evaluator
from placement.scenario import load


def _scenario(tmp_path, body, name="t"):
    p = tmp_path / f"{name}.toml"
    p.write_text(body)
    return load(p)


OPEN = """
name = "open"
[region]
xmin = 0.0
xmax = {W}
ymin = 0.0
ymax = {H}
cell = {cell}
[model]
kind = "exposure"
eta = {eta}
backend = "{backend}"
[[pairs]]
start = [{sx}, {sy}]
target = [{tx}, {ty}]
{extra}
"""


def _open(
    tmp_path,
    backend="dijkstra8",
    eta=2.0,
    W=10.0,
    H=6.0,
    cell=0.5,
    s=(0.3, 0.3),
    t=(9.6, 4.1),
    extra="",
):
    return _scenario(
        tmp_path,
        OPEN.format(
            W=W,
            H=H,
            cell=cell,
            eta=eta,
            backend=backend,
            sx=s[0],
            sy=s[1],
            tx=t[0],
            ty=t[1],
            extra=extra,
        ),
    )


def _cells(sc):
    p = sc.pairs[0]
    return sc.grid.cell_of(*p.start), sc.grid.cell_of(*p.target)


@pytest.mark.parametrize("backend", ["dijkstra4", "dijkstra8"])
def test_closed_forms_on_open_plan(tmp_path, backend):
    sc = _open(tmp_path, backend=backend)
    (sy, sx), (ty, tx) = _cells(sc)
    dx, dy = abs(tx - sx), abs(ty - sy)
    h = sc.grid.h
    expected = (
        (dx + dy) * h
        if backend == "dijkstra4"
        else ((max(dx, dy) - min(dx, dy)) * h + min(dx, dy) * h * math.sqrt(2.0))
    )
    ev = Evaluator(sc)
    e = ev.evaluate(())
    assert e.values[0] == pytest.approx(expected, rel=1e-12)
    # a camera that sees everything multiplies every edge, hence the value, by (1 + eta)
    everything = Camera(5.0, 3.0, 0.0, 360.0, math.inf)
    e1 = ev.evaluate((everything,))
    assert e1.values[0] == pytest.approx((1 + 2.0) * expected, rel=1e-12)
    assert ev.J1 == pytest.approx(3.0 * ev.J0, rel=1e-12)
    assert e1.gain == pytest.approx(1.0, rel=1e-12)
    assert e.gain == pytest.approx(0.0, abs=1e-12)
    norm = math.dist(sc.grid.centre(sy, sx), sc.grid.centre(ty, tx))
    assert e.objective == pytest.approx(expected / norm, rel=1e-12)


def test_evaluations_are_counted_and_bounds_are_free(tmp_path):
    sc = _open(tmp_path)
    ev = Evaluator(sc)
    _ = ev.J0, ev.J1
    assert ev.n_evaluations == 0
    for _ in range(3):
        ev.evaluate(())
    assert ev.n_evaluations == 3


WALLS = """
[[obstacles]]
polygon = [[4, 0], [5, 0], [5, 4], [4, 4]]
[[obstacles]]
polygon = [[7, 2], [8, 2], [8, 6], [7, 6]]
see_through = true
"""


def _random_cams(rng, sc, k):
    cams = []
    free = np.argwhere(~sc.blocked)
    for _ in range(k):
        iy, ix = free[rng.integers(len(free))]
        x, y = sc.grid.centre(iy, ix)
        cams.append(
            Camera(
                x,
                y,
                float(rng.uniform(0, 360)),
                float(rng.uniform(30, 180)),
                float(rng.uniform(2, 9)),
            )
        )
    return tuple(cams)


@pytest.mark.parametrize("backend", ["dijkstra4", "dijkstra8", "dijkstra16", "fmm"])
def test_adding_a_camera_never_lowers_J_and_gain_in_unit_interval(tmp_path, backend):
    sc = _open(tmp_path, backend=backend, extra=WALLS)
    ev = Evaluator(sc)
    rng = np.random.default_rng(7)
    tol = 1e-12 if backend != "fmm" else 1e-9
    for _ in range(6):
        cams = _random_cams(rng, sc, 3)
        Js = [ev.evaluate(cams[:k]).objective for k in range(4)]
        assert all(b >= a - tol for a, b in zip(Js, Js[1:], strict=False)), Js
        g = ev.evaluate(cams).gain
        assert -tol <= g <= 1 + tol


@pytest.mark.parametrize("backend", ["dijkstra8", "dijkstra16", "fmm"])
def test_mirror_symmetry(tmp_path, backend):
    """Mirror plan, cameras and pair in x: the value is the same."""
    W = 10.0
    sc = _open(tmp_path, backend=backend, extra=WALLS)
    mirrored_walls = """
[[obstacles]]
polygon = [[5, 0], [6, 0], [6, 4], [5, 4]]
[[obstacles]]
polygon = [[2, 2], [3, 2], [3, 6], [2, 6]]
see_through = true
"""
    sm = _scenario(
        tmp_path,
        OPEN.format(
            W=W,
            H=6.0,
            cell=0.5,
            eta=2.0,
            backend=backend,
            sx=W - 0.25,
            sy=0.25,
            tx=0.25,
            ty=4.25,
            extra=mirrored_walls,
        ),
        name="m",
    )
    so = _scenario(
        tmp_path,
        OPEN.format(
            W=W,
            H=6.0,
            cell=0.5,
            eta=2.0,
            backend=backend,
            sx=0.25,
            sy=0.25,
            tx=W - 0.25,
            ty=4.25,
            extra=WALLS,
        ),
        name="o",
    )
    rng = np.random.default_rng(3)
    e_o, e_m = Evaluator(so), Evaluator(sm)
    for _ in range(4):
        cams = _random_cams(rng, so, 2)
        mir = tuple(c.moved(x=W - c.x, heading=(180.0 - c.heading) % 360.0) for c in cams)
        a, b = e_o.evaluate(cams), e_m.evaluate(mir)
        assert np.array_equal(a.coverage, b.coverage[:, ::-1])
        assert b.objective == pytest.approx(a.objective, rel=1e-12 if backend != "fmm" else 1e-9)
    del sc


def test_incremental_coverage_equals_fresh_evaluation(tmp_path):
    sc = _open(tmp_path, extra=WALLS)
    ev = Evaluator(sc)
    rng = np.random.default_rng(11)
    cams = list(_random_cams(rng, sc, 3))
    for _ in range(12):
        i = int(rng.integers(3))
        cams[i] = _random_cams(rng, sc, 1)[0]
        layout = tuple(cams)
        inc = ev.evaluate(layout)
        fresh = Evaluator(sc).evaluate(layout)
        assert np.array_equal(inc.coverage, fresh.coverage)
        assert inc.objective == fresh.objective
    # duplicates of one pose are counted twice and removed twice
    c = cams[0]
    ev.evaluate((c, c))
    assert np.array_equal(ev.evaluate((c,)).coverage, Evaluator(sc).evaluate((c,)).coverage)
    assert np.array_equal(ev.evaluate(()).coverage, ev.fixed_mask)


def test_pairs_sharing_a_target_share_one_solve(tmp_path):
    body = OPEN.format(
        W=10.0,
        H=6.0,
        cell=0.5,
        eta=1.0,
        backend="dijkstra8",
        sx=0.25,
        sy=0.25,
        tx=9.75,
        ty=5.75,
        extra=WALLS,
    )
    body += "\n[[pairs]]\nstart = [0.25, 5.75]\ntarget = [9.75, 5.75]\n"
    sc = _scenario(tmp_path, body)
    e = Evaluator(sc).evaluate(())
    assert e.fields[0] is e.fields[1]
    assert e.objective == pytest.approx(np.mean(e.normalised))
    paths = e.paths()
    for p, pair in zip(paths, sc.pairs, strict=True):
        assert np.allclose(p[0], sc.grid.centre_of_point(*pair.start))
        assert np.allclose(p[-1], sc.grid.centre_of_point(*pair.target))


@pytest.mark.parametrize("backend", ["dijkstra4", "dijkstra8", "dijkstra16"])
def test_early_exit_gives_the_full_solve_values_and_paths(tmp_path, backend):
    body = OPEN.format(
        W=10.0,
        H=6.0,
        cell=0.5,
        eta=1.5,
        backend=backend,
        sx=0.25,
        sy=0.25,
        tx=9.75,
        ty=5.75,
        extra=WALLS,
    )
    body += "\n[[pairs]]\nstart = [2.25, 5.75]\ntarget = [9.75, 5.75]\n"
    sc = _scenario(tmp_path, body)
    rng = np.random.default_rng(5)
    fast, full = Evaluator(sc), Evaluator(sc, full_fields=True)
    for _ in range(5):
        cams = _random_cams(rng, sc, 2)
        a, b = fast.evaluate(cams), full.evaluate(cams)
        assert np.array_equal(a.values, b.values)
        assert a.objective == b.objective
        for pa, pb in zip(a.paths(), b.paths(), strict=True):
            assert np.array_equal(pa, pb)


@pytest.mark.parametrize("backend", ["dijkstra4", "dijkstra8", "dijkstra16"])
def test_incremental_coverage_and_values_match_an_independent_rebuild(tmp_path, backend):
    # the evaluator keeps the union beside the counts and hands the bool mask to the solver;
    # both must equal a rebuild from plain scopes and a scipy solve on a float v, bit for bit
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra

    from placement.hj.stencils import arcs
    from placement.visibility import scope

    sc = _open(tmp_path, backend=backend, extra=WALLS)
    free = ~sc.blocked
    ny, nx = sc.grid.shape
    tail, head, length = arcs(free, backend, sc.grid.h)
    (sy, sx), (ty, tx) = _cells(sc)
    ev = Evaluator(sc)
    rng = np.random.default_rng(23)
    cams = list(_random_cams(rng, sc, 3))
    kept = []
    for _ in range(10):
        cams[int(rng.integers(3))] = _random_cams(rng, sc, 1)[0]
        e = ev.evaluate(tuple(cams))
        v = np.zeros(sc.grid.shape, bool)
        for c in cams:
            v |= scope(c, sc.grid, sc.opaque, free)
        assert np.array_equal(e.coverage, v)
        assert np.array_equal(ev.scope_cache.get(cams[0]) | e.coverage, e.coverage)
        vf = v.ravel().astype(np.float64)
        w = length * (1.0 + sc.model.eta * (vf[tail] + vf[head]) / 2.0)
        g = csr_matrix((w, (tail, head)), shape=(ny * nx, ny * nx))
        ref = dijkstra(g, directed=True, indices=ty * nx + tx)[sy * nx + sx]
        assert e.values[0] == ref
        kept.append((e, v))
    # an evaluation's coverage is its own array: later moves do not change it
    for e, v in kept:
        assert np.array_equal(e.coverage, v)


def test_fast_records_hold_exactly_the_dataclass_fields():
    # the annealing step (prefix solver) and the goal-directed path build the frozen record
    # from a template instead of __init__: the same fields, nothing more, nothing missing,
    # and the record still compares, pickles and replaces like one made by __init__
    import dataclasses
    import pickle

    from placement.solvers import Problem

    names = [f.name for f in dataclasses.fields(Evaluation)]
    rng = np.random.default_rng(5)
    for name, search in (("paper-20", "prefix"), ("office", "astar")):
        sc = load(name)
        ev = Evaluator(sc, search=search)
        space = Problem.from_scenario(sc, space="continuous").space
        a, b = space.sample_layout(2, rng), space.sample_layout(2, rng)
        steps = [ev.evaluate(()), ev.evaluate(a), ev.evaluate((a[0], b[1])), ev.evaluate(b)]
        for e in steps:
            assert list(vars(e)) == names
            built = Evaluation(**{n: getattr(e, n) for n in names})
            assert built.objective == e.objective and built.gain == e.gain
            again = pickle.loads(pickle.dumps(e))
            assert again.objective == e.objective and np.array_equal(again.values, e.values)
            assert dataclasses.replace(e, gain=0.25).gain == 0.25
