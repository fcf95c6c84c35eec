"""Exact placement benchmark: monolithic MILP vs row generation vs path branch and bound.

Quick default (a few minutes): 20x20 and 40x40, one pair, N = 1..3, 20 s per run.
``--full``: 20x20, 40x40, 60x60 plans, N = 1..4, 1 and 4 pairs, 60 s per run (hours).
Prints one Markdown row per run: time to optimality or the gap at the limit.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

from placement.grid import Grid
from placement.objective import Evaluator
from placement.scenario import CameraSpec, Model, Pair, PlacementRules, Scenario
from placement.solvers.base import Problem
from placement.solvers.exact.milp import MILP
from placement.solvers.exact.pathbb import PathBB
from placement.solvers.space import generate_candidates

# (size, stride, headings): about 400-600 candidates each
PLANS = {20: (2, 6), 40: (4, 6), 60: (6, 6)}


def plan(n: int, pairs: int, seed: int = 0) -> Scenario:
    """An ``n x n`` plan (1 m cells) with random rectangular blocks; corner-to-corner pairs."""
    rng = np.random.default_rng(seed)
    from scipy import ndimage

    corners = [(0, 0), (n - 1, n - 1), (0, n - 1), (n - 1, 0)]
    while True:
        blocked = np.zeros((n, n), dtype=bool)
        for _ in range(max(3, n // 4)):
            w, h = rng.integers(2, max(3, n // 5), size=2)
            x, y = rng.integers(1, n - w - 1), rng.integers(1, n - h - 1)
            blocked[y : y + h, x : x + w] = True
        lab, _ = ndimage.label(~blocked)
        if len({lab[c] for c in corners}) == 1 and lab[corners[0]] > 0:
            break
    pts = [
        ((0.5, 0.5), (n - 0.5, n - 0.5)),
        ((n - 0.5, 0.5), (0.5, n - 0.5)),
        ((0.5, n - 0.5), (n - 0.5, 0.5)),
        ((n - 0.5, n - 0.5), (0.5, 0.5 + n // 2)),
    ][:pairs]
    stride, headings = PLANS[n]
    return Scenario(
        name=f"bench{n}",
        description="",
        grid=Grid.from_extent(0, n, 0, n, 1.0),
        blocked=blocked,
        opaque=blocked.copy(),
        model=Model(kind="exposure", eta=2.0, backend="dijkstra8"),
        pairs=tuple(Pair(s, t) for s, t in pts),
        camera_defaults=CameraSpec(aperture=90.0, range=n / 3),
        placement=PlacementRules(count=1, stride=stride, headings=headings),
    )


def run(solver, ev, cands, count):
    t = time.perf_counter()
    r = solver.solve(Problem(ev, count=count, candidates=cands), budget=None)
    return r, time.perf_counter() - t


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--full", action="store_true", help="every size, N = 1..4, 1 and 4 pairs")
    ap.add_argument("--time-limit", type=float, default=None)
    ap.add_argument("--methods", default="monolithic,benders,pathbb")
    args = ap.parse_args(argv)
    if args.full:
        sizes, counts, pairs, limit = (20, 40, 60), (1, 2, 3, 4), (1, 4), 60.0
    else:
        sizes, counts, pairs, limit = (20, 40), (1, 2, 3), (1,), 20.0
    limit = args.time_limit or limit
    methods = args.methods.split(",")
    print("| plan | pairs | K (kept) | N | method | status | objective | bound | gap | s | evals |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for n in sizes:
        for P in pairs:
            sc = plan(n, P)
            cands = generate_candidates(sc)
            for N in counts:
                for m in methods:
                    ev = Evaluator(sc)
                    if m == "pathbb":
                        solver = PathBB(time_limit=limit)
                    else:
                        solver = MILP(method=m, time_limit=limit)
                    r, wall = run(solver, ev, cands, N)
                    gap = r.gap if math.isfinite(r.gap) else float("nan")
                    print(
                        f"| {n}x{n} | {P} | {len(cands)} ({r.extra.get('n_kept', '?')}) | {N} "
                        f"| {m} | {r.status.name} | {r.objective:.6f} | {r.bound:.6f} "
                        f"| {100 * gap:.2f}% | {wall:.1f} | {r.n_evaluations} |",
                        flush=True,
                    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
