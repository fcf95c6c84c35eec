"""Benchmark the OUM headwind solver: time and error against Zermelo's closed form.

Run ``python benchmarks/bench_oum.py [--repeat R] [--angle DEG]``. Open unit square, target at
the centre cell, constant drift ``|W|/V`` in {0.5, 0.9} at ``angle`` degrees, grids 100^2,
200^2, 400^2. Columns: median wall and CPU solve time over ``R`` runs after a warm-up run (CPU
time is the fairer one on shared cores); ``radius`` the near-front radius in cells; ``rel``
the max relative error over cells at least a quarter side from the target (the brief's
measure); ``sup`` the sup-norm error over ``max T``; ``corner`` the relative error at the
four corner cells. Orders are ``log2(e(n)/e(2n))``.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from placement.grid import Grid
from placement.hj.oum import oum_radius, solve_oum, travel_time_constant

SIZES = (100, 200, 400)
RATIOS = (0.5, 0.9)


def run_case(n, ratio, angle, repeat):
    """Solve one case; return (median wall s, median CPU s, rel, sup, corner)."""
    g = Grid.from_extent(0.0, 1.0, 0.0, 1.0, 1.0 / n)
    free = np.ones(g.shape, dtype=bool)
    w = ratio * np.array([math.cos(math.radians(angle)), math.sin(math.radians(angle))])
    drift = np.broadcast_to(w, (n, n, 2)).copy()
    tc = (n // 2, n // 2)
    solve_oum(free, drift, 1.0, g, tc)  # warm-up (numba cache load, page faults)
    times, cpus = [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        f = solve_oum(free, drift, 1.0, g, tc)
        times.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    X, Y = g.centres()
    cx, cy = g.centre(*tc)
    exact = travel_time_constant(np.stack([cx - X, cy - Y], axis=-1), w, 1.0)
    err = np.abs(f.values - exact)
    far = np.hypot(X - cx, Y - cy) >= 0.25
    rel = float(np.max(err[far] / exact[far]))
    sup = float(err.max() / exact.max())
    corners = [(0, 0), (0, n - 1), (n - 1, 0), (n - 1, n - 1)]
    corner = max(float(err[c] / exact[c]) for c in corners)
    return float(np.median(times)), float(np.median(cpus)), rel, sup, corner


def main(argv=None):
    """Print the table and the observed orders."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--angle", type=float, default=30.0)
    args = ap.parse_args(argv)
    print(f"OUM, open unit square, constant drift at {args.angle:g} deg, V = 1")
    print(
        f"{'|W|/V':>6} {'grid':>8} {'radius':>7} {'wall s':>8} {'cpu s':>8} {'cpu us/node':>11} "
        f"{'rel':>9} {'sup':>9} {'corner':>9}"
    )
    for ratio in RATIOS:
        rows = []
        for n in SIZES:
            t, cpu, rel, sup, corner = run_case(n, ratio, args.angle, args.repeat)
            rows.append((n, rel, sup, corner))
            print(
                f"{ratio:>6.2f} {f'{n}x{n}':>8} {oum_radius(ratio, 1.0):>7.1f} {t:>8.3f} {cpu:>8.3f} "
                f"{1e6 * cpu / (n * n):>11.2f} {rel:>9.2e} {sup:>9.2e} {corner:>9.2e}"
            )
        for (n1, *e1), (n2, *e2) in zip(rows, rows[1:], strict=False):
            orders = ", ".join(
                f"{name} {math.log2(a / b):.2f}"
                for name, a, b in zip(("rel", "sup", "corner"), e1, e2, strict=True)
            )
            print(f"{'':>6} order {n1}->{n2}: {orders}")


if __name__ == "__main__":
    main()
