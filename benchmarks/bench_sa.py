"""Benchmark: SA evaluations per second with the pose-keyed scope cache vs recomputing every scope.

Usage::

    python benchmarks/bench_sa.py [--budget 300] [--scenarios office concourse] [--move resample]

Both runs use the same seed, scenario, backend (dijkstra8) and SA options, so they make the
same proposals. The baseline evaluator forgets every scope and the coverage before each
evaluation, so it recomputes every camera's scope and ``v(x)`` from scratch (as a fresh
``Evaluator`` would, minus recomputing ``J0``/``J1``); the normal one recomputes only the moved
camera's scope and updates ``v`` by difference. The HJ solve is the same in both.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from placement.coverage import Coverage
from placement.objective import Evaluator
from placement.scenario import load
from placement.solvers import Problem, registry

__all__ = ["ScratchEvaluator", "main", "run_once"]


class ScratchEvaluator(Evaluator):
    """An evaluator that recomputes every scope and the whole coverage at each call.

    It resets the lead's private caches (``_scopes``, ``_cov`` and the slots' scopes ``_last``, ``_masks``): a benchmark
    baseline only, kept here so the library carries no "slow mode".
    """

    def evaluate(self, layout=()):
        self._scopes.clear()
        cov = Coverage(self.grid.shape)
        for c in self.fixed:
            cov.add(self._scopes.get(c))
        self._cov = cov
        self._last = ()
        self._masks = []
        return super().evaluate(layout)


def run_once(scenario, *, scratch: bool, budget: int, move: str, seed: int, count: int | None):
    """One SA run; returns ``(evaluations per second, objective, scope misses)``."""
    ev = (ScratchEvaluator if scratch else Evaluator)(scenario, backend="dijkstra8")
    ev.J0, ev.J1  # noqa: B018 - bounds outside the timed loop, as in a real run
    problem = Problem(ev, count=scenario.placement.count if count is None else count)
    sa = registry.create("sa", move=move)
    t = time.perf_counter()
    r = sa.solve(problem, budget=budget, rng=np.random.default_rng(seed))
    dt = time.perf_counter() - t
    return r.n_evaluations / dt, r.objective, ev.scope_cache.misses


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--budget", type=int, default=300)
    ap.add_argument("--scenarios", nargs="+", default=["office", "concourse"])
    ap.add_argument("--move", default="resample")
    ap.add_argument("--count", type=int, default=None)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeats", type=int, default=3, help="median over alternating repeats")
    a = ap.parse_args(argv)
    print(f"sa, dijkstra8, budget {a.budget}, move {a.move}, seed {a.seed}")
    print(
        f"{'scenario':<12}{'grid':>10}{'N':>4}{'cached ev/s':>14}{'scratch ev/s':>14}"
        f"{'speed-up':>10}{'misses c/s':>14}"
    )
    for name in a.scenarios:
        sc = load(name)
        n = sc.placement.count if a.count is None else a.count
        fasts, slows = [], []
        for _ in range(a.repeats):  # alternate, so load changes on shared cores hit both
            f, j1, m1 = run_once(
                sc, scratch=False, budget=a.budget, move=a.move, seed=a.seed, count=a.count
            )
            s_, j2, m2 = run_once(
                sc, scratch=True, budget=a.budget, move=a.move, seed=a.seed, count=a.count
            )
            fasts.append(f)
            slows.append(s_)
        fast, slow = float(np.median(fasts)), float(np.median(slows))
        if abs(j1 - j2) > 1e-9 * max(1.0, abs(j1)):
            print(f"  warning: objectives differ ({j1} vs {j2})")
        grid = f"{sc.grid.nx}x{sc.grid.ny}"
        print(
            f"{name:<12}{grid:>10}{n:>4}{fast:>14.1f}{slow:>14.1f}{fast / slow:>9.2f}x"
            f"{f'{m1}/{m2}':>14}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
