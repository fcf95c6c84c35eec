"""Path utilities: polyline length, exact length in scope, and the docs/model.md §4 path cost."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .grid import Grid

__all__ = [
    "ON_LINE",
    "SegmentPieces",
    "exposed_length",
    "exposure_split",
    "path_cost",
    "piece_v",
    "polyline_cells",
    "polyline_length",
    "polyline_pieces",
    "segment_pieces",
    "walk_v",
]

# a segment whose x (or y) stays within this many cells of a grid line runs *along* it
ON_LINE = 1e-9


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


class SegmentPieces(NamedTuple):
    """The pieces of a polyline, one per cell each segment crosses (see :func:`polyline_pieces`).

    Attributes
    ----------
    segment
        ``(m,)`` int64: the segment ``[points[s], points[s + 1]]`` each piece belongs to.
    t0, t1
        ``(m,)`` float64: a piece of segment ``[p, q]`` runs from ``p + t0 (q - p)`` to
        ``p + t1 (q - p)``; within a segment the pieces follow each other
        (``t1[i] == t0[i + 1]``) from ``t = 0`` to ``t = 1``.
    cell_a, cell_b
        ``(m, 2)`` int64 ``(iy, ix)``. A piece inside one cell names it twice
        (``cell_a == cell_b``). A piece running along an edge shared by two cells names both,
        the smaller index first. (A piece of round-off length at a grid vertex may name two
        diagonally opposite cells.)
    length
        ``(m,)`` float64 piece lengths in metres, all positive; a segment's add up to its
        length.
    vertices
        ``(k, 2)`` int64 ``(j, i)``: the grid vertices ``(xmin + i h, ymin + j h)`` the closed
        segments pass through, end points included, in path order (a vertex met twice in a
        row is listed once).
    """

    segment: np.ndarray
    t0: np.ndarray
    t1: np.ndarray
    cell_a: np.ndarray
    cell_b: np.ndarray
    length: np.ndarray
    vertices: np.ndarray


def polyline_pieces(points, grid: Grid) -> SegmentPieces:
    """Split every segment of a polyline into pieces that lie in one cell or along one edge.

    This is the one traversal of segments through the grid: the exact costs of this module,
    the raster geometry of :mod:`placement.refine` and the path colours of
    :mod:`placement.plot` all read it, so they agree on every piece.

    The parameters where a segment crosses the grid lines ``x = xmin + i h`` and
    ``y = ymin + j h`` are computed exactly (no sampling), and each piece between two
    consecutive crossings is assigned by its midpoint. A midpoint within ``ON_LINE`` cells of a
    grid line lies *on* it: the piece runs along that edge and names the cells on both sides.
    Which of the two the cost charges is the rule of :func:`piece_v` (the smaller ``v``), not
    the point-location rule of docs/model.md §2 (a point on an edge belongs to the larger
    index), because a walker on an edge can step an arbitrarily small distance to either side.

    Parameters
    ----------
    points
        ``(k, 2)`` vertices in metres. Cell indices are clipped to the grid, so points a
        round-off outside the region are read as on its boundary; callers that must reject
        points outside check that themselves (as :func:`polyline_cells` does).
    grid
        The grid.

    Returns
    -------
    SegmentPieces
        A zero-length segment has no pieces (its ``vertices`` still say whether its point is
        a grid vertex).

    Examples
    --------
    >>> from placement.grid import Grid
    >>> g = Grid.from_extent(0.0, 3.0, 0.0, 2.0, 1.0)
    >>> pc = polyline_pieces([(0.5, 1.0), (2.5, 1.0)], g)  # along the edge of rows 0 and 1
    >>> pc.cell_a.tolist(), pc.cell_b.tolist(), pc.length.tolist()
    ([[0, 0], [0, 1], [0, 2]], [[1, 0], [1, 1], [1, 2]], [0.5, 1.0, 0.5])
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    n = len(pts) - 1
    if n < 1:
        e0, e2 = np.empty(0), np.empty((0, 2), dtype=np.int64)
        return SegmentPieces(np.empty(0, dtype=np.int64), e0, e0, e2, e2, e0, e2)
    # (this runs in tight loops, on one short segment as often as on a long path: it keeps
    # the number of numpy calls small and independent of the number of segments)
    a = (pts - np.array([grid.xmin, grid.ymin])) / grid.h  # grid coordinates, in cells
    a0 = a[:-1]
    step = a[1:] - a0
    # math.hypot, not numpy's: the lengths stay bit-identical to a scalar loop's
    seg = np.array([math.hypot(x, y) for x, y in (pts[1:] - pts[:-1]).tolist()])
    # crossing parameters with every grid line met, both axes at once (flat index 2 s + axis)
    first = np.ceil(np.minimum(a0, a[1:])).ravel()
    count = np.floor(np.maximum(a0, a[1:])).ravel() - first + 1.0
    count = np.where(step.ravel() != 0.0, np.maximum(count, 0.0), 0.0).astype(np.int64)
    k = np.repeat(np.arange(2 * n), count)
    line = first[k] + (np.arange(k.size) - (np.cumsum(count) - count)[k])
    t = (line - a0.ravel()[k]) / step.ravel()[k]
    inside = (t > 0.0) & (t < 1.0)
    ids = np.arange(n)
    sid = np.concatenate([ids, ids, k[inside] // 2])
    ts = np.concatenate([np.zeros(n), np.ones(n), t[inside]])
    order = np.lexsort((ts, sid))
    sid, ts = sid[order], ts[order]
    # grid vertices met: breakpoints where both coordinates lie on grid lines
    at = a0[sid] + ts[:, None] * step[sid]
    r = np.round(at)
    on = np.abs(at - r) <= ON_LINE
    vertices = r[on[:, 0] & on[:, 1]][:, ::-1].astype(np.int64)
    if len(vertices) > 1:  # an x and a y crossing (or two segments' ends) at one vertex
        vertices = vertices[np.r_[True, np.any(vertices[1:] != vertices[:-1], axis=1)]]
    # pieces between consecutive breakpoints of one segment
    piece = sid[:-1]
    t0, t1 = ts[:-1], ts[1:]
    length = (t1 - t0) * seg[piece]
    keep = (piece == sid[1:]) & (length > 0.0)
    piece, t0, t1, length = piece[keep], t0[keep], t1[keep], length[keep]
    # each piece by its midpoint; on a grid line, the cells on both sides
    mid = a0[piece] + (0.5 * (t0 + t1))[:, None] * step[piece]
    r = np.round(mid)
    on = np.abs(mid - r) <= ON_LINE
    upper = np.where(on, r, np.floor(mid))
    top = np.array([grid.nx - 1, grid.ny - 1])
    cell_a = np.minimum(np.maximum(upper - on, 0), top)[:, ::-1].astype(np.int64)
    cell_b = np.minimum(np.maximum(upper, 0), top)[:, ::-1].astype(np.int64)
    return SegmentPieces(piece, t0, t1, cell_a, cell_b, length, vertices)


def segment_pieces(p, q, grid: Grid) -> SegmentPieces:
    """The pieces of the one segment ``[p, q]`` (:func:`polyline_pieces` of ``[p, q]``).

    Examples
    --------
    >>> from placement.grid import Grid
    >>> g = Grid.from_extent(0.0, 4.0, 0.0, 4.0, 1.0)
    >>> pc = segment_pieces((0.0, 0.0), (3.0, 3.0), g)  # a diagonal through grid vertices
    >>> pc.cell_a.tolist(), pc.vertices.tolist()
    ([[0, 0], [1, 1], [2, 2]], [[0, 0], [1, 1], [2, 2], [3, 3]])
    """
    return polyline_pieces(np.array([[p[0], p[1]], [q[0], q[1]]], dtype=np.float64), grid)


def walk_v(v, free=None) -> np.ndarray:
    """``v`` as the exact costs read it: with ``free`` given, 1 on blocked cells.

    A piece along an edge takes the smaller ``v`` of its two sides (:func:`piece_v`), but only
    a free side can be stepped into: 1 on a blocked cell makes the minimum pick the free
    side, so a path hugging a wall is not unseen however well the room is watched.
    """
    v = np.asarray(v, dtype=np.float64)
    if free is None:
        return v
    return np.where(np.asarray(free, dtype=bool), v, 1.0)


def piece_v(v, cell_a, cell_b) -> np.ndarray:
    """The ``v`` charged on each piece: the smaller of its two cells' (the lower envelope).

    Parameters
    ----------
    v
        ``(ny, nx)`` field, usually :func:`walk_v` of the visibility indicator.
    cell_a, cell_b
        ``(m, 2)`` cells of the pieces, as in :class:`SegmentPieces`.

    Returns
    -------
    ndarray
        ``(m,)``.
    """
    return np.minimum(v[cell_a[:, 0], cell_a[:, 1]], v[cell_b[:, 0], cell_b[:, 1]])


def polyline_cells(points, grid: Grid):
    """Split a polyline into pieces, each lying in one cell (or along one shared cell edge).

    The pieces of :func:`polyline_pieces`, for points that must lie in the (closed) region;
    the piece lengths add up to the polyline length to round-off.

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
    lo = np.array([grid.xmin, grid.ymin])
    hi = np.array([grid.xmax, grid.ymax])
    tol = 1e-9 * grid.h
    if np.any(pts < lo - tol) or np.any(pts > hi + tol):
        raise ValueError("a path point lies outside the region")
    pc = polyline_pieces(pts, grid)
    return pc.cell_a, pc.cell_b, pc.length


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
    v = walk_v(v, free)
    pts = _as_points(points)
    if len(pts) < 2:
        return 0.0, 0.0
    ca, cb, ln = polyline_cells(pts, grid)
    if ln.size == 0:
        return 0.0, 0.0
    w = piece_v(v, ca, cb)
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
