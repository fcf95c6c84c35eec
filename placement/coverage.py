"""Incremental coverage: how many cameras see each cell, updated one scope at a time."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from numba import njit

__all__ = [
    "Coverage",
    "cell_centres",
    "distinct_pair",
    "distinct_pairs",
    "view_orientations",
    "watched_mask",
]


# Compiled updates: a scope is a small part of the plan, so the counts (and the union kept
# beside them) are touched only where the mask is set, in one pass with no temporaries;
# numpy would compare, cast and rewrite every cell of the plan for each update.
@njit(cache=True)
def _can_remove(counts, mask):
    for i in range(mask.size):
        if mask[i] and counts[i] <= 0:
            return False
    return True


@njit(cache=True)
def _add(counts, union, mask):
    for i in range(mask.size):
        if mask[i]:
            c = counts[i] + 1
            counts[i] = c
            union[i] = c > 0


@njit(cache=True)
def _remove(counts, union, mask):
    for i in range(mask.size):
        if mask[i]:
            c = counts[i] - 1
            counts[i] = c
            union[i] = c > 0


@njit(cache=True)
def _replace(counts, union, old, new):
    # remove(old) then add(new) in one branch-free pass over the plan (it vectorises): the
    # union is counts > 0 everywhere, so rewriting it where no count changed keeps it. On
    # concourse's scopes (200 x 120) 12 us a call where a pass over each mask with a branch
    # per cell took 37 us.
    for i in range(counts.size):
        c = counts[i] - np.int32(old[i]) + np.int32(new[i])
        counts[i] = c
        union[i] = c > 0


@njit(cache=True)
def _shift_box(counts, union, mask, step, nx, r0, r1, c0, c1):
    # counts += step * mask and union = counts > 0 on rows r0:r1, columns c0:c1 of the flat
    # (ny * nx) arrays, branch-free; outside the box the mask must be unset. Each row is a
    # slice looped from 0, so that the loop vectorises as _replace's does.
    for r in range(r0, r1):
        a = r * nx + c0
        b = r * nx + c1
        cr = counts[a:b]
        ur = union[a:b]
        mr = mask[a:b]
        for i in range(cr.size):
            k = cr[i] + step * np.int32(mr[i])
            cr[i] = k
            ur[i] = k > 0


class Coverage:
    """Per-cell counts of the cameras that see each cell.

    The visibility indicator ``v`` of docs/model.md §3 is ``union`` (count > 0). Counts rather
    than the union is what lets one camera move cheaply: ``remove`` its old scope and ``add``
    its new one, without recomputing the union of all the others.

    Parameters
    ----------
    shape
        ``(ny, nx)`` of the grid.

    Attributes
    ----------
    n_cameras : int
        Masks added minus masks removed.
    """

    __slots__ = ("_counts", "_union", "_view", "n_cameras")

    def __init__(self, shape: tuple[int, int]):
        shape = tuple(int(s) for s in shape)
        if len(shape) != 2 or min(shape) < 1:
            raise ValueError(f"shape must be (ny, nx) with positive sizes, got {shape!r}")
        self._counts = np.zeros(shape, dtype=np.int32)
        # counts > 0, kept up to date by every update (``union`` hands out copies)
        self._union = np.zeros(shape, dtype=np.bool_)
        self._view = self._make_view()
        self.n_cameras = 0

    def _make_view(self) -> np.ndarray:
        view = self._counts.view()
        view.flags.writeable = False
        return view

    @classmethod
    def from_masks(cls, masks: Iterable[np.ndarray], shape: tuple[int, int]) -> Coverage:
        """Coverage of several scopes at once (``shape`` is needed when ``masks`` is empty)."""
        cov = cls(shape)
        for mask in masks:
            cov.add(mask)
        return cov

    def _check(self, mask) -> np.ndarray:
        arr = np.asarray(mask)
        if arr.shape != self._counts.shape:
            raise ValueError(f"mask has shape {arr.shape}, expected {self._counts.shape}")
        # A float v-field or an index array passed by mistake would silently count wrong.
        if arr.dtype != np.bool_:
            raise TypeError(f"mask must be a boolean array, got dtype {arr.dtype}")
        return np.ascontiguousarray(arr).reshape(-1)

    # ------------------------------------------------------------------ updates
    def add(self, mask: np.ndarray) -> None:
        """Count one more camera seeing the cells where ``mask`` is true."""
        _add(self._counts.reshape(-1), self._union.reshape(-1), self._check(mask))
        self.n_cameras += 1

    def remove(self, mask: np.ndarray) -> None:
        """Take back one camera's scope.

        Raises
        ------
        ValueError
            Some count would become negative (the mask was never added); nothing changes.
        """
        arr = self._check(mask)
        counts = self._counts.reshape(-1)
        if not _can_remove(counts, arr):
            raise ValueError("removing this mask would make a coverage count negative")
        _remove(counts, self._union.reshape(-1), arr)
        self.n_cameras -= 1

    def move(self, old: np.ndarray, new: np.ndarray) -> None:
        """Replace one camera's scope ``old`` by ``new`` (``remove`` then ``add``), atomically."""
        old_arr = self._check(old)
        new_arr = self._check(new)
        counts = self._counts.reshape(-1)
        if not _can_remove(counts, old_arr):
            raise ValueError("removing the old mask would make a coverage count negative")
        union = self._union.reshape(-1)
        _remove(counts, union, old_arr)
        _add(counts, union, new_arr)

    def replace_trusted(self, old: np.ndarray, new: np.ndarray) -> None:
        """``move(old, new)`` without the checks, for a caller that knows ``old`` was added.

        Both masks must be C-contiguous bool arrays of the grid's shape (scope-cache masks
        are); the evaluator's hot path uses it once per moved camera.
        """
        counts, union = self._counts.reshape(-1), self._union.reshape(-1)
        _replace(counts, union, old.reshape(-1), new.reshape(-1))

    def replace_in(self, old: np.ndarray, new: np.ndarray, old_box, new_box) -> None:
        """:meth:`replace_trusted` confined to the masks' boxes: ``old_box`` = ``(r0, r1, c0,
        c1)`` (rows ``r0:r1``, columns ``c0:c1``) must hold every set cell of ``old``, and
        ``new_box`` every set cell of ``new`` (:meth:`placement.visibility.ScopeCache.box`).
        The same counts and union, without a pass over the rest of the plan."""
        counts, union = self._counts.reshape(-1), self._union.reshape(-1)
        nx = self._counts.shape[1]
        _shift_box(counts, union, old.reshape(-1), np.int32(-1), nx, *old_box)
        _shift_box(counts, union, new.reshape(-1), np.int32(1), nx, *new_box)

    def flat_views(self) -> tuple[np.ndarray, np.ndarray]:
        """Writable flat views ``(counts, union)`` of the state (int32, and uint8 over bool).

        For a compiled caller that updates both in place exactly as :meth:`replace_trusted`
        does (the evaluator's annealing step, :meth:`placement.hj.prefix.PrefixSolver.step`).
        """
        return self._counts.reshape(-1), self._union.reshape(-1).view(np.uint8)

    def union_into(self, out: np.ndarray) -> np.ndarray:
        """Write the union into ``out`` (bool, the grid's shape) and return it."""
        np.copyto(out, self._union)
        return out

    # ------------------------------------------------------------------ views
    @property
    def shape(self) -> tuple[int, int]:
        """``(ny, nx)``."""
        return self._counts.shape

    @property
    def counts(self) -> np.ndarray:
        """Read-only ``int32 (ny, nx)`` view of the counts (it follows later updates)."""
        return self._view

    @property
    def union(self) -> np.ndarray:
        """Boolean ``(ny, nx)``: cells seen by at least one camera (a new array)."""
        return self._union.copy()

    def copy(self) -> Coverage:
        """An independent copy."""
        other = Coverage.__new__(Coverage)
        other._counts = self._counts.copy()
        other._union = self._union.copy()
        other._view = other._make_view()
        other.n_cameras = self.n_cameras
        return other

    def __repr__(self) -> str:
        ny, nx = self._counts.shape
        return f"Coverage(shape=({ny}, {nx}), n_cameras={self.n_cameras}, covered={int(np.count_nonzero(self._counts))})"


# ---------------------------------------------------------------------- k views (§3)
# The exact solvers decide "distinct" for two views of a cell with the same helpers as
# ``watched_mask`` (cell centres, orientations, the comparison), so an integer program built
# from them agrees with the evaluator at boundary angles bit for bit.
def cell_centres(grid, flat) -> tuple[np.ndarray, np.ndarray]:
    """Centres ``(cx, cy)`` of flat cell indices ``iy * nx + ix`` (docs/model.md §2)."""
    iy, ix = np.divmod(np.asarray(flat), grid.nx)
    return grid.xmin + (ix + 0.5) * grid.h, grid.ymin + (iy + 0.5) * grid.h


def view_orientations(x, y, cx, cy) -> np.ndarray:
    """Orientation (degrees mod 180) of the line of sight from cell centres to cameras.

    ``x, y`` (camera positions) and ``cx, cy`` (cell centres) broadcast; the angle between
    two lines of sight is in ``[a, 180 - a]`` exactly when their orientations lie at least
    ``a`` apart on the circle of circumference 180 (docs/model.md §3).
    """
    return np.mod(np.degrees(np.arctan2(y - cy, x - cx)), 180.0)


@njit(cache=True, inline="always")
def _apart(first, last, x, a, period):
    # ``x`` (>= last >= first, unwrapped) is at least ``a`` past ``last`` and at least ``a``
    # before ``first`` comes round again
    return x - last >= a and first + period - x >= a


@njit(cache=True)
def distinct_pair(t1, t2, a):
    """Two orientations (degrees mod 180) give distinct views at ``min_angle = a``.

    Exactly the test ``watched_mask`` applies to the pair, with ``k = 2``: its search tries
    each orientation as the first pick and the other either later on the circle or wrapped
    once round, so the pair counts when either order passes.
    """
    lo = min(t1, t2)
    hi = max(t1, t2)
    return _apart(lo, lo, hi, a, 180.0) or _apart(hi, hi, lo + 180.0, a, 180.0)


@njit(cache=True)
def distinct_pairs(indptr, orient, a):
    """All ordered pairs of distinct views within each row of a CSR pattern.

    ``orient[e]`` is the orientation of entry ``e``; rows are ``indptr[r]:indptr[r + 1]``.
    Returns ``(e, f)`` arrays of entry positions, ``e != f`` in one row, with
    :func:`distinct_pair` true, grouped by ``e`` in increasing order.
    """
    n = 0
    for r in range(indptr.size - 1):
        for e in range(indptr[r], indptr[r + 1]):
            for f in range(indptr[r], indptr[r + 1]):
                if e != f and distinct_pair(orient[e], orient[f], a):
                    n += 1
    out_e = np.empty(n, dtype=np.int64)
    out_f = np.empty(n, dtype=np.int64)
    m = 0
    for r in range(indptr.size - 1):
        for e in range(indptr[r], indptr[r + 1]):
            for f in range(indptr[r], indptr[r + 1]):
                if e != f and distinct_pair(orient[e], orient[f], a):
                    out_e[m] = e
                    out_f[m] = f
                    m += 1
    return out_e, out_f


@njit(cache=True)
def _distinct_views(bearings, seen, k, a, period):
    # One row per candidate cell: the line-of-sight orientations (degrees mod ``period``) of
    # the cameras seeing it. A set of orientations is "distinct" when every two of them lie at
    # least ``a`` apart on the circle of circumference ``period`` (which is the condition
    # angle in [a, 180 - a] between the lines of sight). The largest such set contains some
    # point t_i, and with t_i fixed every other member lies in [t_i + a, t_i + period - a],
    # where the greedy pick (nearest next point at least ``a`` further on) is optimal for an
    # interval; so trying each t_i as the first pick is exact.
    nc, C = bearings.shape
    out = np.zeros(nc, dtype=np.bool_)
    buf = np.empty(C)
    for r in range(nc):
        m = 0
        for c in range(C):
            if seen[r, c]:
                buf[m] = bearings[r, c]
                m += 1
        if m < k:
            continue
        t = np.sort(buf[:m])
        for i in range(m):
            first = t[i]
            last = first
            got = 1
            for s in range(1, m):
                j = i + s
                x = t[j] if j < m else t[j - m] + period
                if _apart(first, last, x, a, period):
                    got += 1
                    last = x
                    if got >= k:
                        break
            if got >= k:
                out[r] = True
                break
    return out


def watched_mask(counts, union, cameras, scopes, grid, min_views: int, min_angle: float):
    """The "watched" indicator of docs/model.md §3 from per-camera scopes.

    ``min_views == 1``: ``union`` itself (today's ``v``). ``min_views = k >= 2``: cells seen
    by at least ``k`` cameras among which ``k`` views are pairwise distinct, two views being
    distinct when the angle between their lines of sight at the cell centre lies in
    ``[min_angle, 180 - min_angle]`` (``min_angle = 0``: any ``k`` cameras).

    Parameters
    ----------
    counts : ndarray of int, shape (ny, nx)
        How many of ``scopes`` contain each cell.
    union : ndarray of bool, shape (ny, nx)
        ``counts > 0``.
    cameras, scopes
        The cameras (fixed and placed) and their scope masks, aligned.
    grid : placement.grid.Grid
        Supplies the cell centres.
    min_views : int
        ``k >= 1``.
    min_angle : float
        Degrees in ``[0, 90]``.

    Returns
    -------
    numpy.ndarray
        ``(ny, nx)`` bool, a new array.
    """
    if min_views <= 1:
        return np.array(union, dtype=bool, copy=True)
    enough = np.asarray(counts) >= min_views
    if min_angle <= 0.0:
        return enough
    cand = np.flatnonzero(enough)
    out = np.zeros(enough.shape, dtype=bool)
    if cand.size == 0:
        return out
    cx, cy = cell_centres(grid, cand)
    C = len(cameras)
    bearings = np.empty((cand.size, C))
    seen = np.empty((cand.size, C), dtype=bool)
    for j, (cam, mask) in enumerate(zip(cameras, scopes, strict=True)):
        seen[:, j] = np.asarray(mask).reshape(-1)[cand]
        # orientation of the line of sight, mod 180: the angle between two lines of sight is
        # in [a, 180 - a] exactly when their orientations are >= a apart on that circle
        bearings[:, j] = view_orientations(cam.x, cam.y, cx, cy)
    ok = _distinct_views(bearings, seen, int(min_views), float(min_angle), 180.0)
    out.reshape(-1)[cand[ok]] = True
    return out
