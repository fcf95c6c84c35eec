"""Benchmark the headwind solvers: time and error against Zermelo's closed form, new vs reference.

Run ``python benchmarks/bench_oum.py [--repeat R] [--angle DEG] [--sizes 100,200,400]``. Open
unit square, target at the centre cell, constant drift ``|W|/V`` in {0.5, 0.9} at ``angle``
degrees. Each case is solved by the reference ordered upwind method (``oum``) and by the
adaptive-stencil Randers fast marching (``randers``), in the same run. Columns: median wall
and CPU solve time over ``R`` runs after a warm-up run (CPU time is the fairer one on shared
cores); ``rel`` the max relative error over cells at least a quarter side from the target;
``sup`` the sup-norm error over ``max T``; ``corner`` the relative error at the four corner
cells; ``speed-up`` the reference's CPU time over the new one's.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from placement.grid import Grid
from placement.hj.oum import solve_oum, travel_time_constant
from placement.hj.randers import solve_randers

SIZES = (100, 200, 400)
RATIOS = (0.5, 0.9)
SOLVERS = {"oum": solve_oum, "randers": solve_randers}


def run_case(solver, n, ratio, angle, repeat):
    """Solve one case; return (median wall s, median CPU s, rel, sup, corner)."""
    g = Grid.from_extent(0.0, 1.0, 0.0, 1.0, 1.0 / n)
    free = np.ones(g.shape, dtype=bool)
    w = ratio * np.array([math.cos(math.radians(angle)), math.sin(math.radians(angle))])
    drift = np.broadcast_to(w, (n, n, 2)).copy()
    tc = (n // 2, n // 2)
    solver(free, drift, 1.0, g, tc)  # warm-up (numba cache load, page faults)
    times, cpus = [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        f = solver(free, drift, 1.0, g, tc)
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


def camera_case(n, repeat):
    """A plan with walls and four 360-degree cameras (constant law, cap 0.9 V): the model's own
    drift, zero outside the scopes. Returns {solver: (median CPU s, T at the far corner)}."""
    from placement.camera import Camera
    from placement.scenario import Model
    from placement.wind import headwind_drift

    side = 50.0
    g = Grid.from_extent(0.0, side, 0.0, side, side / n)
    X, Y = g.centres()
    free = ~(((np.abs(X - 25.0) < 0.6) & (Y < 35.0)) | ((np.abs(Y - 15.0) < 0.6) & (X > 32.0)))
    cams = [Camera(x, y, 0.0, aperture=360.0) for x, y in ((12, 12), (38, 38), (12, 40), (40, 8))]
    scopes = [free & (np.hypot(X - c.x, Y - c.y) < 10.0) for c in cams]
    model = Model(kind="headwind", speed=1.0, gain=2.0, wind_cap=0.9, wind_law="constant")
    tgt = (n - 3, n - 3)
    drift = headwind_drift(g, free, scopes, cams, g.centre(*tgt), model)
    out = {}
    for name, solver in SOLVERS.items():
        solver(free, drift, 1.0, g, tgt)
        cpus = []
        for _ in range(repeat):
            c0 = time.process_time()
            f = solver(free, drift, 1.0, g, tgt)
            cpus.append(time.process_time() - c0)
        out[name] = (float(np.median(cpus)), float(f.values[2, 2]))
    return out


def main(argv=None):
    """Print the table: both solvers per case, and the CPU-time ratio."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--angle", type=float, default=30.0)
    ap.add_argument("--sizes", default=",".join(map(str, SIZES)))
    args = ap.parse_args(argv)
    sizes = [int(s) for s in args.sizes.split(",")]
    print(f"headwind solvers, open unit square, constant drift at {args.angle:g} deg, V = 1")
    print(
        f"{'|W|/V':>6} {'grid':>8} {'solver':>8} {'wall s':>8} {'cpu s':>8} {'cpu us/node':>11} "
        f"{'rel':>9} {'sup':>9} {'corner':>9} {'speed-up':>9}"
    )
    for ratio in RATIOS:
        for n in sizes:
            ref_cpu = None
            for name, solver in SOLVERS.items():
                t, cpu, rel, sup, corner = run_case(solver, n, ratio, args.angle, args.repeat)
                ref_cpu = cpu if ref_cpu is None else ref_cpu
                print(
                    f"{ratio:>6.2f} {f'{n}x{n}':>8} {name:>8} {t:>8.3f} {cpu:>8.3f} "
                    f"{1e6 * cpu / (n * n):>11.2f} {rel:>9.2e} {sup:>9.2e} {corner:>9.2e} "
                    f"{ref_cpu / cpu:>8.2f}x"
                )
    print("\ncamera drift (walls, four 360-degree cameras, cap 0.9 V, zero outside the scopes)")
    print(f"{'grid':>8} {'solver':>8} {'cpu s':>8} {'T(corner)':>10} {'speed-up':>9}")
    for n in sizes:
        res = camera_case(n, args.repeat)
        ref = res["oum"][0]
        for name, (cpu, tc) in res.items():
            print(f"{f'{n}x{n}':>8} {name:>8} {cpu:>8.3f} {tc:>10.4f} {ref / cpu:>8.2f}x")


if __name__ == "__main__":
    main()
