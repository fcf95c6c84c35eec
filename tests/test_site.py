"""The site-sized built-in: its shape, its generator, and that it evaluates."""

from __future__ import annotations

import numpy as np
import pytest

from placement.scenario import load
from placement.scenarios import builtin_names, builtin_path
from placement.scenarios.make_site import render


@pytest.fixture(scope="module")
def site():
    return load("site")


def test_the_committed_file_is_what_the_script_writes():
    assert builtin_path("site").read_text(encoding="utf-8") == render()


def test_site_has_the_advertised_size_and_contents(site):
    assert "site" in builtin_names()
    assert (site.grid.nx, site.grid.ny, site.grid.cell) == (800, 500, 0.25)
    assert len(site.pairs) == 8
    assert len(site.cameras) + site.placement.count == 12
    assert all(c.fixed for c in site.cameras)
    assert site.model.kind == "exposure" and site.model.backend == "dijkstra8"
    # glass: cells that block walking but not sight; walls: both
    glass = site.blocked & ~site.opaque
    assert glass.sum() > 1000
    assert (site.opaque & site.blocked).sum() > 1000
    assert not np.any(site.opaque & ~site.blocked)


def test_site_doors_connect_every_pair_and_walls_force_detours(site):
    from placement.objective import Evaluator

    ev = Evaluator(site)
    e = ev.evaluate((), count=False)
    # every pair reachable through the doors (finite values), and longer than the straight
    # line (normalised > 1); the north gate to the server room must go round building B
    # and in through a door of building A
    assert np.all(np.isfinite(e.values))
    assert np.all(e.normalised >= 1.0)
    assert e.normalised[3] > 1.8
    # J1 (every free cell seen) is the camera-free value scaled by 1 + eta: same paths
    import dataclasses

    bare = Evaluator(dataclasses.replace(site, cameras=()))
    assert ev.J1 == pytest.approx((1.0 + site.model.eta) * bare.J0, rel=1e-12)
    assert bare.J0 < ev.J0 < ev.J1


def test_closing_a_door_lengthens_the_way_in(site):
    from placement.objective import Evaluator

    ev = Evaluator(site)
    base = ev.evaluate((), count=False).values
    # block the server room's corridor door (x 74-75.5 in the wall y 92-92.5)
    g = site.grid
    cells = [g.cell_of(x, 92.25) for x in np.arange(74.125, 75.5, 0.25)]
    blocked = site.blocked.copy()
    for c in cells:
        blocked[c] = True
    import dataclasses

    closed = dataclasses.replace(site, blocked=blocked)
    # the room keeps its door to the glass bridge: still reachable, never shorter, and the
    # way in from the west gate (through the corridor) gets longer
    e = Evaluator(closed).evaluate((), count=False)
    assert np.all(e.values >= base - 1e-9)
    assert e.values[0] > base[0] + 1.0
