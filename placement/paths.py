"""Path utilities: polyline length, exact length in scope, and the docs/model.md §4 path cost."""

from __future__ import annotations

import math

import numpy as np

from .grid import Grid

__all__ = [
    "exposed_length",
    "exposure_split",
    "path_cost",
    "polyline_cells",
    "polyline_length",
]

# a segment whose x (or y) stays within this many cells of a grid line runs *along* it
_ON_LINE = 1e-9


def _as_points(points) -> np.ndarray:
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"points must have shape (k, 2), got {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise ValueError("points must be finite")
    return pts


def polyline_length(points) -> float:
    """Euclidean length of a polyline.

    Parameters
    ----------
    points
        ``(k, 2)`` array of ``(x, y)`` vertices; ``k`` may be 0 or 1 (length 0).

    Returns
    -------
    float
    """
    pts = _as_points(points) if len(points) else np.zeros((0, 2))
    if len(pts) < 2:
        return 0.0
    d = np.diff(pts, axis=0)
    return float(np.sum(np.hypot(d[:, 0], d[:, 1])))


def _line_cells(t: float, n: int) -> tuple[int, int]:
    """The one or two cell indices along one axis at grid coordinate ``t`` (in cells)."""
    r = round(t)
    if abs(t - r) <= _ON_LINE:
        # on a grid line: the cells on both sides (clipped to the region)
        return (min(max(r - 1, 0), n - 1), min(max(r, 0), n - 1))
    i = min(max(math.floor(t), 0), n - 1)
    return (i, i)


def polyline_cells(points, grid: Grid):
    """Split a polyline into pieces, each lying in one cell (or along one shared cell edge).

    The crossing parameters of every segment with the grid lines are computed exactly
    (no sampling), so the piece lengths add up to the polyline length to round-off.

    Parameters
    ----------
    points
        ``(k, 2)`` vertices inside the (closed) region.
    grid
        The grid.

    Returns
    -------
    cell_a, cell_b : int64 arrays (m, 2) of ``(iy, ix)``
        The cell each piece lies in. A piece running along an edge shared by two cells
        names both (``cell_a != cell_b``); otherwise ``cell_a == cell_b``.
    length : float64 array (m,)
        Piece lengths (m), in path order.
    """
    pts = _as_points(points)
    h = grid.h
    lo = np.array([grid.xmin, grid.ymin])
    hi = np.array([grid.xmax, grid.ymax])
    tol = 1e-9 * h
    if np.any(pts < lo - tol) or np.any(pts > hi + tol):
        raise ValueError("a path point lies outside the region")
    # grid coordinates in cells
    g = (pts - lo) / h
    ca, cb, ln = [], [], []
    for k in range(len(pts) - 1):
        (x0, y0), (x1, y1) = g[k], g[k + 1]
        seg = math.hypot(pts[k + 1, 0] - pts[k, 0], pts[k + 1, 1] - pts[k, 1])
        if seg == 0.0:
            continue
        ts = [0.0, 1.0]
        for a0, a1 in ((x0, x1), (y0, y1)):
            if a1 != a0:
                lo_i, hi_i = sorted((a0, a1))
                for line in range(math.ceil(lo_i), math.floor(hi_i) + 1):
                    t = (line - a0) / (a1 - a0)
                    if 0.0 < t < 1.0:
                        ts.append(t)
        ts.sort()
        for t0, t1 in zip(ts[:-1], ts[1:], strict=True):
            if t1 <= t0:
                continue
            tm = 0.5 * (t0 + t1)
            xm = x0 + tm * (x1 - x0)
            ym = y0 + tm * (y1 - y0)
            ixa, ixb = _line_cells(xm, grid.nx)
            iya, iyb = _line_cells(ym, grid.ny)
            ca.append((iya, ixa))
            cb.append((iyb, ixb))
            ln.append((t1 - t0) * seg)
    return (
        np.asarray(ca, dtype=np.int64).reshape(-1, 2),
        np.asarray(cb, dtype=np.int64).reshape(-1, 2),
        np.asarray(ln, dtype=np.float64),
    )


def exposure_split(points, grid: Grid, v, *, free=None) -> tuple[float, float]:
    """Length of a polyline inside and outside scope.

    Parameters
    ----------
    points
        ``(k, 2)`` vertices in metres.
    grid
        The grid ``v`` lives on.
    v
        ``(ny, nx)`` visibility indicator (bool or float). A float field is integrated:
        the "inside" length is ``integral of v ds``.

    Returns
    -------
    exposed, unexposed : float
        They add up to :func:`polyline_length` (to round-off).

    Notes
    -----
    A piece running exactly along an edge shared by two cells takes the smaller ``v`` of
    the two: one can walk an arbitrarily small distance off the edge on the unseen side,
    so this is the value the continuous model assigns (the lower envelope of ``v``).
    A piece crossing a cell corner has zero length and counts nothing.
    With ``free`` given, a blocked cell beside such an edge is no unseen side to step
    into (blocked cells have ``v = 0``): the edge then takes the free side's ``v``.
    """
    v = np.asarray(v, dtype=np.float64)
    if v.shape != grid.shape:
        raise ValueError(f"v has shape {v.shape}, expected {grid.shape}")
    if free is not None:
        # 1 on blocked cells makes the minimum below pick the free neighbour's v
        v = np.where(np.asarray(free, dtype=bool), v, 1.0)
    pts = _as_points(points)
    if len(pts) < 2:
        return 0.0, 0.0
    ca, cb, ln = polyline_cells(pts, grid)
    if ln.size == 0:
        return 0.0, 0.0
    w = np.minimum(v[ca[:, 0], ca[:, 1]], v[cb[:, 0], cb[:, 1]])
    exposed = float(np.sum(ln * w))
    return exposed, float(np.sum(ln)) - exposed


def exposed_length(points, grid: Grid, v, *, free=None) -> float:
    """Exact length of a polyline inside cells with ``v = 1`` (see :func:`exposure_split`).

    Parameters
    ----------
    points
        ``(k, 2)`` vertices in metres.
    grid
        The grid.
    v
        ``(ny, nx)`` visibility indicator.
    free
        Optional walkable mask (see :func:`exposure_split`).

    Returns
    -------
    float
    """
    return exposure_split(points, grid, v, free=free)[0]


def path_cost(points, grid: Grid, v, eta: float, *, free=None) -> float:
    """docs/model.md §4 cost of a polyline: its length plus ``eta`` times its length inside scope.

    Parameters
    ----------
    points
        ``(k, 2)`` vertices in metres.
    grid
        The grid.
    v
        ``(ny, nx)`` visibility indicator.
    eta
        Exposure weight.
    free
        Optional walkable mask (see :func:`exposure_split`).

    Returns
    -------
    float

    Notes
    -----
    For a path through cell centres this is the continuous cost of the polyline, not the
    graph's edge sum: a graph edge charges ``v`` at its two end cells half each, whereas
    here each piece is charged by the cell it actually lies in. For orthogonal and diagonal
    moves between centres the two agree; a knight move also crosses its guard cells.
    """
    pts = _as_points(points)
    return polyline_length(pts) + float(eta) * exposed_length(pts, grid, v, free=free)
