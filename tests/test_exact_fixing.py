"""Reduced-cost fixing in ``milp`` (Benders) and the swap search of the exact solvers, against brute force."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from placement.objective import Evaluator
from placement.solvers.base import Problem, Recorder, Status
from placement.solvers.candidates import prepare
from placement.solvers.exact.common import Clock, Tracker, greedy, local_search
from placement.solvers.exact.milp import MILP, _add_layout_cuts, _Master
from placement.solvers.exact.network import Network

from .test_milp import CASES, random_scenario, some_candidates


def _setup(case):
    n, seed, backend, pairs, fixed, count, k = case
    sc = random_scenario(n, seed, backend, pairs, fixed)
    cands = some_candidates(sc, k, seed)
    ev = Evaluator(sc)
    cset = prepare(ev, cands)
    net = Network(ev, cset.matrix)
    tr = Tracker(Recorder(Problem(ev, count=count, candidates=cands), None), cset.cameras, net)
    return ev, cset, net, tr, count


def _all_values(ev, cameras, count):
    return {
        S: ev.evaluate(tuple(cameras[k] for k in S)).objective
        for S in itertools.combinations(range(len(cameras)), count)
    }


@pytest.mark.parametrize("case", CASES[:6])
def test_reduced_cost_bounds_hold_for_every_layout(case):
    # rc_ub[k] must bound J of every layout that contains k (brute force over all of them),
    # for the LP masters of the first rounds, whose cuts are still few (the weakest LPs)
    ev, cset, net, tr, count = _setup(case)
    values = _all_values(ev, cset.cameras, count)
    master = _Master(net, count)
    _add_layout_cuts(master, tr, (), "cut")
    checked = 0
    for rnd in range(4):
        res = master.solve(Clock(math.inf, 60.0), lp=True)
        assert res.status == "optimal"
        ub = master.rc_ub
        assert ub is not None
        for k in range(net.K):
            best_k = max(v for S, v in values.items() if k in S)
            assert best_k <= ub[k] + 1e-9 * max(1.0, abs(ub[k]))
            checked += 1
        # the bound of the LP itself is the largest of the per-candidate bounds or above
        assert ub.max() <= -res.objective + 1e-7
        z = [int(k) for k in np.argsort(-res.x[: net.K], kind="stable")[:count]]
        if not _add_layout_cuts(master, tr, z, "cut") and rnd:
            break
    assert checked >= net.K


@pytest.mark.parametrize("case", CASES)
def test_fixing_keeps_benders_exact(case):
    n, seed, backend, pairs, fixed, count, k = case
    sc = random_scenario(n, seed, backend, pairs, fixed)
    cands = some_candidates(sc, k, seed)
    ev = Evaluator(sc)
    best = max(_all_values(ev, cands, count).values())
    r = MILP(method="benders").solve(Problem(ev, count=count, candidates=cands), budget=None)
    assert r.status is Status.OPTIMAL
    assert r.objective == pytest.approx(best, rel=1e-9, abs=0)
    assert r.bound == pytest.approx(best, rel=1e-6)


def test_fixing_does_fix_candidates_on_some_case():
    # the tests above would pass trivially if nothing were ever fixed out
    fixed = 0
    for n, seed, backend, pairs, nfix, count, k in CASES:
        sc = random_scenario(n, seed, backend, pairs, nfix)
        cands = some_candidates(sc, k, seed)
        r = MILP(method="benders").solve(
            Problem(Evaluator(sc), count=count, candidates=cands), budget=None
        )
        fixed += r.extra.get("fixed_out", 0)
    assert fixed > 0


@pytest.mark.parametrize("case", CASES)
def test_local_search_ends_at_a_swap_local_optimum(case):
    ev, cset, net, tr, count = _setup(case)
    g = greedy(tr, count)
    Jg = tr.evaluate(g)[0]
    S = local_search(tr, g)
    J = tr.evaluate(S)[0]
    assert len(S) == len(g) and J >= Jg
    # every single swap, evaluated directly: none is better
    for drop in S:
        for k in range(net.K):
            if k in S:
                continue
            T = tuple(c for c in S if c != drop) + (k,)
            v = ev.evaluate(tuple(cset.cameras[c] for c in T)).objective
            assert v <= J + 1e-12 * max(1.0, abs(J))
