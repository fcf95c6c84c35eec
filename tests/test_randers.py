"""Adaptive-stencil Randers fast marching against closed forms and the reference OUM."""

from __future__ import annotations

import math

import numpy as np
import pytest

from placement.camera import Camera
from placement.grid import Grid
from placement.hj import solve_headwind
from placement.hj.oum import solve_oum, travel_time_constant
from placement.hj.randers import solve_randers, stencil_of
from placement.scenario import Model
from placement.wind import headwind_drift


def _open(n, size=1.0):
    g = Grid.from_extent(0.0, size, 0.0, size, size / n)
    return g, np.ones(g.shape, dtype=bool)


def _const(g, w):
    return np.broadcast_to(np.asarray(w, dtype=float), (g.ny, g.nx, 2)).copy()


def _zermelo_error(solver, n, w, target_frac=(0.5, 0.5)):
    # (sup |T - T*| / max T*, max relative error over cells a quarter side from the target)
    g, free = _open(n)
    tc = (int(target_frac[1] * n), int(target_frac[0] * n))
    f = solver(free, _const(g, w), 1.0, g, tc)
    X, Y = g.centres()
    cx, cy = g.centre(*tc)
    exact = travel_time_constant(np.stack([cx - X, cy - Y], axis=-1), w, 1.0)
    err = np.abs(f.values - exact)
    far = np.hypot(X - cx, Y - cy) >= 0.25
    return float(err.max() / exact.max()), float(np.max(err[far] / exact[far]))


def edge_tau(p, w, speed=1.0):
    return float(travel_time_constant(np.asarray(p, dtype=float), w, speed))


def _grad_tau(p, w, eps=1e-6):
    p = np.asarray(p, dtype=float)
    steps = (np.array([eps, 0.0]), np.array([0.0, eps]))
    return np.array([(edge_tau(p + e, w) - edge_tau(p - e, w)) / (2 * eps) for e in steps])


# ----------------------------------------------------------------------------- the stencils
@pytest.mark.parametrize("order", [1, 2, 3])
def test_stencils_are_unimodular_ccw_and_tau_acute(order):
    rng = np.random.default_rng(7)
    for _ in range(40):
        w = rng.normal(size=2)
        w *= 0.97 * rng.random() / np.linalg.norm(w)
        st = stencil_of(w, 1.0, order=order, angle=25.0)
        nxt = np.roll(st, -1, axis=0)
        det = st[:, 0] * nxt[:, 1] - st[:, 1] * nxt[:, 0]
        # consecutive vectors form lattice bases (no lattice point inside a simplex) and turn
        # counter-clockwise once around
        assert np.all(det == 1)
        ang = np.unwrap(np.arctan2(st[:, 1], st[:, 0]))
        assert np.all(np.diff(ang) > 0) and ang[-1] - ang[0] < 2 * math.pi
        # every primitive vector with sup norm <= order is in the stencil
        have = {tuple(v) for v in st}
        for a in range(-order, order + 1):
            for b in range(-order, order + 1):
                if (a, b) != (0, 0) and math.gcd(a, b) == 1:
                    assert (a, b) in have
        # tau-acute pairs (numerical gradient): the causality condition of the scheme
        for u, v in zip(st, nxt, strict=True):
            assert _grad_tau(u, w) @ v >= -1e-6
            assert _grad_tau(v, w) @ u >= -1e-6


def test_zero_drift_stencil_is_the_farey_cycle():
    assert len(stencil_of((0.0, 0.0), 1.0, order=1, angle=180.0)) == 8
    assert len(stencil_of((0.0, 0.0), 1.0, order=2, angle=180.0)) == 16
    assert len(stencil_of((0.0, 0.0), 1.0, order=3, angle=180.0)) == 32


def test_causality_no_value_below_a_neighbour_it_came_from():
    # tau-acute stencils: the two-point update never undercuts its vertices, so accepting in
    # increasing order is exact. Checked on the result: each value is at most the one-point
    # bound through any stencil vertex, and at least the smallest vertex value
    g, free = _open(40)
    w = np.array([0.6, -0.7])
    f = solve_randers(free, _const(g, w), 1.0, g, (20, 20))
    v = f.values
    st = stencil_of(w, 1.0)
    for iy in range(3, 37, 4):
        for ix in range(3, 37, 4):
            if (iy, ix) == (20, 20):
                continue
            nb = [
                (v[iy + dy, ix + dx], edge_tau((dx * g.h, dy * g.h), w))
                for dx, dy in st
                if 0 <= iy + dy < 40 and 0 <= ix + dx < 40
            ]
            assert v[iy, ix] <= min(a + c for a, c in nb) + 1e-12
            assert v[iy, ix] >= min(a for a, _ in nb)


# ----------------------------------------------------------------------------- constant drift
@pytest.mark.parametrize(
    "mag, angle",
    [(0.5, 30.0), (0.9, 0.0), (0.9, 45.0), (0.9, 100.0), (0.9, 200.0), (0.9, 333.0)],
)
def test_constant_drift_matches_zermelo_and_converges(mag, angle):
    w = mag * np.array([math.cos(math.radians(angle)), math.sin(math.radians(angle))])
    sup, rel = zip(*(_zermelo_error(solve_randers, n, w) for n in (30, 60, 120)), strict=True)
    assert sup[0] > sup[1] > sup[2]
    assert sup[2] < 0.75 * sup[0]
    assert max(rel) < 0.012
    assert rel[2] < 0.01


def test_constant_drift_as_accurate_as_the_oum_at_200():
    # the benchmark case: |W|/V = 0.9 at 30 degrees, 200^2; the reference OUM is at 0.44 %
    w = 0.9 * np.array([math.cos(math.radians(30.0)), math.sin(math.radians(30.0))])
    _, rel_new = _zermelo_error(solve_randers, 200, w)
    _, rel_ref = _zermelo_error(solve_oum, 200, w)
    assert rel_new < 0.005
    assert rel_new <= 1.05 * rel_ref


@pytest.mark.parametrize("gain", [0.6, 2.0])
def test_single_camera_seeing_the_whole_plane(gain):
    # constant-law headwind of min(gain, cap V) pointing away from the target everywhere:
    # every straight line to the target is a characteristic, T = |t - s| / (V - min(gain, cap V))
    model = Model(kind="headwind", speed=1.5, gain=gain, wind_cap=0.8, wind_law="constant")
    w = min(gain, 0.8 * 1.5)
    errs = []
    for n in (24, 48, 96):
        g, free = _open(n, size=12.0)
        cam = Camera(6.0, 6.0, 0.0, aperture=360.0)
        tgt = g.centre(n // 4, n // 3)
        drift = headwind_drift(g, free, [free], [cam], tgt, model)
        f = solve_randers(free, drift, 1.5, g, g.cell_of(*tgt))
        X, Y = g.centres()
        exact = np.hypot(X - tgt[0], Y - tgt[1]) / (1.5 - w)
        far = exact * (1.5 - w) >= 3.0
        errs.append(float(np.max(np.abs(f.values[far] - exact[far]) / exact[far])))
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 0.02


def test_zero_drift_is_the_euclidean_distance():
    errs = []
    for n in (30, 60, 120):
        g, free = _open(n)
        tc = (n // 3, n // 5)
        f = solve_randers(free, np.zeros((n, n, 2)), 2.0, g, tc)
        X, Y = g.centres()
        cx, cy = g.centre(*tc)
        err = float(np.max(np.abs(f.values - np.hypot(X - cx, Y - cy) / 2.0)))
        errs.append(err)
        assert err < 0.15 * g.h
    assert errs[0] > errs[1] > errs[2]


# ----------------------------------------------------------------------------- obstacles
def _wall_case(n, thick=0.5):
    g = Grid.from_extent(0.0, 10.0, 0.0, 10.0, 10.0 / n)
    X, Y = g.centres()
    free = ~((X > 5.0) & (X < 5.0 + thick) & (Y < 8.0))
    tgt = g.cell_of(2.1, 2.1)
    start = g.cell_of(8.1, 2.1)
    return g, free, tgt, start


def test_wall_detour_without_wind_converges_to_euclidean_geodesic():
    errs = []
    for n in (40, 80):
        g, free, tgt, start = _wall_case(n)
        t = np.array(g.centre(*tgt))
        s = np.array(g.centre(*start))
        exact = np.hypot(*(t - (5.0, 8.0))) + 0.5 + np.hypot(*(s - (5.5, 8.0)))
        f = solve_randers(free, np.zeros((n, n, 2)), 1.0, g, tgt)
        errs.append((f.values[start] - exact) / exact)
    assert 0.0 < errs[1] < errs[0] < 0.04


def test_strong_wind_does_not_tunnel_through_a_thin_wall():
    n = 80
    g, free, tgt, start = _wall_case(n, thick=0.125)  # one cell thick
    w = np.array([-0.9, 0.0])
    f = solve_randers(free, _const(g, w), 1.0, g, tgt)
    t = np.array(g.centre(*tgt))
    s = np.array(g.centre(*start))
    c1, c2 = np.array([5.0, 8.0]), np.array([5.125, 8.0])
    legs = [c1 - t, c2 - c1, s - c2]
    detour = float(sum(travel_time_constant(-d, w, 1.0) for d in legs[::-1]))
    straight = float(travel_time_constant(t - s, w, 1.0))
    assert f.values[start] > 1.5 * straight
    assert f.values[start] == pytest.approx(detour, rel=0.03)


def test_diagonal_gap_between_touching_blocks_is_closed():
    # two blocked cells touching at a corner: the no-corner-cutting rule of the graph backends
    # and of the OUM; the only way round is the long one
    g, free = _open(9)
    free[:, 4] = False
    free[4, 4] = True
    free[4, 3] = False
    free[3, 4] = False
    free[5, 4] = False
    # column 4 blocked except (4, 4), itself walled above/below/left: the right side is cut off
    free[4, 5] = False
    f = solve_randers(free, _const(g, (0.8, 0.1)), 1.0, g, (0, 0))
    r = solve_oum(free, _const(g, (0.8, 0.1)), 1.0, g, (0, 0))
    assert np.array_equal(np.isinf(f.values), np.isinf(r.values))
    assert np.all(np.isinf(f.values[:, 5:]))


def test_blocked_and_cut_off_cells_are_inf():
    g, free = _open(30)
    free[10:20, 10] = False
    free[10:20, 19] = False
    free[10, 10:20] = False
    free[19, 10:20] = False
    f = solve_randers(free, _const(g, (0.3, -0.2)), 1.0, g, (2, 2))
    assert np.all(np.isinf(f.values[~free]))
    assert np.all(np.isinf(f.values[12:18, 12:18]))
    outside = free.copy()
    outside[11:19, 11:19] = False
    assert np.all(np.isfinite(f.values[outside]))
    assert f.values[2, 2] == 0.0
    assert f.backend == "randers" and f.source == (2, 2)


# ----------------------------------------------------------------------------- vs reference
def _random_plan(rng, n):
    # random rectangles blocked, and a smooth random drift (a sum of Gaussian bumps) scaled to
    # a random peak |W|/V in [0.3, 0.9]: resolved by the grid, so the two schemes must agree
    # to within their discretisation errors (a drift jumping from 0 to 0.9 V within one cell,
    # as at a scope edge, is not resolved, and there two first-order schemes may differ by
    # more than the jump's width)
    g, free = _open(n, size=float(n) * 0.5)
    for _ in range(rng.integers(2, 6)):
        y0, x0 = rng.integers(0, n - 4, size=2)
        hgt, wid = rng.integers(1, max(2, n // 4), size=2)
        free[y0 : y0 + hgt, x0 : x0 + wid] = False
    X, Y = g.centres()
    drift = np.zeros((n, n, 2))
    side = n * 0.5
    for _ in range(4):
        c = rng.uniform(0.0, side, size=2)
        s = rng.uniform(0.15, 0.4) * side
        bump = np.exp(-((X - c[0]) ** 2 + (Y - c[1]) ** 2) / (2 * s * s))
        drift += bump[..., None] * rng.normal(size=2)
    mag = np.hypot(drift[..., 0], drift[..., 1])
    drift *= rng.uniform(0.3, 0.9) / mag.max()
    cells = np.argwhere(free)
    tgt = tuple(int(c) for c in cells[rng.integers(len(cells))])
    return g, free, drift, tgt


def _diff(a, b, far):
    rel = np.abs(a[far] - b[far]) / b[far]
    return float(rel.max()), float(np.median(rel))


def test_agrees_with_the_oum_on_random_plans_and_converges_with_it():
    # two first-order discretisations of one problem: at a coarse grid they differ by about
    # either one's own error (a few per cent at worst, next to walls and in the shadow of
    # corners); on the same plan at three times the resolution (cell centres coincide) they
    # agree more closely
    rng = np.random.default_rng(2026)
    for _ in range(6):
        n = int(rng.integers(30, 46))
        g, free, drift, tgt = _random_plan(rng, n)
        f = solve_randers(free, drift, 1.0, g, tgt).values
        r = solve_oum(free, drift, 1.0, g, tgt).values
        fin = np.isfinite(r)
        assert np.array_equal(np.isfinite(f), fin)
        iy, ix = np.indices(g.shape)
        far = fin & (np.hypot(iy - tgt[0], ix - tgt[1]) >= 8)
        mx, med = _diff(f, r, far)
        assert mx < 0.05 and med < 0.01
        k = 3
        gk = Grid.from_extent(0.0, n * 0.5, 0.0, n * 0.5, 0.5 / k)
        fk = np.repeat(np.repeat(free, k, 0), k, 1)
        dk = np.repeat(np.repeat(drift, k, 0), k, 1)
        tk = (tgt[0] * k + 1, tgt[1] * k + 1)
        ff = solve_randers(fk, dk, 1.0, gk, tk).values[1::k, 1::k]
        rf = solve_oum(fk, dk, 1.0, gk, tk).values[1::k, 1::k]
        mx3, med3 = _diff(ff, rf, far)
        assert med3 < med and mx3 < 0.03


def test_headwind_camera_plan_agrees_with_the_oum_away_from_the_target():
    # the model's own drift (constant law, disc scopes): unresolved jumps at scope edges, so
    # compare only where it matters for J, well away from the target, in a statistical sense
    rng = np.random.default_rng(5)
    n = 60
    g, free = _open(n, size=30.0)
    free[20:24, 10:45] = False
    X, Y = g.centres()
    cams = [Camera(10.0, 20.0, 0.0, aperture=360.0), Camera(22.0, 8.0, 0.0, aperture=360.0)]
    scopes = [free & (np.hypot(X - c.x, Y - c.y) < 6.0) for c in cams]
    model = Model(kind="headwind", speed=1.0, gain=0.7, wind_cap=0.9, wind_law="constant")
    tgt = (50, 50)
    drift = headwind_drift(g, free, scopes, cams, g.centre(*tgt), model)
    f = solve_randers(free, drift, 1.0, g, tgt).values
    r = solve_oum(free, drift, 1.0, g, tgt).values
    starts = np.argwhere(free & (np.hypot(X - 25.0, Y - 25.0) > 0.0))
    pick = starts[rng.choice(len(starts), size=200, replace=False)]
    pick = [tuple(p) for p in pick if r[tuple(p)] > 10.0]
    rel = np.array([abs(f[p] - r[p]) / r[p] for p in pick])
    assert len(rel) > 100
    assert np.median(rel) < 0.01 and rel.max() < 0.05


def test_headwind_entry_point_dispatches():
    g, free = _open(20)
    d = _const(g, (0.2, 0.1))
    a = solve_headwind(free, d, 1.0, g, (3, 4), "randers")
    b = solve_randers(free, d, 1.0, g, (3, 4))
    assert a.backend == "randers" and np.array_equal(a.values, b.values)
    assert solve_headwind(free, d, 1.0, g, (3, 4)).backend == "oum"
    with pytest.raises(ValueError, match="unknown headwind backend"):
        solve_headwind(free, d, 1.0, g, (3, 4), "nope")


def test_path_follows_the_characteristic_in_constant_wind():
    g, free = _open(60, size=6.0)
    w = np.array([0.5, 0.3])
    tgt = (30, 30)
    f = solve_randers(free, _const(g, w), 1.0, g, tgt)
    start = (8, 50)
    pts = f.path(start)
    s = np.array(g.centre(*start))
    t = np.array(g.centre(*tgt))
    # a straight line from s to t: the max distance of the path from the chord is small
    d = t - s
    nrm = np.array([-d[1], d[0]]) / np.linalg.norm(d)
    assert np.max(np.abs((pts - s) @ nrm)) < 2 * g.h
    assert np.linalg.norm(pts[-1] - t) < 2 * g.h


def test_bad_inputs_raise():
    g, free = _open(10)
    with pytest.raises(ValueError):
        solve_randers(free, _const(g, (1.0, 0.0)), 1.0, g, (5, 5))
    with pytest.raises(ValueError):
        solve_randers(free, np.zeros((10, 10)), 1.0, g, (5, 5))
    with pytest.raises(ValueError):
        solve_randers(free, np.zeros((10, 10, 2)), 1.0, g, (5, 5), order=0)
    with pytest.raises(ValueError):
        solve_randers(free, np.zeros((10, 10, 2)), 1.0, g, (5, 5), angle=0.0)
    blocked = free.copy()
    blocked[5, 5] = False
    with pytest.raises(ValueError):
        solve_randers(blocked, np.zeros((10, 10, 2)), 1.0, g, (5, 5))


# ----------------------------------------------------------------------------- machinery
def _reference_march(free, drift, speed, h, tgt):
    # the same scheme written plainly: per-cell stencils from stencil_of, line of sight checked
    # on the fly, a lazy-deletion heap; no shape tables, reverse lists or precomputed flags
    import heapq

    from placement.hj.oum import edge_tau, segment_clear, two_point_update

    ny, nx = free.shape
    pad = 12
    fp = np.zeros((ny + 2 * pad, nx + 2 * pad), dtype=np.uint8)
    fp[pad:-pad, pad:-pad] = free
    flat = fp.ravel()
    nxp = nx + 2 * pad

    def vis(p, q):
        (py, px), (qy, qx) = p, q
        if not (0 <= qy < ny and 0 <= qx < nx) or not free[q]:
            return False
        return bool(segment_clear(flat, nxp, (py + pad) * nxp + px + pad, (qy + pad) * nxp + qx + pad))

    st = {}
    for c in zip(*np.nonzero(free), strict=True):
        st[c] = stencil_of(drift[c], speed)
    t = np.full(free.shape, np.inf)
    done = np.zeros(free.shape, dtype=bool)
    t[tgt] = 0.0
    heap = [(0.0, tgt)]
    while heap:
        tv, y = heapq.heappop(heap)
        if done[y] or tv > t[y]:
            continue
        done[y] = True
        # every x whose stencil holds y
        for x, s in st.items():
            if done[x]:
                continue
            u = (y[1] - x[1], y[0] - x[0])
            hit = np.nonzero((s[:, 0] == u[0]) & (s[:, 1] == u[1]))[0]
            if hit.size == 0 or not vis(x, y):
                continue
            k = int(hit[0])
            wx, wy = drift[x]
            al = speed * speed - wx * wx - wy * wy
            v = t[y] + edge_tau(u[0] * h, u[1] * h, wx, wy, al)
            for k2 in ((k + 1) % len(s), (k - 1) % len(s)):
                z = (x[0] + s[k2][1], x[1] + s[k2][0])
                if not vis(x, z) or not done[z]:
                    continue
                ya = (pad + y[0]) * nxp + pad + y[1]
                za = (pad + z[0]) * nxp + pad + z[1]
                if not segment_clear(flat, nxp, ya, za):
                    continue
                bx, by = s[k2][0] * h, s[k2][1] * h
                v = min(v, two_point_update(u[0] * h, u[1] * h, t[y], bx, by, t[z], wx, wy, al))
            if v < t[x]:
                t[x] = v
                heapq.heappush(heap, (v, x))
    return t


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_kernel_matches_a_plain_reference_implementation(seed):
    # mixed regions: zero drift (one shared shape), a strong constant patch (another), and a
    # varying patch (a shape per cell), with walls: exercises the uniform-neighbourhood path,
    # the reverse lists and the line-of-sight flags against the plain version
    rng = np.random.default_rng(seed)
    n = 18
    g, free = _open(n, size=9.0)
    free[rng.integers(0, n, 12), rng.integers(0, n, 12)] = False
    free[6:12, 9] = False
    drift = np.zeros((n, n, 2))
    drift[2:8, 2:8] = 0.85 * np.array([math.cos(seed), math.sin(seed)])
    ang = rng.uniform(0, 2 * math.pi, size=(6, 6))
    drift[11:17, 10:16, 0] = 0.7 * np.cos(ang)
    drift[11:17, 10:16, 1] = 0.7 * np.sin(ang)
    cells = np.argwhere(free)
    tgt = tuple(int(c) for c in cells[rng.integers(len(cells))])
    f = solve_randers(free, drift, 1.0, g, tgt).values
    ref = _reference_march(free, drift, 1.0, g.h, tgt)
    assert np.array_equal(np.isfinite(f), np.isfinite(ref))
    fin = np.isfinite(ref)
    assert np.allclose(f[fin], ref[fin], rtol=1e-12, atol=1e-12)
