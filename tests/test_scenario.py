"""Scenario files: rejection of every bad input, rasterisation, floor-plan images, built-ins."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import replace
from fractions import Fraction

import numpy as np
import pytest

from placement.camera import Camera
from placement.errors import ScenarioError
from placement.floorplan import (
    load_image_mask,
    point_in_polygon,
    polygon_self_intersects,
    rasterize_polygons,
)
from placement.grid import Grid
from placement.scenario import Model, Obstacle, Pair, load, validate
from placement.scenario_io import load_scenario, parse_scenario, validate_model, validate_scenario
from placement.scenarios import builtin_names, builtin_path, describe

try:  # tests/ as a package or as a plain folder on sys.path
    from tests.bad_scenarios import CASES, document
except ImportError:  # pragma: no cover - depends on how pytest was started
    from bad_scenarios import CASES, document


def _write(tmp_path, text, name="scenario.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


# --------------------------------------------------------------------------- rejections
def test_base_document_is_valid(tmp_path):
    # Every bad case is BASE with one change: BASE itself must load, or the cases prove nothing.
    s = load_scenario(_write(tmp_path, document()))
    assert s.name == "bad"
    assert s.grid.shape == (10, 10)
    assert s.blocked.sum() == 4


def test_cases_are_many_and_distinct():
    ids = [c[0] for c in CASES]
    assert len(ids) >= 30
    assert len(set(ids)) == len(ids)
    assert all(text != document() for _, text, _ in CASES)


@pytest.mark.parametrize(("case_id", "text", "key"), CASES, ids=[c[0] for c in CASES])
def test_bad_scenario_rejected(tmp_path, case_id, text, key):
    path = _write(tmp_path, text, name=f"{case_id}.toml")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    message = str(info.value)
    assert path.name in message
    assert key in message
    assert info.value.file == str(path)
    if info.value.key is not None:
        assert key in info.value.key


def test_bad_scenario_also_rejected_by_parse(tmp_path):
    # parse_scenario on the decoded dict gives the same key as load_scenario.
    import tomllib

    for case_id, text, key in CASES:
        if case_id in ("toml-syntax", "floorplan-missing-image", "floorplan-threshold"):
            continue
        with pytest.raises(ScenarioError) as info:
            parse_scenario(tomllib.loads(text), source="memory.toml", base_dir=tmp_path)
        assert "memory.toml" in str(info.value)
        assert key in str(info.value), case_id


def test_missing_file_and_unknown_builtin(tmp_path):
    with pytest.raises(ScenarioError, match="no-such.toml"):
        load_scenario(tmp_path / "no-such.toml")
    with pytest.raises(ScenarioError, match="built-ins: .*office"):
        load_scenario("no-such-builtin")
    with pytest.raises(ScenarioError, match="tiny-corridor"):
        builtin_path("nope")


def test_error_message_lists_valid_keys(tmp_path):
    path = _write(tmp_path, document(model='[model]\nbakend = "fmm"\n'))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    for k in ("kind", "eta", "backend", "speed", "gain", "wind_cap", "wind_law"):
        assert k in str(info.value)


# --------------------------------------------------------------------------- in-memory validation
@pytest.fixture
def base(tmp_path):
    return load_scenario(_write(tmp_path, document()))


def test_validate_in_memory_changes(base):
    assert validate_scenario(base) is base
    assert validate(base) is base
    # a sweep changing fields is re-checked
    with pytest.raises(ScenarioError, match="model.eta"):
        base.with_model(eta=-1.0)
    with pytest.raises(ScenarioError, match="model.backend"):
        base.with_model(backend="oum")
    assert base.with_model(eta=3).model.eta == 3.0
    assert base.with_model(kind="headwind", backend="oum").model.kind == "headwind"
    with pytest.raises(ScenarioError, match=r"placement\.count"):
        validate_scenario(base.with_placement(count=-2))
    with pytest.raises(ScenarioError, match=r"placement\.stride"):
        validate_scenario(base.with_placement(stride=1.5))
    # target inside the block
    bad = replace(base, pairs=(Pair((0.5, 0.5), (5.5, 5.5)),))
    with pytest.raises(ScenarioError, match=r"pairs\[0\]\.target"):
        validate_scenario(bad)
    # cut the plan in two with a wall of blocked cells: the pair becomes unreachable
    blocked = base.blocked.copy()
    blocked[:, 7] = True
    with pytest.raises(ScenarioError, match=r"pairs\[0\]\.target.*cannot be reached"):
        validate_scenario(replace(base, blocked=blocked, opaque=blocked.copy()))
    with pytest.raises(ScenarioError, match="opaque"):
        validate_scenario(replace(base, opaque=~base.blocked))
    with pytest.raises(ScenarioError, match=r"cameras\[1\]\.fixed"):
        validate_scenario(replace(base, cameras=(*base.cameras, Camera(1.0, 1.0, 0.0))))
    with pytest.raises(ScenarioError, match=r"cameras\[1\]\.type"):
        validate_scenario(
            replace(base, cameras=(*base.cameras, Camera(1.0, 1.0, 0.0, type="ptz", fixed=True)))
        )
    with pytest.raises(ScenarioError, match="pairs"):
        validate_scenario(replace(base, pairs=()))


def test_validate_model_direct():
    m = validate_model(Model(eta=2, speed=3), "x.toml")
    assert isinstance(m.eta, float) and isinstance(m.speed, float)
    with pytest.raises(ScenarioError, match=r"x\.toml.*model\.eta"):
        validate_model(Model(eta=True), "x.toml")
    with pytest.raises(ScenarioError, match="model.wind_cap"):
        validate_model(Model(kind="headwind", backend="oum", wind_cap=1.0), "x.toml")
    with pytest.raises(ScenarioError, match="model.eta"):
        validate_model(Model(eta=math.inf), None)


# --------------------------------------------------------------------------- defaults
def test_defaults_when_sections_omitted(tmp_path):
    text = document(
        head=None, model=None, camera_defaults=None, camera_types=None, cameras=None, placement=None
    )
    path = _write(tmp_path, text, "plain-name.toml")
    s = load_scenario(path)
    assert s.name == "plain-name"
    assert s.description == ""
    assert s.model == Model(kind="exposure", eta=1.0, backend="dijkstra8")
    assert (s.camera_defaults.aperture, s.camera_defaults.range, s.camera_defaults.price) == (
        90.0,
        math.inf,
        1.0,
    )
    p = s.placement
    assert (p.count, p.stride, p.headings, p.mount, p.candidates) == (1, 1, 8, "free", None)
    assert s.cameras == () and s.camera_types == ()
    assert s.source == str(path)


def test_headwind_defaults(tmp_path):
    s = load_scenario(_write(tmp_path, document(model='[model]\nkind = "headwind"\n')))
    m = s.model
    assert (m.kind, m.backend, m.speed, m.gain, m.wind_cap, m.wind_law) == (
        "headwind",
        "oum",
        1.0,
        1.0,
        0.9,
        "inverse_square",
    )


def test_ints_accepted_as_floats_and_inf_range(tmp_path):
    region = "[region]\nxmin = 0\nxmax = 10\nymin = 0\nymax = 10\ncell = 1\n"
    text = document(
        region=region,
        camera_defaults="[camera_defaults]\naperture = 90\nrange = inf\nprice = 2\n",
        cameras="[[cameras]]\nx = 2\ny = 8\nheading = 270\n",
    )
    s = load_scenario(_write(tmp_path, text))
    assert s.grid == Grid.from_extent(0.0, 10.0, 0.0, 10.0, 1.0)
    assert s.camera_defaults.range == math.inf and s.camera_defaults.price == 2.0
    cam = s.cameras[0]
    assert (cam.x, cam.heading, cam.range) == (2.0, 270.0, math.inf)
    assert isinstance(cam.x, float)


def test_camera_resolution_camera_then_type_then_defaults(tmp_path):
    types = (
        '[[camera_types]]\nname = "dome"\naperture = 360.0\nrange = 4.0\nprice = 1.5\n'
        '[[camera_types]]\nname = "narrow"\naperture = 30.0\n'  # range and price from defaults
    )
    cameras = (
        "[[cameras]]\nx = 1.0\ny = 1.0\nheading = 0.0\n"  # defaults
        '[[cameras]]\nx = 2.0\ny = 1.0\nheading = 10.0\ntype = "dome"\n'  # type
        '[[cameras]]\nx = 3.0\ny = 1.0\nheading = 20.0\ntype = "dome"\nrange = 9.0\n'  # own range
        '[[cameras]]\nx = 1.0\ny = 2.0\nheading = 30.0\ntype = "narrow"\n'
        "[[cameras]]\nx = 1.0\ny = 3.0\nheading = 40.0\naperture = 45.0\n"  # own aperture
    )
    text = document(
        camera_defaults="[camera_defaults]\naperture = 80.0\nrange = 7.0\nprice = 0.5\n",
        camera_types=types,
        cameras=cameras,
    )
    s = load_scenario(_write(tmp_path, text))
    got = [(c.aperture, c.range, c.type, c.fixed) for c in s.cameras]
    assert got == [
        (80.0, 7.0, None, True),
        (360.0, 4.0, "dome", True),
        (360.0, 9.0, "dome", True),
        (30.0, 7.0, "narrow", True),
        (45.0, 7.0, None, True),
    ]
    assert s.camera_type("narrow").price == 0.5
    assert s.price_of(s.cameras[1]) == 1.5
    assert s.price_of(s.cameras[0]) == 0.5


def test_explicit_candidates(tmp_path):
    extra = (
        "[[placement.candidates]]\nx = 0.0\ny = 0.0\nheading = 45.0\n"
        '[[placement.candidates]]\nx = 4.0\ny = 5.0\nheading = 180.0\ntype = "dome"\n'
        "[[placement.candidates]]\nx = 9.5\ny = 2.5\nheading = 90\naperture = 120.0\nrange = 3.0\n"
    )
    s = load_scenario(_write(tmp_path, document(extra=extra)))
    assert s.placement.candidates == (
        Camera(0.0, 0.0, 45.0, 90.0, 8.0, type=None, fixed=False),
        Camera(4.0, 5.0, 180.0, 360.0, 4.0, type="dome", fixed=False),
        Camera(9.5, 2.5, 90.0, 120.0, 3.0, type=None, fixed=False),
    )


def test_loaded_arrays_are_read_only(base):
    with pytest.raises(ValueError):
        base.blocked[0, 0] = True
    with pytest.raises(ValueError):
        base.obstacles[0].polygon[0, 0] = 1.0


def test_closing_vertex_is_dropped(tmp_path):
    text = document(obstacles="[[obstacles]]\npolygon = [[4, 4], [6, 4], [6, 6], [4, 6], [4, 4]]\n")
    s = load_scenario(_write(tmp_path, text))
    assert s.obstacles[0].polygon.shape == (4, 2)
    assert s.blocked.sum() == 4


# --------------------------------------------------------------------------- point location
def test_points_on_shared_edges_go_to_larger_index(tmp_path):
    # Block x in [4, 6] over the full height except a gap at y in [8, 10].
    obstacle = "[[obstacles]]\npolygon = [[4, 0], [6, 0], [6, 8], [4, 8]]\n"
    ok = document(obstacles=obstacle, pairs="[[pairs]]\nstart = [6.0, 3.0]\ntarget = [3.0, 3.0]\n")
    s = load_scenario(_write(tmp_path, ok, "ok.toml"))
    g = s.grid
    # (6.0, 3.0) is on the block's right edge: it belongs to column 6, which is free.
    assert g.cell_of(6.0, 3.0) == (3, 6)
    assert g.cell_of(10.0, 10.0) == (9, 9)  # the region's far edge stays in the last cell
    assert not s.blocked[3, 6] and s.blocked[3, 5]
    # (4.0, 3.0) is on the block's left edge: it belongs to column 4, which is blocked.
    bad = document(obstacles=obstacle, pairs="[[pairs]]\nstart = [4.0, 3.0]\ntarget = [3.0, 3.0]\n")
    with pytest.raises(ScenarioError, match=r"pairs\[0\]\.start"):
        load_scenario(_write(tmp_path, bad, "bad.toml"))
    # Cells (3, 3) and (3, 4) share the edge x = 4; a start at (3.0, 3.0) and a target at
    # (3.999, 3.0) share cell (3, 3).
    same = document(
        obstacles=None, cameras=None, pairs="[[pairs]]\nstart = [3.0, 3.0]\ntarget = [3.999, 3.5]\n"
    )
    with pytest.raises(ScenarioError, match="same cell"):
        load_scenario(_write(tmp_path, same, "same.toml"))


@pytest.mark.parametrize(
    ("x", "y"),
    [
        (4.0, 5.0),  # left edge of the block
        (6.0, 5.0),  # right edge
        (5.0, 6.0),  # top edge
        (5.0, 4.0),  # bottom edge
        (4.0, 4.0),  # corner
        (6.0, 6.0),  # corner
        (5.5, 4.0 + 1e-12),  # within 1e-9 h of the edge
        (4.0 - 1e-12, 5.5),
    ],
)
def test_camera_on_obstacle_edge_accepted(tmp_path, x, y):
    cams = f"[[cameras]]\nx = {x!r}\ny = {y!r}\nheading = 0.0\n"
    s = load_scenario(_write(tmp_path, document(cameras=cams)))
    assert (s.cameras[0].x, s.cameras[0].y) == (x, y)


@pytest.mark.parametrize(
    ("x", "y"),
    [
        (5.0, 5.0),  # the vertex shared by four blocked cells
        (5.0, 4.5),  # the internal edge between two blocked cells
        (4.5, 5.0 + 1e-12),  # that edge, within round-off
        (5.0 - 1e-12, 5.5),
    ],
)
def test_camera_touching_no_free_cell_rejected(tmp_path, x, y):
    # docs/model.md §3: a camera's point must lie in the closure of some free cell; the
    # block is cells [4, 6] x [4, 6], so these points touch blocked cells only
    cams = f"[[cameras]]\nx = {x!r}\ny = {y!r}\nheading = 0.0\n"
    with pytest.raises(ScenarioError, match=r"cameras\[0\].*touches no free cell"):
        load_scenario(_write(tmp_path, document(cameras=cams)))
    cands = f"[[placement.candidates]]\nx = {x!r}\ny = {y!r}\nheading = 0.0\n"
    with pytest.raises(ScenarioError, match=r"placement.candidates\[0\].*touches no free cell"):
        load_scenario(_write(tmp_path, document(cameras=None, extra=cands)))


@pytest.mark.parametrize(
    ("x", "y"),
    [(4.5, 4.5), (5.5, 5.5), (5.5, 4.0 + 1e-6), (4.0 + 1e-7, 5.5), (5.2, 4.7)],
)
def test_camera_strictly_inside_blocked_cell_rejected(tmp_path, x, y):
    cams = f"[[cameras]]\nx = {x!r}\ny = {y!r}\nheading = 0.0\n"
    with pytest.raises(ScenarioError, match=r"cameras\[0\].*inside blocked cell"):
        load_scenario(_write(tmp_path, document(cameras=cams)))


# --------------------------------------------------------------------------- rasterisation
def _winding_inside(px, py, edges) -> bool:
    """Brute force: winding number, an edge point counts as inside.

    ``edges`` is a list of ``((ax, ay), (bx, by))``; exact when the numbers are ``Fraction``.
    """
    wn = 0
    for (ax, ay), (bx, by) in edges:
        cross = (bx - ax) * (py - ay) - (by - ay) * (px - ax)
        if cross == 0 and min(ax, bx) <= px <= max(ax, bx) and min(ay, by) <= py <= max(ay, by):
            return True
        if ay <= py < by and cross > 0:
            wn += 1
        elif by <= py < ay and cross < 0:
            wn -= 1
    return wn != 0


def _brute_inside(px, py, vertices) -> bool:
    """Winding number in floats, redone in exact rationals when the point is near an edge."""
    V = [(float(x), float(y)) for x, y in vertices]
    edges = list(zip(V, V[1:] + V[:1], strict=True))
    near = False
    for (ax, ay), (bx, by) in edges:
        dx, dy = bx - ax, by - ay
        t = min(max(((px - ax) * dx + (py - ay) * dy) / (dx * dx + dy * dy), 0.0), 1.0)
        near |= math.hypot(px - ax - t * dx, py - ay - t * dy) < 1e-6
    if not near:
        return _winding_inside(px, py, edges)
    F = [(Fraction(x), Fraction(y)) for x, y in V]
    return _winding_inside(Fraction(px), Fraction(py), list(zip(F, F[1:] + F[:1], strict=True)))


def _random_star_polygon(rng, centre, rmin, rmax, k):
    """A simple, generally non-convex polygon: vertices at sorted angles, random radii."""
    angles = np.sort(rng.uniform(0.0, 2 * np.pi, k))
    radii = rng.uniform(rmin, rmax, k)
    pts = np.column_stack([centre[0] + radii * np.cos(angles), centre[1] + radii * np.sin(angles)])
    if rng.random() < 0.5:
        pts = pts[::-1]  # clockwise as often as counter-clockwise
    return pts


def test_rasterize_matches_brute_force_on_random_polygons():
    rng = np.random.default_rng(20240611)
    grid = Grid.from_extent(-3.0, 9.0, 1.0, 8.0, 0.25)  # 48 x 28 cells, off-origin
    X, Y = grid.centres()
    n_nonconvex = 0
    for _ in range(12):
        centre = (rng.uniform(0, 6), rng.uniform(3, 6))
        poly = _random_star_polygon(rng, centre, 0.5, 3.5, int(rng.integers(5, 14)))
        assert not polygon_self_intersects(poly)
        blocked, opaque = rasterize_polygons(grid, [Obstacle(poly)])
        expected = np.array(
            [_brute_inside(x, y, poly) for x, y in zip(X.ravel(), Y.ravel(), strict=True)]
        ).reshape(grid.shape)
        assert np.array_equal(blocked, expected)
        assert np.array_equal(opaque, expected)
        assert np.array_equal(point_in_polygon(X, Y, poly), expected)
        # a polygon is non-convex when its turn directions change sign
        d = np.diff(np.vstack([poly, poly[:2]]), axis=0)
        turns = np.sign(d[:-1, 0] * d[1:, 1] - d[:-1, 1] * d[1:, 0])
        n_nonconvex += int(np.any(turns > 0) and np.any(turns < 0))
    assert n_nonconvex >= 6  # the check above really exercised non-convex shapes


def test_rasterize_matches_brute_force_with_centres_on_edges():
    # Vertices on the half-cell lattice: many centres fall exactly on edges or vertices.
    rng = np.random.default_rng(11)
    grid = Grid.from_extent(0.0, 6.0, 0.0, 6.0, 0.25)
    X, Y = grid.centres()
    on_edges = tested = 0
    while tested < 10:
        poly = _random_star_polygon(rng, (3.0, 3.0), 0.5, 2.9, int(rng.integers(4, 10)))
        poly = np.round(poly / 0.125) * 0.125
        if np.any(np.all(poly == np.roll(poly, -1, axis=0), axis=1)) or polygon_self_intersects(
            poly
        ):
            continue
        tested += 1
        blocked, _ = rasterize_polygons(grid, [poly])
        expected = np.array(
            [_brute_inside(x, y, poly) for x, y in zip(X.ravel(), Y.ravel(), strict=True)]
        ).reshape(grid.shape)
        assert np.array_equal(blocked, expected)
        assert np.array_equal(rasterize_polygons(grid, [poly[::-1]])[0], blocked)  # orientation
        V = [(Fraction(float(a)), Fraction(float(b))) for a, b in poly]
        edges = list(zip(V, V[1:] + V[:1], strict=True))
        for x, y in zip(X.ravel(), Y.ravel(), strict=True):
            P = (Fraction(float(x)), Fraction(float(y)))
            on_edges += any(
                (bx - ax) * (P[1] - ay) == (by - ay) * (P[0] - ax)
                and min(ax, bx) <= P[0] <= max(ax, bx)
                and min(ay, by) <= P[1] <= max(ay, by)
                for (ax, ay), (bx, by) in edges
            )
    assert on_edges >= 20  # the boundary rule really was exercised


def test_rasterize_centres_on_boundary_count_as_inside():
    grid = Grid.from_extent(0.0, 8.0, 0.0, 8.0, 1.0)
    # Square with its edges through cell centres: columns/rows 2..5 inclusive.
    square = np.array([[2.5, 2.5], [5.5, 2.5], [5.5, 5.5], [2.5, 5.5]])
    blocked, _ = rasterize_polygons(grid, [square])
    expected = np.zeros(grid.shape, bool)
    expected[2:6, 2:6] = True
    assert np.array_equal(blocked, expected)
    # Right triangle whose hypotenuse x + y = 5 runs through centres: (i, j) with i + j <= 4.
    tri = np.array([[0.5, 0.5], [4.5, 0.5], [0.5, 4.5]])
    for poly in (tri, tri[::-1]):
        blocked, _ = rasterize_polygons(grid, [poly])
        iy, ix = np.nonzero(blocked)
        assert blocked.sum() == 15
        assert np.all(ix + iy <= 4)
    # Non-convex L whose inner corner (3.5, 3.5) is a cell centre.
    ell = np.array([[0.5, 0.5], [6.5, 0.5], [6.5, 3.5], [3.5, 3.5], [3.5, 6.5], [0.5, 6.5]])
    blocked, _ = rasterize_polygons(grid, [ell])
    expected = np.zeros(grid.shape, bool)
    expected[0:4, 0:7] = True
    expected[0:7, 0:4] = True
    assert np.array_equal(blocked, expected)


def test_glass_blocks_walking_not_sight():
    grid = Grid.from_extent(0.0, 10.0, 0.0, 10.0, 1.0)
    wall = Obstacle(np.array([[1.0, 1.0], [4.0, 1.0], [4.0, 3.0], [1.0, 3.0]]))
    glass = Obstacle(np.array([[3.0, 2.0], [7.0, 2.0], [7.0, 5.0], [3.0, 5.0]]), see_through=True)
    blocked, opaque = rasterize_polygons(grid, [wall, glass])
    wall_only, _ = rasterize_polygons(grid, [wall])
    glass_only, glass_opaque = rasterize_polygons(grid, [glass])
    assert glass_only.sum() == 12 and not glass_opaque.any()
    assert np.array_equal(blocked, wall_only | glass_only)
    assert np.array_equal(opaque, wall_only)  # the overlap (cell (2, 3)) stays opaque
    assert blocked[2, 3] and opaque[2, 3]
    assert blocked[3, 5] and not opaque[3, 5]


def test_glass_in_a_scenario(tmp_path):
    obstacles = (
        "[[obstacles]]\npolygon = [[4, 4], [6, 4], [6, 6], [4, 6]]\nsee_through = true\n"
        "[[obstacles]]\npolygon = [[7, 0], [8, 0], [8, 3], [7, 3]]\n"
    )
    s = load_scenario(_write(tmp_path, document(obstacles=obstacles)))
    assert s.blocked[4:6, 4:6].all() and not s.opaque[4:6, 4:6].any()
    assert s.blocked[0:3, 7].all() and s.opaque[0:3, 7].all()
    assert s.blocked.sum() == 7 and s.opaque.sum() == 3
    assert s.obstacles[0].see_through and not s.obstacles[1].see_through


@pytest.mark.parametrize(
    ("vertices", "expected"),
    [
        ([[0, 0], [1, 0], [1, 1], [0, 1]], False),
        ([[0, 0], [0, 1], [1, 1], [1, 0]], False),  # clockwise
        ([[0, 0], [3, 0], [3, 1], [1, 1], [1, 3], [0, 3]], False),  # L (non-convex)
        ([[0, 0], [2, 2], [2, 0], [0, 2]], True),  # bowtie
        ([[0, 0], [4, 0], [4, 4], [0, 4], [2, -1]], True),  # last edges cross the first
        ([[0, 0], [4, 0], [2, 0], [2, 3]], True),  # spike doubling back on itself
        ([[0, 0], [1, 0], [2, 0]], True),  # all collinear
        ([[0, 0], [4, 0], [4, 2], [3, 0], [1, 0], [0, 2]], True),  # non-adjacent collinear overlap
        ([[0, 0], [2, 0], [2, 2], [1, 0], [0, 2]], False),  # vertex touches an edge: allowed
        ([[0, 0], [1, 0], [1.5, 0], [1.5, 1]], False),  # collinear consecutive, no overlap
    ],
)
def test_polygon_self_intersects(vertices, expected):
    assert polygon_self_intersects(np.array(vertices, float)) is expected
    assert polygon_self_intersects(np.array(vertices, float)[::-1]) is expected


def test_star_polygons_are_simple_and_pentagram_is_not():
    rng = np.random.default_rng(7)
    for _ in range(20):
        poly = _random_star_polygon(rng, (0, 0), 0.2, 2.0, int(rng.integers(3, 30)))
        assert not polygon_self_intersects(poly)
    k = np.arange(5)
    star = np.column_stack([np.cos(4 * np.pi * k / 5), np.sin(4 * np.pi * k / 5)])
    assert polygon_self_intersects(star)


# --------------------------------------------------------------------------- floor-plan images
def test_image_mask_one_pixel_per_cell(tmp_path):
    from PIL import Image

    rng = np.random.default_rng(3)
    pixels = rng.integers(0, 256, size=(5, 10)).astype(np.uint8)  # (rows, cols)
    path = tmp_path / "plan.png"
    Image.fromarray(pixels, mode="L").save(path)
    grid = Grid.from_extent(0.0, 10.0, 0.0, 5.0, 1.0)
    mask = load_image_mask(path, grid, 0.5)
    # image row 0 is the top (ymax): grid row iy is image row ny-1-iy
    assert np.array_equal(mask, np.flipud(pixels / 255.0 < 0.5))
    assert np.array_equal(load_image_mask(path, grid, 0.0), np.zeros(grid.shape, bool))


def test_image_mask_samples_pixel_under_centre(tmp_path):
    from PIL import Image

    # 20 x 10 pixels over a 10 x 5 grid: cell (iy, ix) samples row 9 - 2 iy, column 2 ix + 1.
    pixels = np.full((10, 20), 255, np.uint8)
    pixels[::2, :] = 0  # decoys: rows that no centre samples
    pixels[:, ::2] = 0  # decoys: columns that no centre samples
    cells = [(0, 0), (4, 9), (2, 5), (3, 1)]
    for iy, ix in cells:
        pixels[9 - 2 * iy, 2 * ix + 1] = 100  # luminance 0.39: dark at 0.5, light at 0.3
    path = tmp_path / "fine.png"
    Image.fromarray(pixels, mode="L").save(path)
    grid = Grid.from_extent(0.0, 10.0, 0.0, 5.0, 1.0)
    expected = np.zeros(grid.shape, bool)
    for c in cells:
        expected[c] = True
    assert np.array_equal(load_image_mask(path, grid, 0.5), expected)
    assert not load_image_mask(path, grid, 0.3).any()


def test_image_rgb_and_transparency(tmp_path):
    from PIL import Image

    rgba = np.zeros((2, 2, 4), np.uint8)
    rgba[0, 0] = (0, 0, 0, 255)  # opaque black: dark
    rgba[0, 1] = (0, 0, 0, 0)  # fully transparent black: background, light
    rgba[1, 0] = (255, 255, 255, 255)  # white
    rgba[1, 1] = (200, 30, 30, 255)  # red: luma 0.299*200 + 0.587*30 + 0.114*30 = 81 -> dark
    path = tmp_path / "rgba.png"
    Image.fromarray(rgba, mode="RGBA").save(path)
    grid = Grid.from_extent(0.0, 2.0, 0.0, 2.0, 1.0)
    mask = load_image_mask(path, grid, 0.5)
    assert mask.tolist() == [[False, True], [True, False]]  # grid row 0 = image bottom row


def test_floorplan_in_scenario(tmp_path):
    from PIL import Image

    pixels = np.full((10, 10), 255, np.uint8)
    pixels[0:3, 8] = 0  # image rows 0..2 = grid rows 9..7, column 8
    sub = tmp_path / "plans"
    sub.mkdir()
    Image.fromarray(pixels, mode="L").save(sub / "wall.png")
    text = document(
        obstacles="[[obstacles]]\npolygon = [[1, 4], [3, 4], [3, 6], [1, 6]]\nsee_through = true\n",
        extra='[floorplan]\nimage = "plans/wall.png"\n',
    )
    s = load_scenario(_write(tmp_path, text))
    dark = np.zeros((10, 10), bool)
    dark[7:10, 8] = True
    glass = np.zeros((10, 10), bool)
    glass[4:6, 1:3] = True
    assert np.array_equal(s.blocked, dark | glass)
    assert np.array_equal(s.opaque, dark)  # image cells are opaque, glass is not
    # threshold = 0 makes nothing dark
    text0 = document(obstacles=None, extra='[floorplan]\nimage = "plans/wall.png"\nthreshold = 0\n')
    assert not load_scenario(_write(tmp_path, text0, "t0.toml")).blocked.any()


def test_unreadable_image_rejected(tmp_path):
    (tmp_path / "junk.png").write_bytes(b"not an image")
    path = _write(tmp_path, document(extra='[floorplan]\nimage = "junk.png"\n'))
    with pytest.raises(ScenarioError, match=r"floorplan\.image"):
        load_scenario(path)


# --------------------------------------------------------------------------- built-ins
EXPECTED_BUILTINS = {
    "paper-20",
    "paper-one-camera",
    "paper-headwind",
    "office",
    "gallery",
    "concourse",
    "tiny-corridor",
}


def _reachable(free, a, b) -> bool:
    """Plain BFS over 4-neighbours (independent of the loader's scipy labelling)."""
    ny, nx = free.shape
    seen = np.zeros_like(free)
    seen[a] = True
    queue = deque([a])
    while queue:
        iy, ix = queue.popleft()
        if (iy, ix) == b:
            return True
        for dy, dx in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            jy, jx = iy + dy, ix + dx
            if 0 <= jy < ny and 0 <= jx < nx and free[jy, jx] and not seen[jy, jx]:
                seen[jy, jx] = True
                queue.append((jy, jx))
    return False


def _n_generated_candidates(s) -> int:
    """docs/model.md §7 count: free stride-lattice cells (by walls if mount = walls) x headings."""
    free = s.free
    lattice = np.zeros_like(free)
    lattice[:: s.placement.stride, :: s.placement.stride] = True
    sel = free & lattice
    if s.placement.mount == "walls":
        pad = np.pad(s.blocked, 1, constant_values=True)
        sel &= pad[:-2, 1:-1] | pad[2:, 1:-1] | pad[1:-1, :-2] | pad[1:-1, 2:]
    return int(sel.sum()) * s.placement.headings


def test_builtin_names_and_describe():
    assert EXPECTED_BUILTINS <= set(builtin_names())
    rows = describe()
    assert [r["name"] for r in rows] == list(builtin_names())
    for r in rows:
        assert set(r) == {"name", "nx", "ny", "cell", "n_pairs", "description"}
        assert r["description"]


@pytest.mark.parametrize("name", sorted(EXPECTED_BUILTINS))
def test_builtin_loads_and_matches_description(name):
    s = load(name)
    row = next(r for r in describe() if r["name"] == name)
    assert s.name == name
    assert (s.grid.nx, s.grid.ny, s.grid.cell, len(s.pairs)) == (
        row["nx"],
        row["ny"],
        row["cell"],
        row["n_pairs"],
    )
    assert s.description == row["description"]
    assert s.source == str(builtin_path(name))
    for p in s.pairs:
        a, b = s.grid.cell_of(*p.start), s.grid.cell_of(*p.target)
        assert a != b and s.free[a] and s.free[b]
        assert _reachable(s.free, a, b)
    # loading the file by path gives the same plan
    t = load_scenario(builtin_path(name))
    assert np.array_equal(s.blocked, t.blocked) and np.array_equal(s.opaque, t.opaque)


def test_builtin_shapes():
    sizes = {r["name"]: (r["nx"], r["ny"], r["n_pairs"]) for r in describe()}
    assert sizes["paper-20"][:2] == sizes["paper-one-camera"][:2] == (20, 20)
    assert sizes["paper-headwind"][:2] == (20, 20)
    assert sizes["tiny-corridor"][:2] == (12, 8)
    assert sizes["office"] == (100, 60, 3)
    assert sizes["gallery"][2] >= 3
    assert sizes["concourse"][0] == 200 and sizes["concourse"][1] == 120
    assert sizes["concourse"][2] >= 4

    hw = load("paper-headwind").model
    assert (hw.kind, hw.backend, hw.wind_law, hw.gain, hw.wind_cap) == (
        "headwind",
        "oum",
        "constant",
        0.5,
        0.9,
    )
    p20, phw = load("paper-20"), load("paper-headwind")
    assert np.array_equal(p20.blocked, phw.blocked)
    assert p20.placement.count == 2 and load("paper-one-camera").placement.count == 1
    assert len(load("paper-one-camera").obstacles) == 1

    gal = load("gallery")
    dome, bullet = gal.camera_type("dome"), gal.camera_type("bullet")
    assert (dome.aperture, dome.price) == (360.0, 1.5) and dome.range < bullet.range
    assert (bullet.aperture, bullet.price) == (60.0, 1.0)
    assert any(o.see_through for o in gal.obstacles)
    assert (gal.blocked & ~gal.opaque).any()

    office = load("office")
    assert office.placement.mount == "walls"
    conc = load("concourse")
    assert (conc.placement.count, conc.placement.stride) == (4, 4)
    tiny = load("tiny-corridor")
    assert (tiny.placement.count, tiny.placement.stride, tiny.placement.headings) == (2, 1, 4)
    for name in EXPECTED_BUILTINS - {"paper-headwind"}:
        m = load(name).model
        assert (m.kind, m.backend) == ("exposure", "dijkstra8"), name


@pytest.mark.parametrize(
    "name", ["paper-20", "paper-one-camera", "paper-headwind", "tiny-corridor"]
)
def test_small_builtins_have_a_few_hundred_candidates(name):
    n = _n_generated_candidates(load(name))
    assert 100 <= n <= 1000, n


def test_camera_moved_is_dataclasses_replace():
    import pickle

    rng = np.random.default_rng(0)
    base = [
        Camera(1.0, 2.0, 30.0),
        Camera(0.5, 0.25, 359.0, 60.0, 4.0, type="dome", fixed=True, pixels=1920.0, height=3.0,
               tilt=20.0, vertical_aperture=40.0),
    ]  # fmt: skip
    names = ["x", "y", "heading", "aperture", "range", "type", "fixed", "pixels", "height",
             "tilt", "vertical_aperture"]  # fmt: skip
    for cam in base:
        for _ in range(40):
            keys = rng.choice(names, size=int(rng.integers(0, 4)), replace=False)
            changes = {str(k): (None if k == "type" else float(rng.random())) for k in keys}
            got, want = cam.moved(**changes), replace(cam, **changes)
            assert got == want and hash(got) == hash(want) and got.pose == want.pose
            assert type(got) is Camera and got.__dict__ == want.__dict__
            assert pickle.loads(pickle.dumps(got)) == want
            with pytest.raises(AttributeError):
                got.x = 0.0  # still frozen
        assert cam.moved() == cam and cam.moved() is not cam
    with pytest.raises(TypeError):
        base[0].moved(headng=1.0)  # a misspelt field, as replace refuses it
