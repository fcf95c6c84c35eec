"""Heading-exact candidates against a fine heading sweep of ``scope``, and dense points."""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

from placement.camera import Camera
from placement.errors import ScenarioError
from placement.grid import Grid
from placement.scenario_io import parse_scenario
from placement.solvers.headings import (
    cells_to_mask,
    dense_points,
    exact_heading_cells,
    exact_headings,
    heading_exact_candidates,
    wall_points,
)
from placement.solvers.space import generate_candidates, wall_edges
from placement.visibility import scope
from tests.cases import ROOM, WALLS


def _random_plan(seed):
    rng = np.random.default_rng(seed)
    ny, nx = (int(v) for v in rng.integers(6, 13, size=2))
    grid = Grid.from_extent(0.0, nx * 1.0, 0.0, ny * 1.0, 1.0)
    blocked = rng.random((ny, nx)) < 0.2
    opaque = blocked & (rng.random((ny, nx)) < 0.7)  # the rest is glass
    free = ~blocked
    cells = np.argwhere(free)
    iy, ix = (int(v) for v in cells[rng.integers(len(cells))])
    kind = seed % 3
    if kind == 0:  # a cell centre: directions at exact multiples of 45 degrees
        x, y = grid.centre(iy, ix)
    elif kind == 1:  # a random interior point
        x, y = ix + float(rng.random()), iy + float(rng.random())
    else:  # on a vertical grid line, as a wall mount may be
        x, y = float(ix), iy + float(rng.random())
    aperture = float(rng.choice([30.0, 45.0, 60.0, 90.0, 120.0, 180.0, 270.0]))
    rng_ = float(rng.choice([3.0, 5.0, math.inf]))
    return grid, opaque, free, x, y, aperture, rng_


def _cells(mask):
    return frozenset(np.flatnonzero(np.asarray(mask).ravel()).tolist())


@pytest.mark.parametrize("seed", range(12))
def test_exact_headings_cover_a_fine_sweep_and_are_realised(seed):
    grid, opaque, free, x, y, aperture, rng_ = _random_plan(seed)
    exact = exact_heading_cells(grid, opaque, free, x, y, aperture, rng_)
    assert exact
    sets = []
    for heading, cells in exact:
        assert 0.0 <= heading < 360.0
        # each candidate's scope is what scope() gives at its heading, cell for cell
        real = scope(Camera(x, y, heading, aperture, rng_), grid, opaque, free)
        assert np.array_equal(np.flatnonzero(real.ravel()), cells)
        sets.append(frozenset(cells.tolist()))
    # maximal: no candidate's scope inside another's
    for i, s in enumerate(sets):
        assert not any(i != j and s <= t for j, t in enumerate(sets))
    # every scope of a 0.05 degree sweep lies inside some candidate's scope
    for heading in np.arange(0.0, 360.0, 0.05):
        seen = _cells(scope(Camera(x, y, float(heading), aperture, rng_), grid, opaque, free))
        assert any(seen <= s for s in sets), (seed, heading)


def test_wrap_around_the_west_direction():
    # a corridor open only to the west: the best sector straddles 180 degrees (+-pi)
    grid = Grid.from_extent(0.0, 9.0, 0.0, 3.0, 1.0)
    blocked = np.ones((3, 9), dtype=bool)
    blocked[1, :] = False
    blocked[0, 0:3] = False
    blocked[2, 0:3] = False
    free = ~blocked
    x, y = 8.5, 1.5
    exact = exact_heading_cells(grid, blocked, free, x, y, 30.0, math.inf)
    whole = _cells(scope(Camera(x, y, 0.0, 360.0, math.inf), grid, blocked, free))
    # a 30 degree sector aimed west sees the whole corridor row and the bulge's middle
    best = max(exact, key=lambda t: t[1].size)
    assert abs(((best[0] - 180.0) + 180.0) % 360.0 - 180.0) < 15.0 + 1e-9
    west = _cells(scope(Camera(x, y, 180.0, 30.0, math.inf), grid, blocked, free))
    assert any(west <= frozenset(c.tolist()) for _, c in exact)
    assert all(frozenset(c.tolist()) <= whole for _, c in exact)


def test_full_circle_and_blind_points_give_one_candidate():
    grid, opaque, free, x, y, _, rng_ = _random_plan(4)
    (heading, cells), = exact_heading_cells(grid, opaque, free, x, y, 360.0, rng_)
    assert heading == 0.0
    assert frozenset(cells.tolist()) == _cells(
        scope(Camera(x, y, 0.0, 360.0, rng_), grid, opaque, free)
    )
    # zero range: the camera sees its own cell at every heading
    (_, own), = exact_heading_cells(grid, opaque, free, x, y, 90.0, 0.0)
    iy, ix = grid.cell_of(x, y)
    assert own.tolist() == [iy * grid.nx + ix]


def test_mask_form_matches_cells_form():
    grid, opaque, free, x, y, aperture, rng_ = _random_plan(7)
    a = exact_heading_cells(grid, opaque, free, x, y, aperture, rng_)
    b = exact_headings(grid, opaque, free, x, y, aperture, rng_)
    assert [h for h, _ in a] == [h for h, _ in b]
    for (_, c), (_, m) in zip(a, b, strict=True):
        assert m.shape == grid.shape and m.dtype == bool
        assert np.array_equal(m, cells_to_mask(c, grid.shape))


def _load(text):
    return parse_scenario(tomllib.loads(text), source="<test>")


def test_wall_points_cover_the_edges_at_the_spacing():
    sc = _load(WALLS)
    h = sc.grid.h
    for spacing in (h, 0.5 * h, 0.3 * h, 2.5 * h):
        pts = wall_points(sc, spacing)
        edges = wall_edges(sc)
        # every point lies on a wall edge
        for x, y in pts:
            d = _dist_to_edges(edges, x, y)
            assert d < 1e-9
        # every point of every edge is within spacing / 2 of a point (runs are evenly split)
        for x0, y0, x1, y1 in edges:
            for t in np.linspace(0.0, 1.0, 7):
                px, py = x0 + t * (x1 - x0), y0 + t * (y1 - y0)
                assert np.min(np.hypot(pts[:, 0] - px, pts[:, 1] - py)) <= spacing / 2 + 1e-9
        # no duplicates
        keys = {(round(x, 9), round(y, 9)) for x, y in pts}
        assert len(keys) == len(pts)


def test_wall_points_of_an_empty_room_are_its_perimeter_lattice():
    # an empty 6 x 6 room at spacing h: the boundary's 4 * 6 lattice points, corners once
    text = ROOM.replace("[[obstacles]]\npolygon = [[2, 0], [4, 0], [4, 4], [2, 4]]\n", "")
    sc = _load(text)
    pts = wall_points(sc, 1.0)
    assert len(pts) == 24
    assert all(min(x, 6 - x, y, 6 - y) < 1e-12 for x, y in pts)


def _dist_to_edges(edges, x, y):
    ax, ay, bx, by = edges.T
    dx, dy = bx - ax, by - ay
    t = np.clip(((x - ax) * dx + (y - ay) * dy) / (dx * dx + dy * dy), 0.0, 1.0)
    return float(np.min(np.hypot(ax + t * dx - x, ay + t * dy - y)))


def test_dense_points_and_exact_candidates_from_the_scenario():
    text = WALLS.replace("stride = 2", "stride = 1").replace(
        "headings = 4", 'headings = "exact"\nwall_spacing = 0.5'
    )
    sc = _load(text)
    assert sc.placement.headings == "exact" and sc.placement.wall_spacing == 0.5
    pts = dense_points(sc, stride=1, mount="walls", wall_spacing=0.5)
    n_cells = len(dense_points(sc, stride=1, mount="walls"))
    assert len(pts) == n_cells + len(wall_points(sc, 0.5))
    hc = heading_exact_candidates(sc)
    assert hc.complete and hc.n_points == len(pts)
    cams = generate_candidates(sc)
    assert [c.pose for c in cams] == [c.pose for c in hc.cameras]
    # spot-check scopes against the kernel
    for k in range(0, len(cams), max(1, len(cams) // 25)):
        real = scope(cams[k], sc.grid, sc.opaque, ~sc.blocked)
        assert np.array_equal(np.flatnonzero(real.ravel()), hc.cells[k])


def test_deadline_stops_generation_early():
    sc = _load(WALLS.replace("headings = 4", 'headings = "exact"'))
    hc = heading_exact_candidates(sc, points=dense_points(sc), deadline=-math.inf)
    assert not hc.complete and len(hc) == 0 and hc.n_points == 0


@pytest.mark.parametrize(
    "line, key",
    [
        ('headings = "many"', "placement.headings"),
        ("wall_spacing = 0.0", "placement.wall_spacing"),
        ("wall_spacing = -1.0", "placement.wall_spacing"),
        ('wall_spacing = "wide"', "placement.wall_spacing"),
    ],
)
def test_bad_placement_keys_name_the_key(line, key):
    text = ROOM.replace("headings = 4", "headings = 4\n" + line)
    if line.startswith("headings"):
        text = ROOM.replace("headings = 4", line)
    with pytest.raises(ScenarioError) as err:
        _load(text)
    assert err.value.key == key


def test_ceiling_on_scope_entries_is_an_input_error():
    sc = _load(WALLS.replace("headings = 4", 'headings = "exact"'))
    full = heading_exact_candidates(sc, points=dense_points(sc), max_entries=None)
    total = sum(c.size for c in full.cells)
    ok = heading_exact_candidates(sc, points=dense_points(sc), max_entries=total)
    assert len(ok) == len(full)
    with pytest.raises(ScenarioError) as err:
        heading_exact_candidates(sc, points=dense_points(sc), max_entries=total - 1)
    assert err.value.key == "placement.headings"
