"""Benchmark: whole annealing runs with the polish's compiled kernels against their NumPy versions.

Usage::

    python benchmarks/bench_polish.py [--scenarios tiny-corridor paper-20 gallery]
        [--budget 2000] [--seeds 0 1] [--repeats 3]

The annealing polish ranks relocation sites (``RelocationSites.prefilter``) and the poses
at a site (``PathPool.bounds``) before it evaluates anything; both run as compiled kernels
(``placement.solvers.move_kernels``) with NumPy's own sums. The baseline is the same run
with both replaced by their NumPy references (``prefilter_numpy``, ``bounds_numpy``), in
the same process, alternating, the least of ``repeats`` wall times kept. Each pair of runs
must give the same objective and layout (the ``same`` column): the kernels change no bit.

Measured (two shared cores, load about 1; sa with mixed moves and lundy_mees as in
``studies/compare.toml``, 2000 evaluations): see docs/solvers.md, "The annealing polish's
kernels".
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from placement.objective import Evaluator
from placement.scenario import load
from placement.solvers import Problem, registry
from placement.solvers.moves import PathPool, RelocationSites

__all__ = ["main", "run_once"]

_COMPILED = (PathPool.bounds, RelocationSites.prefilter)


def _use(numpy_versions: bool) -> None:
    if numpy_versions:
        PathPool.bounds = PathPool.bounds_numpy
        RelocationSites.prefilter = RelocationSites.prefilter_numpy
    else:
        PathPool.bounds, RelocationSites.prefilter = _COMPILED


def run_once(scenario, *, numpy_versions: bool, budget: int, seed: int):
    """``(seconds, objective, layout poses)`` of one sa run."""
    _use(numpy_versions)
    try:
        problem = Problem(Evaluator(scenario), count=scenario.placement.count)
        solver = registry.create("sa", move="mixed", schedule="lundy_mees")
        t0 = time.perf_counter()
        result = solver.solve(problem, budget=budget, rng=np.random.default_rng(seed))
        dt = time.perf_counter() - t0
    finally:
        _use(False)
    return dt, result.objective, [c.pose for c in result.layout]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", nargs="+", default=["tiny-corridor", "paper-20", "gallery"])
    ap.add_argument("--budget", type=int, default=2000)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--repeats", type=int, default=3, help="least over alternating repeats")
    args = ap.parse_args(argv)
    print(f"{'scenario':14s} {'seed':>4s} {'numpy s':>8s} {'compiled s':>10s} {'ratio':>6s} same")
    for name in args.scenarios:
        scenario = load(name)
        run_once(scenario, numpy_versions=False, budget=50, seed=0)  # compile / load kernels
        for seed in args.seeds:
            base, new = [], []
            for _ in range(args.repeats):
                base.append(run_once(scenario, numpy_versions=True, budget=args.budget, seed=seed))
                new.append(run_once(scenario, numpy_versions=False, budget=args.budget, seed=seed))
            same = all(b[1:] == n[1:] for b, n in zip(base, new, strict=True))
            tb, tn = min(b[0] for b in base), min(n[0] for n in new)
            print(f"{name:14s} {seed:4d} {tb:8.2f} {tn:10.2f} {tb / tn:6.2f} {'yes' if same else 'NO'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
