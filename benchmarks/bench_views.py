"""Exact solvers under k views (docs/model.md §3) on the shipped ``doorway-views`` scenario.

For each candidate set (the scenario's own, 480 wall candidates, and coarser ones) it
times brute force over every pair, ``pathbb``, ``greedy`` (its pair round) and, on the
coarser sets, both ``milp`` methods, and prints each time as a ratio to brute force's,
with the value reached. ``pathbb (whole credits)`` is the node bound that credits each
candidate with the whole weight of every unwatched path cell it sees, as with one view,
instead of ``1/m`` of a cell that still needs ``m`` views: the ablation of that change.

Quick (default, about a minute on a quiet machine): the full set without ``milp``, and
one coarse set with it. ``--full``: three coarse sets.
"""

from __future__ import annotations

import argparse
import itertools
import time

import numpy as np

from placement.objective import Evaluator
from placement.scenario import load
from placement.solvers import registry
from placement.solvers.base import Problem
from placement.solvers.exact import common
from placement.solvers.space import generate_candidates


def brute(ev, cands):
    best = -np.inf
    for a, b in itertools.combinations(range(len(cands)), 2):
        best = max(best, ev.evaluate((cands[a], cands[b])).objective)
    return best


def timed(fn):
    t = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t


def whole_credits(self, chosen):
    return np.ones(self.net.n)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--full", action="store_true")
    args = ap.parse_args(argv)
    sc = load("doorway-views")
    sets = [(None, None, False), (4, 4, True)]
    if args.full:
        sets += [(3, 4, True), (2, 4, True)]
    print("| set | candidates | solver | J | time / brute force |")
    print("| --- | --- | --- | --- | --- |")
    for stride, headings, with_milp in sets:
        s = sc if stride is None else sc.with_placement(stride=stride, headings=headings)
        name = "scenario" if stride is None else f"stride {stride}, {headings} headings"
        ev = Evaluator(s)
        cands = tuple(generate_candidates(s))
        best, t_bf = timed(lambda ev=ev, cands=cands: brute(ev, cands))
        print(f"| {name} | {len(cands)} | brute force | {best:.6f} | 1 |")
        runs = [("pathbb", {}), ("greedy", {})]
        if with_milp:
            runs += [("milp", {"method": "monolithic"}), ("milp", {"method": "benders"})]
        for solver, opts in runs:
            def go(solver=solver, opts=opts, ev=ev, cands=cands):
                return registry.create(solver, **opts).solve(
                    Problem(ev, count=2, candidates=cands), budget=None
                )

            res, t = timed(go)
            label = solver + (f" {opts['method']}" if opts else "")
            print(f"| {name} | {len(cands)} | {label} | {res.objective:.6f} | {t / t_bf:.3f} |")
        saved = common.Tracker.need
        common.Tracker.need = whole_credits
        try:
            res, t = timed(lambda ev=ev, cands=cands: registry.create("pathbb").solve(
                Problem(ev, count=2, candidates=cands), budget=None))  # fmt: skip
        finally:
            common.Tracker.need = saved
        print(f"| {name} | {len(cands)} | pathbb (whole credits) | {res.objective:.6f} | "
              f"{t / t_bf:.3f} |")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
