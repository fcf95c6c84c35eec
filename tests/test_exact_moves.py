"""Heading-exact proposals of ``sa``: maximal scopes by critical headings, and the path-pool bound."""

from __future__ import annotations

import numpy as np
import pytest

from placement.solvers import Problem
from placement.solvers.annealing import SAOptions, make_context
from placement.solvers.moves import PathPool, _windows, critical_headings, heading_choices
from tests import cases


def _scope_set(ev, cam):
    return frozenset(np.flatnonzero(np.asarray(ev.scope(cam)).ravel()).tolist())


@pytest.fixture(scope="module")
def walls():
    return Problem.from_scenario(cases.scenario("walls"), space="continuous")


@pytest.fixture(scope="module")
def room():
    return Problem.from_scenario(cases.scenario("room"), space="continuous")


@pytest.mark.parametrize("which", ["walls", "room"])
def test_critical_headings_give_every_maximal_scope(which, walls, room):
    problem = walls if which == "walls" else room
    ev, space = problem.evaluator, problem.space
    rng = np.random.default_rng(0)
    for _ in range(6):
        cam = space.sample(rng)
        if cam.aperture >= 360.0:
            cam = cam.moved(aperture=90.0)
        got = critical_headings(space, ev, cam)
        assert got is not None
        exact = [_scope_set(ev, cam.moved(heading=float(h))) for h in got[0]]
        # a 0.05-degree sweep: every scope it meets lies inside some heading-exact scope
        for h in np.arange(0.0, 360.0, 0.05):
            s = _scope_set(ev, cam.moved(heading=float(h)))
            assert any(s <= e for e in exact), h
        # and no heading-exact scope is a strict subset of another (they are maximal)
        for a in exact:
            assert not any(a < b for b in exact)


def test_window_sizes_match_the_real_scopes(walls):
    ev, space = walls.evaluator, walls.space
    rng = np.random.default_rng(1)
    for _ in range(10):
        cam = space.sample(rng).moved(aperture=90.0)
        win = _windows(space, ev, cam)
        # plus the camera's own cell, in every scope when it is free (walls: maybe blocked)
        own_in = bool(np.asarray(ev.scope(cam.moved(aperture=360.0))).ravel()[win.own])
        sizes = win.sums(np.ones(win.n)) + own_in
        real = [len(_scope_set(ev, cam.moved(heading=float(h)))) for h in win.headings]
        assert sizes.tolist() == real


def test_pooled_path_bound_is_an_upper_bound_and_tight_on_its_own_path(walls):
    ev, space = walls.evaluator, walls.space
    ctx = make_context(walls, space, SAOptions())
    assert ctx.pool is not None
    pool = PathPool(walls.scenario)
    rng = np.random.default_rng(2)
    for _ in range(15):
        pool.add(ev.evaluate(space.sample_layout(2, rng)))
    pool_ctx = ctx.__class__(**{**ctx.__dict__, "pool": pool})
    checked = 0
    for _ in range(8):
        layout = space.sample_layout(2, rng)
        evaluation = ev.evaluate(layout)
        pool.add(evaluation)
        cams, ub = heading_choices(pool_ctx, layout, 0, evaluation, layout[0])
        for cam, bound in zip(cams, ub, strict=True):
            new = ev.evaluate((cam, layout[1]))
            assert new.objective <= bound + 1e-9  # every pooled path is a route
            checked += 1
    assert checked > 0
    # with the layout's own optimal path pooled, the bound is its value (same edge costs)
    for _ in range(5):
        layout = space.sample_layout(2, rng)
        win = _windows(space, ev, layout[0])
        j = int(rng.integers(win.headings.size))
        layout = (layout[0].moved(heading=float(win.headings[j])), layout[1])
        evaluation = ev.evaluate(layout)
        pool.add(evaluation)
        covered = np.asarray(ev.coverage_mask(layout[1:])).ravel().copy()
        covered[win.own] = True
        bound = pool.bounds(covered, win)[j]
        assert bound == pytest.approx(evaluation.objective, rel=1e-9, abs=1e-9)


def _pooled(walls, seed: int):
    """``(evaluator, space, context, rng)`` with ten random layouts' paths in the pool."""
    ev, space = walls.evaluator, walls.space
    ctx = make_context(walls, space, SAOptions())
    rng = np.random.default_rng(seed)
    for _ in range(10):
        ctx.pool.add(ev.evaluate(space.sample_layout(2, rng)))
    return ev, space, ctx, rng


def test_choices_never_drop_an_improving_heading(walls):
    """Pruning by the bound is safe: the best heading-exact pose is always among the choices."""
    ev, space, ctx, rng = _pooled(walls, 3)
    for _ in range(6):
        layout = space.sample_layout(2, rng)
        evaluation = ev.evaluate(layout)
        ctx.pool.add(evaluation)
        headings = _windows(space, ev, layout[0]).headings
        values = [ev.evaluate((layout[0].moved(heading=float(h)), layout[1])).objective for h in headings]
        cams, _ = heading_choices(ctx, layout, 0, evaluation, layout[0])
        kept = {c.heading for c in cams}
        for h, J in zip(headings, values, strict=True):
            if J > evaluation.objective + 1e-12:
                assert float(h) in kept


def test_critical_headings_agree_with_the_exact_candidate_generator(walls):
    """The kernels' own windows and solvers.headings.exact_headings give the same maximal
    scopes (two independent constructions of the same set)."""
    from placement.solvers.headings import exact_headings

    ev, space = walls.evaluator, walls.space
    rng = np.random.default_rng(4)
    for _ in range(8):
        cam = space.sample(rng).moved(aperture=90.0)
        mine = {_scope_set(ev, cam.moved(heading=float(h))) for h in _windows(space, ev, cam).headings}
        theirs = {
            frozenset(np.flatnonzero(m.ravel()).tolist())
            for _, m in exact_headings(
                ev.grid, ev.opaque, ev.free, cam.x, cam.y, cam.aperture, cam.range
            )
        }
        assert mine == theirs


def test_relocation_prefilter_matches_each_sites_own_windows():
    """The concatenated scoring of every site at once equals, site by site, the heaviest
    maximal scope that ``critical_headings`` finds there with the same weights."""
    from placement.solvers.moves import RelocationSites

    for name in ("walls", "room"):
        p = Problem.from_scenario(cases.scenario(name), space="continuous")
        space = p.space
        sites = RelocationSites(space)
        assert len(sites.points) > 0
        g = space.grid
        rng = np.random.default_rng(0)
        weights = rng.random(g.ny * g.nx)
        cam = space.sample(rng)
        best = []
        for x, y in sites.points:
            c = cam.moved(x=float(x), y=float(y))
            got = critical_headings(space, p.evaluator, c, weights)
            # critical_headings adds the own cell where the scope holds it; the prefilter
            # leaves it out (it is in every scope of the site)
            if got is None:
                best.append(-np.inf)
                continue
            full = np.asarray(p.evaluator.scope(c.moved(aperture=360.0))).ravel()
            iy, ix = g.cell_of(c.x, c.y)
            own = weights[iy * g.nx + ix] * bool(full[iy * g.nx + ix])
            best.append(float(np.max(got[1])) - own)
        best = np.array(best)
        keep = sites.prefilter(space, p.evaluator, cam, weights, 5)
        want = np.lexsort((np.arange(best.size), -best))[:5]
        assert list(keep) == list(want)


def test_exact_relocate_moves_one_camera_to_a_site_and_never_proposes_a_hopeless_pose():
    from placement.solvers.moves import RelocationSites, exact_relocate

    p = Problem.from_scenario(cases.scenario("walls"), space="continuous")
    space = p.space
    ctx = make_context(p, space, SAOptions())
    assert isinstance(ctx.sites, RelocationSites)
    rng = np.random.default_rng(3)
    points = {(float(x), float(y)) for x, y in ctx.sites.points}
    seen_any = False
    for _ in range(10):
        layout = space.sample_layout(p.count, rng)
        ev = p.evaluator.evaluate(layout)
        ctx.pool.add(ev)
        props = exact_relocate(layout, ev, ctx, rng, limit=4)
        assert len(props) <= 4
        for prop in props:
            seen_any = True
            moved = [i for i in range(len(layout)) if prop.layout[i] != layout[i]]
            assert len(moved) == 1
            i = moved[0]
            cam = prop.layout[i]
            assert (cam.x, cam.y) in points
            assert cam.aperture == layout[i].aperture and cam.type == layout[i].type
            # the pose is one of the site's poses that could raise J (bound >= current J)
            cams, _ = heading_choices(ctx, layout, i, ev, cam)
            assert any(abs(c.heading - cam.heading) < 1e-9 for c in cams)
    assert seen_any


def test_spread_order_is_a_permutation_whose_prefixes_spread():
    from placement.solvers.moves import spread_order

    for n in (0, 1, 2, 7, 64, 1000):
        o = spread_order(n)
        assert sorted(o.tolist()) == list(range(n))
    o = spread_order(1000)
    # every prefix of length m leaves no gap wider than about 2 n / m
    for m in (4, 16, 100):
        gaps = np.diff(np.sort(np.concatenate([[-1], o[:m], [1000]])))
        assert gaps.max() <= 2 * 1000 / m + 1


def test_relocation_sites_bound_memory_and_prefilter_the_sites_kept(monkeypatch):
    """Under a small bound the windows cover a spread subset of the points, never more than
    the bound, and the prefilter ranks exactly those sites as brute force does."""
    from placement.solvers import moves
    from placement.solvers.moves import RelocationSites

    p = Problem.from_scenario(cases.scenario("room"), space="continuous")
    space = p.space
    full = RelocationSites(space)
    rng = np.random.default_rng(1)
    cam = space.sample(rng)
    whole = full._kind(space, p.evaluator, cam)
    cap = whole.flat.size // 5
    monkeypatch.setattr(moves, "RELOCATE_ENTRIES", cap)
    sites = RelocationSites(space)
    got = sites._kind(space, p.evaluator, cam)
    assert 0 < got.flat.size <= cap
    kept = got.site  # the sites built, one entry each, in site order
    assert np.array_equal(kept, np.unique(kept))
    assert 1 < kept.size < whole.site.size
    n = len(sites.points)
    assert kept.min() < n // 4 and kept.max() >= 3 * n // 4  # spread over the points
    weights = rng.random(space.grid.ny * space.grid.nx)
    best = np.full(n, -np.inf)
    for k in kept:
        c = cam.moved(x=float(sites.points[k][0]), y=float(sites.points[k][1]))
        win = _windows(space, p.evaluator, c)
        best[k] = win.sums(weights[win.flat]).max()
    want = np.lexsort((np.arange(n), -best))[: min(5, kept.size)]
    assert list(sites.prefilter(space, p.evaluator, cam, weights, 5)) == list(want)


def test_relocation_points_are_thinned_to_a_lattice_under_the_bound(monkeypatch):
    from placement.solvers import moves
    from placement.solvers.moves import RelocationSites

    p = Problem.from_scenario(cases.scenario("room"), space="continuous")
    n_all = len(RelocationSites(p.space).points)
    monkeypatch.setattr(moves, "RELOCATE_POINTS", n_all // 3)
    pts = RelocationSites(p.space).points
    assert 0 < len(pts) <= n_all // 3
    half = 0.5 * p.space.grid.h
    steps = np.diff(np.unique(pts[:, 0]))
    assert np.allclose(steps / half, np.round(steps / half)) and steps.min() > half * 1.5
    assert all(p.space.valid_point(float(x), float(y)) for x, y in pts)


def test_choices_are_made_on_access_and_equal_the_turned_cameras(walls):
    # heading_choices hands out a lazy sequence (the kernels take one or a few of its
    # cameras): each entry is the camera turned to its heading, in the ranked order
    from placement.solvers.moves import _Turned

    ev, space, ctx, rng = _pooled(walls, 4)
    seen = 0
    for _ in range(6):
        layout = space.sample_layout(2, rng)
        evaluation = ev.evaluate(layout)
        cams, ub = heading_choices(ctx, layout, 0, evaluation, layout[0])
        assert isinstance(cams, _Turned) and len(cams) == len(ub)
        eager = [layout[0].moved(heading=float(h)) for h in cams.headings]
        assert list(cams) == eager
        if eager:
            seen += 1
            assert cams[0] == eager[0] and cams[-1] == eager[-1]
            assert cams[1:3] == eager[1:3]
            with pytest.raises(IndexError):
                cams[len(eager)]
    assert seen > 0
