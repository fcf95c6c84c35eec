"""Compiled kernels of the exact solvers' candidate preparation: scope hashes and subset tests.

Loaded lazily by :mod:`placement.solvers.candidates` (numba compiles on first use and caches to disk).
Matrices come as CSC (column = candidate, sorted row indices) and CSR (row = cell, sorted
candidate indices) index arrays, so a subset test costs a merge of two short sorted lists and
the candidates tested against a column are only those that see its least-seen cells: the
inverted index cell -> candidates does the bucketing that an all-pairs product would do
for every pair.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = [
    "column_hashes",
    "covered_k_times",
    "duplicate_of",
    "strictly_dominated",
    "transpose_pattern",
]

_C1 = np.uint64(0x9E3779B97F4A7C15)
_C2 = np.uint64(0xBF58476D1CE4E5B9)
_C3 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)


@njit(cache=True)
def _mix(x):
    """splitmix64 of one row index: a well-spread 64-bit word per cell."""
    z = x + _C1
    z = (z ^ (z >> _S30)) * _C2
    z = (z ^ (z >> _S27)) * _C3
    return z ^ (z >> _S31)


@njit(cache=True)
def column_hashes(indptr, indices):
    """Order-free hash of each column's row set: the wrapping sum of the rows' mixes."""
    K = indptr.size - 1
    out = np.zeros(K, dtype=np.uint64)
    for k in range(K):
        h = np.uint64(0)
        for p in range(indptr[k], indptr[k + 1]):
            h += _mix(np.uint64(indices[p]))
        out[k] = h
    return out


@njit(cache=True)
def _equal(indptr, indices, a, b):
    la = indptr[a + 1] - indptr[a]
    if la != indptr[b + 1] - indptr[b]:
        return False
    pa, pb = indptr[a], indptr[b]
    for t in range(la):
        if indices[pa + t] != indices[pb + t]:
            return False
    return True


@njit(cache=True)
def duplicate_of(indptr, indices, order, size, hashes):
    """``dup[k]``: the smallest index of a column equal to column ``k`` if smaller, else -1.

    ``order`` sorts the columns by (size, hash, index); equal columns are adjacent in it and
    every run of equal keys is checked exactly (a hash collision only costs comparisons).
    """
    K = order.size
    dup = np.full(K, -1, dtype=np.int64)
    i = 0
    while i < K:
        ki = order[i]
        j = i
        while j + 1 < K and size[order[j + 1]] == size[ki] and hashes[order[j + 1]] == hashes[ki]:
            j += 1
        for a in range(i, j + 1):
            ka = order[a]
            if dup[ka] != -1:
                continue
            for b in range(a + 1, j + 1):
                kb = order[b]
                if dup[kb] == -1 and _equal(indptr, indices, ka, kb):
                    dup[kb] = ka
        i = j + 1
    return dup


@njit(cache=True)
def _has(sorted_vals, lo, hi, v):
    """Whether ``v`` occurs in ``sorted_vals[lo:hi]`` (binary search)."""
    while lo < hi:
        mid = (lo + hi) // 2
        x = sorted_vals[mid]
        if x == v:
            return True
        if x < v:
            lo = mid + 1
        else:
            hi = mid
    return False


@njit(cache=True)
def _contains(indices, b0, b1, a0, a1):
    """Whether the sorted rows ``indices[a0:a1]`` all occur in the sorted ``indices[b0:b1]``."""
    q = b0
    for p in range(a0, a1):
        r = indices[p]
        while q < b1 and indices[q] < r:
            q += 1
        if q == b1 or indices[q] != r:
            return False
        q += 1
    return True


@njit(cache=True)
def strictly_dominated(cindptr, cind, rindptr, rind, size, rep, k0, k1, out):
    """Set ``out[k]`` for each representative ``k`` in ``[k0, k1)`` strictly inside another.

    A superset of column ``k`` must see each of ``k``'s cells, so only the candidates seeing
    its least-seen cell are tried, filtered by its next two least-seen cells (binary search
    in the cell's sorted candidate list) before an exact merge test. Only representatives
    (``rep``: non-empty, first of their duplicates) are compared.
    """
    big = np.iinfo(np.int64).max
    for k in range(k0, k1):
        if not rep[k]:
            continue
        s = size[k]
        a0, a1 = cindptr[k], cindptr[k + 1]
        r1 = -1
        r2 = -1
        r3 = -1
        c1 = big
        c2 = big
        c3 = big
        for p in range(a0, a1):
            r = cind[p]
            c = rindptr[r + 1] - rindptr[r]
            if c < c1:
                r3, c3 = r2, c2
                r2, c2 = r1, c1
                r1, c1 = r, c
            elif c < c2:
                r3, c3 = r2, c2
                r2, c2 = r, c
            elif c < c3:
                r3, c3 = r, c
        if r1 < 0:
            continue
        for q in range(rindptr[r1], rindptr[r1 + 1]):
            j = rind[q]
            if j == k or not rep[j] or size[j] <= s:
                continue
            if r2 >= 0 and not _has(rind, rindptr[r2], rindptr[r2 + 1], j):
                continue
            if r3 >= 0 and not _has(rind, rindptr[r3], rindptr[r3 + 1], j):
                continue
            if _contains(cind, cindptr[j], cindptr[j + 1], a0, a1):
                out[k] = True
                break


@njit(cache=True)
def covered_k_times(cindptr, cind, rindptr, rind, size, need, k0, k1, out):
    """Set ``out[k]`` for each non-empty ``k`` in ``[k0, k1)`` with ``need`` superiors.

    A superior of ``k`` is another column containing it that is larger, or equal to it with
    a smaller index (so of ``m`` identical columns the first ``need`` survive). Candidates
    are found as in :func:`strictly_dominated`, through ``k``'s least-seen cells; counting
    stops at ``need``.
    """
    big = np.iinfo(np.int64).max
    for k in range(k0, k1):
        s = size[k]
        if s == 0:
            continue
        a0, a1 = cindptr[k], cindptr[k + 1]
        r1 = -1
        r2 = -1
        c1 = big
        c2 = big
        for p in range(a0, a1):
            r = cind[p]
            c = rindptr[r + 1] - rindptr[r]
            if c < c1:
                r2, c2 = r1, c1
                r1, c1 = r, c
            elif c < c2:
                r2, c2 = r, c
        got = 0
        for q in range(rindptr[r1], rindptr[r1 + 1]):
            j = rind[q]
            if j == k or size[j] < s or (size[j] == s and j > k):
                continue
            if r2 >= 0 and not _has(rind, rindptr[r2], rindptr[r2 + 1], j):
                continue
            if _contains(cind, cindptr[j], cindptr[j + 1], a0, a1):
                got += 1
                if got >= need:
                    out[k] = True
                    break


@njit(cache=True)
def transpose_pattern(indptr, indices, n_rows):
    """The CSR pattern ``(indptr, indices)`` of a CSC pattern's rows, indices sorted.

    Scanning the columns in order appends each column index to its rows' lists in increasing
    order, so the result needs no sort.
    """
    counts = np.zeros(n_rows + 1, dtype=np.int64)
    for p in range(indices.size):
        counts[indices[p] + 1] += 1
    for r in range(n_rows):
        counts[r + 1] += counts[r]
    fill = counts[:-1].copy()
    out = np.empty(indices.size, dtype=np.int64)
    K = indptr.size - 1
    for k in range(K):
        for p in range(indptr[k], indptr[k + 1]):
            r = indices[p]
            out[fill[r]] = k
            fill[r] += 1
    return counts, out
