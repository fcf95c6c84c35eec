"""Tests of placement.visibility: scope against brute force, known cases, the pose cache."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from placement.camera import Camera
from placement.errors import PlacementInputError
from placement.grid import Grid
from placement.visibility import (
    EDGE_TOL,
    ScopeCache,
    _segment_clear,
    _summed_area,
    line_of_sight,
    scope,
    scope_reference,
)

# scope_reference lives in placement/visibility.py (tests and benchmarks use it); the exact
# rational line-of-sight oracle below lives here, as only the tests need it.


def plan(rows: list[str]):
    """Masks from a picture: row 0 of the list is the *top* row; '#' opaque, 'g' glass, '.' free.

    Returns ``(opaque, free)`` as ``(ny, nx)`` arrays with row index = y (bottom row is iy 0).
    """
    pic = np.array([list(r) for r in rows[::-1]])
    opaque = pic == "#"
    free = pic == "."
    return opaque, free


def cells(mask):
    return {(int(j), int(i)) for j, i in zip(*np.nonzero(mask), strict=True)}


def unit_grid(nx: int, ny: int) -> Grid:
    return Grid.from_extent(0.0, float(nx), 0.0, float(ny), 1.0)


# ----------------------------------------------------------------------------- exact oracle
def exact_clear(p, q, opaque, *, closed: bool = False) -> bool:
    """Exact rational test (grid units): does the open segment avoid every open opaque square?

    For points with small denominators any real penetration is far deeper than 1e-9, so this
    tolerance-free answer must equal the toleranced float one. With ``closed=True`` the squares
    are closed instead, so ``exact_clear(closed=True) != exact_clear()`` marks a graze (the
    segment touches an opaque cell only along an edge or at a corner).
    """
    px, py, qx, qy = (Fraction(v) for v in (*p, *q))
    dx, dy = qx - px, qy - py
    if dx == 0 and dy == 0:
        return True
    for j, i in zip(*np.nonzero(opaque), strict=True):
        lo_t, hi_t = Fraction(0), Fraction(1)
        inside = True
        for d, s, lo in ((dx, px, int(i)), (dy, py, int(j))):
            if d == 0:
                if not (lo <= s <= lo + 1 if closed else lo < s < lo + 1):
                    inside = False
                    break
            else:
                a, b = sorted(((lo - s) / d, (lo + 1 - s) / d))
                lo_t, hi_t = max(lo_t, a), min(hi_t, b)
        if inside and (lo_t <= hi_t if closed else lo_t < hi_t):
            return False
    return True


# ----------------------------------------------------------------------------- random plans
def random_case(rng: np.random.Generator):
    nx, ny = int(rng.integers(3, 10)), int(rng.integers(3, 10))
    h = float(rng.choice([1.0, 0.5, 0.1, 0.3]))
    x0, y0 = float(rng.choice([0.0, -1.5, 7.25])), float(rng.choice([0.0, 2.0, -0.7]))
    grid = Grid.from_extent(x0, x0 + nx * h, y0, y0 + ny * h, h)
    blocked = rng.random(grid.shape) < rng.uniform(0.1, 0.45)
    glass = blocked & (rng.random(grid.shape) < 0.3)
    return grid, blocked & ~glass, ~blocked


def random_camera(rng: np.random.Generator, grid: Grid, free: np.ndarray) -> Camera:
    h = grid.h
    kind = rng.integers(4)
    if kind < 3:
        # Quarter-cell lattice: grid vertices, edge midpoints, cell centres and between.
        x = grid.xmin + int(rng.integers(0, 4 * grid.nx + 1)) * h / 4
        y = grid.ymin + int(rng.integers(0, 4 * grid.ny + 1)) * h / 4
    else:
        x = float(rng.uniform(grid.xmin, grid.xmax))
        y = float(rng.uniform(grid.ymin, grid.ymax))
    aperture = float(rng.choice([0.0, 30.0, 45.0, 90.0, 135.0, 180.0, 270.0, 360.0, 400.0]))
    if rng.random() < 0.3:
        aperture = float(rng.uniform(0.0, 360.0))
    fj, fi = np.nonzero(free)
    pick = int(rng.integers(len(fj))) if len(fj) else None
    # Heading: round numbers, or so that a cell centre sits exactly on a sector boundary.
    if pick is not None and rng.random() < 0.4:
        cx, cy = grid.centre(fj[pick], fi[pick])
        ang = math.degrees(math.atan2(cy - y, cx - x))
        heading = ang + rng.choice([-1.0, 1.0]) * aperture / 2
    elif rng.random() < 0.5:
        heading = float(rng.integers(-8, 16) * 45.0)
    else:
        heading = float(rng.uniform(-720.0, 720.0))
    r = rng.random()
    if r < 0.35:
        rng_m = math.inf
    elif r < 0.7 and pick is not None:
        # Range exactly equal to the distance of some cell centre.
        cx, cy = grid.centre(fj[pick], fi[pick])
        rng_m = math.hypot(cx - x, cy - y)
    else:
        rng_m = float(rng.uniform(0.0, 6.0 * h))
    return Camera(x, y, heading, aperture, rng_m)


@pytest.mark.parametrize("seed", range(24))
def test_scope_matches_reference_on_random_plans(seed):
    rng = np.random.default_rng(seed)
    checked = 0
    for _ in range(4):
        grid, opaque, free = random_case(rng)
        for _ in range(12):
            cam = random_camera(rng, grid, free)
            try:
                want = scope_reference(cam, grid, opaque, free)
            except PlacementInputError:
                with pytest.raises(PlacementInputError):
                    scope(cam, grid, opaque, free)
                continue
            got = scope(cam, grid, opaque, free)
            assert got.dtype == np.bool_ and got.shape == grid.shape
            assert np.array_equal(got, want), (cam, grid)
            # The cache always takes the summed-area skip path of the strip walk.
            assert np.array_equal(ScopeCache(grid, opaque, free).get(cam), want), (cam, grid)
            checked += 1
    assert checked >= 20


def test_random_cases_include_tight_cases():
    """The random generator does produce boundary cases (else the brute force proves little)."""
    rng = np.random.default_rng(123)
    on_edge = exact_range = 0
    for _ in range(200):
        grid, _, free = random_case(rng)
        cam = random_camera(rng, grid, free)
        u = (cam.x - grid.xmin) / grid.h
        on_edge += abs(u - round(u)) < 1e-9
        d = np.hypot(*(np.array(grid.centres()) - np.array([cam.x, cam.y])[:, None, None]))
        exact_range += bool(np.any(np.abs(d - cam.range) < 1e-12))
    assert on_edge > 20 and exact_range > 20


# ----------------------------------------------------------------------------- line of sight
@pytest.mark.parametrize("seed", range(6))
def test_line_of_sight_matches_exact_oracle(seed):
    """Lattice endpoints (quarter cells) make many segments graze corners and run along edges.

    Odd seeds use a wide sparse plan, so that the summed-area walk skips whole blocks of
    columns; endpoints may lie up to a cell outside the grid.
    """
    rng = np.random.default_rng(1000 + seed)
    nx, ny, density = (6, 5, 0.3) if seed % 2 == 0 else (23, 6, 0.06)
    grid = unit_grid(nx, ny)
    opaque = rng.random(grid.shape) < density
    sat = _summed_area(opaque)
    grazes = 0
    for _ in range(400):
        p = tuple(int(v) / 4 for v in rng.integers(-4, [4 * nx + 5, 4 * ny + 5]))
        q = tuple(int(v) / 4 for v in rng.integers(-4, [4 * nx + 5, 4 * ny + 5]))
        want = exact_clear(p, q, opaque)
        assert line_of_sight(p, q, grid, opaque) == want, (p, q)
        # The same walk with the summed-area block skip (what ScopeCache and large scopes use).
        assert _segment_clear(opaque, sat, True, *p, *q, EDGE_TOL) == want, (p, q)
        grazes += want and not exact_clear(p, q, opaque, closed=True)
    assert grazes > (10 if seed % 2 == 0 else 2)  # edge and corner contacts do occur


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    data=st.data(),
    nx=st.integers(2, 7),
    ny=st.integers(2, 7),
)
def test_line_of_sight_symmetric_and_exact(data, nx, ny):
    grid = unit_grid(nx, ny)
    bits = data.draw(st.lists(st.booleans(), min_size=nx * ny, max_size=nx * ny))
    opaque = np.array(bits, dtype=bool).reshape(ny, nx)
    coord = st.fractions(min_value=0, max_value=max(nx, ny), max_denominator=6)
    p = (data.draw(coord), data.draw(coord))
    q = (data.draw(coord), data.draw(coord))
    pf, qf = tuple(map(float, p)), tuple(map(float, q))
    fwd = line_of_sight(pf, qf, grid, opaque)
    assert fwd == line_of_sight(qf, pf, grid, opaque)
    assert fwd == exact_clear(p, q, opaque)


def test_line_of_sight_wall_mount_tolerance():
    """A wall spanning y in [2, 3]: along its top edge is clear; into it occludes (h = 0.5 too)."""
    for h in (1.0, 0.5):
        grid = Grid.from_extent(0.0, 6 * h, 0.0, 5 * h, h)
        opaque = np.zeros(grid.shape, dtype=bool)
        opaque[2, :] = True
        top = 3 * h
        assert line_of_sight((0.5 * h, top), (5.5 * h, top), grid, opaque)
        assert not line_of_sight((0.5 * h, top), (5.5 * h, top - 0.1 * h), grid, opaque)
        # Entering by less than 1e-9 h is a graze; by more, an occlusion.
        assert line_of_sight((0.0, top - 0.5e-9 * h), (6 * h, top - 0.5e-9 * h), grid, opaque)
        assert not line_of_sight((0.0, top - 2e-9 * h), (6 * h, top - 2e-9 * h), grid, opaque)
        assert not line_of_sight((0.5 * h, top), (0.5 * h, 2.5 * h), grid, opaque)
        assert line_of_sight((0.5 * h, top), (0.5 * h, top), grid, opaque)
        # Segments leaving the grid see nothing opaque out there.
        assert line_of_sight((-3.0, top + h), (9.0, top + h), grid, opaque)


# ----------------------------------------------------------------------------- known cases
def test_wall_occludes_and_glass_does_not():
    grid = unit_grid(5, 1)
    cam = Camera(0.5, 0.5, heading=0.0, aperture=90.0)
    opaque, free = plan(["..#.."])
    assert cells(scope(cam, grid, opaque, free)) == {(0, 0), (0, 1)}
    opaque, free = plan(["..g.."])
    # Glass: seen through, but itself never in scope.
    assert cells(scope(cam, grid, opaque, free)) == {(0, 0), (0, 1), (0, 3), (0, 4)}


def test_diagonal_through_shared_corner_does_not_occlude():
    opaque, free = plan(["#.", ".#"])  # opaque (1,0) and (0,1); free (0,0) and (1,1)
    grid = unit_grid(2, 2)
    opaque, free = plan([".#", "#."])  # opaque (1,1) and (0,0); free (1,0) and (0,1)
    assert cells(free) == {(1, 0), (0, 1)}
    cam = Camera(0.5, 1.5, heading=-45.0, aperture=10.0)  # centre of (1,0), looking at (0,1)
    assert cells(scope(cam, grid, opaque, free)) == {(1, 0), (0, 1)}
    assert line_of_sight((0.5, 1.5), (1.5, 0.5), grid, opaque)
    # Nudge the segment off the corner and it enters an opaque cell.
    assert not line_of_sight((0.5, 1.5), (1.5, 0.5 + 1e-6), grid, opaque)
    assert not line_of_sight((0.5, 1.5), (1.5, 0.5 - 1e-6), grid, opaque)


def test_corner_of_block():
    # 2x2 opaque block on [2, 4] x [2, 4] in a 6x6 unit grid.
    opaque, free = plan(["......", "......", "..##..", "..##..", "......", "......"])
    grid = unit_grid(6, 6)
    assert cells(opaque) == {(2, 2), (2, 3), (3, 2), (3, 3)}
    # Through the corner (2, 2) and on into the block: occluded.
    assert not line_of_sight((0.5, 0.5), (4.5, 4.5), grid, opaque)
    # Touching the corner (4, 2) from outside, along x - y = 2: clear.
    assert line_of_sight((2.5, 0.5), (5.5, 3.5), grid, opaque)
    # Through the corner (4, 2) along x + y = 6, which then crosses the block: occluded.
    assert not line_of_sight((5.5, 0.5), (0.5, 5.5), grid, opaque)
    cam = Camera(2.5, 0.5, heading=45.0, aperture=0.0)
    assert cells(scope(cam, grid, opaque, free)) == {(0, 2), (1, 3), (2, 4), (3, 5)}
    cam = Camera(5.5, 0.5, heading=135.0, aperture=0.0)
    assert cells(scope(cam, grid, opaque, free)) == {(0, 5), (1, 4)}


def test_camera_at_vertex_between_diagonal_walls():
    grid = unit_grid(3, 3)
    opaque, free = plan(["...", "#..", ".#."])  # opaque (1,0) and (0,1)
    cam = Camera(1.0, 1.0, heading=0.0, aperture=360.0)
    # (0,2) and (2,0) are hidden: their segments cross the walls' interiors.
    assert cells(scope(cam, grid, opaque, free)) == {(0, 0), (1, 1), (1, 2), (2, 1), (2, 2)}
    # From the grid corner, the diagonal passes the walls' shared corner (1,1): clear.
    cam = Camera(0.0, 0.0, heading=45.0, aperture=0.0)
    assert cells(scope(cam, grid, opaque, free)) == {(0, 0), (1, 1), (2, 2)}


def test_camera_on_wall_edge():
    # Wall in row 2 of a 5-row grid, spanning y in [2, 3].
    opaque, free = plan(["......", "......", "######", "......", "......"])
    grid = unit_grid(6, 5)
    upper = {(j, i) for j in (3, 4) for i in range(6)}
    lower = {(j, i) for j in (0, 1) for i in range(6)}
    # On the top edge: the cell above is the camera's (larger index), it sees the whole upper
    # room, including the cells just above the wall at grazing angles, and nothing below.
    cam = Camera(0.5, 3.0, heading=0.0, aperture=360.0)
    assert cells(scope(cam, grid, opaque, free)) == upper
    # Facing along the wall with a narrow fan: the cells right above the wall far away.
    cam = Camera(0.0, 3.0, heading=0.0, aperture=20.0, range=math.inf)
    assert {(3, i) for i in range(3, 6)} <= cells(scope(cam, grid, opaque, free))
    # On the bottom edge the camera's cell is the wall, which is never in scope.
    cam = Camera(2.5, 2.0, heading=270.0, aperture=360.0)
    assert cells(scope(cam, grid, opaque, free)) == lower
    # At the wall's left end, a corner of the region, facing up and down.
    cam = Camera(0.0, 2.0, heading=0.0, aperture=360.0)
    assert cells(scope(cam, grid, opaque, free)) == lower


def test_own_cell_whatever_the_sector():
    grid = unit_grid(4, 1)
    opaque, free = plan(["...."])
    cam = Camera(0.9, 0.5, heading=0.0, aperture=10.0)  # own centre (0.5, 0.5) is behind it
    assert cells(scope(cam, grid, opaque, free)) == {(0, 0), (0, 1), (0, 2), (0, 3)}
    cam = Camera(0.9, 0.5, heading=180.0, aperture=10.0, range=0.0)
    assert cells(scope(cam, grid, opaque, free)) == {(0, 0)}
    # On the shared edge x = 1 the camera belongs to cell (0, 1) (docs/model.md §2).
    cam = Camera(1.0, 0.5, heading=180.0, aperture=10.0, range=0.6)
    assert cells(scope(cam, grid, opaque, free)) == {(0, 0), (0, 1)}
    cam = Camera(1.0, 0.5, heading=180.0, aperture=10.0, range=0.4)
    assert cells(scope(cam, grid, opaque, free)) == {(0, 1)}
    # A camera on the edge of a glass cell: its own cell is the glass, not in scope.
    opaque, free = plan([".g.."])
    cam = Camera(1.0, 0.5, heading=0.0, aperture=10.0)
    assert cells(scope(cam, grid, opaque, free)) == {(0, 2), (0, 3)}


def test_range_boundary():
    grid = unit_grid(5, 5)
    opaque, free = plan(["....."] * 5)
    base = dict(x=0.5, y=0.5, heading=45.0, aperture=90.0)
    within2 = {(0, 0), (0, 1), (1, 0), (1, 1), (0, 2), (2, 0)}  # distances 0, 1, sqrt2, 2
    assert cells(scope(Camera(**base, range=2.0), grid, opaque, free)) == within2
    assert cells(scope(Camera(**base, range=2.0 - 1e-9), grid, opaque, free)) == within2
    assert cells(scope(Camera(**base, range=2.0 - 1e-8), grid, opaque, free)) == within2 - {
        (0, 2),
        (2, 0),
    }
    # Relative tolerance for long ranges: 1e-9 * 4 = 4e-9.
    far = Camera(0.5, 0.5, heading=0.0, aperture=0.0, range=4.0 - 3e-9)
    assert (0, 4) in cells(scope(far, grid, opaque, free))
    far = Camera(0.5, 0.5, heading=0.0, aperture=0.0, range=4.0 - 5e-9)
    assert (0, 4) not in cells(scope(far, grid, opaque, free))


def test_sector_boundaries_and_wrap():
    grid = unit_grid(5, 5)
    opaque, free = plan(["....."] * 5)
    c = dict(x=2.5, y=2.5)
    allc = cells(free)
    # Quadrant including both axes.
    quad = {(j, i) for j, i in allc if j >= 2 and i >= 2}
    assert cells(scope(Camera(**c, heading=45.0, aperture=90.0), grid, opaque, free)) == quad
    # Slightly narrower: the axis cells (not the camera's own) drop out.
    narrow = {(j, i) for j, i in quad if (j > 2 and i > 2)} | {(2, 2)}
    assert (
        cells(scope(Camera(**c, heading=45.0, aperture=90.0 - 1e-6), grid, opaque, free)) == narrow
    )
    # Wrap-around: [-45, 45] written four ways.
    east = {(j, i) for j, i in allc if abs(j - 2) <= i - 2}
    for heading in (0.0, 360.0, -360.0, 720.0):
        got = cells(scope(Camera(**c, heading=heading, aperture=90.0), grid, opaque, free))
        assert got == east
    # [-30 - eps, 10 + eps]: sector straddling 0 degrees.
    got = cells(scope(Camera(**c, heading=350.0, aperture=40.0), grid, opaque, free))
    want = {
        (j, i)
        for j, i in allc
        if (j, i) == (2, 2) or -30.0 <= math.degrees(math.atan2(j - 2, i - 2)) <= 10.0
    }
    assert got == want == {(2, 2), (2, 3), (2, 4), (1, 4)}
    # Full circle, and more than a full circle.
    for ap in (360.0, 500.0):
        assert cells(scope(Camera(**c, heading=123.0, aperture=ap), grid, opaque, free)) == allc
    # Zero aperture: only the ray.
    got = cells(scope(Camera(**c, heading=90.0, aperture=0.0), grid, opaque, free))
    assert got == {(2, 2), (3, 2), (4, 2)}


def test_rejected_inputs():
    grid = unit_grid(3, 3)
    opaque, free = plan(["...", ".#.", "..."])
    with pytest.raises(PlacementInputError, match="inside blocked"):
        scope(Camera(1.5, 1.5, 0.0), grid, opaque, free)
    with pytest.raises(PlacementInputError, match="outside"):
        scope(Camera(3.5, 1.5, 0.0), grid, opaque, free)
    with pytest.raises(PlacementInputError):
        scope(Camera(0.5, 0.5, 0.0, aperture=-1.0), grid, opaque, free)
    with pytest.raises(PlacementInputError):
        scope(Camera(0.5, 0.5, 0.0, range=math.nan), grid, opaque, free)
    with pytest.raises(PlacementInputError):
        scope(Camera(0.5, 0.5, math.inf), grid, opaque, free)
    # On the block's edges and corners is a wall mount, allowed.
    for x, y in ((1.0, 1.0), (2.0, 1.5), (1.5, 2.0), (1.5, 1.0)):
        scope(Camera(x, y, 0.0, aperture=360.0), grid, opaque, free)
    with pytest.raises(ValueError, match="shape"):
        scope(Camera(0.5, 0.5, 0.0), grid, opaque[:2], free)
    with pytest.raises(TypeError):
        scope(Camera(0.5, 0.5, 0.0), grid, opaque.astype(int), free)
    with pytest.raises(ValueError, match="blocked"):
        scope(Camera(0.5, 0.5, 0.0), grid, opaque, np.ones_like(free))


# ----------------------------------------------------------------------------- invariances
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1))
def test_transpose_symmetry(seed):
    """Swapping x and y maps heading theta to 90 - theta and transposes the scope.

    The strip walk treats x and y differently, so this checks it sees both axes alike; the
    cell-ownership rule of docs/model.md §2 is symmetric in x and y, so edge cameras are fair game.
    """
    rng = np.random.default_rng(seed)
    grid, opaque, free = random_case(rng)
    cam = random_camera(rng, grid, free)
    tgrid = Grid.from_extent(grid.ymin, grid.ymax, grid.xmin, grid.xmax, grid.h)
    tcam = Camera(cam.y, cam.x, 90.0 - cam.heading, cam.aperture, cam.range)
    try:
        a = scope(cam, grid, opaque, free)
    except PlacementInputError:
        return
    b = scope(tcam, tgrid, opaque.T.copy(), free.T.copy())
    assert np.array_equal(a, b.T)


def test_scale_and_translation_invariance():
    """Scaling by 1/4 and shifting the origin leaves the scope unchanged.

    Only dyadic grids and shifts are used: with inexact ones a camera meant to sit on a cell
    edge can round to either side, which changes its own cell (docs/model.md §2), not the geometry.
    """
    rng = np.random.default_rng(7)
    for _ in range(40):
        _, opaque, free = random_case(rng)
        ny, nx = free.shape
        grid = Grid.from_extent(-1.5, -1.5 + 0.5 * nx, 2.0, 2.0 + 0.5 * ny, 0.5)
        cam = random_camera(rng, grid, free)
        try:
            a = scope(cam, grid, opaque, free)
        except PlacementInputError:
            continue
        s, ox, oy = 0.25, 3.0, -5.0  # power-of-two scale: exact in binary
        g2 = Grid.from_extent(
            ox + s * grid.xmin,
            ox + s * grid.xmax,
            oy + s * grid.ymin,
            oy + s * grid.ymax,
            s * grid.h,
        )
        c2 = Camera(ox + s * cam.x, oy + s * cam.y, cam.heading, cam.aperture, s * cam.range)
        b = scope(c2, g2, opaque, free)
        if math.isfinite(cam.range) and cam.range * s < 1.0 <= cam.range:
            continue  # the range tolerance is 1e-9 * max(1, range): not scale-free below 1 m
        assert np.array_equal(a, b)


# ----------------------------------------------------------------------------- cache
def test_scope_cache():
    grid = unit_grid(6, 4)
    opaque, free = plan(["......", "..#...", "..g...", "......"])
    cache = ScopeCache(grid, opaque, free, maxsize=2)
    a = Camera(0.5, 0.5, 10.0, 90.0, 5.0)
    b = Camera(5.5, 3.5, 200.0, 120.0)
    c = Camera(3.0, 2.0, 0.0, 360.0)
    sa = cache.get(a)
    assert np.array_equal(sa, scope(a, grid, opaque, free))
    assert not sa.flags.writeable
    with pytest.raises(ValueError):
        sa[0, 0] = False
    with pytest.raises(ValueError):
        sa.flags.writeable = True
    assert (cache.hits, cache.misses) == (0, 1)
    cache.get(a.moved(heading=370.0, type="dome"))  # same pose: heading mod 360
    assert (cache.hits, cache.misses) == (1, 1)
    cache.get(b)
    cache.get(a)  # a becomes most recent, so c evicts b
    cache.get(c)
    assert (cache.hits, cache.misses) == (2, 3)
    assert a in cache and c in cache and b not in cache and len(cache) == 2
    # Full circle: the heading does not matter.
    assert np.array_equal(cache.get(c.moved(heading=77.0)), scope(c, grid, opaque, free))
    assert cache.hits == 3
    # Changing the caller's masks afterwards does not reach the cache.
    opaque[:] = False
    assert np.array_equal(
        cache.get(Camera(0.5, 3.5, 0.0, 0.0)),
        [[False] * 6] * 3 + [[True, True, True, True, True, True]],
    )
    # The memory budget caps the number of entries.
    small = ScopeCache(grid, np.zeros_like(free), free, max_bytes=2 * grid.size)
    assert small.capacity == 2


def test_stored_hands_out_the_one_read_only_mask_that_get_views():
    # the evaluator compares scopes by identity: a hit is the same object, equal to get's
    # view of it, read-only; an evicted and recomputed entry is a new object, equal again
    grid = unit_grid(6, 4)
    opaque, free = plan(["......", "..#...", "..g...", "......"])
    cache = ScopeCache(grid, opaque, free, maxsize=1)
    a = Camera(0.5, 0.5, 10.0, 90.0, 5.0)
    first = cache.stored(a)
    assert cache.stored(a.moved(heading=370.0)) is first
    with pytest.raises(ValueError):  # read-only (its owner, the cache, could unlock it)
        first[0, 0] = True
    view = cache.get(a)
    assert view is not first and view.base is first and np.array_equal(view, first)
    assert (cache.hits, cache.misses) == (2, 1)
    cache.stored(Camera(5.5, 3.5, 200.0, 120.0))  # evicts a
    again = cache.stored(a)
    assert again is not first and np.array_equal(again, scope(a, grid, opaque, free))


@pytest.mark.parametrize("seed", range(6))
def test_the_caches_compiled_camera_check_decides_as_scope_does(seed):
    # ScopeCache checks its misses in compiled code; scope() checks in Python. Same decision
    # and message on every camera, including cameras off the plan, inside blocked cells, on
    # their edges within the tolerance, and with bad headings, apertures and ranges
    rng = np.random.default_rng(900 + seed)
    grid, opaque, free = random_case(rng)
    cache = ScopeCache(grid, opaque, free)
    h = grid.h
    for _ in range(300):
        cam = random_camera(rng, grid, free)
        r = rng.random()
        if r < 0.1:
            cam = cam.moved(x=cam.x + float(rng.choice([-1, 1])) * rng.uniform(0, 2 * h))
        elif r < 0.15:
            cam = cam.moved(x=cam.x + float(rng.choice([-1e-10, 1e-10, -2e-9, 2e-9])) * h)
        elif r < 0.2:
            cam = cam.moved(heading=float(rng.choice([math.nan, math.inf])))
        elif r < 0.25:
            cam = cam.moved(aperture=float(rng.choice([-1.0, math.nan, math.inf])))
        elif r < 0.3:
            cam = cam.moved(range=float(rng.choice([-0.5, math.nan])))
        try:
            want = scope(cam, grid, opaque, free)
        except PlacementInputError as exc:
            with pytest.raises(PlacementInputError) as got:
                cache.get(cam)
            assert str(got.value) == str(exc)
            assert cam not in cache
        else:
            assert np.array_equal(cache.get(cam), want)


@pytest.mark.parametrize("seed", range(4))
def test_holds_and_count_test_cells_as_the_whole_scope_has_them(seed):
    # ScopeCache.holds answers scope[cell] (and count the cells of a list held) from those
    # cells' own test (the fill's), without storing a scope it had not stored; the same
    # answer on every camera and cell, the
    # camera's own cell, cells out of range or beyond walls included, and the same error
    # for a camera that is not allowed
    rng = np.random.default_rng(950 + seed)
    grid, opaque, free = random_case(rng)
    cache = ScopeCache(grid, opaque, free)
    ny, nx = grid.shape
    checked = seen = 0
    for _ in range(150):
        cam = random_camera(rng, grid, free)
        if rng.random() < 0.1:
            cam = cam.moved(range=float(rng.choice([math.inf, 0.0])))
        if rng.random() < 0.1:
            cam = cam.moved(heading=math.nan)
        try:
            want = scope(cam, grid, opaque, free)
        except PlacementInputError as exc:
            with pytest.raises(PlacementInputError) as got:
                cache.holds(cam, (0, 0))
            assert str(got.value) == str(exc)
            continue
        own = grid.cell_of(cam.x, cam.y)
        cells = [own] + [(int(rng.integers(ny)), int(rng.integers(nx))) for _ in range(12)]
        cells += [tuple(int(v) for v in c) for c in np.argwhere(want)[:4]]
        before = len(cache)
        for cell in cells:
            assert cache.holds(cam, cell) == bool(want[cell]), (cam, cell)
            checked += 1
            seen += bool(want[cell])
        # count: the cells of a list held, repeats counted, as count_nonzero of the mask
        flat = np.array([j * nx + i for j, i in cells] * 2 + [0], dtype=np.int64)
        assert cache.count(cam, flat) == int(np.count_nonzero(want.ravel()[flat]))
        assert cache.count(cam, np.zeros(0, np.int64)) == 0
        assert len(cache) == before  # nothing stored
    assert checked > 500 and seen > 50
    # a stored scope is read, not tested again; a cell off the grid is an error
    cam = next(c for c in iter(lambda: random_camera(rng, grid, free), None) if c not in cache
               and _allowed(c, grid, opaque, free))  # fmt: skip
    mask = cache.stored(cam)
    assert all(cache.holds(cam, c) == bool(mask[c]) for c in np.ndindex(*grid.shape))
    assert cache.count(cam, np.arange(grid.size)) == int(mask.sum())
    with pytest.raises(IndexError):
        cache.holds(cam.moved(heading=cam.heading + 1.0), (ny, 0))
    with pytest.raises(IndexError):
        cache.count(cam.moved(heading=cam.heading + 1.0, x=cam.x + 1e-3), np.array([grid.size]))


def _allowed(cam, grid, opaque, free) -> bool:
    try:
        scope(cam, grid, opaque, free)
    except PlacementInputError:
        return False
    return True
