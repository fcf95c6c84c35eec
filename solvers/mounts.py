"""The mount rule's geometry: which cells and which wall edges a camera may stand on.

Shared by the search spaces (`placement.solvers.space`) and the heading-exact candidate points
(`placement.solvers.headings`), docs/model.md §7.
"""

from __future__ import annotations

import numpy as np

__all__ = ["mount_cells", "nearest_on_edges", "wall_edges"]


def _edge_adjacent(free: np.ndarray) -> np.ndarray:
    """Free cells 4-adjacent to a blocked cell or to the region edge."""
    ny, nx = free.shape
    pad = np.zeros((ny + 2, nx + 2), dtype=bool)
    pad[1:-1, 1:-1] = free
    closed = ~pad
    near = closed[:-2, 1:-1] | closed[2:, 1:-1] | closed[1:-1, :-2] | closed[1:-1, 2:]
    return free & near


def mount_cells(scenario, mount: str) -> np.ndarray:
    """``(n, 2)`` int array of the ``(iy, ix)`` cells a camera may be mounted in (row-major).

    ``"free"``: every free cell; ``"walls"``: free cells 4-adjacent to a blocked cell or the
    region edge (docs/model.md §7).
    """
    free = ~np.asarray(scenario.blocked, dtype=bool)
    mask = _edge_adjacent(free) if mount == "walls" else free
    return np.argwhere(mask)


def wall_edges(scenario) -> np.ndarray:
    """``(E, 4)`` float array ``(x0, y0, x1, y1)``: cell sides between free and blocked/outside.

    These are where a ``mount = "walls"`` camera can stand in the continuous space.
    """
    free = ~np.asarray(scenario.blocked, dtype=bool)
    g = scenario.grid
    ny, nx = free.shape
    pad = np.zeros((ny + 2, nx + 2), dtype=bool)
    pad[1:-1, 1:-1] = free
    closed = ~pad
    h = g.h
    out = []
    iy, ix = np.nonzero(free & closed[1:-1, :-2])  # west side
    x0 = g.xmin + ix * h
    y0 = g.ymin + iy * h
    out.append(np.stack([x0, y0, x0, y0 + h], axis=1))
    iy, ix = np.nonzero(free & closed[1:-1, 2:])  # east side
    x0 = g.xmin + (ix + 1) * h
    y0 = g.ymin + iy * h
    out.append(np.stack([x0, y0, x0, y0 + h], axis=1))
    iy, ix = np.nonzero(free & closed[:-2, 1:-1])  # south side
    x0 = g.xmin + ix * h
    y0 = g.ymin + iy * h
    out.append(np.stack([x0, y0, x0 + h, y0], axis=1))
    iy, ix = np.nonzero(free & closed[2:, 1:-1])  # north side
    x0 = g.xmin + ix * h
    y0 = g.ymin + (iy + 1) * h
    out.append(np.stack([x0, y0, x0 + h, y0], axis=1))
    edges = np.concatenate(out).astype(float)
    # clamp onto the closed region (xmin + nx*h may differ from xmax by round-off)
    edges[:, [0, 2]] = np.clip(edges[:, [0, 2]], g.xmin, g.xmax)
    edges[:, [1, 3]] = np.clip(edges[:, [1, 3]], g.ymin, g.ymax)
    return edges


def nearest_on_edges(edges: np.ndarray, x: float, y: float) -> tuple[float, float]:
    """The point of the ``(E, 4)`` segments ``edges`` (from `wall_edges`) nearest ``(x, y)``."""
    ax, ay, bx, by = edges[:, 0], edges[:, 1], edges[:, 2], edges[:, 3]
    dx, dy = bx - ax, by - ay
    t = np.clip(((x - ax) * dx + (y - ay) * dy) / (dx * dx + dy * dy), 0.0, 1.0)
    px, py = ax + t * dx, ay + t * dy
    k = int(np.argmin((px - x) ** 2 + (py - y) ** 2))
    return float(px[k]), float(py[k])
