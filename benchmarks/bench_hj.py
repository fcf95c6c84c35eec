"""Benchmark of the exposure HJ solvers: compiled dijkstra8 vs a scipy csgraph baseline, and fmm."""

from __future__ import annotations

import argparse
import time

import numpy as np

__all__ = ["main"]


def _plan(n: int, rng: np.random.Generator):
    # a plan with some structure: random rectangular obstacles and a random scope mask,
    # so neither solver gets an unrealistically regular front
    free = np.ones((n, n), bool)
    for _ in range(max(1, n // 20)):
        y, x = rng.integers(0, n, 2)
        free[y : y + n // 15 + 1, x : x + 2] = False
    v = np.zeros((n, n))
    for _ in range(max(1, n // 25)):
        y, x = rng.integers(0, n, 2)
        v[y : y + n // 8 + 1, x : x + n // 8 + 1] = 1.0
    target = (n // 2, n // 2)
    free[target] = True
    return free, v, target


def _scipy_solve(free, v, eta, h, target, backend="dijkstra8"):
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra

    from placement.hj.stencils import arcs

    ny, nx = free.shape
    tail, head, length = arcs(free, backend, h)
    vf = v.ravel()
    w = length * (1.0 + eta * (vf[tail] + vf[head]) / 2.0)
    g = csr_matrix((w, (tail, head)), shape=(ny * nx, ny * nx))
    return dijkstra(g, directed=True, indices=target[0] * nx + target[1]).reshape(ny, nx)


def _median_time(fn, repeats: int, *args) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(*args)
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def main(argv=None) -> int:
    """Print a table of ms per solve, ns per node and speed-up ratios."""
    from placement.grid import Grid
    from placement.hj.fmm import solve_fmm
    from placement.hj.graph import dijkstra_grid

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--sizes", type=int, nargs="+", default=[100, 300, 1000])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)

    rng = np.random.default_rng(0)
    eta, h = 2.0, 0.1
    # compile (or load the cached kernel) outside the timings
    f, v, t = _plan(20, rng)
    dijkstra_grid(f, v, eta, h, t, "dijkstra8")

    print(
        f"{'grid':>10} {'dijkstra8 ms':>13} {'ns/node':>8} {'scipy ms':>9} {'ns/node':>8} "
        f"{'ratio':>6} {'fmm ms':>8} {'ns/node':>8} {'max|d-ref|/ref':>15}"
    )
    for n in args.sizes:
        free, v, target = _plan(n, rng)
        reps = args.repeats if n < 1000 else max(1, args.repeats // 2)
        ours = _median_time(dijkstra_grid, reps, free, v, eta, h, target, "dijkstra8")
        base = _median_time(_scipy_solve, reps, free, v, eta, h, target)
        grid = Grid.from_extent(0.0, n * h, 0.0, n * h, h)
        fmm = _median_time(solve_fmm, reps, free, v, eta, grid, target)
        d, _ = dijkstra_grid(free, v, eta, h, target, "dijkstra8")
        ref = _scipy_solve(free, v, eta, h, target)
        fin = np.isfinite(ref) & (ref > 0)
        err = float(np.max(np.abs(d[fin] - ref[fin]) / ref[fin]))
        nodes = n * n
        print(
            f"{n:>4}x{n:<5} {ours * 1e3:>13.2f} {ours / nodes * 1e9:>8.1f} {base * 1e3:>9.2f} "
            f"{base / nodes * 1e9:>8.1f} {base / ours:>6.1f} {fmm * 1e3:>8.2f} "
            f"{fmm / nodes * 1e9:>8.1f} {err:>15.1e}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
