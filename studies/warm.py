"""Warm a worker process before its first run: imports and compiled (numba) kernels loaded.

``warm()`` imports the evaluation stack and calls each compiled kernel once on a tiny problem,
so numba loads it from its on-disk cache now rather than inside a timed run. The local
executor runs it once in its fork server (``placement.studies.executors``): every worker forked from
there starts with all of it already in memory, instead of paying for it one worker at a time.
Nothing here changes a result; it only moves work earlier.
"""

from __future__ import annotations

import time

__all__ = ["warm"]

_done: float | None = None


def warm() -> float:
    """Import and load everything a run needs; returns the seconds it took (0 if done before)."""
    global _done
    if _done is not None:
        return 0.0
    t0 = time.perf_counter()
    import numpy as np
    import pandas  # noqa: F401 - studies.runner needs it

    from placement.camera import Camera
    from placement.grid import Grid
    from placement.hj import solve_exposure, solve_headwind
    from placement.objective import Evaluator
    from placement.scenario import load
    from placement.solvers import registry  # noqa: F401 - registers the solvers

    # what studies.runner (the code a worker executes) loads at import; not runner itself,
    # which reaches the executors that call this: warm would close a loop runner ->
    # executors -> warm -> runner (tests/test_cycles.py), for a module that imports in ms
    from placement.studies import points, spec, store  # noqa: F401

    sc = load("tiny-corridor")
    ev = Evaluator(sc)
    ev.evaluate([Camera(2.5, 2.5, 0.0)], count=False)  # scope and dijkstra8 kernels
    g = Grid.from_extent(0.0, 6.0, 0.0, 6.0, 1.0)
    free = np.ones(g.shape, dtype=bool)
    free[2, 3] = False
    v = np.zeros(g.shape, dtype=bool)
    for backend in ("dijkstra4", "dijkstra16"):
        solve_exposure(free, v, 1.0, g, (0, 0), backend)
    drift = np.zeros(g.shape + (2,))
    drift[..., 0] = 0.5
    for backend in ("oum", "randers"):
        solve_headwind(free, drift, 1.0, g, (0, 0), backend)
    # every solver module (the registry imports them on first look-up; their imports,
    # scipy.sparse among them, were 0.16 s of each worker's first run), then a short
    # annealing run for the kernels of its moves and polish
    registry.names()
    from placement.solvers.problem import Problem

    problem = Problem.from_scenario(sc, count=sc.placement.count, space="continuous")
    registry.create("sa").solve(problem, budget=60, rng=np.random.default_rng(0))
    _done = time.perf_counter() - t0
    return _done
