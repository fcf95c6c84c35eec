"""A starting layout snapped onto the candidate set (``snap_incumbent``), against brute force."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from placement.errors import PlacementInputError
from placement.objective import Evaluator
from placement.solvers.base import Problem, Recorder, Status
from placement.solvers.candidates import prepare
from placement.solvers.exact.common import Tracker, incumbent_indices, snap_camera
from placement.solvers.exact.milp import MILP
from placement.solvers.exact.network import Network
from placement.solvers.exact.pathbb import PathBB

from .test_milp import CASES, brute_force, random_scenario, some_candidates


def _setup(case):
    n, seed, backend, pairs, fixed, count, k = case
    sc = random_scenario(n, seed, backend, pairs, fixed)
    cands = some_candidates(sc, k, seed)
    ev = Evaluator(sc)
    cset = prepare(ev, cands)
    net = Network(ev, cset.matrix)
    pb = Problem(ev, count=count, candidates=cands)
    return ev, cands, cset, Tracker(Recorder(pb, None), cset.cameras, net, ev), count


def _moved(cam, rng):
    # off every candidate pose: a continuous solver's camera near a candidate
    return dataclasses.replace(
        cam,
        x=cam.x + float(rng.uniform(-0.3, 0.3)),
        y=cam.y + float(rng.uniform(-0.3, 0.3)),
        heading=(cam.heading + float(rng.uniform(3.0, 9.0))) % 360.0,
    )


def _seen(ev, cam, cells):
    # a second way to the camera's own scope: its coverage mask against the fixed cameras'
    # view counts, one cell at a time
    counts0 = np.asarray(ev.view_counts(()))
    counts1 = np.asarray(ev.view_counts((cam,)))
    return {int(i) for i, c in enumerate(cells) if counts1.flat[c] > counts0.flat[c]}


@pytest.mark.parametrize("case", CASES[:6])
def test_a_candidate_snaps_to_itself(case):
    ev, _, cset, tr, _ = _setup(case)
    for k, cam in enumerate(cset.cameras):
        assert snap_camera(tr, cam) == k


@pytest.mark.parametrize("case", CASES[:6])
def test_snap_is_the_best_jaccard_match(case):
    # brute force: Jaccard of the moved camera's scope with each kept candidate's scope
    ev, _, cset, tr, _ = _setup(case)
    cells = tr.net.cells
    scopes = [_seen(ev, c, cells) for c in cset.cameras]
    rng = np.random.default_rng(case[1])
    for cam in cset.cameras[:8]:
        moved = _moved(cam, rng)
        s = _seen(ev, moved, cells)
        got = snap_camera(tr, moved)
        if not s:
            assert got is None
            continue
        jac = [len(s & t) / len(s | t) for t in scopes]
        assert got is not None
        assert jac[got] == pytest.approx(max(jac), rel=1e-12)


@pytest.mark.parametrize("solver", [MILP, PathBB])
@pytest.mark.parametrize("case", CASES)
def test_snapped_incumbent_keeps_the_solvers_exact(solver, case):
    ev, cands, cset, tr, count = _setup(case)
    best, arg = brute_force(ev, cands, count)
    rng = np.random.default_rng(100 + case[1])
    start = tuple(_moved(cands[k], rng) for k in arg)
    r = solver(incumbent=start, snap_incumbent=True).solve(
        Problem(ev, count=count, candidates=cands), budget=None
    )
    assert r.status is Status.OPTIMAL
    assert r.objective == pytest.approx(best, rel=1e-9, abs=0)


@pytest.mark.parametrize("solver", [MILP, PathBB])
def test_the_snapped_layout_is_evaluated_as_the_incumbent(solver):
    # the layout evaluated as "incumbent" is the brute-force Jaccard snap of each camera
    case = CASES[5]
    ev, cands, cset, tr, count = _setup(case)
    _, arg = brute_force(ev, cands, count)
    rng = np.random.default_rng(7)
    start = tuple(_moved(cands[k], rng) for k in arg)
    cells = tr.net.cells
    scopes = [_seen(ev, c, cells) for c in cset.cameras]
    want = []
    for cam in start:
        s = _seen(ev, cam, cells)
        jac = [len(s & t) / len(s | t) if k not in want else -1.0 for k, t in enumerate(scopes)]
        want.append(int(np.argmax(jac)))
    value = ev.evaluate(tuple(cset.cameras[k] for k in want)).objective
    assert incumbent_indices(tr, cset, start, count, snap=True, solver="t") == tuple(sorted(want))
    r = solver(incumbent=start, snap_incumbent=True, node_limit=1).solve(
        Problem(ev, count=count, candidates=cands), budget=None
    )
    rows = r.history[r.history["move"] == "incumbent"]
    assert len(rows) == 1
    assert float(rows["proposal"].iloc[0]) == value
    assert r.objective >= value


@pytest.mark.parametrize("solver", [MILP, PathBB])
def test_a_camera_off_the_set_is_refused_without_snap(solver):
    ev, cands, _, _, count = _setup(CASES[1])
    start = (_moved(cands[0], np.random.default_rng(0)),)
    with pytest.raises(PlacementInputError, match="not a candidate"):
        solver(incumbent=start).solve(Problem(ev, count=count, candidates=cands), budget=None)
    with pytest.raises(PlacementInputError, match="snap_incumbent"):
        solver(snap_incumbent=1)
