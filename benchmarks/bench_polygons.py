"""Benchmark of polygon loading: the simplicity test and the rasterisation, old against new.

Run ``python benchmarks/bench_polygons.py``. The polygon is a circle of ``k`` vertices over a
200 x 200 grid (h = 0.5 m). The baselines are measured in the same run: the ``O(k^2)``
test on every pair of edges (``polygon_self_intersects_bruteforce``) and the per-edge sweep
of ``point_in_polygon`` over every cell centre of the bounding box. Prints times and ratios.
"""

from __future__ import annotations

import time

import numpy as np

from placement.floorplan import (
    _BOUNDARY_TOL,
    _polygon_mask,
    point_in_polygon,
    polygon_self_intersects,
    polygon_self_intersects_bruteforce,
)
from placement.grid import Grid

__all__ = ["main"]


def _time(fn, *args, **kwargs) -> float:
    t = time.perf_counter()
    fn(*args, **kwargs)
    return time.perf_counter() - t


def main() -> None:
    grid = Grid.from_extent(0.0, 100.0, 0.0, 100.0, 0.5)
    X, Y = grid.centres()
    tol = _BOUNDARY_TOL * grid.cell
    print(f"{'k':>7}  {'simple new':>10}  {'simple old':>10}  {'ratio':>7}  "
          f"{'raster new':>10}  {'raster old':>10}  {'ratio':>7}")
    for k in (300, 1000, 3000):
        a = np.linspace(0.0, 2 * np.pi, k, endpoint=False)
        v = np.c_[50 + 40 * np.cos(a), 50 + 40 * np.sin(a)]
        s_new = _time(polygon_self_intersects, v)
        s_old = _time(polygon_self_intersects_bruteforce, v)
        r_new = _time(_polygon_mask, grid, v)
        r_old = _time(point_in_polygon, X, Y, v, tol=tol)
        print(f"{k:>7}  {s_new:>10.4f}  {s_old:>10.4f}  {s_old / s_new:>7.1f}  "
              f"{r_new:>10.4f}  {r_old:>10.4f}  {r_old / r_new:>7.1f}")


if __name__ == "__main__":
    main()
