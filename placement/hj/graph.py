"""Compiled implicit-grid Dijkstra for the graph backends ``dijkstra4|8|16`` (docs/model.md §4)."""

from __future__ import annotations

import math
import operator
import threading

import numpy as np
from numba import njit

from .field import ValueField
from .stencils import GRAPH_BACKENDS, MOVES

__all__ = [
    "GoalSolver",
    "GraphPlan",
    "HEURISTIC_SLACK",
    "MAX_BUCKET_SPAN",
    "PAD",
    "SEARCHES",
    "SPLIT_RATIO",
    "canonical_path",
    "canonical_predecessors",
    "dijkstra_grid",
    "move_tables",
    "solve_graph",
]

PAD = 2
"""Width of the ring of blocked cells around the padded grid: the longest move (a knight
move, two cells) then never leaves the array, so the kernel needs no bounds checks."""


def move_tables(backend: str, h: float, width: int):
    """Flat offsets, guard offsets and lengths of a backend's moves on a padded grid.

    Parameters
    ----------
    backend
        ``"dijkstra4"``, ``"dijkstra8"`` or ``"dijkstra16"``; the moves come from
        :data:`placement.hj.stencils.MOVES`.
    h
        Cell side (m).
    width
        Row length of the padded grid (``nx + 2 * PAD``).

    Returns
    -------
    offsets : int64 array (k,)
        ``dy * width + dx`` per move.
    guard1, guard2 : int64 arrays (k,)
        Flat offsets of the cells that must be free for the move. Moves without guards
        (orthogonal ones) get offset 0, i.e. the cell itself, which is free by construction;
        that keeps the kernel branch-free.
    lengths : float64 array (k,)
        Move lengths in metres, ``length_in_cells * h`` exactly as in
        :func:`placement.hj.stencils.arcs`, so both graphs carry bit-identical lengths.
    """
    if backend not in MOVES:
        raise ValueError(f"unknown graph backend {backend!r}; choose from {GRAPH_BACKENDS}")
    moves = MOVES[backend]
    k = len(moves)
    offsets = np.empty(k, np.int64)
    guard1 = np.zeros(k, np.int64)
    guard2 = np.zeros(k, np.int64)
    lengths = np.empty(k, np.float64)
    for i, (dx, dy, length, guard) in enumerate(moves):
        if max(abs(dx), abs(dy)) > PAD:
            raise ValueError(f"move ({dx}, {dy}) is longer than the padding {PAD}")
        offsets[i] = dy * width + dx
        lengths[i] = length * h
        if len(guard) > 2:
            raise ValueError("the kernel supports at most two guard cells per move")
        for j, (gx, gy) in enumerate(guard):
            (guard1 if j == 0 else guard2)[i] = gy * width + gx
    return offsets, guard1, guard2, lengths


@njit(cache=True, inline="always")
def _sift_up(hnode, hkey, pos, i, node, key):
    # move the hole at i up until its parent's key is not larger, then drop (node, key) in
    while i > 0:
        parent = (i - 1) >> 2
        pk = hkey[parent]
        if pk <= key:
            break
        pn = hnode[parent]
        hnode[i] = pn
        hkey[i] = pk
        pos[pn] = i
        i = parent
    hnode[i] = node
    hkey[i] = key
    pos[node] = i


@njit(cache=True, inline="always")
def _sift_down(hnode, hkey, pos, size, node, key):
    # pop helper, bottom-up variant: walk the root hole down along smallest children to a
    # leaf without comparing against ``key`` (the last element almost always belongs near
    # the bottom), then sift (node, key) up from there
    i = 0
    while True:
        c = 4 * i + 1
        if c >= size:
            break
        best = c
        bk = hkey[c]
        end = c + 4
        if end > size:
            end = size
        for j in range(c + 1, end):
            kj = hkey[j]
            if kj < bk:
                bk = kj
                best = j
        bn = hnode[best]
        hnode[i] = bn
        hkey[i] = bk
        pos[bn] = i
        i = best
    _sift_up(hnode, hkey, pos, i, node, key)


@njit(cache=True)
def _dijkstra_kernel(
    free, vp, offsets, guard1, guard2, lengths, back, eta, src, stop, nstop, ny, nx, pad
):
    """Dijkstra on the padded flat grid; returns unpadded ``(dist, pred)`` as flat arrays."""
    n = free.size
    width = nx + 2 * pad
    dist = np.full(n, np.inf)
    # the move that reached each cell: one byte per cell instead of an 8-byte index, and the
    # unpadded predecessor then follows with a subtraction instead of a division
    how = np.full(n, -1, np.int8)
    # pos: -2 settled or blocked (never relax into it: one load instead of two), -1 not yet
    # reached, >= 0 slot in the heap
    pos = np.empty(n, np.int32)
    for q in range(n):
        pos[q] = -1 if free[q] else -2
    hnode = np.empty(ny * nx + 1, np.int32)
    hkey = np.empty(ny * nx + 1, np.float64)
    nmove = offsets.size

    is_stop = np.zeros(n if nstop > 0 else 1, np.uint8)
    remaining = 0
    for i in range(nstop):
        s = stop[i]
        if free[s] and is_stop[s] == 0:
            is_stop[s] = 1
            remaining += 1

    hnode[0] = src
    hkey[0] = 0.0
    pos[src] = 0
    size = 1
    while size > 0:
        u = hnode[0]
        du = hkey[0]
        size -= 1
        if size > 0:
            _sift_down(hnode, hkey, pos, size, hnode[size], hkey[size])
        pos[u] = -2
        # a cell's value is written once, when it is settled; while it waits in the heap
        # its tentative value lives in hkey only, which keeps the inner loop to one array
        dist[u] = du
        if nstop > 0 and is_stop[u] == 1:
            remaining -= 1
            if remaining == 0:
                break
        vu = vp[u]
        for k in range(nmove):
            w = u + offsets[k]
            pw = pos[w]
            if pw == -2:
                continue
            if free[u + guard1[k]] == 0 or free[u + guard2[k]] == 0:
                continue
            # docs/model.md §4 edge cost, written in exactly this order so that an independent
            # implementation gets the same bits
            cost = lengths[k] * (1.0 + eta * (vu + vp[w]) / 2.0)
            nd = du + cost
            if pw == -1:
                how[w] = k
                _sift_up(hnode, hkey, pos, size, w, nd)
                size += 1
            elif nd < hkey[pw]:
                how[w] = k
                _sift_up(hnode, hkey, pos, pw, w, nd)
    if size > 0:
        # early exit: cells still waiting keep their tentative (upper-bound) values
        for i in range(size):
            dist[hnode[i]] = hkey[i]

    out_d = np.empty(ny * nx)
    out_p = np.empty(ny * nx, np.int64)
    for iy in range(ny):
        row = (iy + pad) * width + pad
        for ix in range(nx):
            q = row + ix
            i = iy * nx + ix
            out_d[i] = dist[q]
            k = how[q]
            out_p[i] = -1 if k < 0 else i - back[k]
    return out_d, out_p


# ---------------------------------------------------------------------- bucket queue
# Dial's algorithm with buckets narrower than the cheapest edge. Every edge costs at least
# ``cmin = min(lengths) * 1.0`` (v >= 0, eta >= 0, and the cost expression is monotone in
# floating point), and the buckets are ``cmin / 2`` wide, so a relaxation from the bucket
# being emptied always lands at least one bucket further on, and no cell in the lowest
# non-empty bucket can still be improved: every cell popped from it is settled with its exact
# Dijkstra value, whatever the order inside the bucket. (The margin, half an edge, is many
# orders of magnitude above the round-off of ``key * inv_width`` for any reachable key.)
# Values are therefore bit-identical to a heap Dijkstra's; only ties between equally cheap
# predecessors may be broken differently, and every predecessor chain still costs exactly
# its value. Keys in the queue span at most ``cmax`` above the current bucket, so a ring of
# ``> cmax / width + 1`` buckets never aliases. Pops and decrease-keys are O(1) (a doubly
# linked list per bucket); the price is a scan over empty buckets, bounded by
# ``max value / width``: with a very large ``eta`` the ring would be long and mostly empty,
# and the heap kernel above is used instead (see ``MAX_BUCKET_SPAN``).

MAX_BUCKET_SPAN = 256
"""Largest ``cmax / bucket width`` for which the bucket queue is used (heap above it).

``cmax / width = 2 * max_length * (1 + eta * max v) / min_length``: 8.5 for dijkstra8 at
eta = 2, 40 for dijkstra16 at eta = 8, so every practical eta takes the bucket queue; the
bound keeps the empty-bucket scan (at most this many loads per settled cell, in a corridor
that is seen throughout) below the cost of the heap it replaces."""

_UNREACHED = np.inf
_BLOCKED = -np.inf  # sentinel in ``dist``: no ``nd < dist`` test ever passes


# The bucket kernels below (this one, the goal-directed Dial search, _astar_buckets and
# _dial_bounded) each spell out the same bucket unlink / push on ``link`` and ``head``. Folding
# them into two inline njit helpers kept every value but measured the concourse SA-step
# replay 2.2x slower (benchmarks/bench_evaluate.py --sa), so the copies are deliberate.
@njit(cache=True)
def _bucket_kernel(
    free,
    v,
    binary,
    offsets,
    guard1,
    guard2,
    lengths,
    back,
    eta,
    src,
    stop,
    nstop,
    pad,
    inv_width,
    ring_mask,
    cellp,
    vp,
    dist,
    how,
    link,
    head,
):
    """Dial's Dijkstra on the padded flat grid; returns unpadded ``(dist, pred)``.

    ``free`` and ``v`` are the unpadded ``(ny, nx)`` inputs (``v`` bool when ``binary``,
    else float64); ``cellp`` .. ``head`` are workspace arrays (padded size, ``link`` twice
    that, ``head`` the ring), fully re-initialised here, so they can be reused between calls.

    ``cellp`` bits: 1 free, 2 stop cell, 4 seen (``binary`` only: then the edge cost comes
    from a table of the three possible ``v(a) + v(b)``, computed with the same expression,
    and ``vp`` is not touched). ``dist``: ``-inf`` blocked, ``inf`` not reached, the tentative
    value while queued, and minus the final value once settled (negation is exact), so one
    ``dist[w] <= 0`` test skips both walls and settled cells. ``link[2 q]``, ``link[2 q + 1]``:
    next and previous cell in q's bucket (``-1``: none), side by side for locality.
    """
    ny, nx = free.shape
    width = nx + 2 * pad
    nrow = ny + 2 * pad
    nmove = offsets.size
    nguardless = 0
    while nguardless < nmove and guard1[nguardless] == 0 and guard2[nguardless] == 0:
        nguardless += 1
    table = np.empty(3 * nmove)
    for k in range(nmove):
        for t in range(3):
            # v(a) + v(b) is exactly 0.0, 1.0 or 2.0 for a 0/1 field
            table[3 * k + t] = lengths[k] * (1.0 + eta * (float(t)) / 2.0)
    # one pass pads free and v, and initialises the distances (the padding ring is blocked)
    for r in range(nrow):
        base = r * width
        iy = r - pad
        if iy < 0 or iy >= ny:
            for c in range(width):
                cellp[base + c] = 0
                dist[base + c] = _BLOCKED
                if not binary:
                    vp[base + c] = 0.0
            continue
        for c in range(pad):
            for q in (base + c, base + width - 1 - c):
                cellp[q] = 0
                dist[q] = _BLOCKED
                if not binary:
                    vp[q] = 0.0
        for ix in range(nx):
            q = base + pad + ix
            f = np.uint8(1) if free[iy, ix] else np.uint8(0)
            if binary:
                seen = np.uint8(4) if v[iy, ix] else np.uint8(0)
            else:
                vp[q] = v[iy, ix]
                seen = np.uint8(0)
            cellp[q] = (f | seen) * f
            dist[q] = _UNREACHED if f else _BLOCKED
            how[q] = -1
    for b in range(ring_mask + 1):
        head[b] = -1
    remaining = 0
    for i in range(nstop):
        s = stop[i]
        if cellp[s] & 3 == 1:
            cellp[s] |= 2
            remaining += 1

    dist[src] = 0.0
    head[0] = src
    link[2 * src] = -1
    link[2 * src + 1] = -1
    count = 1
    cur = 0
    while count > 0:
        slot = cur & ring_mask
        u = head[slot]
        while u == -1:
            cur += 1
            slot = cur & ring_mask
            u = head[slot]
        # pop the head of the lowest non-empty bucket: settled, its value is final
        nu = link[2 * u]
        head[slot] = nu
        if nu != -1:
            link[2 * nu + 1] = -1
        count -= 1
        du = dist[u]
        dist[u] = -du
        cu = cellp[u]
        if nstop > 0 and cu & 2:
            remaining -= 1
            if remaining == 0:
                break
        vu = 0.0 if binary else vp[u]
        su = (cu >> 2) & 1
        for k in range(nmove):
            w = u + offsets[k]
            dw = dist[w]
            if dw <= 0.0:  # wall, settled, or the target itself
                continue
            # the first moves are the orthogonal ones, without guards (see move_tables)
            if k >= nguardless and (cellp[u + guard1[k]] == 0 or cellp[u + guard2[k]] == 0):
                continue
            if binary:
                cost = table[3 * k + su + ((cellp[w] >> 2) & 1)]
            else:
                # docs/model.md §4 edge cost, written in exactly this order so that an independent
                # implementation gets the same bits
                cost = lengths[k] * (1.0 + eta * (vu + vp[w]) / 2.0)
            nd = du + cost
            if nd < dw:
                nb = np.int64(nd * inv_width)
                if dw != _UNREACHED:
                    ob = np.int64(dw * inv_width)
                    if ob == nb:
                        # same bucket: the order inside a bucket does not matter
                        dist[w] = nd
                        how[w] = k
                        continue
                    # unlink w from its old bucket
                    nw = link[2 * w]
                    pw = link[2 * w + 1]
                    if pw == -1:
                        head[ob & ring_mask] = nw
                    else:
                        link[2 * pw] = nw
                    if nw != -1:
                        link[2 * nw + 1] = pw
                else:
                    count += 1
                dist[w] = nd
                how[w] = k
                s2 = nb & ring_mask
                h2 = head[s2]
                link[2 * w] = h2
                link[2 * w + 1] = -1
                if h2 != -1:
                    link[2 * h2 + 1] = w
                head[s2] = w

    out_d = np.empty(ny * nx)
    out_p = np.empty(ny * nx, np.int64)
    for iy in range(ny):
        row = (iy + pad) * width + pad
        for ix in range(nx):
            q = row + ix
            i = iy * nx + ix
            # settled cells hold -value, queued ones (early exit) +value, blocked -inf,
            # unreached +inf; the cells never reached by a move (those, and the target)
            # kept how = -1
            out_d[i] = abs(dist[q])
            k = how[q]
            out_p[i] = -1 if k < 0 else i - back[k]
    return out_d, out_p


_workspace = threading.local()


def _buffers(n: int, ring: int):
    """Per-thread scratch arrays of the bucket kernel for a padded size ``n``.

    Reused while ``n`` and the ring length stay the same: one set per thread, so concurrent
    solves never share one (a forked process gets its own copy). The kernel re-initialises
    them on every call, and the arrays it returns are always fresh, never these, so callers
    may keep them. The set holds about 26 bytes per cell (26 MB at 1000 x 1000) for the
    life of the thread; a solve on another shape replaces it.
    """
    ws = getattr(_workspace, "bufs", None)
    if ws is None or ws[0] != (n, ring):
        ws = (
            (n, ring),
            np.empty(n, np.uint8),
            np.empty(n, np.float64),
            np.empty(n, np.float64),
            np.empty(n, np.int8),
            np.empty(2 * n, np.int32),
            np.empty(ring, np.int32),
        )
        _workspace.bufs = ws
    return ws[1:]


def dijkstra_grid(free, v, eta, h, target_cell, backend="dijkstra8", *, stop_cells=None):
    """Cheapest-path values to one target cell on the implicit grid graph of docs/model.md §4.

    The graph is undirected, so the value at a cell ``s`` is both the cost from ``s`` to the
    target and the distance of ``s`` from the target; the solve starts at the target.

    Parameters
    ----------
    free
        ``(ny, nx)`` bool mask of walkable cells.
    v
        ``(ny, nx)`` visibility indicator (bool or float; read as float64), finite and
        ``>= 0`` everywhere. A bool mask is used as it is (no float copy; its edge costs
        come from a table of the three possible ``v(a) + v(b)``, with the same bits).
    eta
        Exposure weight, finite and ``>= 0``.
    h
        Cell side (m).
    target_cell
        ``(iy, ix)`` of the target; must be free.
    backend
        ``"dijkstra4"``, ``"dijkstra8"`` or ``"dijkstra16"``.
    stop_cells
        Optional iterable of ``(iy, ix)`` cells. When given, the search stops as soon as
        every free one of them has been settled. Their values (and those of every cell
        settled before them) are then final; every other finite value is only an upper
        bound (a real path's cost: its predecessor chain still leads to the target with
        exactly that cost), and cells never reached are ``inf``. Default: full solve.

    Returns
    -------
    values : float64 array (ny, nx)
        Path cost to the target, ``inf`` where blocked or unreachable.
    pred : int64 array (ny, nx)
        Row-major flat index of the next cell toward the target, ``-1`` at the target and
        at cells without a path.

    Notes
    -----
    Two exact queues: for moderate ``eta`` (see :data:`MAX_BUCKET_SPAN`) a bucket queue
    (Dial's algorithm, buckets half the cheapest edge wide, so every pop is settled), else
    the 4-ary indexed heap. Both give the same, exact Dijkstra values; where two
    predecessors give a cell exactly the same value, they may pick different ones. Both
    arrays returned are fresh (the kernels' scratch space is reused per thread).
    """
    free = np.ascontiguousarray(free, dtype=bool)
    ny, nx = free.shape
    v = np.asarray(v)
    if v.dtype != np.bool_:
        # a bool v (the evaluator's coverage) is read as 0.0 / 1.0 by the kernel itself,
        # which saves a float copy of the plan; anything else is converted here
        v = np.asarray(v, dtype=np.float64)
    v = np.ascontiguousarray(v)
    if v.shape != free.shape:
        raise ValueError(f"v has shape {v.shape}, expected {free.shape}")
    # negative or nan costs would silently break Dijkstra's invariant
    if v.dtype != np.bool_ and v.size and not (np.all(np.isfinite(v)) and v.min() >= 0.0):
        raise ValueError("v must be finite and >= 0")
    eta = float(eta)
    if not (math.isfinite(eta) and eta >= 0.0):
        raise ValueError(f"eta must be finite and >= 0, got {eta!r}")
    if not (math.isfinite(h) and h > 0.0):
        raise ValueError(f"h must be finite and > 0, got {h!r}")
    ty, tx = (int(c) for c in target_cell)
    if not (0 <= ty < ny and 0 <= tx < nx):
        raise ValueError(f"target cell {target_cell!r} lies outside the {ny}x{nx} grid")
    if not free[ty, tx]:
        raise ValueError(f"target cell {target_cell!r} is blocked")
    width = nx + 2 * PAD
    offsets, g1, g2, lengths = move_tables(backend, float(h), width)
    if stop_cells is None:
        stop = np.zeros(0, np.int64)
    else:
        cells = np.asarray(list(stop_cells), dtype=np.int64).reshape(-1, 2)
        if np.any((cells < 0) | (cells >= np.array([ny, nx]))):
            raise ValueError("a stop cell lies outside the grid")
        stop = (cells[:, 0] + PAD) * width + cells[:, 1] + PAD
    src = (ty + PAD) * width + tx + PAD
    # unpadded flat offset of each move, to turn "reached by move k" into a predecessor
    back = np.array([dy * nx + dx for dx, dy, _, _ in MOVES[backend]], np.int64)

    # bucket queue when the ring it needs is short (always, for moderate eta)
    vmax = 1.0 if v.dtype == np.bool_ else (float(v.max()) if v.size else 0.0)
    cmin = float(lengths.min())  # the cheapest possible edge: v = 0 at both ends
    cmax = float(lengths.max()) * (1.0 + eta * (vmax + vmax) / 2.0)
    inv_width = 2.0 / cmin
    span = cmax * inv_width
    if math.isfinite(span) and span <= MAX_BUCKET_SPAN:
        ring = 1 << max(4, int(span + 3.0).bit_length())
        n = (ny + 2 * PAD) * width
        dist, pred = _bucket_kernel(
            free, v, v.dtype == np.bool_, offsets, g1, g2, lengths, back, eta, src, stop,
            stop.size, PAD, inv_width, ring - 1, *_buffers(n, ring),
        )  # fmt: skip
        return dist.reshape(ny, nx), pred.reshape(ny, nx)

    # the padding ring is blocked, so every neighbour and guard lookup stays in the array
    freep = np.zeros((ny + 2 * PAD, width), np.uint8)
    freep[PAD:-PAD, PAD:-PAD] = free
    vp = np.zeros((ny + 2 * PAD, width), np.float64)
    vp[PAD:-PAD, PAD:-PAD] = v
    dist, pred = _dijkstra_kernel(
        freep.ravel(),
        vp.ravel(),
        offsets,
        g1,
        g2,
        lengths,
        back,
        eta,
        src,
        stop,
        stop.size,
        ny,
        nx,
        PAD,
    )
    return dist.reshape(ny, nx), pred.reshape(ny, nx)


def solve_graph(free, v, eta, grid, target_cell, backend="dijkstra8", *, stop_cells=None):
    """:class:`~placement.hj.field.ValueField` of a graph backend (see :func:`dijkstra_grid`).

    Parameters
    ----------
    free, v, eta, target_cell, backend, stop_cells
        As for :func:`dijkstra_grid`.
    grid
        :class:`~placement.grid.Grid`; ``free`` and ``v`` must have its shape.

    Returns
    -------
    ValueField
        With ``predecessors`` set, so ``path`` and ``path_cells`` follow the chain.
    """

    free = np.asarray(free, dtype=bool)
    if free.shape != grid.shape:
        raise ValueError(f"free has shape {free.shape}, grid is {grid.shape}")
    values, pred = dijkstra_grid(free, v, eta, grid.h, target_cell, backend, stop_cells=stop_cells)
    data = {
        "eta": float(eta),
        "stop_cells": None
        if stop_cells is None
        else tuple((int(a), int(b)) for a, b in stop_cells),
    }
    return ValueField(
        values, tuple(target_cell), backend, grid, predecessors=pred, data=data, copy=False
    )


# ---------------------------------------------------------------------- goal-directed solves
# The evaluator needs u only at each pair's start, so it runs A* from the target toward the
# starts instead of growing a Dijkstra disc until the farthest start is settled.
#
# Exactness. The value of a cell is the fixpoint of d(w) = min over neighbours p of
# fl(d(p) + c(p, w)), which is unique because fl(a + c) is monotone in a and exceeds a for
# every arc; any label-setting or label-correcting method that stops only when no label can
# fall any more computes the same bits, whatever the order or the ties. A* pops cells in order
# of f = g + H, H the exact distance to the nearest start under a coverage ``base`` that every
# solved v contains (the fixed cameras'; nothing seen by default). An arc costs no less under
# v than under base, so H is admissible and consistent, and it knows the walls, which the
# move-set distance (octile and its kin) does not. On annealing layouts A* pops about 0.37 of
# the free cells per target on concourse where the early-exit Dijkstra settles 0.84, and 0.8
# against 0.98 on office (eta = 2, whose paths detour round the cameras). H is scaled by
# (1 - HEURISTIC_SLACK) so that consistency holds with a margin of ``HEURISTIC_SLACK`` times
# each arc's cost, many orders of magnitude above the round-off of the keys; a popped cell's
# label is then its exact value, and a cell improved after its pop (never, in practice) is
# simply queued again. Cells from which no start can be reached (H = inf) are never queued.
#
# Paths. The path of a pair is *canonical*: from the start, repeatedly step to the neighbour
# whose value plus the arc cost (same expression, same bits) is the current cell's value,
# the one that advances furthest toward the target among several (see _canonical_next).
# That depends only on the exact values, never on the order a solver settled cells in, so
# A*, the early-exit Dijkstra and the full solve give the same path. Every neighbour that can
# pass the test is settled before the last start is popped (its f is below the start's value
# by at least the margin), so the walk reads exact values.
#
# Incremental calls. A search reads v only at the cells it pops and their neighbours. When no
# cell whose v changed since the coverage its record was searched on (``vref``) is among
# them, the search would repeat itself step for step, and its result is kept (see
# _astar_kernel); the record then holds for this v too. Second rule: when the cells that lost
# their view are all unread and those that gained one all lie off the target's paths, the
# values and paths are still the record's, though the search would differ: the losses alone
# leave the search as it was (first rule), and then a gain off every path leaves each path's
# cost as it was while no other path gets cheaper, so every path cell keeps its value (the
# value is monotone in v), a neighbour attains a path cell's value under the new v only if it
# did before, and the canonical step, which still attains, stays the first choice. The record
# keeps its own ``vref`` then, and later calls compare against that.
#
# Dial's queue. Per settled cell A* costs about 1.8 times Dial's early-exit Dijkstra (the
# heap against O(1) buckets), so a target whose A* settles most of what it can reach is
# searched with Dial's queue instead (_dial_search), and back with A* when A* would settle
# under half as many (counted exactly on the settled labels). Both are exact, so values and
# canonical paths do not depend on the choice.
#
# Two-way search. Where the cameras make the direct route dear, the heuristic (which knows
# only the fixed cameras) is far below the true cost and A* from the target settles most of
# the plan; on concourse's platform-2 pair A* from the *start* toward the target (heuristic:
# the target's base distance) settles 0.22 of the free cells where the one from the target
# settles 0.56. For a target searched toward a single start, phase 1 runs that A* from the
# start s to the target t (in buckets, as below): its popped cells S get start-rooted labels
# d1, exact on every near-cheapest cell (defined below) and upper bounds at worst on others
# (which only prune more where phase 2 needs nothing). Phase 2 is Dial's Dijkstra from t pruned by them (_dial_bounded): a cell is
# queued only when its tentative value plus (1 - HEURISTIC_SLACK) d1 (inf outside S) is
# below ub = d1(t) (1 + 1e-8). Values come from phase 2, so the start's value is a sum in the
# target-rooted order like every other solve's. Why it is the full solve's: call a cell
# near-cheapest when the cheapest paths through it cost at most the start's value plus the
# round-off of a sum (about 1e-12 relative). Every near-cheapest x other than t has
# d_s(x) + (1 - slack) h_t(x) below d1(t) by about slack * h_t(x), far above the round-off,
# so phase 1 settles it with its exact label (the argument of A* in buckets below, from the
# other end): S holds every near-cheapest cell. Every near-cheapest cell w then passes phase 2's test once its
# label is exact (g(w) + (1 - slack) d1(w) < ub), and its cheapest predecessors are
# near-cheapest too, so by induction in Dijkstra's order its label is exact; the start's
# value, the minimum over paths of the target-rooted sum, is attained by a near-cheapest
# path, hence it is the full solve's. Other cells may keep upper bounds, which the canonical
# walk cannot mistake: a neighbour with an inflated label never attains (the value is
# monotone in its label), and one that truly attains is near-cheapest, hence exact. The
# record of cells read is phase 1's settled set (phase 2 settles a subset of it and reads v
# only next to it), so both reuse rules hold unchanged. ``auto`` measures each way per target
# (its pops; heap pops weighted 1.8 times bucket pops) and uses the cheaper, measuring the other again
# every TWOWAY_RETRY searches (one search of concourse's platform-2 pair: 0.56 of the plan
# by A* from the target, 0.22 in phase 1 and 0.11 in phase 2). Phase 1 in Dial's queue
# keyed by g alone, pruned by the cost of the recorded
# path under the new v, was measured and dropped: the recorded path often runs through the
# moved camera's new view, the bound is then far above the value, and the search settled
# more cells (1.1 times slower on concourse); the same held for the one-way A*.
#
# A* in buckets. With ``auto`` and ``twoway``, A* (one-way, and phase 1) keeps its queue in
# Dial's buckets (half the cheapest arc wide) keyed by f = g + H (_astar_buckets) instead of
# the heap. A consistent H never lets a key fall along an arc, but a key may stay in its
# bucket, so the order inside a bucket is not the order of f and a cell popped early may
# still improve through another cell of the same bucket: it is then queued again (label
# correcting). The search stops once every bucket up to that of the largest value among its
# starts is empty. Then every cell whose exact key lies in those buckets has been expanded
# with its exact label: along its cheapest path the keys do not fall, so each cell of the
# path is pushed with its exact label into one of those buckets after its predecessor was,
# and popped again later. That covers every near-cheapest cell (key below the starts' values
# by the heuristic's margin), so the walk reads exact values as before. (A cell popped from
# the last, unfinished bucket may keep an upper bound; it is no near-cheapest cell, and the
# walk cannot mistake an inflated label, see Paths.) On the concourse replay it made the
# searches 1.6 times faster than the heap (O(1) pushes and pops; re-expansions are about a
# tenth of the pops). The previous attempt, a heap inside each bucket, was no faster
# (0.92-1.08 times). A reached cell is queued unless its back link marks it popped (no
# in-queue flags), and the bucket searches index through unsigned ints (``_U``): 52-56 ns
# per pop became 41 on the concourse replay, with the same pops (docs/solvers.md).
#
# A full dynamic repair of the
# shortest-path tree (invalidate the subtrees behind costlier arcs, propagate the cheaper
# ones) was measured first and not built: on concourse annealing steps 59 % of the cells A*
# pops change their value (and 59 % of the whole field), so a repair would touch as many
# cells as the search, at a higher cost per cell.

MAX_BOXES = 4
"""The most boxes :meth:`GoalSolver.solve` takes for its changed-cell scan: an annealing
step moves one or two cameras, each with the box of its old and of its new scope; a caller
with more merges them (the evaluator's ``_dirty``)."""

SPLIT_RATIO = 1.0
"""The evaluator's ``GoalSolver`` ``split``: two starts of a target are searched together
when they are nearer each other than the nearer of them is to the target. Measured on the
SA replays: searching apart the starts of the ``site`` targets (pairwise ratios 1.1-2.5)
made its searches 4 times faster; searching apart office's two starts of one target (ratio
0.76) made them 1.4 times slower."""

SEARCHES = ("auto", "astar", "dial", "twoway", "oneway")
"""How :class:`GoalSolver` searches each target: ``auto`` picks per target between the
one-way search (A* in buckets or Dial's queue, from its previous search, see
``_dial_search``) and, for a target searched toward a single start, the two-way search (see
the notes above), by the cells each settled when last measured; ``oneway`` is the policy
before those two (heap A* or Dial's queue, no two-way search); ``astar`` (heap) and
``dial`` fix one, ``twoway`` the two-way search (tests compare them all)."""

TWOWAY_RETRY = 16
"""``auto``: a target's searches between two measurements of the way (one-way or two-way)
it does not use."""

HEURISTIC_SLACK = 1e-6
"""Relative amount by which the A* heuristic is shrunk (see the notes above)."""

_U = np.uintp
# An index cast to unsigned: numba then emits no wraparound code for a negative index (two
# instructions and a live array length per access, which also crowd the registers). The
# hot loops of the bucket searches index through it; measured on the concourse SA replay,
# 58 -> 46 ns per pop of A* in buckets.

class GraphPlan:
    """Move tables of one grid and graph backend, built once and reused by every solve.

    Parameters
    ----------
    free
        ``(ny, nx)`` bool mask of walkable cells.
    backend
        ``"dijkstra4"``, ``"dijkstra8"`` or ``"dijkstra16"``.
    h
        Cell side (m).

    Attributes
    ----------
    legal : uint16 array (ny * nx,)
        Bit ``k`` set when move ``k`` of ``MOVES[backend]`` is allowed from the cell (both
        ends and every guard cell free, inside the grid). Blocked cells have no bits.
    offsets : int64 array (k,)
        Unpadded row-major flat offset of each move.
    lengths : float64 array (k,)
        Move lengths in metres, bit-identical to :func:`move_tables`.
    """

    def __init__(self, free, backend: str, h: float):
        if backend not in MOVES:
            raise ValueError(f"unknown graph backend {backend!r}; choose from {GRAPH_BACKENDS}")
        free = np.ascontiguousarray(free, dtype=bool)
        if len(MOVES[backend]) > 16:  # pragma: no cover - the move sets have 4, 8, 16 moves
            raise ValueError("at most 16 moves fit the legality mask")
        ny, nx = free.shape
        self.shape = (ny, nx)
        self.backend = backend
        self.h = float(h)
        _, _, _, self.lengths = move_tables(backend, self.h, nx + 2 * PAD)
        self.offsets = np.array([dy * nx + dx for dx, dy, _, _ in MOVES[backend]], np.int64)
        # (dx, dy) per move, for the canonical tie-break (see _canonical_next)
        self.align = np.array([(dx, dy) for dx, dy, _, _ in MOVES[backend]], np.float64).ravel()
        iy, ix = np.mgrid[0:ny, 0:nx]
        legal = np.zeros((ny, nx), np.uint16)

        def ok(dx, dy):
            jx, jy = ix + dx, iy + dy
            inside = (jx >= 0) & (jx < nx) & (jy >= 0) & (jy < ny)
            out = np.zeros((ny, nx), bool)
            out[inside] = free[jy[inside], jx[inside]]
            return out

        for k, (dx, dy, _, guard) in enumerate(MOVES[backend]):
            m = free & ok(dx, dy)
            for gx, gy in guard:
                m &= ok(gx, gy)
            legal[m] |= np.uint16(1 << k)
        self.legal = legal.ravel()
        self.free = free


@njit(cache=True, inline="always")
def _canonical_next(g, vb, legal, offsets, table, align, nx, src, u):
    """The canonical predecessor of ``u``: -1 when no neighbour attains its value.

    Among the neighbours ``w`` with ``g[w] + cost(w, u) == g[u]`` (the cost written as the
    solves write it), the one whose move ``m`` advances furthest toward the target (largest
    ``m . r``, ``r`` from ``u`` to the target, in cells; the first in move order on a tie).
    A function of the exact values alone, so every exact solve gives the same path.
    """
    gu = g[_U(u)]
    lm = legal[_U(u)]
    vu = np.int64(vb[_U(u)])
    uy = u // nx
    ry = src // nx - uy
    rx = (src - (src // nx) * nx) - (u - uy * nx)
    best = -1
    score = -np.inf
    for k in range(offsets.size):
        if (lm >> k) & 1:
            w = u + offsets[_U(k)]
            gw = g[_U(w)]
            if gw < gu and gw + table[_U(3 * k + vu + vb[_U(w)])] == gu:
                sc = align[2 * k] * rx + align[2 * k + 1] * ry
                if sc > score:
                    score = sc
                    best = w
    return best


@njit(cache=True)
def _walk(g, vb, legal, offsets, table, align, nx, src, s, out, at):
    """Canonical path from ``s`` to ``src`` into ``out[at:]``; returns its length (0: none)."""
    if not g[s] < np.inf:
        return 0
    u = s
    out[at] = u
    n = 1
    limit = g.size
    while u != src:
        nxt = _canonical_next(g, vb, legal, offsets, table, align, nx, src, u)
        if nxt < 0 or n >= limit:
            return -1
        u = nxt
        out[at + n] = u
        n += 1
    return n


@njit(cache=True)
def _dial_search(legal, vb, offsets, table, src, hh, g, isstart, remaining, popped, plist,
                 touched, link, head, ring_mask, inv_width):  # fmt: skip
    """Dial's early-exit Dijkstra from ``src`` until every start is settled (see the notes).

    Buckets are half the cheapest arc wide, so every cell popped from the lowest non-empty
    bucket is settled with its exact value (the argument of the bucket kernel above); cells
    from which no start can be reached (``hh`` inf) are never queued, as in A*. Writes the
    labels into ``g``, the cells it reached into ``touched`` and the settled ones into
    ``popped`` / ``plist``; returns ``(settled, reached)``.
    """
    nmove = offsets.size
    for b in range(ring_mask + 1):
        head[b] = -1
    g[src] = 0.0
    touched[0] = src
    ntouch = 1
    npop = 0
    head[0] = src
    link[2 * src] = -1
    link[2 * src + 1] = -1
    count = 1
    cur = 0
    while count > 0:
        slot = _U(cur & ring_mask)
        u = head[slot]
        while u == -1:
            cur += 1
            slot = _U(cur & ring_mask)
            u = head[slot]
        uu = _U(u)
        nu = link[2 * uu]
        head[slot] = nu
        if nu != -1:
            link[_U(2 * nu + 1)] = -1
        count -= 1
        popped[uu] = 1
        plist[_U(npop)] = u
        npop += 1
        if isstart[uu] == 1:
            isstart[uu] = 2
            remaining -= 1
            if remaining == 0:
                break
        gu = g[uu]
        lm = legal[uu]
        tu = np.int64(vb[uu])
        for k in range(nmove):
            if (lm >> k) & 1:
                w = _U(u + offsets[_U(k)])
                if popped[w]:
                    continue
                nd = gu + table[_U(3 * k + tu + vb[w])]
                gw = g[w]
                if nd < gw:
                    if hh[w] == np.inf:  # no start beyond w: never worth queueing
                        continue
                    nb = np.int64(nd * inv_width)
                    if gw == np.inf:
                        touched[_U(ntouch)] = w
                        ntouch += 1
                        count += 1
                    else:
                        ob = np.int64(gw * inv_width)
                        if ob == nb:
                            # same bucket: the order inside a bucket does not matter
                            g[w] = nd
                            continue
                        nw = link[2 * w]
                        pw = link[2 * w + 1]
                        if pw == -1:
                            head[_U(ob & ring_mask)] = nw
                        else:
                            link[_U(2 * pw)] = nw
                        if nw != -1:
                            link[_U(2 * nw + 1)] = pw
                    g[w] = nd
                    s2 = _U(nb & ring_mask)
                    h2 = head[s2]
                    link[2 * w] = h2
                    link[2 * w + 1] = -1
                    if h2 != -1:
                        link[_U(2 * h2 + 1)] = w
                    head[s2] = w
    return npop, ntouch


@njit(cache=True)
def _astar_buckets(legal, vb, offsets, table, src, hs, g, touched, popped, plist, npop,
                   link, head, ring_mask, inv_width, stops):  # fmt: skip
    """A* from ``src`` in Dial's buckets keyed by ``g + hs`` (label-correcting), to ``stops``.

    The keys of a consistent heuristic never fall along an arc, but may stay in the same
    bucket, so a cell popped from a bucket may still improve through another cell of it:
    it is then queued again. Once every bucket up to that of the largest label among the
    ``stops`` (``hs`` is 0 there) is empty, every cell whose key lies there has been expanded
    with its exact label (by induction along its cheapest path, whose keys do not fall);
    the search stops there, so every near-cheapest cell (key below the stops' values by the
    heuristic's margin) is settled with its exact value; a cell popped from the last bucket
    may keep an upper bound (see the notes above). Labels go into ``g``, the reached
    cells into ``touched``, the popped ones into ``popped`` / ``plist`` from ``npop`` on.
    A reached cell is in the queue unless its back link is -2 (set when it is popped): no
    in-queue flags to keep or reset. Returns ``(npop, ntouch, pops)``, ``pops`` counting
    re-expansions too.
    """
    nmove = offsets.size
    for b in range(ring_mask + 1):
        head[b] = -1
    g[src] = 0.0
    touched[0] = src
    ntouch = 1
    cur = np.int64(hs[src] * inv_width)
    head[cur & ring_mask] = src
    link[2 * src] = -1
    link[2 * src + 1] = -1
    count = 1
    pops = 0
    while count > 0:
        slot = _U(cur & ring_mask)
        u = head[slot]
        while u == -1:
            cur += 1
            slot = _U(cur & ring_mask)
            u = head[slot]
        top = 0.0
        for i in range(stops.size):
            gs = g[_U(stops[i])]
            if gs > top:
                top = gs
        if top < np.inf and cur > np.int64(top * inv_width):
            break
        uu = _U(u)
        nu = link[2 * uu]
        head[slot] = nu
        if nu != -1:
            link[_U(2 * nu + 1)] = -1
        link[2 * uu + 1] = -2  # out of the queue
        count -= 1
        pops += 1
        if popped[uu] == 0:
            popped[uu] = 1
            plist[_U(npop)] = u
            npop += 1
        gu = g[uu]
        lm = legal[uu]
        tu = np.int64(vb[uu])
        for k in range(nmove):
            if (lm >> k) & 1:
                w = _U(u + offsets[_U(k)])
                nd = gu + table[_U(3 * k + tu + vb[w])]
                gw = g[w]
                if nd < gw:
                    hw = hs[w]
                    if hw == np.inf:  # no stop beyond w
                        continue
                    nb = np.int64((nd + hw) * inv_width)
                    if gw == np.inf:  # reached for the first time
                        touched[_U(ntouch)] = w
                        ntouch += 1
                        count += 1
                    elif link[2 * w + 1] == -2:  # popped before: queued again
                        count += 1
                    else:
                        ob = np.int64((gw + hw) * inv_width)
                        if ob == nb:
                            g[w] = nd
                            continue
                        nw = link[2 * w]
                        pw = link[2 * w + 1]
                        if pw == -1:
                            head[_U(ob & ring_mask)] = nw
                        else:
                            link[_U(2 * pw)] = nw
                        if nw != -1:
                            link[_U(2 * nw + 1)] = pw
                    g[w] = nd
                    s2 = _U(nb & ring_mask)
                    h2 = head[s2]
                    link[2 * w] = h2
                    link[2 * w + 1] = -1
                    if h2 != -1:
                        link[_U(2 * h2 + 1)] = w
                    head[s2] = w
    return npop, ntouch, pops


@njit(cache=True)
def _dial_bounded(legal, vb, offsets, table, src, hs, ub, g, isstart, remaining, stop, touched,
                  pos, mark, popped, plist, npop, link, head, ring_mask, inv_width):  # fmt: skip
    """Dial's Dijkstra from ``src`` pruned by a heuristic and an upper bound (A* in buckets).

    A cell ``w`` is queued only when its tentative value plus ``hs[w]`` (a lower bound of
    its distance to the goal, consistent or exact, inf where there is none) is below ``ub``,
    an upper bound of the goal's value: every cell of a near-cheapest path passes, with its
    cheapest predecessors before it, so its label is the full solve's, and every settled
    label is exact where ``hs`` is consistent (see the notes above). Stops when the cell
    ``stop`` is settled or, for ``stop < 0``, when the ``remaining`` starts (``isstart``) are.
    Labels go into ``g``, the reached cells into ``touched``; ``pos`` marks settled cells
    with -3 (the caller resets it through ``touched``); with ``mark``, settled cells are
    also recorded in ``popped`` / ``plist`` from ``npop`` on. Returns ``(settled, reached)``.
    """
    nmove = offsets.size
    for b in range(ring_mask + 1):
        head[b] = -1
    g[src] = 0.0
    touched[0] = src
    ntouch = 1
    nset = 0
    head[0] = src
    link[2 * src] = -1
    link[2 * src + 1] = -1
    count = 1
    cur = 0
    while count > 0:
        slot = _U(cur & ring_mask)
        u = head[slot]
        while u == -1:
            cur += 1
            slot = _U(cur & ring_mask)
            u = head[slot]
        uu = _U(u)
        nu = link[2 * uu]
        head[slot] = nu
        if nu != -1:
            link[_U(2 * nu + 1)] = -1
        count -= 1
        pos[uu] = -3
        nset += 1
        if mark and popped[uu] == 0:
            popped[uu] = 1
            plist[_U(npop)] = u
            npop += 1
        if stop >= 0:
            if u == stop:
                break
        elif isstart[uu] == 1:
            isstart[uu] = 2
            remaining -= 1
            if remaining == 0:
                break
        gu = g[uu]
        lm = legal[uu]
        tu = np.int64(vb[uu])
        for k in range(nmove):
            if (lm >> k) & 1:
                w = _U(u + offsets[_U(k)])
                if pos[w] == -3:
                    continue
                nd = gu + table[_U(3 * k + tu + vb[w])]
                gw = g[w]
                if nd < gw:
                    if not nd + hs[w] < ub:  # on no near-cheapest path
                        continue
                    nb = np.int64(nd * inv_width)
                    if gw == np.inf:
                        touched[_U(ntouch)] = w
                        ntouch += 1
                        count += 1
                    else:
                        ob = np.int64(gw * inv_width)
                        if ob == nb:
                            g[w] = nd
                            continue
                        nw = link[2 * w]
                        pw = link[2 * w + 1]
                        if pw == -1:
                            head[_U(ob & ring_mask)] = nw
                        else:
                            link[_U(2 * pw)] = nw
                        if nw != -1:
                            link[_U(2 * nw + 1)] = pw
                    g[w] = nd
                    s2 = _U(nb & ring_mask)
                    h2 = head[s2]
                    link[2 * w] = h2
                    link[2 * w + 1] = -1
                    if h2 != -1:
                        link[_U(2 * h2 + 1)] = w
                    head[s2] = w
    return nset, ntouch


@njit(cache=True)
def _astar_kernel(legal, vb, u8, ints, i32, flt):
    """A*, Dial or two-way from each target toward its starts; canonical paths; see the notes.

    The arguments are packed (one array per dtype) because the call itself, on a small
    plan, would otherwise cost more than the search.

    * ``u8`` (uint8): ``isstart`` (n, 0), the coverage of the previous call ``vlast`` (n),
      then one ``popped`` flag array (n) per target (1 popped, 2 popped and on a path), then
      per target the coverage ``vref`` (n) its record was searched on, a scratch mark (n).
    * ``ints`` (int64): ``nmove, n, T, m, nx, reuse``; the move offsets; the ``T`` targets;
      the ``T + 1`` start pointers; the ``m`` starts; the ``m`` path lengths; per target,
      whether its previous search is on record and how many cells it popped; ``searched``
      per target; per target the search (``mode``: 0 A*, 1 Dial) and the most cells it can
      settle; the Dial ring's mask (0: no Dial); per target whether ``vref`` is ``vlast``;
      the policy (index in :data:`SEARCHES`); per target the length of its dirty list; per
      target the way it is searched (``way``: 0 one-way, 1 two-way), the weighted cells each
      way settled when last measured (``cost1``, ``cost2``; -1 never) and the searches since
      the other way was last measured (``age``).
    * ``i32``: ``pos`` (n, -1), ``touched`` (n), ``hnode`` (n + 1), ``changed`` (n), the
      path buffer (``m * n``: start ``j``'s path at ``j * n``), one popped list (n) per
      target, one dirty list (n) per target (where ``v`` differed from ``vref`` at the
      previous call, for a record that is not current), Dial's bucket links (2 n) and ring
      heads, the two-way search's phase-1 touched list (n).
    * ``flt``: ``g`` (n, inf), ``hkey`` (n + 1), the ``3 nmove`` arc-cost table, ``2 nmove``
      move directions, the ``m`` values, the ``T`` heuristic fields (already shrunk; inf
      where no start can be reached), Dial's inverse bucket width, the phase-1 labels ``g1``
      (n, inf), and with a two-way policy the ``T`` targets' base distances (shrunk; inf for
      a target with several starts).

    Reuse (``reuse`` = 1): the two rules of the notes above. Returns ``(status, searched,
    values, paths, ptr)``: status -1 if a walk failed (a label was not exact), else 0; how
    many targets were searched (the others kept); and fresh output arrays, the starts' paths
    one after another with their pointers.
    """
    nmove = ints[0]
    n = ints[1]
    T = ints[2]
    m = ints[3]
    nx = ints[4]
    reuse = ints[5]
    o = 6
    offsets = ints[o : o + nmove]
    o += nmove
    targets = ints[o : o + T]
    o += T
    start_ptr = ints[o : o + T + 1]
    o += T + 1
    starts = ints[o : o + m]
    o += m
    path_len = ints[o : o + m]
    o += m
    have = ints[o : o + T]
    o += T
    npopped = ints[o : o + T]
    o += T
    searched = ints[o : o + T]
    o += T
    mode = ints[o : o + T]
    o += T
    ncells = ints[o : o + T]
    o += T
    ring_mask = ints[o]
    o += 1
    current = ints[o : o + T]
    o += T
    policy = ints[o]
    o += 1
    ndirty = ints[o : o + T]
    o += T
    way = ints[o : o + T]
    o += T
    cost1 = ints[o : o + T]
    o += T
    cost2 = ints[o : o + T]
    o += T
    age = ints[o : o + T]
    o += T
    # the boxes (rows r0:r1, columns c0:c1 each) outside which v equals the previous
    # call's (the caller's promise; the whole plan unless it knows better)
    nbox = ints[o]
    boxes = ints[o + 1 : o + 1 + 4 * nbox]
    isstart = u8[0:n]
    vlast = u8[n : 2 * n]
    mark = u8[(2 + 2 * T) * n : (3 + 2 * T) * n]
    pos = i32[0:n]
    touched = i32[n : 2 * n]
    hnode = i32[2 * n : 3 * n + 1]
    changed = i32[3 * n + 1 : 4 * n + 1]
    paths = i32[4 * n + 1 : 4 * n + 1 + m * n]
    plist0 = 4 * n + 1 + m * n
    dirty0 = plist0 + T * n
    link0 = dirty0 + T * n
    link = i32[link0 : link0 + 2 * n]
    head = i32[link0 + 2 * n : link0 + 2 * n + ring_mask + 1]
    touched1 = i32[link0 + 2 * n + ring_mask + 1 : link0 + 3 * n + ring_mask + 1]
    g = flt[0:n]
    hkey = flt[n : 2 * n + 1]
    f = 2 * n + 1
    table = flt[f : f + 3 * nmove]
    f += 3 * nmove
    align = flt[f : f + 2 * nmove]
    f += 2 * nmove
    values = flt[f : f + m]
    f += m
    inv_width = flt[f + T * n]
    g1 = flt[f + T * n + 1 : f + T * n + 1 + n]
    fb = f + T * n + 1 + n  # the targets' shrunk base distances (two-way policies only)
    status = 0
    nchanged = 0
    for bi in range(nbox):
        # a cell in two boxes is listed once: the first scan brings vlast up to date
        c0 = boxes[4 * bi + 2]
        c1 = boxes[4 * bi + 3]
        for r in range(boxes[4 * bi], boxes[4 * bi + 1]):
            for q in range(r * nx + c0, r * nx + c1):
                if vb[_U(q)] != vlast[_U(q)]:
                    changed[_U(nchanged)] = q
                    nchanged += 1
                    vlast[_U(q)] = vb[_U(q)]
    for ti in range(T):
        src = targets[ti]
        hh = flt[f + ti * n : f + (ti + 1) * n]
        popped = u8[(2 + ti) * n : (3 + ti) * n]
        plist = i32[plist0 + ti * n : plist0 + (ti + 1) * n]
        j0 = start_ptr[ti]
        j1 = start_ptr[ti + 1]
        vref = u8[(2 + T + ti) * n : (3 + T + ti) * n]
        if reuse and have[ti]:
            # the cells whose v differs from the coverage the record was searched on: those
            # changed since the previous call, or, for a record kept by the second rule
            # (not current), its dirty list and those
            diff = changed
            ndiff = nchanged
            dl = i32[dirty0 + ti * n : dirty0 + (ti + 1) * n]
            if current[ti] == 0:
                # the cells that differed at the previous call (its dirty list) or changed
                # since, where v still differs from vref, each once
                diff = touched
                ndiff = 0
                for i in range(ndirty[ti] + nchanged):
                    q = dl[i] if i < ndirty[ti] else changed[i - ndirty[ti]]
                    if mark[q] == 0 and vb[q] != vref[q]:
                        mark[q] = 1
                        touched[ndiff] = q
                        ndiff += 1
                for i in range(ndiff):
                    mark[touched[i]] = 0
            same = True  # no changed cell read: the search itself would repeat
            kept = True  # or: losses of v unread, gains off every path (see the notes)
            for i in range(ndiff):
                c = _U(diff[i])
                near = popped[c] != 0
                if not near:
                    lm = legal[c]
                    for k in range(nmove):
                        if (lm >> k) & 1 and popped[_U(c + offsets[_U(k)])]:
                            near = True
                            break
                if vb[c] == 0:
                    if near:
                        same = False
                        kept = False
                        break
                else:
                    if near:
                        same = False
                    if popped[c] == 2:
                        kept = False
                        if not same:
                            break
            if same:
                # the record is the search on this v too
                for i in range(ndiff):
                    vref[diff[i]] = vb[diff[i]]
                current[ti] = 1
                searched[ti] = 0
                continue
            if kept:
                for i in range(ndiff):
                    dl[i] = diff[i]
                ndirty[ti] = ndiff
                current[ti] = 0
                searched[ti] = 0
                continue
            # to be searched: vref becomes v now (``touched`` is the search's from here on)
            for i in range(ndiff):
                vref[diff[i]] = vb[diff[i]]
            current[ti] = 1
        searched[ti] = 1
        for i in range(npopped[ti]):
            popped[_U(plist[i])] = 0
        npop = 0
        remaining = 0
        for j in range(j0, j1):
            s = starts[j]
            if isstart[s] == 0 and legal[s] != 0:
                isstart[s] = 1
                remaining += 1
        # the two-way search (phase 1 from the start, phase 2 from the target, see the
        # notes above): a single start, another cell than the target, reachable
        two = False
        if (
            (policy == 0 or policy == 3)
            and j1 - j0 == 1
            and ring_mask > 0
            and remaining == 1
            and starts[j0] != src
            and hh[src] < np.inf
        ):
            if policy == 3:
                two = True
            else:
                # the way measured cheaper; the other one again after TWOWAY_RETRY searches
                # (or when never measured), as the plan's cameras move on
                other = 1 - way[ti]
                if (cost1[ti] if other == 0 else cost2[ti]) < 0 or age[ti] >= TWOWAY_RETRY:
                    two = other == 1
                    age[ti] = 0
                else:
                    two = way[ti] == 1
                    age[ti] += 1
        dialed = (not two) and mode[ti] == 1 and remaining > 0 and hh[src] < np.inf
        if two:
            s0 = starts[j0]
            ht = flt[fb + ti * n : fb + (ti + 1) * n]
            npop, ntouch1, pops1 = _astar_buckets(
                legal, vb, offsets, table, s0, ht, g1, touched1, popped, plist, 0, link,
                head, ring_mask, inv_width, targets[ti : ti + 1],
            )  # fmt: skip
            d1 = g1[src]
            # popped: the value, shrunk (exact on every near-cheapest cell; a cell of the last
            # bucket may keep an upper bound, which only prunes more where phase 2 needs
            # nothing); reached but not popped: no heuristic (phase 2 never queues them)
            for i in range(ntouch1):
                q = _U(touched1[i])
                if popped[q]:
                    g1[q] = g1[q] * (1.0 - HEURISTIC_SLACK)
                else:
                    g1[q] = np.inf
            # an upper bound of the start's target-rooted value with room for the round-off
            # of two sums in different orders
            ub = d1 * (1.0 + 1e-8)
            npop2, ntouch = _dial_bounded(
                legal, vb, offsets, table, src, g1, ub, g, isstart, remaining, -1, touched,
                pos, False, popped, plist, 0, link, head, ring_mask, inv_width,
            )  # fmt: skip
            for i in range(ntouch):
                pos[_U(touched[i])] = -1
            for i in range(ntouch1):
                g1[_U(touched1[i])] = np.inf
            # heap pops cost about 1.8 times bucket pops (see the notes above)
            cost2[ti] = 55 * (pops1 + npop2)
            size = 0
        elif dialed:
            npop, ntouch = _dial_search(
                legal, vb, offsets, table, src, hh, g, isstart, remaining, popped, plist,
                touched, link, head, ring_mask, inv_width,
            )  # fmt: skip
            # back to A* when it would settle far fewer cells: those with g + h below the
            # last start's value (the settled labels are exact)
            top = 0.0
            for j in range(j0, j1):
                if g[starts[j]] < np.inf and g[starts[j]] > top:
                    top = g[starts[j]]
            fewer = 0
            for i in range(npop):
                q = plist[i]
                if g[q] + hh[q] < top:
                    fewer += 1
            if (policy == 0 or policy == 4) and 2 * fewer < npop:
                mode[ti] = 0
            size = 0
        else:
            g[src] = 0.0
            touched[0] = src
            ntouch = 1
            size = 0
        # auto and twoway run A* in buckets (_astar_buckets), the others in the heap below
        bucketed = (
            (policy == 0 or policy == 3)
            and not (dialed or two)
            and ring_mask > 0
            and remaining > 0
            and hh[src] < np.inf
        )
        pops = 0
        if bucketed:
            if remaining == j1 - j0:
                stops = starts[j0:j1]  # every start searched for (the common case)
            else:
                stops = np.empty(remaining, np.int64)
                i = 0
                for j in range(j0, j1):
                    if isstart[starts[j]] == 1:
                        stops[i] = starts[j]
                        isstart[starts[j]] = 3  # listed once
                        i += 1
                for i in range(remaining):
                    isstart[stops[i]] = 1
            npop, ntouch, pops = _astar_buckets(
                legal, vb, offsets, table, src, hh, g, touched, popped, plist, 0, link,
                head, ring_mask, inv_width, stops,
            )  # fmt: skip
        elif not dialed and not two and remaining > 0 and hh[src] < np.inf:
            hnode[0] = src
            hkey[0] = hh[src]
            pos[src] = 0
            size = 1
        while size > 0:
            u = hnode[0]
            size -= 1
            if size > 0:
                _sift_down(hnode, hkey, pos, size, hnode[size], hkey[size])
            pos[u] = -1
            if popped[u] == 0:
                popped[u] = 1
                plist[npop] = u
                npop += 1
            if isstart[u] == 1:
                isstart[u] = 2
                remaining -= 1
                if remaining == 0:
                    break
            gu = g[u]
            lm = legal[u]
            vu = vb[u]
            for k in range(nmove):
                if (lm >> k) & 1:
                    w = u + offsets[k]
                    nd = gu + table[3 * k + vu + vb[w]]
                    gw = g[w]
                    if nd < gw:
                        hw = hh[w]
                        if hw == np.inf:  # no start beyond w: never worth queueing
                            continue
                        if gw == np.inf:
                            touched[ntouch] = w
                            ntouch += 1
                        g[w] = nd
                        key = nd + hw
                        pw = pos[w]
                        if pw >= 0:
                            _sift_up(hnode, hkey, pos, pw, w, key)
                        else:
                            # new, or (round-off only) improved after its pop: queue it
                            _sift_up(hnode, hkey, pos, size, w, key)
                            size += 1
        for i in range(size):
            pos[hnode[i]] = -1
        # to Dial's queue when A* settles most of what it can reach: the heuristic then
        # saves fewer cells than the heap costs
        if (policy == 0 or policy == 4) and not (dialed or two) and (
            ring_mask > 0 and 10 * npop > 6 * ncells[ti]
        ):
            mode[ti] = 1
        if bucketed:
            cost1[ti] = 55 * pops
        elif not two:
            cost1[ti] = (55 if dialed else 100) * npop
        if cost1[ti] >= 0 and cost2[ti] >= 0:
            way[ti] = 1 if cost2[ti] < cost1[ti] else 0
        if popped[src] == 0:  # the walk reads v at the target too
            popped[src] = 1
            plist[npop] = src
            npop += 1
        have[ti] = 1
        for j in range(j0, j1):
            s = starts[j]
            values[j] = g[s]
            k = _walk(g, vb, legal, offsets, table, align, nx, src, s, paths, j * n)
            if k < 0:
                status = -1
                k = 0
            path_len[j] = k
            for i in range(k):
                # popped (the walk reads v there and next to it), and on a path
                c = paths[j * n + i]
                if popped[c] == 0:  # never, as the walk's cells are settled ones
                    plist[npop] = c
                    npop += 1
                popped[c] = 2
        npopped[ti] = npop
        # the record's coverage
        if current[ti] == 1:
            for i in range(nchanged):
                c = _U(changed[i])
                vref[c] = vb[c]
        else:
            for q in range(n):
                vref[q] = vb[q]
            current[ti] = 1
        for j in range(j0, j1):
            isstart[starts[j]] = 0
        for i in range(ntouch):
            g[_U(touched[i])] = np.inf
    # the outputs, fresh arrays (the workspace is kept for the next call): each start's
    # path one after another, their pointers, the values, and how many targets searched
    ptr = np.empty(m + 1, np.int64)
    ptr[0] = 0
    for j in range(m):
        ptr[j + 1] = ptr[j] + path_len[j]
    flat = np.empty(ptr[m], np.int32)
    for j in range(m):
        flat[ptr[j] : ptr[j + 1]] = paths[j * n : j * n + path_len[j]]
    nsearched = 0
    for ti in range(T):
        nsearched += searched[ti]
    return status, nsearched, values.copy(), flat, ptr


def _table(lengths, eta):
    # the three possible costs of each move on a 0/1 coverage, as every kernel computes them
    t = np.arange(3, dtype=np.float64)
    return (lengths[:, None] * (1.0 + eta * t[None, :] / 2.0)).ravel()


@njit(cache=True)
def _walk_field(values, vb, legal, offsets, table, align, nx, src, s, out):
    return _walk(values, vb, legal, offsets, table, align, nx, src, s, out, 0)


@njit(cache=True)
def _canonical_pred(values, vb, legal, offsets, table, align, nx, src, fallback, out):
    for u in range(values.size):
        out[u] = fallback[u]
        if values[u] < np.inf and u != src:
            w = _canonical_next(values, vb, legal, offsets, table, align, nx, src, u)
            if w >= 0:
                out[u] = w


def _split_groups(groups, field, nx, ratio):
    """Each target's starts in clusters, searched apart (see :class:`GoalSolver` ``split``).

    A start joins the first cluster of its target all of whose starts lie within ``ratio``
    times the nearer one's distance to the target (base distances); else it opens its own.
    """
    out = []
    for t, starts in groups:
        tf = t[0] * nx + t[1]
        clusters = []
        for st in starts:
            st = (int(st[0]), int(st[1]))
            dt = field[st][tf]
            for c in clusters:
                if all(
                    field[st][o[0] * nx + o[1]] <= ratio * min(dt, field[o][tf]) for o in c
                ):
                    c.append(st)
                    break
            else:
                clusters.append([st])
        out += [(t, c) for c in clusters]
    return out


class GoalSolver:
    """Values at given start cells and their canonical paths, by A* (see the notes above).

    Built once per evaluator: the move tables, the per-target start lists and the workspace
    are reused by every :meth:`solve`, which allocates nothing but its outputs.

    Parameters
    ----------
    plan
        The :class:`GraphPlan` of the grid.
    groups
        ``[(target_cell, [start_cell, ...]), ...]``: one entry per distinct target.
    eta
        Exposure weight, finite and ``>= 0``.
    base
        Optional ``(ny, nx)`` bool coverage that every solved ``v`` contains (the fixed
        cameras'). The heuristic of a target is the exact distance to its nearest start
        under ``base``: arcs cost no less under any ``v >= base``, so it is admissible and
        consistent, and unlike the move-set distance it knows the walls. Default: nothing
        seen. One full solve per distinct start, once.
    search
        ``"auto"`` (default): each target by A* (its queue in buckets) or by Dial's
        early-exit Dijkstra, whichever its previous search suggests is cheaper, or, for a
        target with a single start, by the two-way search (A* from the start, then Dial's
        Dijkstra from the target pruned by its exact labels; see the notes above) when that
        settled fewer cells when last measured; ``"oneway"``: the policy before A* in
        buckets and the two-way search (heap A* or Dial); ``"astar"`` (heap) or ``"dial"``
        fix one, ``"twoway"`` the two-way search wherever a target has a single start (A*
        in buckets elsewhere). Same values and paths; ``"dial"`` needs ``max arc / min arc <=
        MAX_BUCKET_SPAN / 2``, and without it the two-way search is not used.
    split
        ``None`` (default): one search per entry of ``groups``. A ratio ``r``: a target's
        starts are searched in clusters instead, a start joining a cluster when its base
        distance to each member is at most ``r`` times the nearer one's distance to the
        target (the evaluator uses :data:`SPLIT_RATIO`). One search toward starts in
        different directions settles a disc as wide as the farthest start (its heuristic is
        the distance to the *nearest* start), searches apart settle an ellipse each, and are
        kept apart. The searched grouping is :attr:`groups`, the order of the outputs.

    Notes
    -----
    Memory: two plan-sized arrays per distinct target (the heuristic, float64, and the
    coverage its kept search was run on, uint8) besides the workspace, and with ``"auto"``
    or ``"twoway"`` a third (the target's base distance, float64; one more full solve per
    distinct single-start target, once).
    """

    def __init__(
        self, plan: GraphPlan, groups, eta: float, base=None, *, search="auto", split=None
    ):
        self.plan = plan
        ny, nx = plan.shape
        self.nx = nx
        eta = float(eta)
        if not (math.isfinite(eta) and eta >= 0.0):
            raise ValueError(f"eta must be finite and >= 0, got {eta!r}")
        self.eta = eta
        if search not in SEARCHES:
            raise ValueError(f"search must be one of {', '.join(SEARCHES)}, got {search!r}")
        self.search = search
        if split is not None and not (math.isfinite(split) and split >= 0.0):
            raise ValueError(f"split must be None or a finite ratio >= 0, got {split!r}")
        n = ny * nx
        base = np.zeros(plan.shape, bool) if base is None else np.asarray(base, dtype=bool)
        # the exact distance under base from each distinct start: the heuristics, and what
        # the split of a target's starts is decided on
        field = {}
        for _, starts in groups:
            for st in starts:
                st = (int(st[0]), int(st[1]))
                if st not in field:
                    field[st] = (
                        dijkstra_grid(plan.free, base, eta, plan.h, st, plan.backend)[0].reshape(-1)
                        if plan.free[st]
                        else np.full(n, np.inf)
                    )
        if split is not None:
            groups = _split_groups(groups, field, nx, split)
        self.groups = [((int(t[0]), int(t[1])), [(int(a), int(b)) for a, b in ss])
                       for t, ss in groups]  # fmt: skip
        groups = self.groups
        self.targets = np.array([t[0] * nx + t[1] for t, _ in groups], np.int64)
        ptr = [0]
        flat = []
        for _, starts in groups:
            flat += [s[0] * nx + s[1] for s in starts]
            ptr.append(len(flat))
        self.start_ptr = np.array(ptr, np.int64)
        self.starts = np.array(flat, np.int64)
        hfield = np.empty((len(groups), n))
        for ti, (_, starts) in enumerate(groups):
            best = np.full(n, np.inf)
            for st in starts:
                np.minimum(best, field[st], out=best)
            hfield[ti] = best * (1.0 - HEURISTIC_SLACK)
        m, T, k = self.starts.size, len(groups), plan.offsets.size
        self._m, self._T, self._n = m, T, n
        table = _table(plan.lengths, eta)
        # Dial's queue (see _dial_search) when its ring is short, as for dijkstra_grid
        cmin, cmax = float(table.min()), float(table.max())
        span = 2.0 * cmax / cmin
        # (twice the span: the two-way search's phase 1 keys g + h spread over two arcs)
        ring = 1 << max(4, int(2.0 * span + 3.0).bit_length()) if span <= MAX_BUCKET_SPAN else 0
        if search == "dial" and ring == 0:
            raise ValueError(f"search='dial' needs max arc / min arc <= {MAX_BUCKET_SPAN // 2}")
        # the cells a search can settle at most: free, with some start beyond them
        ncells = np.isfinite(hfield).sum(axis=1)
        self._ints = np.concatenate(
            [[k, n, T, m, nx, 1], plan.offsets, self.targets, self.start_ptr, self.starts,
             np.zeros(m + 3 * T, np.int64), np.zeros(T, np.int64), ncells,
             [max(ring - 1, 0)], np.zeros(T, np.int64), [SEARCHES.index(search)], np.zeros(T, np.int64),
             np.zeros(T, np.int64), np.full(2 * T, -1, np.int64), np.zeros(T, np.int64),
             [1, 0, ny, 0, nx], np.zeros(4 * (MAX_BOXES - 1), np.int64)]  # fmt: skip
        ).astype(np.int64)
        self._mode_at = 6 + k + T + T + 1 + m + m + 3 * T
        # the boxes of the changed-cell scan (see solve), last: their count, then each box
        self._box_at = self._ints.size - 1 - 4 * MAX_BOXES
        self._full = ((0, ny, 0, nx),)
        # per target: way, cost1, cost2, age (see _astar_kernel)
        self._way_at = self._box_at - 4 * T
        if search == "dial":
            self._ints[self._mode_at : self._mode_at + T] = 1
        self._i32 = np.empty(4 * n + 1 + m * n + 2 * T * n + 3 * n + max(ring, 1), np.int32)
        self._i32[:n] = -1
        # the two-way search's phase 1 heads for the target: its base distance, shrunk, for
        # each target with a single start (one full solve each, once)
        twoway = search in ("auto", "twoway") and ring > 0
        tfield = np.full((T if twoway else 0, n), np.inf)
        tcache = {}
        for ti, (t, starts) in enumerate(groups if twoway else ()):
            if len(starts) == 1 and plan.free[t]:
                if t not in tcache:
                    d = dijkstra_grid(plan.free, base, eta, plan.h, t, plan.backend)[0]
                    tcache[t] = d.reshape(-1) * (1.0 - HEURISTIC_SLACK)
                tfield[ti] = tcache[t]
        self._flt = np.concatenate(
            [np.full(n, np.inf), np.empty(n + 1), table, plan.align,
             np.empty(m), hfield.ravel(), [2.0 / cmin], np.full(n, np.inf), tfield.ravel()]  # fmt: skip
        )
        self._u8 = np.zeros((3 + 2 * T) * n, np.uint8)
        self.searches = 0
        self.reuses = 0
        self.calls = 0

    def solve(self, v, *, reuse: bool = True, boxes=None):
        """Run every target's search on the bool coverage ``v`` (``(ny, nx)``, C-contiguous).

        Parameters
        ----------
        v
            The coverage.
        reuse
            Keep a target's previous result when no cell whose coverage changed since the
            previous call can have been read by its search (exact; see the kernel's notes).
            ``False`` searches every target again.
        boxes
            Up to :data:`MAX_BOXES` boxes ``(r0, r1, c0, c1)`` (rows ``r0:r1``, columns
            ``c0:c1``): a promise that ``v`` equals the previous call's ``v`` outside them
            (the previous call being the one that left :attr:`calls` where the caller saw
            it), so that only they are scanned for changed cells. Default: the whole plan.
            Integers only (``TypeError`` otherwise). A wrong promise gives wrong values; the
            evaluator makes it from the scope boxes of the cameras it moved.

        Returns
        -------
        values : float64 array (m,)
            The value of each start, in the order of :attr:`groups` (``inf``: unreachable).
        paths : int32 array
            The starts' canonical paths one after another, as flat cell indices, each start
            first and target last (none for an unreachable start).
        ptr : int64 array (m + 1,)
            Start ``j``'s path is ``paths[ptr[j]:ptr[j + 1]]``.

        Attributes ``searches`` and ``reuses`` count the targets searched and kept, ``calls``
        the calls.
        """
        ints = self._ints
        ints[5] = 1 if reuse else 0
        b = self._box_at
        if boxes is None:
            boxes = self._full
        elif len(boxes) > MAX_BOXES:
            raise ValueError(f"at most {MAX_BOXES} boxes, got {len(boxes)}")
        ny, nx = self.plan.shape
        ints[b] = len(boxes)
        for box in boxes:
            r0, r1, c0, c1 = (operator.index(x) for x in box)  # integers only: no truncation
            if not (0 <= r0 <= r1 <= ny and 0 <= c0 <= c1 <= nx):
                raise ValueError(f"box {box!r} is not within the plan's {self.plan.shape}")
            ints[b + 1 : b + 5] = r0, r1, c0, c1
            b += 4
        self.calls += 1
        status, searched, values, flat, ptr = _astar_kernel(
            self.plan.legal, v.reshape(-1).view(np.uint8), self._u8, self._ints, self._i32,
            self._flt,
        )  # fmt: skip
        if status < 0:  # pragma: no cover - would mean a label was not exact
            raise RuntimeError("canonical path walk failed: a value is not exact")
        self.searches += searched
        self.reuses += self._T - searched
        return values, flat, ptr


def canonical_path(values, v, plan: GraphPlan, eta: float, target_cell, start_cell):
    """The canonical path (flat cells, start first) of a field's exact values; see notes above.

    ``values`` must be exact at every cell the walk reads: a full solve, an early-exit solve
    stopped at ``start_cell``, or an A* solve toward it all qualify. Empty if unreachable.
    """
    nx = plan.shape[1]
    vals = np.ascontiguousarray(values, dtype=np.float64).reshape(-1)
    vb = np.ascontiguousarray(v, dtype=bool).reshape(-1).view(np.uint8)
    out = np.empty(vals.size, np.int32)
    src = int(target_cell[0]) * nx + int(target_cell[1])
    s = int(start_cell[0]) * nx + int(start_cell[1])
    k = _walk_field(
        vals, vb, plan.legal, plan.offsets, _table(plan.lengths, float(eta)), plan.align, nx,
        src, s, out,
    )  # fmt: skip
    if k < 0:
        raise RuntimeError("canonical path walk failed: the values are not exact along it")
    return out[:k].copy()


def canonical_predecessors(values, v, plan: GraphPlan, eta: float, target_cell, fallback):
    """Canonical predecessors where a neighbour attains the value, ``fallback`` elsewhere."""
    src = int(target_cell[0]) * plan.shape[1] + int(target_cell[1])
    vals = np.ascontiguousarray(values, dtype=np.float64).reshape(-1)
    vb = np.ascontiguousarray(v, dtype=bool).reshape(-1).view(np.uint8)
    fb = np.ascontiguousarray(fallback, dtype=np.int64).reshape(-1)
    out = np.empty(vals.size, np.int64)
    _canonical_pred(
        vals, vb, plan.legal, plan.offsets, _table(plan.lengths, float(eta)), plan.align,
        plan.shape[1], src, fb, out,
    )  # fmt: skip
    return out.reshape(plan.shape)


# For placement.hj.prefix (PrefixSolver): the arc-cost table and the canonical walk under
# public names, so that both solvers build the same costs and walk the same paths.
arc_cost_table = _table
walk_canonical = _walk
