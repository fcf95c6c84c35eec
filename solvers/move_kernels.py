"""Compiled kernel of the annealing polish: the pooled-path bounds of one camera's windows.

``PathPool.bounds`` (:mod:`placement.solvers.moves`) ranks a camera's heading-exact poses at
a mount point by an upper bound on ``J`` from the adversary's pooled paths. It is asked
thousands of times in a run (paper-20, 2000 evaluations: some 11,000 times, 42 % of the
run's time in NumPy calls on a few dozen cells each), so the per-path arithmetic runs here.

Every sum is the one the NumPy version made, in the same order, so the bounds are the same
to the bit (``tests/test_move_kernels.py`` checks both against each other and the sum
against ``np.sum``): a path's base cost sums the half-lengths of its covered cells as
``np.sum`` sums an array (pairwise, eight-way unrolled blocks of up to 128 entries, from
the additive identity), and a window's added cost is the difference of two running sums
along the path's visible cells in angular order, as ``np.cumsum`` makes them.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["np_sum", "pool_best"]

_BLOCK = 128  # NumPy's pairwise-summation block (PW_BLOCKSIZE)


@njit(cache=True)
def _block(a, lo, n):
    # NumPy's pairwise_sum for float64 (numpy/_core/src/umath/loops_utils.h.src) on at
    # most _BLOCK entries: a plain loop below eight, else eight running sums
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r0 = a[lo]
    r1 = a[lo + 1]
    r2 = a[lo + 2]
    r3 = a[lo + 3]
    r4 = a[lo + 4]
    r5 = a[lo + 5]
    r6 = a[lo + 6]
    r7 = a[lo + 7]
    i = 8
    m = n - n % 8
    while i < m:
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@njit(cache=True)
def np_sum(a, n):
    """``float(np.sum(a[:n]))`` for a contiguous float64 ``a``, to the bit.

    NumPy halves a longer run (the first half a multiple of eight) and adds the halves'
    sums; that recursion is unrolled here onto a stack of frames, because numba's disk
    cache of a recursive function crashes the process that loads it (numba issue 6061).
    """
    if n <= _BLOCK:
        return 0.0 + _block(a, 0, n)
    # frame f: run lo[f] of size size[f]; stage 0 = not split, 1 = its first half being
    # summed, 2 = its second half being summed (first half's sum in left[f])
    lo = np.empty(64, np.int64)
    size = np.empty(64, np.int64)
    stage = np.zeros(64, np.int64)
    left = np.empty(64)
    lo[0] = 0
    size[0] = n
    stage[0] = 0
    top = 0
    value = 0.0
    while top >= 0:
        k = size[top]
        if k <= _BLOCK or stage[top] == 2:
            if k <= _BLOCK:
                value = _block(a, lo[top], k)
            else:
                value = left[top] + value  # value: the second half's sum
            top -= 1
            if top >= 0 and stage[top] == 1:
                # a first half done: sum the second one next
                left[top] = value
                stage[top] = 2
                h = size[top] // 2
                h -= h % 8
                top += 1
                lo[top] = lo[top - 1] + h
                size[top] = size[top - 1] - h
                stage[top] = 0
            continue
        # split: the first half first
        h = k // 2
        h -= h % 8
        stage[top] = 1
        top += 1
        lo[top] = lo[top - 1]
        size[top] = h
        stage[top] = 0
    return 0.0 + value


@njit(cache=True)
def pool_best(cells, half, lengths, first, covered, flat, start, stop, eta, pos, out):
    """Per window, the cheapest of one pair's pooled paths when the window is covered too.

    Path ``r`` holds ``cells[first[r]:first[r + 1]]`` (flat cell indices) with the cells'
    half-lengths ``half``, and ``lengths[r]`` is its length. ``covered`` (bool, flat) is the
    other cameras' coverage; the windows are those of a ``Windows``: ``flat`` its visible
    cells in angular order (``n = flat.size``), window ``j`` the ranks ``start[j]`` to
    ``stop[j]`` taken cyclically. Writes into ``out`` (one per window) the minimum over the
    paths of ``lengths[r] + eta * (covered half-lengths) + eta * (window's uncovered
    half-lengths)``. ``pos`` is scratch of one int64 per cell, all ``-1``, left so.
    """
    n = flat.size
    for i in range(n):
        pos[flat[i]] = i
    nwin = start.size
    # windows whose starts and stops both rise (as _windows makes them) are answered by a
    # merge along the path's keys, the others by binary search: the same counts of keys
    # below each start and stop either way
    rising = True
    for j in range(1, nwin):
        if start[j] < start[j - 1] or stop[j] < stop[j - 1]:
            rising = False
    for j in range(nwin):
        out[j] = np.inf
    longest = 0
    for r in range(lengths.size):
        longest = max(longest, first[r + 1] - first[r])
    buf = np.empty(longest)
    ranks = np.empty(longest, np.int64)
    weights = np.empty(longest)
    run = np.empty(2 * longest + 1)
    keys = np.empty(2 * longest, np.int64)
    for r in range(lengths.size):
        a = first[r]
        b = first[r + 1]
        # the path's cost under ``covered``: its length plus eta times its covered cells'
        # half-lengths, summed as np.sum sums the masked array
        m = 0
        for i in range(a, b):
            if covered[cells[i]]:
                buf[m] = half[i]
                m += 1
        base = lengths[r] + eta * np_sum(buf, m)
        # the visible cells the others leave uncovered, in path order, then by rank
        # (stable: the NumPy version's lexsort)
        m = 0
        for i in range(a, b):
            c = cells[i]
            k = pos[c]
            if k >= 0 and not covered[c]:
                ranks[m] = k
                weights[m] = half[i]
                m += 1
        order = np.argsort(ranks[:m], kind="mergesort")
        # running sums twice round the circle (ranks k, then k + n), as np.cumsum of the
        # row [0, w..., w...]
        run[0] = 0.0
        for t in range(m):
            run[t + 1] = run[t] + weights[order[t]]
            keys[t] = ranks[order[t]]
        for t in range(m):
            run[m + t + 1] = run[m + t] + weights[order[t]]
            keys[m + t] = ranks[order[t]] + n
        lo = 0
        hi = 0
        for j in range(nwin):
            if rising:  # the counts only grow: advance them
                while lo < 2 * m and keys[lo] < start[j]:
                    lo += 1
                while hi < 2 * m and keys[hi] < stop[j]:
                    hi += 1
            else:
                lo = np.searchsorted(keys[: 2 * m], start[j])
                hi = np.searchsorted(keys[: 2 * m], stop[j])
            cost = base + eta * (run[hi] - run[lo])
            if cost < out[j]:
                out[j] = cost
    for i in range(n):
        pos[flat[i]] = -1


@njit(cache=True)
def site_best(weights, flat, start, stop, first, offset, size, site, best):
    """``RelocationSites.prefilter``'s scores: per site, its best window's sum of ``weights``.

    The kind's arrays (``_KindSites``): site ``r`` holds its visible cells twice round at
    ``flat[offset[r]:offset[r] + 2 size[r]]`` and its windows ``first[r]`` to
    ``first[r + 1]`` (``start``, ``stop`` index ``flat``). Writes ``best[site[r]]``. A
    window's sum is the difference of two entries of the running sum of ``weights[flat]``
    over the whole kind, in ``flat``'s order, as ``np.cumsum`` makes it; a site's best is
    the first of its largest, as ``np.maximum.reduceat`` keeps it. The running sum is kept
    one site at a time, so no array of the kind's size is made.
    """
    nsite = site.size
    nwin = start.size
    longest = 0
    for r in range(nsite):
        longest = max(longest, 2 * size[r])
    run = np.empty(longest + 1)
    total = 0.0
    for r in range(nsite):
        lo = offset[r]
        m = 2 * size[r]
        run[0] = total
        for t in range(m):
            x = weights[flat[lo + t]]
            if lo + t == 0:
                run[t + 1] = x  # np.cumsum's first entry is the first term itself
            else:
                run[t + 1] = run[t] + x
        total = run[m]
        w0 = first[r]
        w1 = first[r + 1] if r + 1 < nsite else nwin
        top = -np.inf
        for j in range(w0, w1):
            s = run[stop[j] - lo] - run[start[j] - lo]
            if j == w0 or s > top:
                top = s
        best[site[r]] = top
