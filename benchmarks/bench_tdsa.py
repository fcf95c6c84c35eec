"""Evaluations to reach 99 % of the best known ``J - price * count``: tdsa versus SA per count.

The question a user asks is "how many cameras, and where?". One transdimensional run
answers it directly; the alternative is one fixed-count SA run per count, splitting the
same total budget. This prints, per seed, the evaluations each approach needs before its
best score ``J - price * k`` reaches 99 % of the possible improvement over the empty
layout (``S >= J0 + 0.99 (S* - J0)``, with ``S*`` the best score seen by any run here),
and the final best score. Budgets are in objective evaluations, never seconds.

    python benchmarks/bench_tdsa.py [--scenario office] [--price 0.05] [--budget 4000]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from placement.scenario import load
from placement.solvers import registry
from placement.solvers.base import Problem


def _first_reach(scores: np.ndarray, target: float) -> float:
    hit = np.nonzero(scores >= target - 1e-12)[0]
    return float(hit[0] + 1) if hit.size else math.inf


def run_tdsa(scenario, price, kmax, budget, seed):
    pb = Problem.from_scenario(scenario, count=kmax)
    r = registry.create("tdsa", price=price, min_cameras=0, max_cameras=kmax).solve(
        pb, budget=budget, rng=np.random.default_rng(seed)
    )
    best = np.maximum.accumulate(r.history["proposal"].to_numpy())  # tdsa logs scores
    return best, r.score, len(r.layout)


def run_sa_per_count(scenario, price, kmax, budget, seed):
    """Counts 1..kmax one after another, ``budget / kmax`` evaluations each."""
    per = budget // kmax
    trace, best_score, best_k = [], -math.inf, 0
    for k in range(1, kmax + 1):
        pb = Problem.from_scenario(scenario, count=k)
        r = registry.create("sa").solve(pb, budget=per, rng=np.random.default_rng([seed, k]))
        scores = r.history["proposal"].to_numpy() - price * k
        trace.append(scores)
        if r.objective - price * k > best_score:
            best_score, best_k = r.objective - price * k, k
    best = np.maximum.accumulate(np.concatenate(trace))
    return best, best_score, best_k


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="office")
    ap.add_argument("--price", type=float, default=0.05)
    ap.add_argument("--max-cameras", type=int, default=4)
    ap.add_argument("--budget", type=int, default=4000)
    ap.add_argument("--seeds", type=int, default=3)
    args = ap.parse_args(argv)
    sc = load(args.scenario)
    J0 = Problem.from_scenario(sc, count=1).evaluator.J0
    runs = []
    for seed in range(args.seeds):
        for name, fn in (("tdsa", run_tdsa), ("sa per count", run_sa_per_count)):
            t = time.perf_counter()
            best, score, k = fn(sc, args.price, args.max_cameras, args.budget, seed)
            runs.append((name, seed, best, score, k, time.perf_counter() - t))
    s_star = max(max(r[3], float(r[2].max())) for r in runs)
    targets = {f: J0 + f * (s_star - J0) for f in (0.95, 0.99)}
    print(
        f"# {args.scenario}: price {args.price}/camera, counts 0..{args.max_cameras}, "
        f"total budget {args.budget} evaluations per approach"
    )
    print(
        f"# J0 = {J0:.4f}, best known score S* = {s_star:.4f}, targets "
        + ", ".join(f"{int(f * 100)} %: {t:.4f}" for f, t in targets.items())
        + "\n"
    )
    print("| approach | seed | best score | cameras | evaluations to 95 % | to 99 % | wall s |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: |")

    def txt(e):
        return "not reached" if math.isinf(e) else f"{int(e)}"

    for name, seed, best, score, k, wall in runs:
        e95, e99 = (_first_reach(best, t) for t in targets.values())
        print(f"| {name} | {seed} | {score:.4f} | {k} | {txt(e95)} | {txt(e99)} | {wall:.1f} |")
    for name in ("tdsa", "sa per count"):
        mine = [r for r in runs if r[0] == name]
        for f, t in targets.items():
            es = [_first_reach(r[2], t) for r in mine]
            ok = [e for e in es if math.isfinite(e)]
            med = f"{np.median(ok):.0f}" if ok else "-"
            print(
                f"{name}: {int(f * 100)} % reached in {len(ok)}/{len(es)} seeds, "
                f"median evaluations {med}"
            )
        print(f"{name}: mean best score {np.mean([r[3] for r in mine]):.4f}")


if __name__ == "__main__":
    main()
