"""Benchmark: how often ``sa`` reaches the best known value at 2,000 evaluations, old vs new.

Usage::

    python benchmarks/bench_sa_hits.py            # quick: 10 seeds
    python benchmarks/bench_sa_hits.py --seeds 15 --workers 2
    python benchmarks/bench_sa_hits.py --seeds 15 --study-seeds   # the study's generators

For each built-in scenario of ``studies/compare.toml`` (tiny-corridor, paper-20, gallery,
office; each at its own eta and camera count, continuous space, as the study runs it) and
each configuration (``old``: the defaults before the change, reconstructed by their options;
``new``: today's defaults; both with the study's ``move = "mixed"`` and ``schedule =
"lundy_mees"``, as its "SA" row runs; ``--config NAME=JSON`` adds one, e.g.
``--config 'far={"polish_relocate": 0.25}'``), ``K`` seeds are run at the same budget and
the script prints (``--verbose``: also every run's ``J`` by seed):

* ``hit J*`` - share of seeds with ``J >= 0.99 J*`` (within 1 % of the best known value);
* ``hit 99`` - share with regret at most 1 %, regret ``(J* - J) / (J* - J0)`` (the study's
  "hit 99", stricter);
* the median regret (%), and evaluations per second (the whole ``solve`` call).

``J*`` is the best known value (from ``reports/compare``), raised when a run here beats it
(that is printed). ``--study-seeds`` gives seed ``k`` the generator the compare study's
"SA" row gets for seed ``k`` (derived from the run's key, ``RunSpec.seed_sequence``), for
every configuration, so the study's hit rates can be reproduced without running it. Both
configurations run in the same invocation, interleaved over at most
``--workers`` processes, so load on the shared cores hits both alike.
"""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

__all__ = ["BEST_KNOWN", "CONFIGS", "STUDY", "main", "run_one", "study_rng"]

BEST_KNOWN = {"tiny-corridor": 3.4012, "paper-20": 2.5413, "gallery": 2.5943, "office": 3.3916}

# What studies/compare.toml's "SA" row sets; every configuration here runs with it.
STUDY = {"move": "mixed", "schedule": "lundy_mees"}

# The defaults of ``sa`` before the change, spelled out so that the comparison survives the
# new defaults (``new`` passes only the study's options).
OLD_DEFAULTS = {
    **STUDY,
    "p_resample": 0.2,
    "p_perturb": 0.4,
    "p_rotate": 0.3,
    "p_path": 0.7,
    "p_aim": 0.3,
    "p_cover": 0.4,
    "p_snap": 0.5,
    "p_exact": 1.5,
    "polish": 0.2,
    "polish_exact": 0.5,
    "chain_polish": 0.4,
    "restarts": 4,
    "restart_from": "random",
    "recombine": False,
    "accept0": 0.8,
    "sigma_heading": 30.0,
    "n_calibration": 30,
}

CONFIGS = {"old": OLD_DEFAULTS, "new": dict(STUDY)}


def study_rng(name: str, seed: int, budget: int) -> np.random.Generator:
    """The generator of the compare study's "SA" row for ``(name, seed)`` (as
    ``RunSpec.rng``: a ``SeedSequence`` from the words of the run's key)."""
    from placement.studies.spec import run_key

    key = run_key(
        scenario=name, sweep={}, solver="sa", params=STUDY, seed=seed, budget=budget, backend=None
    )
    words = [int(key[i : i + 8], 16) for i in range(0, len(key), 8)]
    return np.random.default_rng(np.random.SeedSequence(words))


def run_one(task):
    """One run: ``(scenario, config, seed, budget) -> (scenario, config, seed, J, J0, ev/s)``."""
    name, config, seed, budget, options, study = task
    from placement.scenario import load
    from placement.solvers import Problem, registry

    sc = load(name)
    problem = Problem.from_scenario(sc, count=sc.placement.count, space="continuous")
    j0 = problem.evaluator.J0
    problem.evaluator.J1  # noqa: B018 - bounds outside the timed solve, as the runner does
    solver = registry.create("sa", **options)
    t = time.perf_counter()
    rng = study_rng(name, seed, budget) if study else np.random.default_rng(seed)
    r = solver.solve(problem, budget=budget, rng=rng)
    dt = time.perf_counter() - t
    return name, config, seed, float(r.objective), float(j0), r.n_evaluations / dt


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--budget", type=int, default=2000)
    ap.add_argument("--workers", type=int, default=2, help="processes (at most 2)")
    ap.add_argument("--scenarios", nargs="+", default=list(BEST_KNOWN))
    ap.add_argument(
        "--config",
        action="append",
        default=[],
        metavar="NAME=JSON",
        help="an extra configuration: the study's options updated by a JSON object",
    )
    ap.add_argument(
        "--study-seeds",
        action="store_true",
        help="seed k gets the compare study's generator for its seed k (the SA row's key)",
    )
    ap.add_argument("--verbose", action="store_true", help="print every run's J by seed")
    ap.add_argument("--configs", nargs="+", default=None, help="which configurations to run")
    a = ap.parse_args(argv)
    configs = dict(CONFIGS)
    for spec in a.config:
        label, _, text = spec.partition("=")
        configs[label] = {**STUDY, **json.loads(text)}
    a.configs = a.configs or list(configs)
    tasks = [
        (name, cfg, seed, a.budget, configs[cfg], a.study_seeds)
        for name in a.scenarios
        for seed in range(a.seeds)
        for cfg in a.configs
    ]
    # the long scenarios first, so the two workers finish together
    order = {"office": 0, "gallery": 1, "tiny-corridor": 2, "paper-20": 3}
    tasks.sort(key=lambda t: order.get(t[0], -1))
    t = time.perf_counter()
    with ProcessPoolExecutor(max_workers=max(1, min(2, a.workers))) as pool:
        rows = list(pool.map(run_one, tasks))
    wall = time.perf_counter() - t
    seeds = "the study's generators" if a.study_seeds else "default_rng(seed)"
    print(f"sa, budget {a.budget}, {a.seeds} seeds ({seeds}), continuous space; wall {wall:.0f} s")
    print(
        f"{'scenario':<14}{'config':<9}{'J*':>8}{'hit J*':>8}{'hit 99':>8}"
        f"{'regret med %':>14}{'J med':>8}{'J best':>8}{'ev/s':>8}"
    )
    for name in a.scenarios:
        mine = [r for r in rows if r[0] == name]
        star = max([BEST_KNOWN.get(name, -np.inf)] + [r[3] for r in mine])
        if star > BEST_KNOWN.get(name, -np.inf) + 1e-9:
            print(f"  {name}: new best value {star:.6f} (was {BEST_KNOWN.get(name)})")
        speeds = {}
        for cfg in a.configs:
            rs = [r for r in mine if r[1] == cfg]
            J = np.array([r[3] for r in rs])
            j0 = rs[0][4]
            regret = (star - J) / (star - j0)
            hit_rel = np.mean(J >= 0.99 * star - 1e-12)
            hit_99 = np.mean(regret <= 0.01 + 1e-12)
            speeds[cfg] = float(np.median([r[5] for r in rs]))
            print(
                f"{name:<14}{cfg:<9}{star:>8.4f}{100 * hit_rel:>7.0f}%{100 * hit_99:>7.0f}%"
                f"{100 * np.median(regret):>14.2f}{np.median(J):>8.4f}{J.max():>8.4f}"
                f"{speeds[cfg]:>8.0f}"
            )
            if a.verbose:
                by_seed = " ".join(f"{r[3]:.4f}" for r in sorted(rs, key=lambda r: r[2]))
                print(f"{'':<14}{cfg:<9}J by seed: {by_seed}")
        if "old" in speeds and "new" in speeds:
            print(f"{'':<14}speed new/old {speeds['new'] / speeds['old']:.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
