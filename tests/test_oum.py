"""Headwind model: OUM values, drift fields and characteristic paths against closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from placement.camera import Camera
from placement.grid import Grid
from placement.hj.characteristics import characteristic_path, time_gradient
from placement.hj.oum import solve_drift, solve_oum, travel_time_constant, two_point_update
from placement.scenario import Model
from placement.wind import full_drift, headwind_drift


def _open(n, size=1.0):
    g = Grid.from_extent(0.0, size, 0.0, size, size / n)
    return g, np.ones(g.shape, dtype=bool)


def _const(g, w):
    return np.broadcast_to(np.asarray(w, dtype=float), (g.ny, g.nx, 2)).copy()


def _zermelo_error(n, w, target_frac=(0.5, 0.5)):
    """``(sup |T - T*| / max T*, max relative error over cells a quarter side from the target)``.

    The sup-norm error is the one that shrinks with h at every resolution: the relative error
    is a function of the distance in cells (it peaks about two near-front radii out, then decays
    slowly), so its maximum over a fixed region only starts to fall once that region lies
    beyond the peak.
    """
    g, free = _open(n)
    tc = (int(target_frac[1] * n), int(target_frac[0] * n))
    f = solve_oum(free, _const(g, w), 1.0, g, tc)
    X, Y = g.centres()
    cx, cy = g.centre(*tc)
    # the drift acts on the forward motion from each cell x to the target: d = t - x
    exact = travel_time_constant(np.stack([cx - X, cy - Y], axis=-1), w, 1.0)
    err = np.abs(f.values - exact)
    far = np.hypot(X - cx, Y - cy) >= 0.25
    return float(err.max() / exact.max()), float(np.max(err[far] / exact[far]))


# ----------------------------------------------------------------------------- closed forms
def test_travel_time_constant_is_reachable_with_unit_heading():
    rng = np.random.default_rng(1)
    for _ in range(50):
        d = rng.normal(size=2)
        w = rng.normal(size=2)
        w *= 0.95 * rng.random() / np.linalg.norm(w)
        t = float(travel_time_constant(d, w, 1.0))
        # the required own velocity d/t - W must have exactly the own speed
        assert np.linalg.norm(d / t - w) == pytest.approx(1.0, rel=1e-12)


def test_two_point_update_matches_brute_force_minimisation():
    rng = np.random.default_rng(2)
    lam = np.linspace(0.0, 1.0, 20001)
    for _ in range(200):
        a = rng.normal(size=2) * 3
        b = a + rng.normal(size=2)
        w = rng.normal(size=2)
        w *= 0.9 * rng.random() / np.linalg.norm(w)
        alpha = 1.0 - w @ w
        ty, tz = rng.random(2) * 2
        pts = a[None, :] + lam[:, None] * (b - a)[None, :]
        brute = np.min((1 - lam) * ty + lam * tz + travel_time_constant(pts, w, 1.0))
        got = two_point_update(a[0], a[1], ty, b[0], b[1], tz, w[0], w[1], alpha)
        assert got <= brute + 1e-12
        assert got == pytest.approx(brute, abs=1e-7)


def test_two_point_update_solves_the_papers_upwind_quadratic():
    # interior minimiser (characteristic inside the simplex): the simplex gradient g of the
    # linear interpolant through (x, u), (y, ty), (z, tz) satisfies V |g| = 1 + <g, W>
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(400):
        a = rng.normal(size=2)
        b = rng.normal(size=2)
        if abs(a[0] * b[1] - a[1] * b[0]) < 0.2:
            continue
        w = rng.normal(size=2)
        w *= 0.9 * rng.random() / np.linalg.norm(w)
        ty, tz = rng.random(2)
        u = two_point_update(a[0], a[1], ty, b[0], b[1], tz, w[0], w[1], 1.0 - w @ w)
        # is the minimiser interior? compare with both one-point updates
        one = min(ty + travel_time_constant(a, w, 1.0), tz + travel_time_constant(b, w, 1.0))
        if u > one - 1e-9:
            continue
        g = np.linalg.solve(np.array([a, b]), np.array([ty - u, tz - u]))
        assert np.linalg.norm(g) == pytest.approx(1.0 + g @ w, rel=1e-9)
        checked += 1
    assert checked > 50


# ----------------------------------------------------------------------------- constant drift
@pytest.mark.parametrize(
    "mag, angle",
    [(0.5, 30.0), (0.9, 0.0), (0.9, 45.0), (0.9, 100.0), (0.9, 200.0), (0.9, 333.0)],
)
def test_constant_drift_matches_zermelo_and_converges(mag, angle):
    w = mag * np.array([math.cos(math.radians(angle)), math.sin(math.radians(angle))])
    sup, rel = zip(*(_zermelo_error(n, w) for n in (30, 60, 120)), strict=True)
    assert sup[0] > sup[1] > sup[2]
    assert sup[2] < 0.75 * sup[0]
    assert max(rel) < 0.012
    assert rel[2] < 0.01


def test_constant_drift_off_centre_target_strong_tailwind_corner():
    # target in a corner, the drift blowing towards it at 0.9 V: long fast characteristics
    w = 0.9 * np.array([-1.0, -1.0]) / math.sqrt(2.0)
    sup, rel = _zermelo_error(80, w, target_frac=(0.0, 0.0))
    assert sup < 0.005 and rel < 0.015
    # and blowing away from it: the slowest direction of the metric
    sup, rel = _zermelo_error(80, -w, target_frac=(0.0, 0.0))
    assert sup < 0.001 and rel < 0.003


# --------------------------------------------------------------------------- docs/model.md §5 check
@pytest.mark.parametrize("gain", [0.6, 2.0])
def test_spec5_radial_constant_headwind(gain):
    model = Model(kind="headwind", speed=1.5, gain=gain, wind_cap=0.8, wind_law="constant")
    w = min(gain, 0.8 * 1.5)
    errs = []
    for n in (24, 48, 96):
        g, free = _open(n, size=12.0)
        cam = Camera(6.0, 6.0, 0.0, aperture=360.0)
        tgt = g.centre(n // 4, n // 3)
        drift = headwind_drift(g, free, [free], [cam], tgt, model)
        f = solve_oum(free, drift, 1.5, g, g.cell_of(*tgt))
        X, Y = g.centres()
        exact = np.hypot(X - tgt[0], Y - tgt[1]) / (1.5 - w)
        far = exact * (1.5 - w) >= 3.0
        errs.append(float(np.max(np.abs(f.values[far] - exact[far]) / exact[far])))
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 0.02


# ----------------------------------------------------------------------------- no drift
def test_zero_drift_is_the_euclidean_distance():
    errs = []
    for n in (30, 60, 120):
        g, free = _open(n)
        tc = (n // 3, n // 5)
        f = solve_drift(free, np.zeros((n, n, 2)), 2.0, g, tc)
        X, Y = g.centres()
        cx, cy = g.centre(*tc)
        dist = np.hypot(X - cx, Y - cy)
        err = float(np.max(np.abs(f.values - dist / 2.0)))
        errs.append(err)
        # well inside one cell of travel: first-order fast marching is ~0.5-1 h here
        assert err < 0.15 * g.h
    assert errs[0] > errs[1] > errs[2]


def test_zero_drift_agrees_with_scikit_fmm_around_a_wall():
    skfmm = pytest.importorskip("skfmm")
    n = 80
    g, free = _open(n)
    X, Y = g.centres()
    free &= ~((np.abs(X - 0.5) < 0.05) & (Y < 0.7))
    tc = (10, 10)
    f = solve_oum(free, np.zeros((n, n, 2)), 1.0, g, tc)
    phi = np.ma.MaskedArray(np.ones(g.shape), mask=~free)
    phi[tc] = -1.0
    tt = skfmm.travel_time(phi, np.ones(g.shape), dx=g.h, order=2)
    # skfmm's zero level set sits half a cell from the source centre
    ref = np.ma.filled(tt, np.inf) + 0.5 * g.h
    assert np.array_equal(np.isfinite(ref), np.isfinite(f.values))
    diff = np.abs(f.values[free] - ref[free])
    # both are discretisations of the same geodesic distance: within a cell everywhere (the
    # worst is skfmm's crude start next to the source), a small fraction of one typically
    assert diff.max() < 1.0 * g.h
    assert np.median(diff) < 0.25 * g.h


# ----------------------------------------------------------------------------- obstacles
def _wall_case(n):
    g = Grid.from_extent(0.0, 10.0, 0.0, 10.0, 10.0 / n)
    X, Y = g.centres()
    free = ~((X > 5.0) & (X < 5.5) & (Y < 8.0))  # wall [5, 5.5] x [0, 8]; gap above
    tgt = g.cell_of(2.1, 2.1)
    start = g.cell_of(8.1, 2.1)
    t = np.array(g.centre(*tgt))
    s = np.array(g.centre(*start))
    # shortest path in the plane: over both top corners of the wall
    exact = np.hypot(*(t - (5.0, 8.0))) + 0.5 + np.hypot(*(s - (5.5, 8.0)))
    return g, free, tgt, start, exact


def test_wall_detour_without_wind_converges_to_euclidean_geodesic():
    errs = []
    for n in (40, 80):
        g, free, tgt, start, exact = _wall_case(n)
        f = solve_oum(free, np.zeros((n, n, 2)), 1.0, g, tgt)
        errs.append((f.values[start] - exact) / exact)
    assert 0.0 < errs[1] < errs[0] < 0.04
    assert errs[1] < 0.6 * errs[0]


def test_strong_wind_does_not_tunnel_through_a_thin_wall():
    # |W| = 0.9 V gives a near-front radius of ~27 cells: far wider than the wall is thick
    n = 80
    g, free, tgt, start, exact_len = _wall_case(n)
    X, Y = g.centres()
    free = ~((X > 5.0) & (X < 5.125) & (Y < 8.0))  # one cell thick
    w = np.array([-0.9, 0.0])  # blowing towards the target side
    f = solve_oum(free, _const(g, w), 1.0, g, tgt)
    t = np.array(g.centre(*tgt))
    s = np.array(g.centre(*start))
    c1, c2 = np.array([5.0, 8.0]), np.array([5.125, 8.0])
    legs = [c1 - t, c2 - c1, s - c2]
    detour = float(sum(travel_time_constant(-d, w, 1.0) for d in legs[::-1]))
    straight = float(travel_time_constant(t - s, w, 1.0))
    assert f.values[start] > 1.5 * straight
    assert f.values[start] == pytest.approx(detour, rel=0.03)


def test_blocked_and_cut_off_cells_are_inf():
    n = 30
    g, free = _open(n)
    free[10:20, 10] = False
    free[10:20, 19] = False
    free[10, 10:20] = False
    free[19, 10:20] = False  # a closed box: its inside is free but cut off
    f = solve_oum(free, _const(g, (0.3, -0.2)), 1.0, g, (2, 2))
    assert np.all(np.isinf(f.values[~free]))
    assert np.all(np.isinf(f.values[12:18, 12:18]))
    outside = free.copy()
    outside[11:19, 11:19] = False
    assert np.all(np.isfinite(f.values[outside]))
    assert f.values[2, 2] == 0.0
    assert f.backend == "oum" and f.source == (2, 2)


def test_bad_inputs_raise():
    g, free = _open(10)
    with pytest.raises(ValueError, match="below the own speed"):
        solve_oum(free, _const(g, (1.0, 0.0)), 1.0, g, (5, 5))
    with pytest.raises(ValueError, match="shape"):
        solve_oum(free, np.zeros((10, 10)), 1.0, g, (5, 5))
    blocked = free.copy()
    blocked[5, 5] = False
    with pytest.raises(ValueError, match="blocked"):
        solve_oum(blocked, np.zeros((10, 10, 2)), 1.0, g, (5, 5))


# ----------------------------------------------------------------------------- drift fields
def test_headwind_drift_inverse_square_sum_cap_and_target_cell():
    g = Grid.from_extent(0.0, 4.0, 0.0, 4.0, 1.0)
    free = np.ones(g.shape, dtype=bool)
    model = Model(kind="headwind", speed=2.0, gain=3.0, wind_cap=0.75, wind_law="inverse_square")
    cams = [Camera(0.5, 0.5, 0.0, 360.0), Camera(3.5, 0.5, 0.0, 360.0)]
    s1 = np.zeros(g.shape, bool)
    s1[:, :2] = True
    s2 = np.zeros(g.shape, bool)
    s2[0, :] = True
    target = (3.3, 3.6)  # not a cell centre: the direction uses the point itself
    W = headwind_drift(g, free, [s1, s2], cams, target, model)
    # cell (0, 1), centre (1.5, 0.5): both cameras, d = 1 and 2 -> 3 + 0.75 = 3.75 > cap 1.5
    # cell (2, 0), centre (0.5, 2.5): camera 1 only, d = 2 -> 0.75
    # cell (0, 3), centre (3.5, 0.5): camera 2 at d = 0 < h -> gain / h^2 = 3 -> capped
    # cell (1, 3), centre (3.5, 1.5): no camera -> 0
    for (iy, ix), mag in (((0, 1), 1.5), ((2, 0), 0.75), ((0, 3), 1.5), ((1, 3), 0.0)):
        c = np.array(g.centre(iy, ix))
        away = (c - target) / np.linalg.norm(c - target)
        np.testing.assert_allclose(W[iy, ix], mag * away, atol=1e-15)
    assert np.all(W[g.cell_of(*target)] == 0.0)
    s1[3, 3] = True
    W2 = headwind_drift(g, free, [s1, s2], cams, target, model)
    assert np.all(W2[3, 3] == 0.0)


def test_headwind_drift_constant_law_and_blocked_cells():
    g = Grid.from_extent(0.0, 3.0, 0.0, 3.0, 1.0)
    free = np.ones(g.shape, dtype=bool)
    free[1, 1] = False
    model = Model(kind="headwind", speed=1.0, gain=0.25, wind_cap=0.9, wind_law="constant")
    cams = [Camera(0.0, 0.0, 45.0, 90.0)] * 3
    W = headwind_drift(g, free, [free] * 3, cams, (2.5, 2.5), model)
    mag = np.hypot(W[..., 0], W[..., 1])
    expect = np.full(g.shape, 0.75)
    expect[1, 1] = 0.0
    expect[2, 2] = 0.0
    np.testing.assert_allclose(mag, expect, atol=1e-15)
    with pytest.raises(ValueError, match="scopes"):
        headwind_drift(g, free, [free], cams, (2.5, 2.5), model)


def test_full_drift_has_the_cap_everywhere():
    g, free = _open(8, size=8.0)
    model = Model(kind="headwind", speed=1.2, wind_cap=0.5)
    W = full_drift(g, free, (1.0, 1.0), model)
    mag = np.hypot(W[..., 0], W[..., 1])
    expect = np.full(g.shape, 0.6)
    expect[g.cell_of(1.0, 1.0)] = 0.0
    np.testing.assert_allclose(mag, expect, atol=1e-15)
    # away from the target: positive component along x - t
    X, Y = g.centres()
    assert np.all(W[..., 0] * (X - 1.0) + W[..., 1] * (Y - 1.0) >= 0.0)


# ----------------------------------------------------------------------------- characteristics
def test_characteristic_path_in_constant_wind_is_straight_and_timed():
    n = 80
    g, free = _open(n)
    w = np.array([0.0, 0.7])  # crosswind: plain descent on T would drift off the line
    drift = _const(g, w)
    tc = (10, 10)
    f = solve_oum(free, drift, 1.0, g, tc)
    start = (70, 66)
    s = np.array(g.centre(*start))
    t = np.array(g.centre(*tc))
    pts, at = characteristic_path(f, drift, 1.0, s)
    np.testing.assert_allclose(pts[0], s)
    np.testing.assert_allclose(pts[-1], t)
    exact = float(travel_time_constant(t - s, w, 1.0))
    assert at == pytest.approx(exact, rel=0.01)
    assert at == pytest.approx(f.values[start], rel=0.01)
    # the optimal trajectory under constant drift is the straight segment
    u = (t - s) / np.linalg.norm(t - s)
    off = np.abs((pts - s) @ np.array([-u[1], u[0]]))
    assert off.max() < 1.5 * g.h
    # the field's own path() traces the same characteristic
    np.testing.assert_allclose(f.path(start), pts)


def test_characteristic_path_detours_around_the_wall():
    n = 80
    g, free, tgt, start, exact = _wall_case(n)
    drift = np.zeros((n, n, 2))
    f = solve_oum(free, drift, 1.0, g, tgt)
    pts, at = characteristic_path(f, drift, 1.0, g.centre(*start))
    assert at == pytest.approx(f.values[start], rel=0.02)
    assert at == pytest.approx(exact, rel=0.03)
    cells = [g.cell_of(x, y) for x, y in pts]
    assert all(free[c] for c in cells)
    assert max(y for _, y in pts) > 7.9  # it went over the top of the wall


def test_time_gradient_handles_inf():
    t = np.array([[0.0, 1.0, np.inf], [1.0, 2.0, 3.0]])
    gx, gy = time_gradient(t, 0.5)
    assert np.all(np.isfinite(gx)) and np.all(np.isfinite(gy))
    assert gx[0, 1] == pytest.approx(2.0)  # one-sided: right neighbour is inf
    assert gx[1, 1] == pytest.approx(2.0)  # central
    assert gx[0, 2] == 0.0 and gy[0, 2] == 0.0
