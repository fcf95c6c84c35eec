"""Benchmark of one ``Evaluator.evaluate`` after one camera moved, against a scipy baseline.

Usage::

    python benchmarks/bench_evaluate.py [--sizes 100 300 1000] [--moves 9] [--backends dijkstra8 fmm]
    python benchmarks/bench_evaluate.py --sa [--scenarios paper-20 office concourse] [--budget 300]

    python benchmarks/bench_evaluate.py --views [--views-size 300] [--views-cameras 6]

``--views``: the cost of the view requirement of docs/model.md §3. The same sequence of
one-camera moves (random plan as below, ``--views-cameras`` cameras with range a quarter of
the plan width) is evaluated, alternating, by a default evaluator (``min_views = 1``) and by
one with ``min_views = 2, min_angle = 30``; the table gives each one's median CPU time per
evaluation and their ratio (issue target: at most 1.5 at 300 x 300).

``--sa``: the cost of one SA-step evaluation on built-in scenarios. One SA run (default
options, seed 0) is recorded, and the layouts it evaluated are replayed, in order, through
six evaluators in the same process, alternating their order between repeats: *today*
(``goal_directed=False`` and the Counter layout update of before, kept in this file: the
early-exit Dijkstra of every target on every call, the evaluator as it was before
goal-directed solves), *A** (``search="astar", incremental=False``: every target searched by
A* on every call), *A* kept* (``search="astar"``: A* with its reuse rules, the default
before the prefix solver), *one-way* (``search="astar"`` with
``GoalSolver(search="oneway")``: no two-way searches), *general path* (the default
evaluator with its lean per-call path switched off) and *new* (the default evaluator: on
plans of at most ``PREFIX_MAX_CELLS`` cells the prefix solver in one compiled call per
annealing step, above that A* kept). The
scope kernel is the same in all of them (its faster call is not counted as a gain). Only
``Evaluator.evaluate`` is timed (the replay makes the same calls an annealing run makes,
without the proposal work); all must give the same objectives, bit for bit. The table gives
each column's median time per evaluation and the median over repeats of the ratios
``today / column`` (each repeat's columns are measured back to back, so the ratios survive a
changing load), and the share of target searches kept whole. A ``site`` scenario is
included when the built-ins have one. A second table splits *new*'s time per evaluation:
the scope look-ups of the moved cameras (cache hits), the solver alone on the replay's
coverages (its Python call included; it scans the whole plan for changed cells, where the
evaluator's step names the moved scopes' boxes, so on large plans the rest comes out a little
low), and the rest (layout diff, coverage bookkeeping, the ``Evaluation`` record).

*today* is today's code for the parts it shares with the evaluator of before (the early-exit
search, the scope cache, the record), and later work made those faster. So a third table
(``--frozen REV``, default :data:`FROZEN_REV`, the tree before goal-directed solves;
``--no-frozen`` skips it) replays the same layouts through the code of that commit itself:
``git archive`` unpacks it in a temporary directory, and ``_replay.py`` times the replay in
child processes, alternately with ``PYTHONPATH`` on that tree and on this one
(``--frozen-rounds`` each, ``--repeats`` replays in each, the same code timing both, each in
a process of its own as an annealing run is). It gives *frozen* and *new* per evaluation
(medians) and the median over rounds of ``frozen / new``; the objectives must equal the
default evaluator's, bit for bit. A built-in scenario is passed as its file, so scenarios
built in later (``site``) are read by the old loader too.

Measured (2 shared cores, ``--budget 300``; ratios are today / new from one run each).
Before this file's last round of changes (load 3-5, ``--repeats 3``, four runs): paper-20
(20 x 20) 4.5-5.5, office (100 x 60) 2.1-2.4, concourse (200 x 120) 3.2-3.55, site
(800 x 500) 5.9-8.8. After it (the prefix solver's packed output, unsigned indexes in
every bucket search, A* in buckets without in-queue flags, the branch-free coverage swap,
``PREFIX_MAX_CELLS`` at 2,500; load 1-2, ``--repeats 5``): paper-20 7.9-8.1 in most runs
(one run 10.1, its *today* column 40 % above the others), office 3.2-3.35, concourse
3.6-3.9, site 9.8-10.4, tiny-corridor 10.6. The 10x target on paper-20 and the 5x on
concourse are not reached. Then the prefix step's boundary (the caller's output array,
one pass for the swap and the scan, vectorised resets, scopes compared by identity, the
record from a template; load about 1, three runs): paper-20 9.0-9.4, tiny-corridor
13.4-13.9, office 3.2, concourse 3.9, site 10.0. paper-20's 18.5-21 us: about 10 us of
search (some 250 newly settled cells besides some 55 kept from the previous search), the
canonical walk 1.4 us, the call of ten arrays and its wrapper 1.4 us, the Python around it
5.3 us (docs/solvers.md, "The prefix solver's step, its boundary"); concourse's searches
settle 0.12-0.17 of the plan per target at about 41 ns a pop, because the heuristic knows
only the fixed cameras (docs/solvers.md, "Concourse's searches").

Plan per size ``n``: an ``n x n`` grid (h = 0.1 m) with random rectangular obstacles
covering about 10 % of the cells (all opaque), one pair from the lower-left to the
upper-right corner cell, eta = 2, and 3 cameras with aperture 90 and range a quarter of
the plan width. Each *move* re-poses one camera (new random free cell and heading, so its
scope is a cache miss), and times:

* ``ours``: ``Evaluator.evaluate(layout)``: scope of the moved camera, coverage update by
  difference, one solve, the objective. Default evaluator (graph solves stop once the
  start cell is settled) and ``full_fields=True`` (whole plan solved, no early exit);
  ``fmm`` always solves the whole plan.
* ``baseline``: everything from scratch, as a plain scipy implementation would: every
  camera's scope by :func:`placement.visibility.scope` (no cache), ``v`` as their union,
  the docs/model.md §4 graph rebuilt (``stencils.arcs``, edge costs, ``scipy.sparse.csr_matrix``)
  and ``scipy.sparse.csgraph.dijkstra`` from the target (dijkstra8).

``solve-only`` times the solver alone (``placement.hj.solve_exposure``, whole plan) on
each move's coverage. Times (process CPU time by default, ``--clock wall`` for
wall-clock) are medians over the moves (the same moves for every column); ``ns/node``
is the evaluation time divided by the number of grid cells (one solve per evaluation).
Each graph value is checked against the baseline's: it must agree to round-off.
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np

__all__ = ["baseline_evaluate", "main", "main_views", "make_scenario", "run_sa"]

H = 0.1
ETA = 2.0


def make_scenario(n: int, rng: np.random.Generator):
    """A validated ``n x n`` exposure scenario with ~10 % rectangular obstacles."""
    from placement.grid import Grid
    from placement.scenario import Model, Pair, Scenario, validate

    grid = Grid.from_extent(0.0, n * H, 0.0, n * H, H)
    blocked = np.zeros((n, n), bool)
    while blocked.mean() < 0.10:
        y, x = rng.integers(0, n, 2)
        hy, hx = rng.integers(1, max(2, n // 25) + 1, 2)
        blocked[y : y + hy, x : x + hx] = True
    # keep the corners (start and target) and their surroundings open
    k = max(2, n // 50)
    blocked[:k, :k] = False
    blocked[-k:, -k:] = False
    pair = Pair(start=(0.5 * H, 0.5 * H), target=(n * H - 0.5 * H, n * H - 0.5 * H))
    sc = Scenario(
        name=f"bench{n}",
        description="bench_evaluate random plan",
        grid=grid,
        blocked=blocked,
        opaque=blocked.copy(),
        model=Model(kind="exposure", eta=ETA, backend="dijkstra8"),
        pairs=(pair,),
    )
    return validate(sc)


def _random_camera(sc, rng):
    from placement.camera import Camera

    fy, fx = np.nonzero(~sc.blocked)
    i = int(rng.integers(len(fy)))
    x, y = sc.grid.centre(int(fy[i]), int(fx[i]))
    return Camera(x, y, float(rng.uniform(0.0, 360.0)), 90.0, 0.25 * sc.grid.nx * sc.grid.h)


def baseline_evaluate(sc, layout, backend="dijkstra8"):
    """J of ``layout`` from scratch: scopes, union, scipy graph build and csgraph dijkstra."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra

    from placement.hj.stencils import arcs
    from placement.visibility import scope

    grid = sc.grid
    free = ~sc.blocked
    v = np.zeros(grid.shape, bool)
    for cam in layout:
        v |= scope(cam, grid, sc.opaque, free)
    ny, nx = grid.shape
    tail, head, length = arcs(free, backend, grid.h)
    vf = v.ravel().astype(np.float64)
    w = length * (1.0 + sc.model.eta * (vf[tail] + vf[head]) / 2.0)
    g = csr_matrix((w, (tail, head)), shape=(ny * nx, ny * nx))
    p = sc.pairs[0]
    s, t = grid.cell_of(*p.start), grid.cell_of(*p.target)
    u = dijkstra(g, directed=True, indices=t[0] * nx + t[1])
    value = float(u[s[0] * nx + s[1]])
    cs, ct = grid.centre(*s), grid.centre(*t)
    return value / math.hypot(ct[0] - cs[0], ct[1] - cs[1]), value


_CLOCK = time.process_time


def _timed(fn, *args, **kw):
    t0 = _CLOCK()
    out = fn(*args, **kw)
    return _CLOCK() - t0, out


def run_size(n: int, moves: int, backends, seed: int = 0):
    """Rows ``(backend, ours_ms, ours_full_ms, base_ms, max_rel_err)`` for one size."""
    from placement.hj import solve_exposure
    from placement.objective import Evaluator

    rng = np.random.default_rng(seed + n)
    sc = make_scenario(n, rng)
    warm = tuple(_random_camera(sc, rng) for _ in range(3))
    layout = [_random_camera(sc, rng) for _ in range(3)]
    # the same sequence of moves for every column
    prev = tuple(layout)
    seq = []
    for _ in range(moves):
        i = int(rng.integers(3))
        layout = list(layout)
        layout[i] = _random_camera(sc, rng)
        seq.append(tuple(layout))

    evs = {}
    for b in backends:
        evs[(b, False)] = Evaluator(sc, backend=b)
        if b != "fmm":
            evs[(b, True)] = Evaluator(sc, backend=b, full_fields=True)
    for ev in evs.values():
        ev.J0, ev.J1  # noqa: B018 - bounds and compilation outside the timings
        ev.evaluate(warm)  # warm the kernels on this shape (warm shares no camera with prev)
    times = {k: [] for k in evs}
    solve_t = {b: [] for b in backends}
    base_t = []
    err = {b: 0.0 for b in backends}
    target = evs[(backends[0], False)].target_cells[0]
    keys = list(evs)
    for m, lay in enumerate(seq):
        # interleave so a load change on the shared cores hits every column alike, and
        # alternate the order
        tb, (_, ref) = _timed(baseline_evaluate, sc, lay)
        base_t.append(tb)
        for key in keys if m % 2 == 0 else keys[::-1]:
            ev = evs[key]
            # untimed: the previous layout again (its scopes are cached), so every timed
            # call starts from warm caches, not after the baseline's large allocations,
            # and still finds exactly one camera moved
            ev.evaluate(prev)
            t, e = _timed(ev.evaluate, lay)
            times[key].append(t)
            b = key[0]
            if b != "fmm":
                err[b] = max(err[b], abs(float(e.values[0]) - ref) / ref)
            if not key[1]:
                # the solver alone, whole plan, on this layout's coverage
                ts, _ = _timed(solve_exposure, ev.free, e.coverage, ETA, sc.grid, target, b)
                solve_t[b].append(ts)
        prev = lay
    rows = []
    for b in backends:
        ours = float(np.median(times[(b, False)]))
        full = ours if b == "fmm" else float(np.median(times[(b, True)]))
        rows.append(
            (
                b,
                ours,
                full,
                float(np.median(solve_t[b])),
                float(np.median(base_t)),
                err[b] if b != "fmm" else None,
            )
        )
    return rows


def _today_evaluator(sc):
    """The evaluator as it was: early-exit Dijkstra per target, Counter layout updates."""
    from collections import Counter

    from placement.camera import Camera
    from placement.coverage import Coverage
    from placement.objective import Evaluator

    class Today(Evaluator):
        # the layout update of before goal-directed solves, kept here as the baseline: the
        # placed poses as a Counter, the scopes of its difference removed and added
        def __init__(self, sc):
            super().__init__(sc, goal_directed=False)
            self._placed = Counter()
            cov = Coverage(self.grid.shape)
            for c in self.fixed:
                cov.add(self._scopes.get(c))
            self._cov = cov

        def _set_layout(self, layout):
            new = Counter(c.pose for c in layout)
            if new == self._placed:
                return
            cams = {c.pose: c for c in layout}
            gone = self._placed - new
            added = new - self._placed
            for pose, k in gone.items():
                mask = self._scopes.get(Camera.from_pose(pose))
                for _ in range(k):
                    self._cov.remove(mask)
            for pose, k in added.items():
                mask = self._scopes.get(cams[pose])
                for _ in range(k):
                    self._cov.add(mask)
            self._placed = new

    return Today(sc)


def run_sa(name: str, budget: int, repeats: int, seed: int = 0):
    """``(grid, n_evals, {column: median s per evaluation}, {column: median today / column},
    kept fraction, same)`` for one SA replay."""
    from placement.objective import Evaluator
    from placement.scenario import load
    from placement.solvers import Problem, registry

    sc = load(name)
    log = []

    class Recorder(Evaluator):
        def evaluate(self, layout=(), **kw):
            log.append(tuple(layout))
            return super().evaluate(layout, **kw)

    ev = Recorder(sc)
    registry.create("sa").solve(
        Problem(ev, count=sc.placement.count), budget=budget, rng=np.random.default_rng(seed)
    )

    def general(sc):
        # the default evaluator through the general per-call path (no lean path)
        e = Evaluator(sc)
        e._lean = e._fused = False
        return e

    def oneway(sc):
        # A* with the one-way searches only (before the two-way search)
        from placement.hj.graph import SPLIT_RATIO, GoalSolver

        e = Evaluator(sc, search="astar")
        e.goal_solver  # noqa: B018 - builds the default solver and the pairs' slots
        e._goal = GoalSolver(*e._goal_args, split=SPLIT_RATIO, search="oneway")
        return e

    makers = {
        "today": _today_evaluator,
        "goal": lambda sc: Evaluator(sc, search="astar", incremental=False),
        "astar": lambda sc: Evaluator(sc, search="astar"),
        "oneway": oneway,
        "general": general,
        "new": Evaluator,
    }
    evs = {k: f(sc) for k, f in makers.items()}
    for e in evs.values():
        e.J0, e.J1  # noqa: B018 - bounds and compilation outside the timings
        for lay in log[:3]:
            e.evaluate(lay)
    times = {k: [] for k in evs}
    objectives = {}
    for r in range(repeats):
        for k in list(evs) if r % 2 == 0 else list(evs)[::-1]:
            e = evs[k]
            e.evaluate(())  # the same starting state for every repeat
            out = []
            t0 = _CLOCK()
            for lay in log:
                out.append(e.evaluate(lay).objective)
            times[k].append((_CLOCK() - t0) / len(log))
            objectives[k] = out
    same = all(objectives[k] == objectives["today"] for k in objectives)
    _REPLAYED[name] = (log, objectives["new"])
    ny, nx = sc.grid.shape
    g = evs["new"].goal_solver
    kept = g.reuses / max(1, g.reuses + g.searches)
    # per repeat, the ratio of two columns measured back to back; the median of those
    ratio = {k: float(np.median([a / b for a, b in zip(times["today"], times[k], strict=True)]))
             for k in times}  # fmt: skip
    med = {k: float(np.median(v)) for k, v in times.items()}
    return f"{nx}x{ny}", len(log), med, ratio, kept, same, _phases(sc, log, repeats)


# the layouts of each scenario's recorded run and the default evaluator's objectives on them,
# for the frozen tree's replay (run_sa fills it)
_REPLAYED: dict = {}

# The evaluator before goal-directed solves: the parent of the commit that brought them
# ("Evaluator: A* toward the starts with a wall-aware heuristic, ..."). Its early-exit
# Dijkstra, layout update and record are the code an annealing step ran then; the *today*
# column runs today's versions of the parts it shares (the early-exit search, the scope
# cache, the record), which later work made faster.
FROZEN_REV = "cb06b90"


def _export_tree(rev: str, into: str) -> str | None:
    """``git archive`` of ``rev`` unpacked under ``into``; ``None`` (and a note) on failure."""
    import subprocess
    import tarfile
    from io import BytesIO
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    try:
        tar = subprocess.run(["git", "-C", str(root), "archive", "--format=tar", rev],
                             check=True, capture_output=True).stdout  # fmt: skip
    except (OSError, subprocess.CalledProcessError) as exc:
        print(f"(no frozen column: git archive {rev} failed: {exc})")
        return None
    with tarfile.open(fileobj=BytesIO(tar)) as tf:
        tf.extractall(into, filter="data")
    pkg = Path(into) / "placement"
    # the installed layout maps solvers/ and studies/ into the package
    for sub in ("solvers", "studies"):
        if (Path(into) / sub).is_dir() and not (pkg / sub).exists():
            (pkg / sub).symlink_to(Path("..") / sub)
    return into


def _log_json(name: str, log) -> dict | None:
    """The recorded layouts as ``_replay.py`` reads them, or ``None`` if a camera has more
    than the five pose fields an older tree knows."""
    layouts, same, last = [], [], ()
    for lay in log:
        poses, keep = [], []
        for i, c in enumerate(lay):
            if len(c.pose) != 5:
                return None
            rng = None if math.isinf(c.range) else float(c.range)
            poses.append([float(c.x), float(c.y), float(c.heading), float(c.aperture), rng])
            keep.append(len(lay) == len(last) and c is last[i])
        layouts.append(poses)
        same.append(keep)
        last = lay
    from placement.scenarios import builtin_names, builtin_path

    # the file, not the name: a scenario built in since the frozen tree is not one of its own
    source = str(builtin_path(name)) if name in builtin_names() else name
    return {"scenario": source, "layouts": layouts, "same": same}


def replay_child(log_path, tree: str, repeats: int, cwd) -> dict:
    """``_replay.py``'s result for the log at ``log_path``, run with ``PYTHONPATH=tree``.

    Raises ``ChildProcessError`` (the child's last line of stderr) when the child fails,
    ``RuntimeError`` when it imported ``placement`` from somewhere other than ``tree``.
    """
    import json
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parent / "_replay.py"
    env = dict(os.environ, PYTHONPATH=str(tree))
    got = subprocess.run([sys.executable, str(script), str(log_path), str(repeats)],
                         capture_output=True, text=True, env=env, cwd=cwd)  # fmt: skip
    if got.returncode:
        raise ChildProcessError((got.stderr.strip().splitlines() or ["no message"])[-1])
    res = json.loads(got.stdout.strip().splitlines()[-1])
    if not Path(res["package"]).resolve().is_relative_to(Path(tree).resolve()):
        raise RuntimeError(f"the replay on {tree} imported {res['package']}")
    return res


def run_frozen(name: str, tree: str, repeats: int, rounds: int):
    """``(frozen s, child new s, median frozen / new, same)`` for one scenario: the recorded
    replay timed by ``_replay.py`` in child processes, alternately on the frozen ``tree`` and on
    this one (``rounds`` each, ``repeats`` replays in each), or ``None`` (with a note) if a
    pose has fields the frozen tree lacks or a child fails."""
    import json
    import tempfile
    from pathlib import Path

    log, objectives = _REPLAYED[name]
    data = _log_json(name, log)
    if data is None:
        return None
    trees = {"frozen": tree, "new": str(Path(__file__).resolve().parents[1])}
    times = {k: [] for k in trees}
    ratios, same = [], True
    with tempfile.TemporaryDirectory(prefix="bench-replay-") as tmp:
        path = Path(tmp) / "log.json"
        path.write_text(json.dumps(data), encoding="utf-8")
        for r in range(rounds):
            med = {}
            for k in list(trees) if r % 2 == 0 else list(trees)[::-1]:
                try:
                    res = replay_child(path, trees[k], repeats, tmp)
                except ChildProcessError as exc:
                    print(f"(the {k} replay of {name} failed: {exc})")
                    return None
                same = same and res["objectives"] == objectives
                times[k] += res["times"]
                med[k] = float(np.median(res["times"]))
            ratios.append(med["frozen"] / med["new"])
    return (float(np.median(times["frozen"])), float(np.median(times["new"])),
            float(np.median(ratios)), same)  # fmt: skip


def _phases(sc, log, repeats):
    """``(scope s, solver s, new s)`` per evaluation of the default evaluator's replay."""
    from placement.objective import Evaluator

    ev = Evaluator(sc)
    ev.J0  # noqa: B018
    # the coverages the replay solves, and the moved cameras it looks up
    covs, moved, last = [], [], ()
    for lay in log:
        ev._set_layout(lay)
        covs.append(ev._cov.union)
        n = len(lay) if len(lay) != len(last) else 0
        moved.append([c for i, c in enumerate(lay) if n or c is not last[i]])
        last = lay
    solver = type(ev.goal_solver)
    plan, groups, eta, base = ev._goal_args
    fresh = solver(plan, groups, eta) if solver.__name__ == "PrefixSolver" else None
    if fresh is None:
        from placement.hj.graph import SPLIT_RATIO

        fresh = solver(plan, groups, eta, base, split=SPLIT_RATIO)
    get = ev.scope_cache.get
    t_scope, t_solve, t_new = [], [], []
    for _ in range(repeats):
        t0 = _CLOCK()
        for cams in moved:
            for c in cams:
                get(c)
        t_scope.append((_CLOCK() - t0) / len(log))
        fresh.solve(ev.fixed_mask.copy())
        t0 = _CLOCK()
        for v in covs:
            fresh.solve(v)
        t_solve.append((_CLOCK() - t0) / len(log))
        ev.evaluate(())
        t0 = _CLOCK()
        for lay in log:
            ev.evaluate(lay)
        t_new.append((_CLOCK() - t0) / len(log))
    # the least of the repeats: a split of one time, so the least disturbed replay of each
    return tuple(float(np.min(t)) for t in (t_scope, t_solve, t_new))


def main_sa(a) -> int:
    from placement.scenarios import builtin_names

    names = list(a.scenarios)
    if "site" in builtin_names() and "site" not in names and a.site:
        names.append("site")
    print(
        f"SA-step replay, {a.clock} time, medians of {a.repeats} alternating repeats; "
        f"load average {os.getloadavg()[0]:.2f}"
    )
    print()
    print(
        "| scenario | grid | evaluations | today us | A* us | A* kept us | one-way us "
        "| general path us | new us | today / A* | today / A* kept | today / one-way "
        "| today / general | today / new | A* kept / new | one-way / new | searches kept "
        "| same J |"
    )
    print("| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: "
          "| ---: | ---: | ---: | ---: | ---: | --- |")  # fmt: skip
    phases = []
    for name in names:
        grid, n, t, r, kept, same, ph = run_sa(name, a.budget, a.repeats, a.seed)
        phases.append((name, ph))
        print(
            f"| {name} | {grid} | {n} | {t['today'] * 1e6:.0f} | {t['goal'] * 1e6:.0f} "
            f"| {t['astar'] * 1e6:.0f} | {t['oneway'] * 1e6:.0f} | {t['general'] * 1e6:.0f} "
            f"| {t['new'] * 1e6:.0f} | {r['goal']:.2f} | {r['astar']:.2f} | {r['oneway']:.2f} "
            f"| {r['general']:.2f} | {r['new']:.2f} | {r['new'] / r['astar']:.2f} "
            f"| {r['new'] / r['oneway']:.2f} | {kept:.0%} | {'yes' if same else 'NO'} |",
            flush=True,
        )
    if a.frozen:
        import tempfile

        with tempfile.TemporaryDirectory(prefix="bench-frozen-") as tmp:
            tree = _export_tree(a.frozen, tmp)
            if tree is not None:
                print()
                print(f"Against the tree at {a.frozen} (the evaluator before goal-directed "
                      f"solves), each side in {a.frozen_rounds} alternating child processes "
                      f"of {a.repeats} replays:")  # fmt: skip
                print()
                print("| scenario | frozen us | new us | frozen / new | same J |")
                print("| --- | ---: | ---: | ---: | --- |")
                for name in names:
                    got = run_frozen(name, tree, a.repeats, a.frozen_rounds)
                    if got is None:
                        print(f"| {name} | - | - | - | (not replayed) |")
                        continue
                    tf, tn, ratio, same = got
                    print(f"| {name} | {tf * 1e6:.0f} | {tn * 1e6:.0f} | {ratio:.2f} "
                          f"| {'yes' if same else 'NO'} |", flush=True)  # fmt: skip
    print()
    print("| scenario | new us | scope look-ups us | solver us | rest us |")
    print("| --- | ---: | ---: | ---: | ---: |")
    for name, (sc_t, so_t, new_t) in phases:
        print(
            f"| {name} | {new_t * 1e6:.1f} | {sc_t * 1e6:.1f} | {so_t * 1e6:.1f} "
            f"| {(new_t - sc_t - so_t) * 1e6:.1f} |"
        )
    return 0


def main_views(a) -> int:
    """``--views``: k = 2, min_angle = 30 against k = 1 on the same moves, as a ratio."""
    from dataclasses import replace

    from placement.objective import Evaluator

    n = a.views_size
    rng = np.random.default_rng(a.seed)
    sc1 = make_scenario(n, rng)
    sc2 = replace(sc1, model=replace(sc1.model, min_views=2, min_angle=30.0))
    layout = [_random_camera(sc1, rng) for _ in range(a.views_cameras)]
    seq = []
    for _ in range(a.moves * 3):
        layout[int(rng.integers(len(layout)))] = _random_camera(sc1, rng)
        seq.append(tuple(layout))
    ev1, ev2 = Evaluator(sc1), Evaluator(sc2)
    ev1.evaluate(seq[0]), ev2.evaluate(seq[0])  # J0, J1, heuristics and kernels out of the way
    t1, t2, tw, watched1, watched2 = [], [], [], [], []
    for lay in seq:
        for ev, ts, ws in ((ev1, t1, watched1), (ev2, t2, watched2)):
            dt, e = _timed(ev.evaluate, lay)
            ts.append(dt)
            ws.append(int(e.coverage.sum()))
        # the watched mask alone (the layout is already set: no scope work)
        tw.append(_timed(ev2.coverage_mask, lay)[0])
    m1, m2 = float(np.median(t1)), float(np.median(t2))
    print(f"{a.clock} time, median of {len(seq)} moves; load average {os.getloadavg()[0]:.2f}")
    print()
    print(
        "| grid | cameras | k=1 ms | k=2, 30 deg ms | ratio | watched mask ms "
        "| watched k=1 | watched k=2 |"
    )
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    print(
        f"| {n}x{n} | {a.views_cameras} | {m1 * 1e3:.2f} | {m2 * 1e3:.2f} | {m2 / m1:.2f} "
        f"| {float(np.median(tw)) * 1e3:.2f} "
        f"| {int(np.median(watched1))} | {int(np.median(watched2))} |"
    )
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[100, 300, 1000])
    ap.add_argument("--moves", type=int, default=9, help="moves per size (1000: a third)")
    ap.add_argument("--backends", nargs="+", default=["dijkstra8", "fmm"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--clock",
        choices=["cpu", "wall"],
        default="cpu",
        help="process CPU time (default: robust on shared cores) or wall-clock time",
    )
    ap.add_argument("--sa", action="store_true", help="SA-step replay on built-in scenarios")
    ap.add_argument("--scenarios", nargs="+", default=["paper-20", "office", "concourse"])
    ap.add_argument("--budget", type=int, default=300, help="--sa: SA evaluations recorded")
    ap.add_argument("--repeats", type=int, default=3, help="--sa: alternating replays")
    ap.add_argument(
        "--no-site", dest="site", action="store_false", help="--sa: skip a built-in 'site'"
    )
    ap.add_argument(
        "--frozen", default=FROZEN_REV, metavar="REV",
        help="--sa: also replay through the tree at git revision REV in child processes "
        "(default: the evaluator before goal-directed solves)",
    )  # fmt: skip
    ap.add_argument("--no-frozen", dest="frozen", action="store_const", const=None,
                    help="--sa: skip the frozen tree's replay")  # fmt: skip
    ap.add_argument("--frozen-rounds", type=int, default=2,
                    help="--sa: child processes per side for the frozen replay")  # fmt: skip
    ap.add_argument("--views", action="store_true", help="min_views = 2 against 1, a ratio")
    ap.add_argument("--views-size", type=int, default=300, help="--views: grid side")
    ap.add_argument("--views-cameras", type=int, default=6, help="--views: cameras")
    a = ap.parse_args(argv)
    global _CLOCK
    _CLOCK = time.process_time if a.clock == "cpu" else time.perf_counter
    if a.views:
        return main_views(a)
    if a.sa:
        return main_sa(a)
    print(
        f"{a.clock} time, median of moves; ns/node = time / (n*n); "
        f"load average {os.getloadavg()[0]:.2f}"
    )
    print()
    print(
        "| grid | backend | ours ms | ours full ms | baseline ms | ratio | ratio full "
        "| ours ns/node | full ns/node | solve-only full ns/node | baseline ns/node "
        "| max rel diff |"
    )
    print("| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for n in a.sizes:
        moves = a.moves if n < 1000 else max(3, a.moves // 3)
        for b, ours, full, solve, base, err in run_size(n, moves, a.backends, a.seed):
            nodes = n * n
            e = "-" if err is None else f"{err:.1e}"
            print(
                f"| {n}x{n} | {b} | {ours * 1e3:.2f} | {full * 1e3:.2f} | {base * 1e3:.2f} "
                f"| {base / ours:.1f} | {base / full:.1f} | {ours / nodes * 1e9:.0f} "
                f"| {full / nodes * 1e9:.0f} | {solve / nodes * 1e9:.0f} "
                f"| {base / nodes * 1e9:.0f} | {e} |",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
