"""One traversal of segments through the grid: the cost, refine and plot agree on every piece."""

from __future__ import annotations

import math

import numpy as np
import pytest

from placement import plot
from placement.grid import Grid
from placement.paths import exposure_split, polyline_cells, polyline_pieces, segment_pieces
from placement.refine.common import Raster

GRIDS = (
    Grid.from_extent(0.0, 6.0, 0.0, 4.0, 1.0),
    Grid.from_extent(-1.3, 1.7, 2.0, 4.1, 0.3),  # h = 0.3: grid lines are not exact in binary
    Grid.from_extent(0.0, 1.0, 0.0, 0.7, 0.1),
)


def _polyline(rng, g: Grid, kind: str) -> np.ndarray:
    """Random polylines, with vertices anywhere, on grid lines, or on grid vertices."""
    k = int(rng.integers(2, 7))
    ix = rng.integers(0, g.nx + 1, k)
    iy = rng.integers(0, g.ny + 1, k)
    vx, vy = g.xmin + ix * g.h, g.ymin + iy * g.h  # grid vertices
    ux, uy = rng.uniform(g.xmin, g.xmax, k), rng.uniform(g.ymin, g.ymax, k)
    if kind == "anywhere":
        pts = np.c_[ux, uy]
    elif kind == "vertices":  # diagonals through vertices, segments along edges
        pts = np.c_[vx, vy]
    elif kind == "edges":  # axis-aligned, each segment running along one grid line
        pts = np.empty((k, 2))
        pts[0] = vx[0], vy[0]
        for i in range(1, k):
            if i % 2:  # along the horizontal grid line the walk is on, to a vertex or not
                pts[i] = (vx[i] if i % 4 == 1 else ux[i], pts[i - 1, 1])
            else:  # vertical to a grid line: along a vertical line when x is a vertex's
                pts[i] = (pts[i - 1, 0], vy[i])
    else:  # centres, as the graph paths are
        pts = np.c_[g.xmin + (np.minimum(ix, g.nx - 1) + 0.5) * g.h, uy]
    return pts


def _cases():
    rng = np.random.default_rng(2026)
    for gi, g in enumerate(GRIDS):
        for kind in ("anywhere", "vertices", "edges", "centres"):
            for rep in range(12):
                pts = _polyline(rng, g, kind)
                v = rng.random(g.shape) < 0.5
                free = rng.random(g.shape) < 0.8
                yield pytest.param(g, pts, v, free, id=f"g{gi}-{kind}-{rep}")


def _lower_envelope_exposure(pts, g: Grid, v, free, n=4000) -> float:
    """Independent: midpoint samples, each charged the smallest walkable ``v`` just beside it.

    A sample on a grid line is shifted a little to each side (diagonally, so a vertex sees all
    four cells); a blocked side counts as 1 (not a side one can step into). Error ~ length/n
    per crossing.
    """
    w = np.where(free, v.astype(float), 1.0)
    d = 1e-7 * g.h
    total = 0.0
    for p0, p1 in zip(pts[:-1], pts[1:], strict=True):
        t = (np.arange(n) + 0.5) / n
        q = p0 + t[:, None] * (p1 - p0)
        best = np.full(n, np.inf)
        for sx in (-d, d):
            for sy in (-d, d):
                cx = np.clip(np.floor((q[:, 0] + sx - g.xmin) / g.h), 0, g.nx - 1).astype(int)
                cy = np.clip(np.floor((q[:, 1] + sy - g.ymin) / g.h), 0, g.ny - 1).astype(int)
                best = np.minimum(best, w[cy, cx])
        total += best.mean() * math.hypot(*(p1 - p0))
    return total


# --------------------------------------------------------------------------- the traversal
@pytest.mark.parametrize(("g", "pts", "v", "free"), list(_cases()))
def test_pieces_tile_the_segment_and_name_the_cells_they_lie_in(g, pts, v, free):
    for p, q in zip(pts[:-1], pts[1:], strict=True):
        pc = segment_pieces(p, q, g)
        seg = math.hypot(*(q - p))
        if seg == 0.0:
            assert pc.length.size == 0
            continue
        assert pc.length.sum() == pytest.approx(seg, rel=1e-12)
        assert np.all(pc.length > 0)
        assert pc.t0[0] == 0.0 and pc.t1[-1] == 1.0
        np.testing.assert_array_equal(pc.t1[:-1], pc.t0[1:])
        np.testing.assert_allclose(pc.length, (pc.t1 - pc.t0) * seg, rtol=1e-12, atol=0)
        # each piece's midpoint lies in the closed square of every cell it names
        mid = p + (0.5 * (pc.t0 + pc.t1))[:, None] * (q - p)
        tol = 1e-9 * g.h
        for cells in (pc.cell_a, pc.cell_b):
            lo = np.c_[g.xmin + cells[:, 1] * g.h, g.ymin + cells[:, 0] * g.h]
            assert np.all(mid >= lo - tol) and np.all(mid <= lo + g.h + tol)
        # two cells only for a piece along the edge they share
        two = np.any(pc.cell_a != pc.cell_b, axis=1) & (pc.length > 1e-9 * g.h)
        diff = pc.cell_b[two] - pc.cell_a[two]
        assert np.all(diff.sum(axis=1) == 1) and np.all(diff >= 0)


def test_a_segment_along_an_edge_names_both_sides():
    g = GRIDS[0]
    pc = segment_pieces((0.5, 1.0), (2.5, 1.0), g)
    assert pc.cell_a.tolist() == [[0, 0], [0, 1], [0, 2]]
    assert pc.cell_b.tolist() == [[1, 0], [1, 1], [1, 2]]
    assert pc.length.tolist() == [0.5, 1.0, 0.5]
    # through grid vertices: pieces inside cells only, and the vertices it meets
    pc = segment_pieces((0.0, 0.0), (3.0, 3.0), g)
    assert pc.cell_a.tolist() == pc.cell_b.tolist() == [[0, 0], [1, 1], [2, 2]]
    assert pc.vertices.tolist() == [[0, 0], [1, 1], [2, 2], [3, 3]]
    assert pc.length == pytest.approx([math.sqrt(2)] * 3, rel=1e-15)


@pytest.mark.parametrize(("g", "pts", "v", "free"), list(_cases())[::7])
def test_a_polyline_is_its_segments_one_after_the_other(g, pts, v, free):
    whole = polyline_pieces(pts, g)
    parts = [segment_pieces(p, q, g) for p, q in zip(pts[:-1], pts[1:], strict=True)]
    for name in ("t0", "t1", "cell_a", "cell_b", "length"):
        want = np.concatenate([getattr(pc, name) for pc in parts])
        np.testing.assert_array_equal(getattr(whole, name), want, err_msg=name)
    # vertices: each segment's, a vertex shared by two segments' ends listed once
    want = [tuple(x) for pc in parts for x in pc.vertices.tolist()]
    want = [x for i, x in enumerate(want) if i == 0 or x != want[i - 1]]
    assert [tuple(x) for x in whole.vertices.tolist()] == want
    want = np.concatenate([np.full(pc.length.size, s) for s, pc in enumerate(parts)])
    np.testing.assert_array_equal(whole.segment, want)
    ca, cb, ln = polyline_cells(pts, g)
    np.testing.assert_array_equal(ca, whole.cell_a)
    np.testing.assert_array_equal(cb, whole.cell_b)
    np.testing.assert_array_equal(ln, whole.length)


# --------------------------------------------------------------------------- the three callers
def _plot_exposed(pts, g, v, free) -> float:
    runs = plot.split_path_by_exposure(pts, g, v, free=free)
    return sum(float(np.hypot(*np.diff(s, axis=0).T).sum()) for s, ex in runs if ex)


def _refine_exposed(pts, g, v, free) -> float:
    r = Raster(g, free if free is not None else np.ones(g.shape, bool), v)
    return sum(r.segment_cost(p, q, 1.0)[1] for p, q in zip(pts[:-1], pts[1:], strict=True))


@pytest.mark.parametrize(("g", "pts", "v", "free"), list(_cases()))
def test_cost_refine_and_plot_agree(g, pts, v, free):
    cost = exposure_split(pts, g, v, free=free)[0]
    assert _refine_exposed(pts, g, v, free) == pytest.approx(cost, rel=1e-12, abs=1e-12)
    assert _plot_exposed(pts, g, v, free) == pytest.approx(cost, rel=1e-12, abs=1e-12)
    # without a walkable mask the plot and the cost agree too (every cell is a side)
    cost_all = exposure_split(pts, g, v)[0]
    assert _plot_exposed(pts, g, v, None) == pytest.approx(cost_all, rel=1e-12, abs=1e-12)
    # and all of them are the lower envelope of v, measured independently
    length = float(np.hypot(*np.diff(pts, axis=0).T).sum())
    assert cost == pytest.approx(_lower_envelope_exposure(pts, g, v, free), abs=2e-3 * length)


@pytest.mark.parametrize("h", [1.0, 0.1, 0.3])
def test_an_on_edge_piece_is_exposed_only_when_both_sides_are_seen(h):
    # a walk along the edge y = 3 h between row 2 (unseen) and row 3 (seen): the walker can
    # keep an arbitrarily small distance on the unseen side, so the piece is unseen. (The
    # point rule of docs/model.md §2 would give the edge to row 3, the seen side.)
    g = Grid.from_extent(0.0, 6 * h, 0.0, 6 * h, h)
    v = np.zeros(g.shape, bool)
    v[3, :] = True
    pts = np.array([[0.5 * h, 3 * h], [5.5 * h, 3 * h]])
    assert exposure_split(pts, g, v)[0] == 0.0
    assert _refine_exposed(pts, g, v, None) == 0.0
    ((seg, exposed),) = plot.split_path_by_exposure(pts, g, v)
    assert not exposed and seg[[0, -1]].tolist() == pts.tolist()
    # both sides seen: exposed over its whole length
    v[2, 1:4] = True
    runs = plot.split_path_by_exposure(pts, g, v)
    assert [ex for _, ex in runs] == [False, True, False]
    assert _plot_exposed(pts, g, v, None) == pytest.approx(3 * h, rel=1e-12)
    assert exposure_split(pts, g, v)[0] == pytest.approx(3 * h, rel=1e-12)
    # a vertical walk along x = 2 h beside a blocked column: the blocked side is no refuge
    free = np.ones(g.shape, bool)
    free[:, 1] = False
    v = np.zeros(g.shape, bool)
    v[:, 2] = True
    pts = np.array([[2 * h, 0.5 * h], [2 * h, 4.5 * h]])
    assert exposure_split(pts, g, v)[0] == 0.0 == _plot_exposed(pts, g, v, None)
    want = 4 * h
    assert exposure_split(pts, g, v, free=free)[0] == pytest.approx(want, rel=1e-12)
    assert _plot_exposed(pts, g, v, free) == pytest.approx(want, rel=1e-12)
    assert _refine_exposed(pts, g, v, free) == pytest.approx(want, rel=1e-12)
