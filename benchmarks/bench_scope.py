"""Benchmark of one camera scope (placement.visibility.scope) against the pure-Python reference.

Run ``python benchmarks/bench_scope.py``. Plans are random (h = 0.5 m, a share of blocked
cells, a fifth of them glass); each row is the median time of one ``scope`` call over a few
random cameras (aperture 90 and 360 degrees). The last rows compare the compiled scope with
``scope_reference`` on a small plan, the baseline the speed-up is measured against.
"""

from __future__ import annotations

import math
import statistics
import time

import numpy as np

from placement.camera import Camera
from placement.grid import Grid
from placement.visibility import ScopeCache, scope, scope_reference

__all__ = ["main"]


def random_plan(n: int, density: float, rng: np.random.Generator):
    """A square ``n x n`` plan with cell 0.5 m."""
    grid = Grid.from_extent(0.0, 0.5 * n, 0.0, 0.5 * n, 0.5)
    blocked = rng.random(grid.shape) < density
    glass = blocked & (rng.random(grid.shape) < 0.2)
    return grid, blocked & ~glass, ~blocked


def random_cameras(grid: Grid, free: np.ndarray, k: int, aperture: float, rng_m: float, rng):
    fj, fi = np.nonzero(free)
    picks = rng.choice(len(fj), size=k, replace=False)
    return [
        Camera(*grid.centre(fj[p], fi[p]), float(rng.uniform(0, 360)), aperture, rng_m)
        for p in picks
    ]


def time_call(fn, *, min_time: float = 0.05) -> float:
    """Seconds per call: repeat until ``min_time`` has passed, once warm."""
    fn()
    n, t0 = 0, time.perf_counter()
    while True:
        fn()
        n += 1
        elapsed = time.perf_counter() - t0
        if elapsed >= min_time:
            return elapsed / n


def median_ms(cams, fn, **kw) -> float:
    return 1e3 * statistics.median(time_call(lambda c=c: fn(c), **kw) for c in cams)


def main() -> None:
    rng = np.random.default_rng(20240601)
    rows = []
    for n in (100, 300):
        for density in (0.0, 0.1):
            grid, opaque, free = random_plan(n, density, rng)
            for rng_m in (12.0, math.inf):
                for aperture in (90.0, 360.0):
                    cams = random_cameras(grid, free, 5, aperture, rng_m, rng)
                    ms = median_ms(cams, lambda c, g=grid, o=opaque, f=free: scope(c, g, o, f))
                    rows.append((f"{n}x{n}", density, rng_m, aperture, "scope", ms))
    # Baseline: the reference on a small plan, against the compiled scope on the same cameras.
    grid, opaque, free = random_plan(20, 0.1, rng)
    for aperture in (90.0, 360.0):
        cams = random_cameras(grid, free, 3, aperture, math.inf, rng)
        ref = median_ms(cams, lambda c: scope_reference(c, grid, opaque, free), min_time=0.2)
        fast = median_ms(cams, lambda c: scope(c, grid, opaque, free))
        rows.append(("20x20", 0.1, math.inf, aperture, "reference", ref))
        rows.append(("20x20", 0.1, math.inf, aperture, f"scope (x{ref / fast:.0f} faster)", fast))
    # A cache hit, for scale.
    grid, opaque, free = random_plan(300, 0.1, rng)
    cache = ScopeCache(grid, opaque, free)
    cam = random_cameras(grid, free, 1, 90.0, 12.0, rng)[0]
    hit_ms = 1e3 * time_call(lambda: cache.get(cam))
    rows.append(("300x300", 0.1, 12.0, 90.0, "ScopeCache hit", hit_ms))

    print(f"{'plan':>8} {'blocked':>7} {'range':>6} {'apert':>6}  {'ms/scope':>9}  what")
    for plan, dens, rng_m, ap, what, ms in rows:
        print(f"{plan:>8} {dens:>7.2f} {rng_m:>6} {ap:>6.0f}  {ms:>9.3f}  {what}")


if __name__ == "__main__":
    main()
