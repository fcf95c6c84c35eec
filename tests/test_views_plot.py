"""plot_views and dori_classes (docs/model.md §3): the data drawn, against closed forms."""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from placement import plot  # noqa: E402
from placement.camera import Camera  # noqa: E402
from placement.grid import Grid  # noqa: E402
from placement.objective import Evaluator  # noqa: E402
from placement.scenario import Model, Pair, Scenario, load  # noqa: E402


def _open(n=60, h=0.5):
    grid = Grid.from_extent(0.0, n * h, 0.0, n * h, h)
    z = np.zeros(grid.shape, bool)
    return Scenario(
        name="open", description="", grid=grid, blocked=z, opaque=z.copy(),
        model=Model(target_height=1.7), pairs=(Pair((0.25, 0.25), (n * h - 0.25, 0.25)),),
    )  # fmt: skip


def test_dori_classes_follow_the_four_closed_form_radii():
    sc = _open()
    cam = Camera(0.0, 15.0, 0.0, 60.0, pixels=1920)
    cls = plot.dori_classes(sc, [cam])
    X, Y = sc.grid.centres()
    d = np.hypot(X - cam.x, Y - cam.y)
    seen = np.abs(np.degrees(np.arctan2(Y - cam.y, X - cam.x))) <= 30.0
    seen[sc.grid.cell_of(cam.x, cam.y)] = True  # the camera's own cell is always in scope
    radii = [1920 / (2 * q * math.tan(math.radians(30))) for q in (25, 62.5, 125, 250)]
    want = sum(((d <= r) & seen).astype(int) for r in radii)
    assert np.array_equal(cls, want)
    assert set(np.unique(cls)) == {0, 1, 2, 3, 4}
    # a height moves every class boundary inward: horizontal sqrt(r^2 - D^2)
    high = Camera(0.0, 15.0, 0.0, 60.0, pixels=1920, height=6.7, tilt=0.0, vertical_aperture=170)
    got = plot.dori_classes(sc, [high])
    near = 5.0 / math.tan(math.radians(85.0))
    ring = (d >= near * (1 - 1e-9)) & seen
    want_h = sum(((d <= math.sqrt(r * r - 25.0)) & ring).astype(int) for r in radii)
    assert np.array_equal(got, want_h)


def test_plot_views_returns_the_axes_and_draws_counts_and_watched():
    sc = load("doorway-views")
    a = sc.make_camera(7.5, 4.5, 45.0)
    b = sc.make_camera(8.5, 6.5, 270.0)
    ev = Evaluator(sc)
    fig, ax = plt.subplots()
    assert plot.plot_views(sc, [a, b], ax=ax, evaluator=ev) is ax
    im = [i for i in ax.get_images() if i.get_gid() == "views-views"][0]
    counts = np.asarray(im.get_array())
    assert np.array_equal(counts, ev.scope(a).astype(int) + ev.scope(b))
    watched = [p for p in ax.patches if p.get_gid() == "watched"]
    assert len(watched) == 1
    # one square per watched cell (five vertices each)
    assert len(watched[0].get_path().vertices) == 5 * int(ev.coverage_mask((a, b)).sum())
    plt.close(fig)
    ax2 = plot.plot_views(sc, [a], by="dori")
    assert [i for i in ax2.get_images() if i.get_gid() == "views-dori"]
    plt.close(ax2.figure)
    with pytest.raises(ValueError, match="by"):
        plot.plot_views(sc, [a], by="colour")
