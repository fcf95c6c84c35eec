"""Move sets of the graph backends (docs/model.md §4) and vectorised arc enumeration.

Both the compiled Dijkstra kernels and the integer program read their moves from here, so
the graph the adversary walks on is defined exactly once.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["GRAPH_BACKENDS", "MOVES", "arcs"]

GRAPH_BACKENDS = ("dijkstra4", "dijkstra8", "dijkstra16")

# Each move: (dx, dy, length in cells, ((dx, dy) offsets of cells that must be free)).
_ORTH = [(1, 0), (-1, 0), (0, 1), (0, -1)]
_DIAG = [(1, 1), (1, -1), (-1, 1), (-1, -1)]
_KNIGHT = [(1, 2), (2, 1), (-1, 2), (-2, 1), (1, -2), (2, -1), (-1, -2), (-2, -1)]


def _diag_guard(dx: int, dy: int) -> tuple[tuple[int, int], ...]:
    # no corner cutting: both orthogonally adjacent cells must be free
    return ((dx, 0), (0, dy))


def _knight_guard(dx: int, dy: int) -> tuple[tuple[int, int], ...]:
    # the segment from (0,0) to (dx,dy), |dx|=1,|dy|=2, passes through (0, sy) and (sx, sy);
    # for |dx|=2,|dy|=1 through (sx, 0) and (sx, sy) (docs/model.md §4: (1,2): (0,1), (1,1))
    sx, sy = int(math.copysign(1, dx)), int(math.copysign(1, dy))
    if abs(dx) == 1:
        return ((0, sy), (sx, sy))
    return ((sx, 0), (sx, sy))


def _moves(backend: str):
    out = [(dx, dy, 1.0, ()) for dx, dy in _ORTH]
    if backend in ("dijkstra8", "dijkstra16"):
        out += [(dx, dy, math.sqrt(2.0), _diag_guard(dx, dy)) for dx, dy in _DIAG]
    if backend == "dijkstra16":
        out += [(dx, dy, math.sqrt(5.0), _knight_guard(dx, dy)) for dx, dy in _KNIGHT]
    return tuple(out)


MOVES = {b: _moves(b) for b in GRAPH_BACKENDS}
"""``MOVES[backend]`` = tuple of ``(dx, dy, length_in_cells, guard_offsets)``."""


def arcs(free: np.ndarray, backend: str, h: float = 1.0):
    """All directed arcs of the grid graph.

    Parameters
    ----------
    free
        ``(ny, nx)`` bool mask of walkable cells.
    backend
        ``"dijkstra4"``, ``"dijkstra8"`` or ``"dijkstra16"``.
    h
        Cell side; lengths are multiplied by it.

    Returns
    -------
    tail, head : int64 arrays of row-major flat cell indices
    length : float64 array, the arc lengths in metres

    Every undirected edge appears twice (once per direction).
    """
    if backend not in MOVES:
        raise ValueError(f"unknown graph backend {backend!r}; choose from {GRAPH_BACKENDS}")
    free = np.asarray(free, dtype=bool)
    ny, nx = free.shape
    iy, ix = np.nonzero(free)
    tails, heads, lens = [], [], []
    for dx, dy, length, guard in MOVES[backend]:
        jx, jy = ix + dx, iy + dy
        ok = (jx >= 0) & (jx < nx) & (jy >= 0) & (jy < ny)
        ok[ok] &= free[jy[ok], jx[ok]]
        for gx, gy in guard:
            kx, ky = ix + gx, iy + gy
            inside = (kx >= 0) & (kx < nx) & (ky >= 0) & (ky < ny)
            g = np.zeros_like(ok)
            g[inside] = free[ky[inside], kx[inside]]
            ok &= g
        tails.append(iy[ok] * nx + ix[ok])
        heads.append(jy[ok] * nx + jx[ok])
        lens.append(np.full(int(ok.sum()), length * h))
    return (
        np.concatenate(tails).astype(np.int64),
        np.concatenate(heads).astype(np.int64),
        np.concatenate(lens),
    )
