"""Compiled implicit-grid Dijkstra for the graph backends ``dijkstra4|8|16`` (docs/model.md §4)."""

from __future__ import annotations

import math
import threading

import numpy as np
from numba import njit

from .stencils import GRAPH_BACKENDS, MOVES

__all__ = ["MAX_BUCKET_SPAN", "PAD", "dijkstra_grid", "move_tables", "solve_graph"]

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
    from .field import ValueField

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
