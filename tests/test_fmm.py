"""Backend ``fmm``: convergence to known continuous values, obstacles, paths."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from placement.errors import UnreachableError
from placement.grid import Grid
from placement.hj import solve_exposure
from placement.hj.fmm import solve_fmm
from placement.paths import exposure_split, path_cost, polyline_length

SIDE = 4.0
HS = (0.1, 0.05, 0.025)


def square(h):
    return Grid.from_extent(0.0, SIDE, 0.0, SIDE, h)


def observed_orders(errors):
    return [math.log2(a / b) for a, b in zip(errors[:-1], errors[1:], strict=True)]


# measured max errors for HS = (0.1, 0.05, 0.025): order 1: 1.07e-1, 6.45e-2, 3.81e-2 (observed
# orders 0.72, 0.76); order 2: 3.3e-2, 1.6e-2, 8.2e-3 (orders 1.0, 1.0: the point source caps it)
@pytest.mark.parametrize(("order", "first_error", "min_order"), [(1, 0.15, 0.65), (2, 0.05, 0.9)])
def test_converges_to_euclidean_distance(order, first_error, min_order):
    errors = []
    for h in HS:
        g = square(h)
        free = np.ones(g.shape, bool)
        t = g.cell_of(1.3, 1.7)
        f = solve_fmm(free, np.zeros(g.shape), 2.0, g, t, order=order)
        X, Y = g.centres()
        cx, cy = g.centre(*t)
        errors.append(np.max(np.abs(f.values - np.hypot(X - cx, Y - cy))))
    orders = observed_orders(errors)
    assert errors[0] < first_error
    assert all(p > min_order for p in orders), (errors, orders)


def refraction(s, t, eta, y0):
    """Exact cost from s (seen side, y > y0, slowness 1 + eta) to t (unseen side)."""

    def cost(x):
        return (1 + eta) * math.hypot(s[0] - x, s[1] - y0) + math.hypot(t[0] - x, t[1] - y0)

    lo, hi = sorted((s[0], t[0]))
    r = minimize_scalar(cost, bounds=(lo, hi), method="bounded", options={"xatol": 1e-12})
    # the bounded search may not touch the ends; they are candidates too
    return min(r.fun, cost(lo), cost(hi))


# measured relative errors for HS: order 1, eta 1: 5.3e-2, 3.1e-2, 1.75e-2 (orders 0.79, 0.81);
# eta 5: 6.5e-2, 3.6e-2, 1.9e-2 (0.88, 0.90); order 2, eta 1: 9.3e-3, 4.5e-3, 2.2e-3 (1.05, 1.02)
@pytest.mark.parametrize(
    ("order", "eta", "last_error"),
    [(1, 1.0, 0.025), (1, 5.0, 0.03), (2, 1.0, 4e-3), (2, 5.0, 3e-3)],
)
def test_converges_to_refraction_value(order, eta, last_error):
    errors = []
    for h in HS:
        g = square(h)
        X, Y = g.centres()
        v = (Y > 2.0).astype(float)  # straight visibility edge at y = 2
        t = g.cell_of(1.03, 1.01)
        f = solve_fmm(np.ones(g.shape, bool), v, eta, g, t, order=order)
        err = 0.0
        for sp in [(3.02, 3.51), (0.51, 3.77), (2.0, 2.6), (1.2, 3.9)]:
            s = g.cell_of(*sp)
            exact = refraction(g.centre(*s), g.centre(*t), eta, 2.0)
            err = max(err, abs(f.values[s] - exact) / exact)
        errors.append(err)
    orders = observed_orders(errors)
    assert errors[-1] < last_error
    assert all(p > 0.7 for p in orders), (errors, orders)


def test_order_two_beats_order_one_here():
    # the reason order 2 is the default (and a check that `order` is honoured)
    g = square(0.05)
    X, Y = g.centres()
    v = (Y > 2.0).astype(float)
    t = g.cell_of(1.03, 1.01)
    s = g.cell_of(3.02, 3.51)
    exact = refraction(g.centre(*s), g.centre(*t), 2.0, 2.0)
    e = {
        o: abs(solve_fmm(np.ones(g.shape, bool), v, 2.0, g, t, order=o).values[s] - exact)
        for o in (1, 2)
    }
    assert e[2] < 0.5 * e[1]


def test_obstacles_unreachable_and_detour():
    g = square(0.1)
    free = np.ones(g.shape, bool)
    free[:, 20] = False  # a full wall at x in [2.0, 2.1]
    f = solve_exposure(free, np.zeros(g.shape), 1.0, g, (5, 5), "fmm")
    assert np.all(np.isinf(f.values[:, 20:]))
    assert np.all(np.isfinite(f.values[:, :20]))
    with pytest.raises(UnreachableError):
        f.path((5, 30))
    # a wall with a gap: the value must exceed the straight-line distance by the detour
    free[35:, 20] = True  # a gap above y = 3.5
    f = solve_fmm(free, np.zeros(g.shape), 1.0, g, (5, 5), order=2)
    s = (5, 35)
    corner = (2.0, 3.5)  # the gap's lower corner, on the left side of the wall
    via = math.dist(g.centre(*s), (2.1, 3.5)) + 0.1 + math.dist(corner, g.centre(5, 5))
    assert f.values[s] == pytest.approx(via, rel=0.03)
    # order 1 over-estimates more (measured +4.6 %) but stays above the detour too
    u1 = solve_fmm(free, np.zeros(g.shape), 1.0, g, (5, 5), order=1).values[s]
    assert via * 0.99 < u1 < via * 1.08


def test_path_avoids_obstacles_and_matches_value():
    g = Grid.from_extent(0, 10, 0, 10, 0.1)
    free = np.ones(g.shape, bool)
    free[20:80, 50:53] = False
    v = np.zeros(g.shape)
    v[60:, :] = 1.0
    f = solve_exposure(free, v, 1.0, g, (10, 10), "fmm")
    for s in [(90, 90), (15, 90), (85, 20)]:
        pts = f.path(s)
        assert np.allclose(pts[0], g.centre(*s)) and np.allclose(pts[-1], g.centre(10, 10))
        blocked, _ = exposure_split(pts, g, (~free).astype(float))
        assert blocked == 0.0
        # the path's own cost is within a few percent of the value (measured <= 1 %)
        assert path_cost(pts, g, v, 1.0) == pytest.approx(f.values[s], rel=0.03)
        cells = f.path_cells(s)
        assert np.all(free[cells[:, 0], cells[:, 1]])


def test_path_is_straight_on_empty_plan():
    g = square(0.05)
    f = solve_exposure(np.ones(g.shape, bool), np.zeros(g.shape), 1.0, g, (10, 10), "fmm")
    pts = f.path((70, 55))
    straight = math.dist(g.centre(70, 55), g.centre(10, 10))
    assert polyline_length(pts) == pytest.approx(straight, rel=2e-3)


def test_mirror_symmetry_structured_plan():
    g = square(0.1)
    X, Y = g.centres()
    v = (Y > 2.0).astype(float)
    free = np.ones(g.shape, bool)
    free[10:15, 12:30] = False
    for order in (1, 2):
        u = solve_fmm(free, v, 2.0, g, (4, 6), order=order).values
        m = solve_fmm(free[:, ::-1], v[:, ::-1], 2.0, g, (4, g.nx - 7), order=order).values
        fin = np.isfinite(u)
        assert np.array_equal(fin, np.isfinite(m[:, ::-1]))
        np.testing.assert_allclose(m[:, ::-1][fin], u[fin], rtol=1e-12)


def test_mirror_symmetry_rough_mask():
    # order 1 is mirror-symmetric to round-off on any plan; scikit-fmm's order-2 update is
    # not next to blocks of slow cells (measured: 5.3 % here), which is documented in solve_fmm
    rng = np.random.default_rng(2)
    g = Grid.from_extent(0, 3.0, 0, 2.4, 0.1)
    free = rng.random(g.shape) > 0.15
    v = (rng.random(g.shape) < 0.3).astype(float)
    free[4, 6] = True
    for order, rtol in ((1, 1e-12), (2, 0.1)):
        u = solve_fmm(free, v, 2.0, g, (4, 6), order=order).values
        m = solve_fmm(free[:, ::-1], v[:, ::-1], 2.0, g, (4, g.nx - 7), order=order).values
        fin = np.isfinite(u)
        assert np.array_equal(fin, np.isfinite(m[:, ::-1]))
        np.testing.assert_allclose(m[:, ::-1][fin], u[fin], rtol=rtol)


def test_monotone_in_v_first_order():
    # order 1 is a monotone scheme: raising v never lowers u (order 2 may)
    rng = np.random.default_rng(4)
    g = square(0.1)
    free = rng.random(g.shape) > 0.1
    free[3, 3] = True
    v = (rng.random(g.shape) < 0.2).astype(float)
    u = solve_fmm(free, v, 3.0, g, (3, 3), order=1).values
    v2 = np.maximum(v, rng.random(g.shape) < 0.2)
    u2 = solve_fmm(free, v2, 3.0, g, (3, 3), order=1).values
    fin = np.isfinite(u)
    assert np.all(u2[fin] >= u[fin] * (1 - 1e-12))
    assert np.any(u2[fin] > u[fin])


def test_target_and_cost_scale():
    g = square(0.1)
    f = solve_exposure(np.ones(g.shape, bool), np.ones(g.shape), 2.0, g, (20, 20), "fmm")
    assert f.values[20, 20] == 0.0
    assert f.data["order"] == 1  # the default: the monotone scheme
    # v = 1 everywhere: exactly (1 + eta) times the unseen field (speed is one constant)
    f0 = solve_exposure(np.ones(g.shape, bool), np.zeros(g.shape), 2.0, g, (20, 20), "fmm")
    np.testing.assert_allclose(f.values, 3.0 * f0.values, rtol=1e-12)


def test_order_two_falls_back_to_order_one(monkeypatch):
    import skfmm

    real = skfmm.travel_time

    def flaky(phi, speed, dx=1.0, order=2, **kw):
        if order == 2:
            raise RuntimeError("Negative discriminant in time marcher quadratic.")
        return real(phi, speed, dx=dx, order=order, **kw)

    monkeypatch.setattr(skfmm, "travel_time", flaky)
    g = square(0.1)
    free = np.ones(g.shape, bool)
    f = solve_fmm(free, np.zeros(g.shape), 1.0, g, (3, 3), order=2)
    assert f.data["order"] == 1
    ref = solve_fmm(free, np.zeros(g.shape), 1.0, g, (3, 3), order=1)
    np.testing.assert_array_equal(f.values, ref.values)
    with pytest.raises(ValueError, match="order"):
        solve_fmm(free, np.zeros(g.shape), 1.0, g, (3, 3), order=3)
