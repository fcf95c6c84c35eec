"""Tests of placement.plot: the data each figure computes, and the artists it draws."""

from __future__ import annotations

import math
import subprocess
import sys
from types import SimpleNamespace

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.colors import to_rgba  # noqa: E402
from matplotlib.patches import Wedge  # noqa: E402
from matplotlib.quiver import Quiver  # noqa: E402

from placement import plot  # noqa: E402
from placement.camera import Camera  # noqa: E402
from placement.grid import Grid  # noqa: E402
from placement.scenario import Model, Obstacle, Pair, Scenario  # noqa: E402


@pytest.fixture(autouse=True)
def _close_figures(monkeypatch):
    def no_show(*args, **kwargs):
        raise AssertionError("plot functions must never call plt.show()")

    monkeypatch.setattr(plt, "show", no_show)
    yield
    plt.close("all")


# --------------------------------------------------------------------------- fixtures
def _grid() -> Grid:
    return Grid.from_extent(0.0, 10.0, 0.0, 6.0, 1.0)  # nx = 10, ny = 6


def _scenario(cameras=()) -> Scenario:
    g = _grid()
    X, Y = g.centres()
    wall = (X > 4) & (X < 6) & (Y < 3)  # cells ix 4..5, iy 0..2
    glass = (X > 7) & (X < 8) & (Y > 3) & (Y < 5)  # cell ix 7, iy 3..4
    blocked = wall | glass
    return Scenario(
        name="tiny",
        description="",
        grid=g,
        blocked=blocked,
        opaque=wall,
        model=Model(),
        pairs=(
            Pair((0.5, 0.5), (9.5, 5.5)),
            Pair((0.5, 0.5), (9.5, 0.5)),
            Pair((0.5, 5.5), (9.5, 5.5)),
        ),
        obstacles=(
            Obstacle(np.array([[4.0, 0.0], [6.0, 0.0], [6.0, 3.0], [4.0, 3.0]])),
            Obstacle(np.array([[7.0, 3.0], [8.0, 3.0], [8.0, 5.0], [7.0, 5.0]]), see_through=True),
        ),
        cameras=tuple(cameras),
    )


def _gid_artists(ax, gid):
    return [a for a in ax.get_children() if a.get_gid() == gid]


# --------------------------------------------------------------------------- import hygiene
def test_package_import_does_not_load_matplotlib():
    code = "import sys, placement; assert 'matplotlib' not in sys.modules, 'matplotlib loaded'"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_plot_import_does_not_load_pyplot():
    code = (
        "import sys, placement.plot; "
        "assert 'matplotlib.pyplot' not in sys.modules, 'pyplot loaded at import'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


# --------------------------------------------------------------------------- plan
def test_plan_rgba_colours_walls_glass_and_free():
    sc = _scenario()
    img = plot.plan_rgba(sc.blocked, sc.opaque)
    assert img.shape == (6, 10, 4)
    np.testing.assert_allclose(img[1, 4], to_rgba(plot.COLOURS["wall"]))
    np.testing.assert_allclose(img[3, 7], to_rgba(plot.COLOURS["glass"]))
    assert img[0, 0, 3] == 0.0  # free is transparent
    assert not np.allclose(img[1, 4], img[3, 7])  # walls and glass differ
    assert (img[..., 3] > 0).sum() == sc.blocked.sum()


def test_plot_plan_draws_everything_and_returns_ax():
    fixed = Camera(2.0, 3.0, 0.0, 90.0, 4.0, fixed=True)
    sc = _scenario([fixed])
    ax = plot.plot_plan(sc)
    assert ax is not None and ax.figure is not None

    (im,) = _gid_artists(ax, "plan")
    assert tuple(im.get_extent()) == sc.grid.extent()
    assert im.origin == "lower"
    assert ax.get_aspect() == 1.0

    (hatch,) = _gid_artists(ax, "glass-hatch")
    assert hatch.get_hatch() == "///"
    # the hatch path covers exactly the two glass cells
    verts = hatch.get_path().vertices
    assert len(verts) == 2 * 5
    assert verts[:, 0].min() == 7.0 and verts[:, 0].max() == 8.0
    assert verts[:, 1].min() == 3.0 and verts[:, 1].max() == 5.0

    assert len(_gid_artists(ax, "obstacle")) == 2
    (frame,) = _gid_artists(ax, "frame")
    assert frame.get_width() == 10.0 and frame.get_height() == 6.0

    (starts,) = _gid_artists(ax, "starts")
    (targets,) = _gid_artists(ax, "targets")
    # pairs 1 and 2 share a start, pairs 1 and 3 a target: drawn once each
    assert len(starts.get_offsets()) == 2
    assert len(targets.get_offsets()) == 2
    labels = sorted(t.get_text() for t in _gid_artists(ax, "pair-label"))
    assert labels == ["s1,2", "s3", "t1,3", "t2"]

    (cams,) = _gid_artists(ax, "fixed-cameras")
    np.testing.assert_allclose(cams.get_offsets(), [[2.0, 3.0]])

    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    for entry in ("wall", "glass", "start", "target", "fixed camera"):
        assert entry in legend


def test_plot_plan_uses_given_ax():
    fig, ax = plt.subplots()
    assert plot.plot_plan(_scenario(), ax=ax) is ax
    assert plot.plot_plan(_scenario([Camera(1, 1, 0, fixed=True)]), ax=ax, show_cameras=False) is ax
    assert _gid_artists(ax, "fixed-cameras") == []


def test_figure_size_follows_grid_aspect():
    wide = Grid.from_extent(0, 40, 0, 10, 1)
    tall = Grid.from_extent(0, 10, 0, 40, 1)
    w1, h1 = plot._new_axes(wide).figure.get_size_inches()
    w2, h2 = plot._new_axes(tall).figure.get_size_inches()
    assert w1 > h1 and h2 > w2


# --------------------------------------------------------------------------- cameras
def test_fov_wedge_polygon_vertices():
    g = _grid()
    cam = Camera(2.0, 3.0, 30.0, 90.0, 2.0)
    poly = plot.fov_wedge_polygon(cam, g, resolution=3.0)
    np.testing.assert_allclose(poly[0], [2.0, 3.0])  # apex first
    arc = poly[1:]
    d = arc - [2.0, 3.0]
    np.testing.assert_allclose(np.hypot(d[:, 0], d[:, 1]), 2.0)
    ang = np.degrees(np.arctan2(d[:, 1], d[:, 0]))
    np.testing.assert_allclose(ang[0], -15.0, atol=1e-9)
    np.testing.assert_allclose(ang[-1], 75.0, atol=1e-9)
    assert np.all(np.diff(ang) > 0) and np.all(np.diff(ang) <= 3.0 + 1e-9)


def test_fov_wedge_polygon_infinite_range_and_full_circle():
    g = _grid()
    diag = math.hypot(10.0, 6.0)
    poly = plot.fov_wedge_polygon(Camera(0.0, 0.0, 45.0, 60.0, math.inf), g)
    assert np.all(np.isfinite(poly))
    np.testing.assert_allclose(np.hypot(*(poly[1:] - [0, 0]).T), diag)
    circle = plot.fov_wedge_polygon(Camera(5.0, 3.0, 0.0, 360.0, 1.5), g)
    np.testing.assert_allclose(np.hypot(*(circle - [5, 3]).T), 1.5)  # no apex
    assert not np.allclose(circle[0], circle[-1])  # not closed
    assert plot.wedge_radius(Camera(0, 0, 0, 90, 3.0), g) == 3.0


def test_scope_rgba_overlap_is_darker_and_zero_outside():
    a = np.zeros((3, 4), bool)
    b = np.zeros((3, 4), bool)
    a[0, :2] = True
    b[0, 1:3] = True
    img = plot.scope_rgba([a, b], ["red", "blue"], alpha=0.3)
    assert img[0, 0, 3] == pytest.approx(0.3)
    assert img[0, 2, 3] == pytest.approx(0.3)
    assert img[0, 1, 3] == pytest.approx(1 - 0.7**2)  # union darker
    assert np.all(img[1:, :, 3] == 0) and img[0, 3, 3] == 0
    np.testing.assert_allclose(img[0, 0, :3], to_rgba("red")[:3])
    np.testing.assert_allclose(img[0, 2, :3], to_rgba("blue")[:3])
    # the later camera dominates the overlap ("over"), both contribute
    assert 0 < img[0, 1, 0] < 1 and 0 < img[0, 1, 2] < 1 and img[0, 1, 2] > img[0, 1, 0]


def test_plot_cameras_wedges_markers_arrows_and_scopes():
    sc = _scenario()
    g = sc.grid
    cams = [
        Camera(1.0, 1.0, 45.0, 90.0, math.inf),
        Camera(9.0, 5.0, 180.0, 360.0, 3.0),
        Camera(3.0, 5.0, -90.0, 60.0, 2.5, fixed=True),
    ]
    scopes = [np.zeros(g.shape, bool) for _ in cams]
    scopes[0][0:3, 0:3] = True
    scopes[1][4:6, 7:10] = True
    scopes[2][2:5, 2:4] = True
    scopes[0][2, 2] = True  # overlap with camera 3 at cell (2, 2)
    ax = plot.plot_cameras(sc, cams, scopes)

    wedges = [p for p in ax.patches if isinstance(p, Wedge)]
    assert len(wedges) == 3
    w0, w1, w2 = wedges
    assert w0.center == (1.0, 1.0)
    assert w0.r == pytest.approx(math.hypot(10, 6))  # infinite range capped
    assert (w0.theta1, w0.theta2) == (0.0, 90.0)
    assert (w1.theta1, w1.theta2, w1.r) == (0.0, 360.0, 3.0)
    assert (w2.theta1, w2.theta2) == (-120.0, -60.0)
    # clipped to the region frame (matplotlib turns a Rectangle clip into a clip box)
    box = w0.get_clip_box()
    inv = ax.transData.inverted()
    np.testing.assert_allclose(
        inv.transform(box.get_points()), [[0.0, 0.0], [10.0, 6.0]], atol=1e-9
    )

    # heading arrows: one per camera with aperture < 360
    arrows = _gid_artists(ax, "heading-arrow")
    assert len(arrows) == 2
    np.testing.assert_allclose(arrows[0].xyann, (1.0, 1.0))  # tail at the camera
    dx, dy = np.subtract(arrows[0].xy, (1.0, 1.0))
    assert math.degrees(math.atan2(dy, dx)) == pytest.approx(45.0)

    (placed,) = _gid_artists(ax, "placed-cameras")
    (fixed,) = _gid_artists(ax, "fixed-cameras")
    assert len(placed.get_offsets()) == 2 and len(fixed.get_offsets()) == 1

    (im,) = _gid_artists(ax, "scopes")
    alpha = np.asarray(im.get_array())[..., 3]
    union = np.logical_or.reduce(scopes)
    assert np.all((alpha > 0) == union)  # exactly the (occlusion-aware) scope cells
    assert alpha[2, 2] > alpha[0, 0]  # seen twice: darker
    assert tuple(im.get_extent()) == g.extent()


def test_plot_cameras_checks_scope_count():
    sc = _scenario()
    with pytest.raises(ValueError, match="scopes"):
        plot.plot_cameras(sc, [Camera(1, 1, 0)], [np.zeros(sc.grid.shape, bool)] * 2)


def test_plot_cameras_computes_scopes_with_visibility():
    pytest.importorskip("placement.visibility")
    sc = _scenario()
    cam = Camera(0.5, 1.5, 0.0, 360.0, math.inf)
    ax = plot.plot_cameras(sc, [cam])
    (im,) = _gid_artists(ax, "scopes")
    alpha = np.asarray(im.get_array())[..., 3]
    assert alpha[1, 0] > 0  # own cell
    assert alpha[1, 4] == 0  # the wall itself is not free
    assert alpha[1, 7] == 0  # occluded behind the wall


# --------------------------------------------------------------------------- value
def test_plot_value_masks_inf_and_adds_colourbar_and_contours():
    g = _grid()
    X, Y = g.centres()
    u = np.hypot(X - 9.5, Y - 5.5)
    u[0:3, 4:6] = np.inf
    ax = plot.plot_value(u, g, contours=5)
    (im,) = _gid_artists(ax, "value")
    arr = im.get_array()
    assert np.ma.isMaskedArray(arr)
    np.testing.assert_array_equal(np.ma.getmaskarray(arr), np.isinf(u))
    assert len(ax.figure.axes) == 2  # the colour bar
    (cs,) = _gid_artists(ax, "value-contours")
    fin = u[np.isfinite(u)]
    np.testing.assert_allclose(cs.levels, np.linspace(fin.min(), fin.max(), 7)[1:-1])


def test_plot_value_accepts_value_field_and_degenerate_maps():
    g = _grid()
    field = SimpleNamespace(values=np.full(g.shape, np.inf))
    ax = plot.plot_value(field, g)  # all unreachable: no contours, no crash
    assert _gid_artists(ax, "value-contours") == []
    ax = plot.plot_value(np.ones(g.shape), g, contours=0)
    assert _gid_artists(ax, "value-contours") == []
    with pytest.raises(ValueError, match="shape"):
        plot.plot_value(np.ones((2, 2)), g)


# --------------------------------------------------------------------------- paths
def _length(seg):
    return float(np.hypot(*np.diff(seg, axis=0).T).sum())


def test_split_path_horizontal_exact_boundaries():
    g = _grid()
    v = np.zeros(g.shape, bool)
    v[2, 3] = True  # cell x in [3, 4], y in [2, 3]
    runs = plot.split_path_by_exposure([[0.5, 2.5], [6.5, 2.5]], g, v)
    assert [ex for _, ex in runs] == [False, True, False]
    np.testing.assert_allclose(runs[0][0][[0, -1]], [[0.5, 2.5], [3.0, 2.5]])
    np.testing.assert_allclose(runs[1][0][[0, -1]], [[3.0, 2.5], [4.0, 2.5]])
    np.testing.assert_allclose(runs[2][0][[0, -1]], [[4.0, 2.5], [6.5, 2.5]])
    for (a, _), (b, _) in zip(runs[:-1], runs[1:], strict=True):
        np.testing.assert_array_equal(a[-1], b[0])  # contiguous


def test_split_path_diagonal_through_corners_and_vertices():
    g = _grid()
    v = np.zeros(g.shape, bool)
    v[1, 1] = True
    v[2, 2] = True
    # a diagonal through cell corners (1,1) and (3,3), then a vertical leg
    pts = [[0.5, 0.5], [3.5, 3.5], [3.5, 5.5]]
    runs = plot.split_path_by_exposure(pts, g, v)
    assert [ex for _, ex in runs] == [False, True, False]
    np.testing.assert_allclose(runs[1][0][[0, -1]], [[1.0, 1.0], [3.0, 3.0]])
    np.testing.assert_allclose(_length(runs[1][0]), 2 * math.sqrt(2))
    # original vertex (3.5, 3.5) kept inside the last run
    assert any(np.allclose(p, [3.5, 3.5]) for p in runs[-1][0])
    total = sum(_length(s) for s, _ in runs)
    np.testing.assert_allclose(total, 3 * math.sqrt(2) + 2.0)


def test_split_path_exposed_length_matches_dense_sampling():
    g = Grid.from_extent(-1.0, 4.0, 2.0, 5.0, 0.25)
    rng = np.random.default_rng(7)
    for _ in range(5):
        v = rng.random(g.shape) < 0.4
        pts = np.c_[rng.uniform(-1, 4, 6), rng.uniform(2, 5, 6)]
        runs = plot.split_path_by_exposure(pts, g, v)
        exact = sum(_length(s) for s, ex in runs if ex)
        # dense midpoint sampling of every segment
        approx = 0.0
        for p0, p1 in zip(pts[:-1], pts[1:], strict=True):
            n = 20000
            t = (np.arange(n) + 0.5) / n
            q = p0 + t[:, None] * (p1 - p0)
            ix = np.clip(np.floor((q[:, 0] + 1.0) / 0.25).astype(int), 0, g.nx - 1)
            iy = np.clip(np.floor((q[:, 1] - 2.0) / 0.25).astype(int), 0, g.ny - 1)
            approx += v[iy, ix].mean() * np.hypot(*(p1 - p0))
        assert exact == pytest.approx(approx, abs=2e-3)
        total = sum(_length(s) for s, _ in runs)
        assert total == pytest.approx(np.hypot(*np.diff(pts, axis=0).T).sum())
        # runs alternate: merging is maximal
        flags = [ex for _, ex in runs]
        assert all(a != b for a, b in zip(flags[:-1], flags[1:], strict=True))


def test_split_path_degenerate_inputs():
    g = _grid()
    v = np.ones(g.shape, bool)
    assert plot.split_path_by_exposure(np.empty((0, 2)), g, v) == []
    ((seg, ex),) = plot.split_path_by_exposure([[1.5, 1.5], [1.5, 1.5]], g, v)
    assert ex and seg.shape == (1, 2)
    with pytest.raises(ValueError, match="shape"):
        plot.split_path_by_exposure([[0, 0], [1, 1]], g, np.ones((2, 2)))


def test_plot_path_colours_runs():
    g = _grid()
    v = np.zeros(g.shape, bool)
    v[2, 3] = True
    ax = plot.plot_path([[0.5, 2.5], [6.5, 2.5]], g, v)
    (exp,) = _gid_artists(ax, "path-exposed")
    (unexp,) = _gid_artists(ax, "path-unexposed")
    assert isinstance(exp, LineCollection)
    np.testing.assert_allclose(exp.get_colors()[0], to_rgba(plot.COLOURS["exposed"]))
    np.testing.assert_allclose(unexp.get_colors()[0], to_rgba(plot.COLOURS["unexposed"]))
    assert len(exp.get_segments()) == 1 and len(unexp.get_segments()) == 2
    np.testing.assert_allclose(exp.get_segments()[0], [[3.0, 2.5], [4.0, 2.5]])
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert sorted(legend) == ["exposed path", "unexposed path"]
    (casing,) = _gid_artists(ax, "path-casing")
    assert len(casing.get_segments()) == 3


def test_plot_path_all_unexposed_has_no_exposed_collection():
    g = _grid()
    ax = plot.plot_path([[0.5, 0.5], [9.5, 5.5]], g, np.zeros(g.shape, bool))
    assert _gid_artists(ax, "path-exposed") == []
    assert len(_gid_artists(ax, "path-unexposed")) == 1


# --------------------------------------------------------------------------- drift
def test_drift_arrows_and_quiver():
    g = _grid()
    W = np.zeros(g.shape + (2,))
    W[1:5, 2:8] = [-0.3, 0.4]
    W[0, 0] = [np.nan, 0.0]  # non-finite: skipped
    x, y, u, w = plot.drift_arrows(W, g, every=1)
    assert len(x) == 4 * 6
    np.testing.assert_allclose(u, -0.3) and np.testing.assert_allclose(w, 0.4)
    x2, *_ = plot.drift_arrows(W, g, every=2)
    assert len(x2) == 2 * 3  # rows 1, 3 and columns 3, 5, 7 of the 2-lattice offset by 1
    ax = plot.plot_drift(W, g, every=1)
    (q,) = [a for a in ax.get_children() if isinstance(a, Quiver)]
    assert len(q.get_offsets()) == 24
    np.testing.assert_allclose(q.U, -0.3)
    ax = plot.plot_drift(np.zeros(g.shape + (2,)), g)  # nothing to draw
    assert not any(isinstance(a, Quiver) for a in ax.get_children())
    with pytest.raises(ValueError):
        plot.drift_arrows(np.zeros(g.shape), g)


# --------------------------------------------------------------------------- evaluation
def _stand_ins(sc, placed, *, with_coverage=True, drift=None):
    g = sc.grid
    X, Y = g.centres()

    def scope(cam):
        m = (np.hypot(X - cam.x, Y - cam.y) <= min(cam.range, 3.0)) & sc.free
        return m

    cams = tuple(sc.cameras) + tuple(placed)
    cov = np.logical_or.reduce([scope(c) for c in cams]) if cams else np.zeros(g.shape, bool)
    u = np.hypot(X - 9.5, Y - 5.5)
    u[sc.blocked] = np.inf
    paths = [
        np.array([[0.5, 0.5], [3.5, 3.5], [9.5, 5.5]]),
        np.array([[0.5, 0.5], [3.5, 3.5], [6.5, 3.5], [9.5, 0.5]]),
        np.array([[0.5, 5.5], [9.5, 5.5]]),
    ]
    evaluation = SimpleNamespace(
        objective=1.2345,
        gain=0.4321,
        layout=tuple(placed),
        fields=tuple(SimpleNamespace(values=u) for _ in paths),
        paths=lambda: paths,
    )
    if with_coverage:
        evaluation.coverage = cov
    if drift is not None:
        evaluation.drifts = (drift, None, None)
    calls = []

    def coverage_mask(layout):
        calls.append(layout)
        return cov

    evaluator = SimpleNamespace(scope=scope, coverage_mask=coverage_mask, calls=calls)
    return evaluation, evaluator, cov


def test_plot_evaluation_everything_together():
    fixed = Camera(5.0, 4.0, 90.0, 90.0, 3.0, fixed=True)
    sc = _scenario([fixed])
    placed = (Camera(1.0, 1.0, 45.0, 90.0, math.inf), Camera(8.0, 2.0, 180.0, 360.0, 2.0))
    ev, evr, cov = _stand_ins(sc, placed, with_coverage=False)
    ax = plot.plot_evaluation(sc, ev, evr)
    title = ax.get_title()
    assert "J = 1.234" in title and "gain = 0.432" in title
    assert len([p for p in ax.patches if isinstance(p, Wedge)]) == 3
    assert len(_gid_artists(ax, "value")) == 1 and len(ax.figure.axes) == 2
    # three paths: their runs are split by the coverage mask the evaluator returned
    exp = _gid_artists(ax, "path-exposed")
    unexp = _gid_artists(ax, "path-unexposed")
    assert len(exp) + len(unexp) >= 3
    got = sum(_length(s) for c in exp for s in c.get_segments())
    want = sum(
        _length(s)
        for pts in ev.paths()
        for s, e in plot.split_path_by_exposure(pts, sc.grid, cov)
        if e
    )
    assert got == pytest.approx(want) and got > 0
    assert evr.calls == [placed]
    (fixed_marks,) = _gid_artists(ax, "fixed-cameras")
    assert len(fixed_marks.get_offsets()) == 1  # drawn once, not by the plan too
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert len(legend) == len(set(legend))
    assert {"exposed path", "placed camera", "fixed camera", "start", "target"} <= set(legend)


def test_plot_evaluation_no_value_uses_evaluation_coverage_and_drift():
    fixed = Camera(5.0, 4.0, 90.0, 90.0, 3.0, fixed=True)
    sc = _scenario([fixed])
    placed = (fixed, Camera(1.0, 1.0, 45.0, 90.0, 4.0))  # a layout listing a fixed one too
    W = np.zeros(sc.grid.shape + (2,))
    W[2, 2] = [1.0, 0.0]
    ev, evr, _ = _stand_ins(sc, placed, drift=W)
    fig, ax = plt.subplots()
    assert plot.plot_evaluation(sc, ev, evr, ax=ax, show_value=False) is ax
    assert _gid_artists(ax, "value") == [] and len(fig.axes) == 1
    assert evr.calls == []  # evaluation.coverage was used
    assert len([p for p in ax.patches if isinstance(p, Wedge)]) == 2  # fixed not duplicated
    (q,) = [a for a in ax.get_children() if isinstance(a, Quiver)]
    assert len(q.get_offsets()) == 1
    assert "1 placed, 1 fixed" in ax.get_title()
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "headwind drift (max |W| = 1 m/s)" in legend


def test_plot_evaluation_nan_gain_is_labelled():
    sc = _scenario()
    ev, evr, _ = _stand_ins(sc, (Camera(1.0, 1.0, 0.0, 90.0, 2.0),))
    ev.gain = math.nan
    ax = plot.plot_evaluation(sc, ev, evr)
    assert "gain = n/a" in ax.get_title()
    assert "(1 placed)" in ax.get_title()


# --------------------------------------------------------------------------- saving
def test_save_figure_atomic_png(tmp_path):
    ax = plot.plot_plan(_scenario())
    out = tmp_path / "a" / "b" / "plan.png"
    got = plot.save_figure(ax, out, dpi=50)
    assert got == out
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in out.parent.iterdir()) == ["plan.png"]  # no temp left
    # a Figure works too, and overwrites in place
    plot.save_figure(ax.figure, out, dpi=40, close=True)
    assert sorted(p.name for p in out.parent.iterdir()) == ["plan.png"]
    assert not plt.fignum_exists(ax.figure.number)


def test_save_figure_failure_leaves_nothing(tmp_path):
    ax = plot.plot_plan(_scenario())
    out = tmp_path / "fig.notaformat"
    with pytest.raises(ValueError):
        plot.save_figure(ax, out)
    assert list(tmp_path.iterdir()) == []
    # an existing file is not clobbered by a failed write
    good = tmp_path / "keep.png"
    plot.save_figure(ax, good, dpi=30)
    before = good.read_bytes()

    class Boom(Exception):
        pass

    def bad_savefig(*a, **k):
        raise Boom

    fig = ax.figure
    fig.savefig = bad_savefig
    with pytest.raises(Boom):
        plot.save_figure(fig, good)
    assert good.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.png"]


# --------------------------------------------------------------------------- the real stack
def test_plot_evaluation_with_real_evaluator(tmp_path):
    pytest.importorskip("placement.scenario_io")
    objective = pytest.importorskip("placement.objective")
    from placement.scenario import load

    sc = load("tiny-corridor")
    ev = objective.Evaluator(sc)
    g = sc.grid
    iy, ix = np.argwhere(sc.free)[0]
    layout = (sc.make_camera(*g.centre(iy, ix), 45.0),)
    e = ev.evaluate(layout)
    ax = plot.plot_evaluation(sc, e, ev)
    assert f"J = {e.objective:.3f}" in ax.get_title()
    drawn = sum(
        _length(s)
        for gid in ("path-exposed", "path-unexposed")
        for c in _gid_artists(ax, gid)
        for s in c.get_segments()
    )
    assert drawn == pytest.approx(sum(_length(p) for p in e.paths()))
    (im,) = _gid_artists(ax, "scopes")
    alpha = np.asarray(im.get_array())[..., 3]
    np.testing.assert_array_equal(alpha > 0, ev.coverage_mask(layout))
    out = plot.save_figure(ax, tmp_path / "eval.png", dpi=60, close=True)
    assert out.stat().st_size > 0


def test_plot_refined_overlays_one_dashed_line_per_path():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from placement.plot import plot_refined

    fig, ax = plt.subplots()
    paths = [
        np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 1.5]]),
        np.array([[0.0, 1.0], [2.0, 0.0]]),
        np.zeros((1, 2)),
    ]  # a one-point path draws nothing
    plot_refined(paths, ax)
    lines = [ln for ln in ax.get_lines() if ln.get_label() == "refined path"]
    assert len(lines) == 2
    assert np.array_equal(lines[0].get_xydata(), paths[0])
    assert ax.get_legend() is not None
    plt.close(fig)
