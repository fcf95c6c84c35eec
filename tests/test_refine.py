"""Path refinement and continuous-time cross-checks (placement.refine) against known answers."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from placement.grid import Grid
from placement.hj import solve_exposure
from placement.paths import path_cost
from placement.refine import (
    path_admissible,
    polyline_exposure_cost,
    polyline_raster_time,
    refine_evaluation,
    refine_exposure_path,
    segment_admissible,
    shortcut_path,
    zermelo_constant_time,
    zermelo_min_time,
)

BACKENDS = ("dijkstra4", "dijkstra8", "dijkstra16", "fmm")


# ------------------------------------------------------------------ exact geometry
def test_segment_admissible_known_cases():
    g = Grid.from_extent(0, 4, 0, 4, 1.0)
    free = np.ones(g.shape, bool)
    free[1, 1] = False  # cell [1,2] x [1,2]
    assert segment_admissible((0.5, 0.5), (3.5, 0.5), g, free)
    assert not segment_admissible((0.5, 1.5), (3.5, 1.5), g, free)  # through the blocked cell
    assert segment_admissible((0.5, 1.0), (3.5, 1.0), g, free)  # along its lower edge
    assert segment_admissible((0.5, 0.5), (1.0, 1.0), g, free)  # touching its corner
    assert not segment_admissible((0.5, 0.5), (4.5, 0.5), g, free)  # leaves the region
    # diagonal pinch: (1,1) and (2,2) blocked; the segment squeezes through their shared corner
    free[2, 2] = False
    assert not segment_admissible((1.5, 2.5), (2.5, 1.5), g, free)
    # the crack between two blocked cells (1,1) and (1,2): both sides blocked
    free2 = np.ones(g.shape, bool)
    free2[1, 1:3] = False
    free2[2, 1:3] = False
    assert not segment_admissible((0.5, 2.0), (3.5, 2.0), g, free2)


def test_exact_cost_matches_paths_module_and_blocked_sides_do_not_hide():
    rng = np.random.default_rng(3)
    g = Grid.from_extent(0, 5, 0, 5, 0.5)
    free = np.ones(g.shape, bool)
    v = (rng.random(g.shape) < 0.4).astype(float)
    for _ in range(20):
        pts = rng.uniform(0, 5, size=(5, 2))
        c, length, exposed = polyline_exposure_cost(pts, g, free, v, 1.7)
        assert c == pytest.approx(path_cost(pts, g, v, 1.7), rel=1e-12)
        assert c == pytest.approx(length + 1.7 * exposed, rel=1e-12)
    # a path along a wall edge whose free side is watched is exposed (not 0 as min(v) says)
    free[:, 4] = False
    v = np.zeros(g.shape)
    v[:, 3] = 1.0
    pts = np.array([[2.0, 0.5], [2.0, 4.5]])  # x = 2.0: edge between columns 3 and 4
    c, length, exposed = polyline_exposure_cost(pts, g, free, v, 1.0)
    assert exposed == pytest.approx(4.0) and c == pytest.approx(8.0)


# ------------------------------------------------------------------ exposure refinement
def test_open_plan_staircase_becomes_the_straight_line():
    g = Grid.from_extent(0, 10, 0, 6, 0.25)
    free = np.ones(g.shape, bool)
    v = np.zeros(g.shape)
    s, t = (2, 3), (21, 37)
    p = solve_exposure(free, v, 1.0, g, t, "dijkstra4").path(s)
    rp = refine_exposure_path(g, free, v, 1.0, p)
    straight = math.dist(g.centre(*s), g.centre(*t))
    assert rp.initial_cost == pytest.approx(0.25 * (19 + 34))  # the L1 staircase
    assert rp.cost == pytest.approx(straight, rel=1e-9)
    assert rp.status == "refined" and rp.exposed_length == 0.0
    np.testing.assert_allclose(rp.points[[0, -1]], p[[0, -1]])


@pytest.mark.parametrize("backend", ["dijkstra4", "dijkstra16"])
def test_half_plane_edge_reaches_the_exact_refraction_minimum(backend):
    g = Grid.from_extent(0, 10, 0, 10, 0.25)
    free = np.ones(g.shape, bool)
    v = np.zeros(g.shape)
    v[20:, :] = 1.0  # seen above y = 5
    eta = 2.0
    sc, tc = (4, 3), (34, 30)
    p = solve_exposure(free, v, eta, g, tc, backend).path(sc)
    rp = refine_exposure_path(g, free, v, eta, p)
    s, t = np.array(g.centre(*sc)), np.array(g.centre(*tc))

    def snell(x):
        return math.hypot(x - s[0], 5 - s[1]) + (1 + eta) * math.hypot(t[0] - x, t[1] - 5)

    best = minimize_scalar(snell, bounds=(0, 10), method="bounded", options={"xatol": 1e-12})
    assert rp.cost <= rp.initial_cost
    # measured: within 1e-11 relative for every backend (the polish slides the kink along
    # the edge to the refraction point)
    assert rp.cost == pytest.approx(best.fun, rel=1e-7)
    assert rp.initial_cost > best.fun * 1.005  # and the grid path was visibly worse


def _random_plan(seed):
    rng = np.random.default_rng(seed)
    g = Grid.from_extent(0, 8, 0, 8, 0.5)
    free = rng.random(g.shape) > 0.22
    v = (rng.random(g.shape) < 0.35) & free
    # keep start and target free and in one component
    from scipy.ndimage import label

    free[1, 1] = free[14, 14] = True
    lab, _ = label(free)
    if lab[1, 1] != lab[14, 14]:
        return None
    return g, free, v.astype(float)


@pytest.mark.parametrize("seed", [0, 1, 4])
def test_refined_path_never_costs_more_on_random_plans(seed):
    plan = _random_plan(seed)
    if plan is None:
        pytest.skip("start and target disconnected for this seed")
    g, free, v = plan
    eta = 1.5
    for backend in BACKENDS:
        f = solve_exposure(free, v, eta, g, (14, 14), backend)
        p = f.path((1, 1))
        rp = refine_exposure_path(g, free, v, eta, p)
        c0 = polyline_exposure_cost(p, g, free, v, eta)[0]
        assert rp.initial_cost == pytest.approx(c0, rel=1e-12)
        assert rp.cost <= rp.initial_cost
        assert rp.cost == pytest.approx(
            polyline_exposure_cost(rp.points, g, free, v, eta)[0], rel=1e-12
        )
        assert path_admissible(rp.points, g, free), backend
        np.testing.assert_allclose(rp.points[[0, -1]], p[[0, -1]])
        if backend in ("dijkstra4", "dijkstra8"):
            # the graph value itself: the grid path's cost is the graph's u for 4/8 moves
            assert c0 == pytest.approx(f.values[1, 1], rel=1e-9)


def test_shortcut_never_dearer_and_stays_clear():
    plan = _random_plan(0)
    g, free, v = plan
    p = solve_exposure(free, v, 3.0, g, (14, 14), "dijkstra8").path((1, 1))
    q = shortcut_path(p, g, free, v, 3.0)
    assert len(q) <= len(p)
    assert (
        polyline_exposure_cost(q, g, free, v, 3.0)[0]
        <= polyline_exposure_cost(p, g, free, v, 3.0)[0]
    )
    assert path_admissible(q, g, free)


# ------------------------------------------------------------------ Zermelo
def test_zermelo_constant_drift_matches_closed_form():
    g = Grid.from_extent(0, 10, 0, 10, 0.5)
    free = np.ones(g.shape, bool)
    W = np.array([0.3, 0.2])
    drift = np.broadcast_to(W, (*g.shape, 2)).copy()
    s, t = np.array(g.centre(2, 2)), np.array(g.centre(15, 17))
    init = np.array([s, [s[0], t[1]], t])  # a bent initial guess
    rp = zermelo_min_time(g, free, drift, 1.0, s, t, init)
    exact = (-(t - s) @ W + math.sqrt(((t - s) @ W) ** 2 + (1 - W @ W) * (t - s) @ (t - s))) / (
        1 - W @ W
    )
    assert float(zermelo_constant_time(t - s, W, 1.0)) == pytest.approx(exact, rel=1e-14)
    assert rp.status == "refined"
    # measured: 1e-15 relative (straight line, exact quadrature)
    assert rp.time == pytest.approx(exact, rel=1e-8)
    assert rp.info["ocp_time"] == pytest.approx(exact, rel=1e-8)
    assert rp.info["raster_time"] == pytest.approx(exact, rel=1e-8)
    assert rp.initial_cost == pytest.approx(
        polyline_raster_time(init, g, free, drift, 1.0), rel=1e-9
    )
    assert rp.cost < rp.initial_cost


def test_zermelo_failure_returns_the_initial_path():
    g = Grid.from_extent(0, 10, 0, 10, 0.5)
    free = np.ones(g.shape, bool)
    drift = np.zeros((*g.shape, 2))
    drift[..., 0] = 0.4
    s, t = np.array(g.centre(2, 2)), np.array(g.centre(15, 17))
    init = np.array([s, [s[0], t[1]], t])
    rp = zermelo_min_time(g, free, drift, 1.0, s, t, init, max_iter=1)
    assert rp.status == "initial" and "Maximum_Iterations" in rp.solver_status
    np.testing.assert_array_equal(rp.points, init)
    assert rp.cost == rp.initial_cost


def test_zermelo_variable_wind_agrees_with_oum():
    pytest.importorskip("placement.hj.oum")
    from placement.hj.oum import solve_oum

    L, V = 8.0, 1.0
    errs = []
    for h in (0.2, 0.1):
        g = Grid.from_extent(0, L, 0, L, h)
        X, Y = g.centres()
        W = np.stack([0.5 * np.sin(np.pi * Y / L), 0.4 * np.cos(np.pi * X / L)], axis=-1)
        free = np.ones(g.shape, bool)
        s, t = g.cell_of(1.0, 1.0), g.cell_of(7.0, 6.5)
        f = solve_oum(free, W, V, g, t)
        p = f.path(s)
        # the field is smooth: interpolate it as it is
        rp = zermelo_min_time(g, free, W, V, g.centre(*s), g.centre(*t), p, smoothing=0.0)
        assert rp.solver_status == "Solve_Succeeded"
        assert rp.cost <= rp.initial_cost
        T = rp.info["ocp_time"]
        assert rp.time == pytest.approx(T, rel=1e-4)  # chord polyline vs shooting trajectory
        errs.append(abs(f.values[s] - T) / T)
    # measured: OUM off by 1.24 % at h = 0.2 and 0.61 % at h = 0.1 (first order)
    assert errs[1] < 0.7 * errs[0]
    assert errs[1] < 0.01


def test_zermelo_avoids_a_wall():
    g = Grid.from_extent(0, 10, 0, 10, 0.5)
    free = np.ones(g.shape, bool)
    free[0:14, 9:11] = False  # a wall from the floor up to y = 7
    drift = np.zeros((*g.shape, 2))
    s, t = np.array(g.centre(2, 2)), np.array(g.centre(2, 17))
    init = np.array([s, [4.75, 8.25], [5.25, 8.25], t])
    rp = zermelo_min_time(g, free, drift, 1.0, s, t, init)
    assert rp.status == "refined"
    assert path_admissible(rp.points, g, free)
    corner_l, corner_r = np.array([4.5, 7.0]), np.array([5.5, 7.0])
    geodesic = np.linalg.norm(corner_l - s) + 1.0 + np.linalg.norm(t - corner_r)
    # the clearance margin (0.25 h) costs a little: the time is above the geodesic
    assert geodesic <= rp.time <= geodesic * 1.02


# ------------------------------------------------------------------ evaluation
def test_refine_evaluation_exposure_and_headwind():
    import placement.scenario as S
    from placement.objective import Evaluator

    for name in ("tiny-corridor", "paper-headwind"):
        sc = S.load(name)
        ev = Evaluator(sc)
        e = ev.evaluate(())
        out = refine_evaluation(ev, e)
        assert len(out) == len(sc.pairs)
        for d in out:
            assert {"cost", "initial_cost", "length", "status", "points"} <= set(d)
            assert ("exposed_length" in d) == (sc.model.kind == "exposure")
            assert ("time" in d) == (sc.model.kind == "headwind")
            assert d["cost"] <= d["initial_cost"]
            assert path_admissible(np.array(d["points"]), sc.grid, ev.free)


def test_casadi_is_imported_lazily():
    code = "import sys, placement.refine; print('casadi' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
