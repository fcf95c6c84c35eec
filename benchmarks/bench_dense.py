"""Exact solvers on dense heading-exact candidate sets: preparation, proofs, time limits.

For office, gallery and concourse at N cameras it prints, per scenario and N:

* raw and kept candidates, and the preparation time (generation, matrix, fast pruning);
* the fast pruning against the old all-pairs pruning on the same matrix, as a ratio (on the
  first ``--ref-columns`` candidates when the set is larger, so the old pass stays bounded);
* for ``pathbb`` and ``milp``: status, value, bound and gap at the limit (or time to proof);
* the certified (or best) value against the best continuous SA value known today.

Then the time-limit overshoot of ``milp`` and ``pathbb`` at ``--time-limit 10`` on the
built-in concourse (its own stride-4, 8-heading candidates): wall seconds minus the limit.

``--quick`` (about ten minutes): N = 3, 45 s per exact run; office and gallery
heading-exact at strides 2 and 3 without wall points. Full mode (hours): N = 3..5, 600 s per run; office and
gallery heading-exact at stride 1 with wall points every cell side (ceiling raised to 8e7
scope entries). Concourse always uses its built-in lattice (stride 4, 8 headings): a
heading-exact set of that open hall is refused by the default ceiling at any useful stride.
``--wall``: N = 3, 600 s per run, dense along the walls and coarse inside (office stride 8
with wall points every 0.25 m, gallery stride 4 with wall points every 0.5 m: both hold SA's
best layout to within snapping). ``--sa-start`` hands SA's best layout to the exact solvers
as a snapped incumbent (``snap_incumbent``); ``--solvers milp`` runs one solver only.
Run from the repository root: ``python benchmarks/bench_dense.py --quick``.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from placement.camera import Camera  # noqa: E402
from placement.objective import Evaluator  # noqa: E402
from placement.scenario import load  # noqa: E402
from placement.solvers import registry  # noqa: E402
from placement.solvers.base import Problem  # noqa: E402
from placement.solvers.candidates import (  # noqa: E402
    candidate_scopes,
    coverage_matrix,
    free_cells,
    prune,
    prune_fast,
)
from placement.solvers.headings import heading_exact_candidates  # noqa: E402
from placement.solvers.space import generate_candidates  # noqa: E402

# best continuous SA values in reports/compare today (None: not in that study)
SA_BEST = {"office": 3.3916, "gallery": 2.5850, "paper-20": 2.5413, "tiny-corridor": 3.4012}
# the layouts of those values (reports/compare/runs.jsonl, the best `sa` run): with
# ``--sa-start`` the exact solvers start from them, snapped onto the candidates
SA_LAYOUT = {
    "office": ((3.75, 17.0, 314.999999999), (41.479376622712884, 0.0, 52.4051444800433),
               (23.75, 13.0, 45.73452103325482)),
    "gallery": ((13.5, 25.5, 300.73452103325485), (40.0, 10.389125335887291, 188.98821936427066),
                (0.1710208787934839, 30.0, 300.31755255904955)),
}

# scenario -> (stride, wall spacing in cells or None, headings), per mode. Concourse is an
# open hall with 25 m range: about 1,500 maximal scopes per point and 1e6 scope entries, so
# a heading-exact set is refused at any useful stride (2e6 candidates, 3e9 entries at
# stride 4); its exact rows use the built-in lattice (stride 4, 8 headings) instead.
DENSITY = {
    "quick": {
        "office": (2, None, "exact"),
        "gallery": (3, None, "exact"),
        "concourse": (4, None, 8),
    },
    "full": {
        "office": (1, 1.0, "exact"),
        "gallery": (1, 1.0, "exact"),
        "concourse": (4, None, 8),
    },
    # dense along the walls, coarse inside (mount = "walls": SA's best cameras are all on
    # walls): wall points every half cell on office, every cell on gallery
    "wall": {
        "office": (8, 0.5, "exact"),
        "gallery": (4, 1.0, "exact"),
        "concourse": (4, None, 8),
    },
}
# full mode's office and gallery sets exceed the default ceiling (about 5e7 entries)
MAX_ENTRIES = 80_000_000


def dense_scenario(name: str, mode: str):
    sc = load(name)
    stride, spacing, headings = DENSITY[mode][name]
    ws = None if spacing is None else spacing * sc.grid.h
    return sc.with_placement(stride=stride, headings=headings, wall_spacing=ws)


def prep_row(sc, ref_columns: int) -> dict:
    ev = Evaluator(sc)
    t = time.perf_counter()
    if sc.placement.headings == "exact":
        hc = heading_exact_candidates(sc, max_entries=MAX_ENTRIES)
        cams, cells, n_points = hc.cameras, hc.cells, hc.n_points
    else:
        cams = generate_candidates(sc)
        cells, _ = candidate_scopes(ev, cams)
        n_points = len({(c.x, c.y) for c in cams})
    t_gen = time.perf_counter() - t
    t = time.perf_counter()
    M = coverage_matrix(ev, cams, cells)
    t_mat = time.perf_counter() - t
    _, index = free_cells(ev.free)
    fixed = np.asarray(ev.fixed_mask).ravel()[index >= 0]
    prune_fast(M[:, :1], fixed)  # compile outside the timing (numba caches to disk)
    t = time.perf_counter()
    p = prune_fast(M, fixed)
    t_fast = time.perf_counter() - t
    # old all-pairs pruning on (a prefix of) the same matrix, against the fast one there
    sub = M[:, : min(ref_columns, M.shape[1])]
    t = time.perf_counter()
    pa = prune(sub, fixed)
    t_old = time.perf_counter() - t
    t = time.perf_counter()
    pb = prune_fast(sub, fixed)
    t_new = time.perf_counter() - t
    assert np.array_equal(pa.keep, pb.keep), "fast pruning disagrees with the all-pairs pruning"
    return {
        "raw": M.shape[1],
        "kept": len(p.keep),
        "points": n_points,
        "gen_s": t_gen,
        "matrix_s": t_mat,
        "prune_s": t_fast,
        "ref_cols": sub.shape[1],
        "old_over_fast": t_old / max(t_new, 1e-9),
    }


def sa_layout(sc):
    """SA's best layout of the scenario as cameras of its default type (``SA_LAYOUT``)."""
    spec = sc.camera_defaults
    return tuple(
        Camera(x, y, heading, spec.aperture, spec.range) for x, y, heading in SA_LAYOUT[sc.name]
    )


def exact_row(sc, solver: str, count: int, limit: float, sa_start: bool = False) -> dict:
    pb = Problem.from_scenario(sc, count=count)
    kw = {}
    if sa_start and sc.name in SA_LAYOUT and count == len(SA_LAYOUT[sc.name]):
        kw = {"incumbent": sa_layout(sc), "snap_incumbent": True}
    r = registry.create(solver, time_limit=limit, max_scope_entries=MAX_ENTRIES, **kw).solve(
        pb, budget=None
    )
    return {
        "status": r.status.value,
        "J": r.objective,
        "bound": r.bound,
        "gap": r.gap,
        "wall": r.wall_time_s,
        "evals": r.n_evaluations,
        "prep": r.extra.get("prep_s", {}).get("total", math.nan),
    }


def overshoot(limit: float) -> list[str]:
    rows = []
    sc = load("concourse")
    for solver in ("milp", "pathbb"):
        pb = Problem.from_scenario(sc)
        r = registry.create(solver, time_limit=limit).solve(pb, budget=None)
        over = r.wall_time_s - limit
        rows.append(
            f"| concourse | {solver} | {limit:g} | {r.wall_time_s:.2f} | {over:+.2f} | "
            f"{100 * over / limit:+.1f} % | {r.status.value} | {r.objective:.4f} | "
            f"{r.bound:.4f} |"
        )
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="N = 3, 45 s per run, coarser sets")
    ap.add_argument(
        "--wall", action="store_true", help="N = 3, 600 s per run, dense wall points only"
    )
    ap.add_argument("--solvers", default="pathbb,milp", help="comma list of exact solvers")
    ap.add_argument(
        "--sa-start", action="store_true", help="start from SA's best layout, snapped"
    )
    ap.add_argument("--scenarios", default="office,gallery,concourse")
    ap.add_argument("--counts", default=None, help="comma list (default 3 quick, 3,4,5 full)")
    ap.add_argument("--time-limit", type=float, default=None, help="s per exact run")
    ap.add_argument("--ref-columns", type=int, default=None, help="columns for the old pruning")
    ap.add_argument("--no-overshoot", action="store_true")
    ap.add_argument("--overshoot-only", action="store_true")
    args = ap.parse_args(argv)
    if args.overshoot_only:
        print("| scenario | solver | limit s | wall s | overshoot s | overshoot | status | J "
              "| bound |")
        print("| --- | --- | ---: | ---: | ---: | ---: | --- | ---: | ---: |")
        for _ in range(2):
            for row in overshoot(10.0):
                print(row, flush=True)
        return 0
    mode = "quick" if args.quick else "wall" if args.wall else "full"
    counts = [int(c) for c in (args.counts or ("3,4,5" if mode == "full" else "3")).split(",")]
    limit = args.time_limit or (45.0 if args.quick else 600.0)
    ref_cols = args.ref_columns or (8000 if args.quick else 20000)
    print(f"# bench_dense ({mode}): N = {counts}, {limit:g} s per exact run\n")
    print("| scenario | stride | headings | wall pts | points | raw | kept | gen s | matrix s "
          "| prune s | old/fast prune (cols) |")
    print("| --- | ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    scen = [s.strip() for s in args.scenarios.split(",") if s.strip()]
    dense = {}
    for name in scen:
        sc = dense_scenario(name, mode)
        dense[name] = sc
        p = prep_row(sc, ref_cols)
        stride, spacing, headings = DENSITY[mode][name]
        print(
            f"| {name} | {stride} | {headings} "
            f"| {'every ' + format(spacing, 'g') + ' cell' if spacing else '-'}"
            f" | {p['points']} | {p['raw']} | {p['kept']} | {p['gen_s']:.2f} | "
            f"{p['matrix_s']:.2f} | {p['prune_s']:.2f} | {p['old_over_fast']:.1f}x "
            f"({p['ref_cols']}) |",
            flush=True,
        )
    print("\n| scenario | N | solver | status | J | bound | gap % | wall s | prep s | evals "
          "| SA best today | J - SA |")
    print("| --- | ---: | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for name in scen:
        for n in counts:
            for solver in [s.strip() for s in args.solvers.split(",") if s.strip()]:
                r = exact_row(dense[name], solver, n, limit, args.sa_start)
                sa = SA_BEST.get(name) if n == load(name).placement.count else None
                print(
                    f"| {name} | {n} | {solver} | {r['status']} | {r['J']:.4f} | "
                    f"{r['bound']:.4f} | {100 * r['gap']:.2f} | {r['wall']:.1f} | "
                    f"{r['prep']:.1f} | {r['evals']} | "
                    f"{'-' if sa is None else format(sa, '.4f')} | "
                    f"{'-' if sa is None else format(r['J'] - sa, '+.4f')} |",
                    flush=True,
                )
    if not args.no_overshoot:
        print("\n| scenario | solver | limit s | wall s | overshoot s | overshoot | status | J "
              "| bound |")
        print("| --- | --- | ---: | ---: | ---: | ---: | --- | ---: | ---: |")
        for row in overshoot(10.0):
            print(row, flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
