"""Characteristic paths of the headwind model: always reach the target, stay free, are timed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from placement.camera import Camera
from placement.grid import Grid
from placement.hj.characteristics import _trace, characteristic_path
from placement.hj.oum import solve_oum, travel_time_constant
from placement.objective import Evaluator
from placement.scenario import Model, load
from placement.visibility import line_of_sight
from placement.wind import headwind_drift


def _squeezes(p, q, grid, blocked):
    """Whether segment p-q passes through a grid corner between two diagonal blocked cells."""
    (x0, y0), (x1, y1) = (
        (np.asarray(p) - (grid.xmin, grid.ymin)) / grid.h,
        (np.asarray(q) - (grid.xmin, grid.ymin)) / grid.h,
    )
    d = np.array([x1 - x0, y1 - y0])
    L2 = float(d @ d)
    if L2 == 0.0:
        return False
    lo = np.floor(np.minimum([x0, y0], [x1, y1])).astype(int)
    hi = np.ceil(np.maximum([x0, y0], [x1, y1])).astype(int)
    for vx in range(lo[0], hi[0] + 1):
        for vy in range(lo[1], hi[1] + 1):
            if not (0 < vx < grid.nx and 0 < vy < grid.ny):
                continue
            r = np.array([vx - x0, vy - y0])
            s = float(r @ d) / L2
            if not (0.0 < s < 1.0) or abs(r[0] * d[1] - r[1] * d[0]) / math.sqrt(L2) > 1e-9:
                continue
            a, b = blocked[vy - 1, vx - 1], blocked[vy, vx]  # SW, NE
            c, e = blocked[vy - 1, vx], blocked[vy, vx - 1]  # SE, NW
            if (a and b and d[0] * d[1] < 0) or (c and e and d[0] * d[1] > 0):
                return True
    return False


def _check_path(pts, grid, free, target):
    blocked = ~free
    np.testing.assert_array_equal(pts[-1], target)  # exactly the target cell centre
    for p in pts:
        assert free[grid.cell_of(*p)]
    for p, q in zip(pts[:-1], pts[1:], strict=True):
        assert line_of_sight(p, q, grid, blocked), (p, q)
        assert not _squeezes(p, q, grid, blocked), (p, q)


# ----------------------------------------------------------------------------- paper-headwind
# measured (seed 7, 12 layouts of 1-3 random cameras): arrival/T in [0.994, 1.087], mean 1.030.
# Much of it is the OUM's own error at h = 1 m under a 0.5-0.9 V piecewise-constant headwind
# (the same layouts solved at h = 1/4 differ from T(h = 1) by up to 6 %), not the tracer's.
PAPER_TOL = 0.10


@pytest.fixture(scope="module")
def paper():
    sc = load("paper-headwind")
    return sc, Evaluator(sc, full_fields=True)


def _paper_case(sc, ev, cams):
    e = ev.evaluate(tuple(cams))
    f, s = e.fields[0], e.start_cells[0]
    pts, at, info = _trace(f, e.drifts[0], sc.model.speed, f.grid.centre(*s))
    _check_path(pts, sc.grid, ~sc.blocked, np.array(f.grid.centre(*f.source)))
    return f.values[s], at, info


def test_reported_headwind_layout_reaches_the_target(paper):
    sc, ev = paper
    cams = (sc.make_camera(11.52, 19.76, -30.0), sc.make_camera(19.7, 11.2, 100.0))
    T, at, info = _paper_case(sc, ev, cams)
    assert math.isfinite(at)
    assert info[1] > 0  # the continuous integration stalled next to the octagon
    # T(h=1) = 53.1 underestimates: the same problem at h = 1/2 and 1/4 gives 58.6 and 61.1;
    # the traced path (59.3) is timed honestly along its own drift
    assert 1.0 < at / T < 1.15
    # and the field's own tracer returns that path
    e = ev.evaluate(cams)
    np.testing.assert_array_equal(e.paths()[0][-1], sc.grid.centre(*ev.target_cells[0]))


def test_random_layouts_reach_the_target_in_free_cells_on_time(paper):
    sc, ev = paper
    rng = np.random.default_rng(7)
    cells = np.argwhere(~sc.blocked)
    ratios = []
    for _ in range(12):
        cams = [
            sc.make_camera(
                *sc.grid.centre(*cells[rng.integers(len(cells))]), 45.0 * rng.integers(8)
            )
            for _ in range(rng.integers(1, 4))
        ]
        T, at, _ = _paper_case(sc, ev, cams)
        ratios.append(at / T)
    assert max(abs(r - 1.0) for r in ratios) < PAPER_TOL
    assert abs(np.mean(ratios) - 1.0) < 0.04


# ----------------------------------------------------------------------------- thin wall
def _thin_wall(n=80):
    g = Grid.from_extent(0.0, 10.0, 0.0, 10.0, 10.0 / n)
    X, Y = g.centres()
    free = ~((X > 5.0) & (X < 5.0 + 10.0 / n) & (Y < 8.0))  # one cell thick, gap above y = 8
    return g, free


def test_thin_wall_constant_strong_headwind():
    g, free = _thin_wall()
    tgt = g.cell_of(2.1, 2.1)
    w = np.array([0.9, 0.0])  # blowing away from the target side: the slow direction
    drift = np.broadcast_to(w, (g.ny, g.nx, 2)).copy()
    f = solve_oum(free, drift, 1.0, g, tgt)
    for start in ((8.1, 2.1), (9.3, 0.4), (5.6, 7.0), (7.0, 9.6)):
        s = g.cell_of(*start)
        pts, at, _ = _trace(f, drift, 1.0, g.centre(*s))
        _check_path(pts, g, free, np.array(g.centre(*tgt)))
        assert at == pytest.approx(f.values[s], rel=0.03)


def test_thin_wall_radial_spec_headwind():
    g, free = _thin_wall()
    model = Model(kind="headwind", speed=1.0, gain=0.5, wind_cap=0.9, wind_law="constant")
    tp = g.centre(*g.cell_of(2.1, 2.1))
    cams = [Camera(5.5, 9.5, -90.0, 360.0), Camera(8.0, 5.0, 180.0, 360.0)]
    drift = headwind_drift(g, free, [free, free], cams, tp, model)  # 0.9 V everywhere
    f = solve_oum(free, drift, 1.0, g, g.cell_of(*tp))
    for start in ((8.1, 2.1), (9.5, 9.5), (5.6, 0.3)):
        s = g.cell_of(*start)
        pts, at, _ = _trace(f, drift, 1.0, g.centre(*s))
        _check_path(pts, g, free, np.array(tp))
        assert at == pytest.approx(f.values[s], rel=0.03)


# ----------------------------------------------------------------------------- open plan
@pytest.mark.parametrize("angle", [0.0, 100.0, 200.0, 333.0])
def test_open_plan_constant_drift_straight_and_exact(angle):
    n = 80
    g = Grid.from_extent(0.0, 1.0, 0.0, 1.0, 1.0 / n)
    free = np.ones(g.shape, bool)
    w = 0.9 * np.array([math.cos(math.radians(angle)), math.sin(math.radians(angle))])
    drift = np.broadcast_to(w, (n, n, 2)).copy()
    tc = (40, 40)
    f = solve_oum(free, drift, 1.0, g, tc)
    t = np.array(g.centre(*tc))
    for start in ((5, 5), (75, 70), (10, 72), (70, 8)):
        s = np.array(g.centre(*start))
        pts, at = characteristic_path(f, drift, 1.0, s)
        np.testing.assert_array_equal(pts[-1], t)
        exact = float(travel_time_constant(t - s, w, 1.0))
        assert at == pytest.approx(exact, rel=0.01)
        u = (t - s) / np.linalg.norm(t - s)
        assert np.abs((pts - s) @ np.array([-u[1], u[0]])).max() < 1.5 * g.h


def test_a_local_minimum_of_the_cell_values_is_left_by_a_disc_step():
    # a pit no 8-neighbour undercuts (the OUM takes updates from its whole near front, so its
    # values can have such pits): the walk jumps to a lower cell further out and still ends
    from placement.hj.field import ValueField

    g = Grid.from_extent(0.0, 9.0, 0.0, 9.0, 1.0)
    X, Y = g.centres()
    vals = np.hypot(X - 0.5, Y - 0.5)
    vals[6, 6] = 4.9  # its 8 neighbours are >= 7.07; the lower cells are 3 or more away
    f = ValueField(vals, (0, 0), "oum", g)
    drift = np.zeros(g.shape + (2,))
    pts, at, info = _trace(f, drift, 1.0, g.centre(6, 6))
    assert info[2] >= 1
    _check_path(pts, g, np.ones(g.shape, bool), np.array([0.5, 0.5]))
    assert math.isfinite(at)
