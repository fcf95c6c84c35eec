"""``exact_relocate_pair``: two cameras relocated at once, ranked by the pooled-path bound of
the pair (``pair_bounds``), one row-generation round per proposal."""

from __future__ import annotations

import numpy as np
import pytest

from placement.scenario import load
from placement.solvers import Problem
from placement.solvers.annealing import SAOptions, make_context
from placement.solvers.moves import (
    MoveContext,
    PathPool,
    _pair_poses,
    exact_relocate_pair,
    pair_bounds,
)
from tests import cases


@pytest.fixture(scope="module")
def tiny():
    """tiny-corridor (two cameras on the end walls) and a layout of its 3.2829 basin: a
    camera on each end wall, where the best known layout (3.4012) needs both moved."""
    p = Problem.from_scenario(load("tiny-corridor"), count=2, space="continuous")
    cam = p.space.sample(np.random.default_rng(0))
    layout = (
        cam.moved(x=0.0, y=5.0, heading=350.5376777909744),
        cam.moved(x=12.0, y=2.804847755596555, heading=162.56181683940957),
    )
    return p, layout


def _direct_pair_bound(pool, covered0, scope_a, scope_b):
    """The pooled bound of one pair, path by path with the union of the scopes (no algebra)."""
    cov = covered0 | scope_a | scope_b
    total = 0.0
    for p, paths in enumerate(pool.paths):
        best = min(
            length + pool.eta * float(np.sum(half[cov[cells]])) for cells, half, length in paths
        )
        total += best / pool.norm[p]
    return total / len(pool.paths)


def test_pair_bounds_equal_a_direct_sum_and_bound_the_objective():
    p = Problem.from_scenario(cases.scenario("walls"), space="continuous")
    space, ev = p.space, p.evaluator
    ctx = make_context(p, space, SAOptions())
    rng = np.random.default_rng(5)
    for _ in range(20):
        ctx.pool.add(ev.evaluate(space.sample_layout(2, rng)))
    layout = space.sample_layout(2, rng)
    evaluation = ev.evaluate(layout)
    ctx.pool.add(evaluation)
    covered0 = np.asarray(ev.coverage_mask(())).ravel().copy()
    g = space.grid
    w = np.full(g.ny * g.nx, 1e-5)
    cams, scopes = _pair_poses(ctx, layout[0], covered0, w)
    assert len(cams) > 4
    # each pose's scope row is the real scope of that camera (the own cell where it is free)
    for cam, row in zip(cams[:6], scopes[:6], strict=True):
        real = np.asarray(ev.scope(cam)).ravel()
        iy, ix = g.cell_of(cam.x, cam.y)
        extra = np.flatnonzero(row & ~real)
        assert set(extra.tolist()) <= {iy * g.nx + ix}
        assert not (real & ~row).any()
    ub = pair_bounds(ctx.pool, covered0, scopes, scopes)
    checked = 0
    for a in range(0, len(cams), 3):
        for b in range(1, len(cams), 5):
            want = _direct_pair_bound(ctx.pool, covered0, scopes[a], scopes[b])
            assert ub[a, b] == pytest.approx(want, rel=1e-12, abs=1e-12)
            J = ev.evaluate((cams[a], cams[b])).objective
            assert J <= ub[a, b] + 1e-9  # every pooled path is a route the adversary has
            checked += 1
    assert checked > 10


def test_pair_bounds_memo_gives_the_same_bits_as_the_pool_grows_and_drops_paths():
    # _pair_rounds asks again after each evaluation has been pooled: with the memo each
    # pooled path's costs are computed once, and the bounds must be the ones computed afresh
    p = Problem.from_scenario(cases.scenario("walls"), space="continuous")
    space, ev = p.space, p.evaluator
    ctx = make_context(p, space, SAOptions())
    pool = PathPool(p.scenario, size=3)  # small, so that the rounds below evict paths
    rng = np.random.default_rng(8)
    for _ in range(4):
        pool.add(ev.evaluate(space.sample_layout(2, rng)))
    layout = space.sample_layout(2, rng)
    covered0 = np.asarray(ev.coverage_mask(())).ravel().copy()
    w = np.full(space.grid.ny * space.grid.nx, 1e-5)
    ctx = MoveContext(**{**ctx.__dict__, "pool": pool})
    cams, scopes = _pair_poses(ctx, layout[0], covered0, w)
    assert len(cams) > 2
    memo = {}
    reused = 0
    for _ in range(6):
        before = len(memo)
        got = pair_bounds(pool, covered0, scopes, scopes, memo)
        want = pair_bounds(pool, covered0, scopes, scopes)
        assert np.array_equal(got, want)
        reused += sum(len(paths) for paths in pool.paths) - (len(memo) - before)
        pool.add(ev.evaluate(space.sample_layout(2, rng)))
    assert reused > 0  # the memo was read, not only filled
    assert len(memo) > 3 * len(pool.paths)  # and evicted paths came and went


def test_pair_move_leaves_a_basin_no_one_camera_move_leaves(tiny):
    """Brute force: no site pose of either camera alone improves the layout; the pair move
    (its rounds run to the end) finds the best pair of its candidate poses, as the
    exhaustive search over those pairs does, and that pair is better."""
    p, layout = tiny
    space, ev = p.space, p.evaluator
    ctx = make_context(p, space, SAOptions())
    J0 = ev.evaluate(layout).objective
    assert J0 == pytest.approx(3.2829, abs=1e-4)
    sites = ctx.sites
    kind = sites._kind(space, ev, layout[0])
    single = []
    for k in kind.site:
        win = sites.windows(space, ev, layout[0], int(k))
        x, y = sites.points[int(k)]
        for h in win.headings:
            cam = layout[0].moved(x=float(x), y=float(y), heading=float(h))
            for i in range(2):
                new = list(layout)
                new[i] = cam
                e = ev.evaluate(tuple(new))
                ctx.pool.add(e)
                single.append(e.objective)
    assert len(single) > 500
    assert max(single) <= J0 + 1e-12  # no one-camera relocation helps
    evaluation = ev.evaluate(layout)
    ctx.pool.add(evaluation)
    # the pair move, every round (each proposal evaluated and pooled before the next)
    rng = np.random.default_rng(0)
    found = []
    for prop in exact_relocate_pair(layout, evaluation, ctx, rng, limit=100_000):
        e = ev.evaluate(prop.layout)
        ctx.pool.add(e)
        found.append(e.objective)
        moved = [i for i in range(2) if prop.layout[i] != layout[i]]
        assert moved
    assert max(found) > J0 + 0.01
    # exhaustive over the same candidate poses: the rounds ended only when no untried pair's
    # bound reached J0, and the bound is an upper bound, so they found the best pair
    covered0 = np.asarray(ev.coverage_mask(())).ravel()
    g = space.grid
    w = np.full(g.ny * g.nx, 1e-5)
    path = np.concatenate(
        [np.asarray(c).reshape(-1, 2) @ np.array([g.nx, 1]) for c in evaluation.path_cells()]
    )
    w[path] = 1.0
    cams, _ = _pair_poses(ctx, layout[0], covered0, w)
    best = max(
        ev.evaluate((cams[a], cams[b])).objective
        for a in range(len(cams))
        for b in range(a + 1, len(cams))
    )
    assert max(found) == pytest.approx(best, abs=1e-12)
    # a second call on the same layout and pair proposes nothing (each is tried once)
    assert list(exact_relocate_pair(layout, evaluation, ctx, rng, limit=4)) == []


def test_pair_move_needs_two_cameras_and_a_ready_pool(tiny):
    p, layout = tiny
    ctx = make_context(p, p.space, SAOptions())
    e = p.evaluator.evaluate(layout)
    rng = np.random.default_rng(1)
    assert exact_relocate_pair(layout[:1], e, ctx, rng, limit=4) == []
    fresh = MoveContext(**{**ctx.__dict__, "pool": PathPool(p.scenario)})
    assert exact_relocate_pair(layout, e, fresh, rng, limit=4) == []  # empty pool: no bound


def test_polish_pair_is_validated_and_zero_keeps_the_previous_kernels():
    from placement.errors import PlacementInputError
    from placement.solvers import registry
    from placement.solvers.annealing import _polish_kernels

    with pytest.raises(PlacementInputError, match="polish_pair"):
        registry.create("sa", polish_pair=1.5)
    p = Problem.from_scenario(cases.scenario("walls"), space="continuous")
    ctx = make_context(p, p.space, SAOptions())
    without = _polish_kernels(ctx, 0.5, 0.5, 0.0)
    with_pair = _polish_kernels(ctx, 0.5, 0.5, 0.2)
    assert len(with_pair) == len(without) + 1
    assert sum(w for w, _ in with_pair) == pytest.approx(sum(w for w, _ in without))
    # the pair kernel takes its share of the heading-exact weight (0.5) and no more
    assert with_pair[-1][0] == pytest.approx(0.5 * 0.2)
