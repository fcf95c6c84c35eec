"""Discrete candidate sets: the coverage matrix and exact dominance pruning."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from placement.camera import Camera
from placement.errors import PlacementInputError

__all__ = [
    "CandidateSet",
    "Pruning",
    "candidate_scopes",
    "coverage_matrix",
    "free_cells",
    "generate",
    "prepare",
    "prune",
    "prune_fast",
    "view_rule",
]

# columns of the dominance test between two looks at the clock
_PRUNE_CHUNK = 4096

# columns of the pairwise-overlap product computed at once: bounds the dense work to
# about K * _BLOCK entries, so 10^4 candidates stay well under a gigabyte
_BLOCK = 512


def generate(scenario) -> tuple[Camera, ...]:
    """The scenario's candidate cameras (docs/model.md §7), from :mod:`placement.solvers.space`."""
    from .space import generate_candidates

    return tuple(generate_candidates(scenario))


def free_cells(free: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Row-major flat indices of the free cells and the inverse map.

    Parameters
    ----------
    free
        ``(ny, nx)`` bool mask.

    Returns
    -------
    cells : int64 array (n_free,)
        Flat index ``iy * nx + ix`` of the j-th free cell (the j-th row of a coverage matrix).
    index : int64 array (ny * nx,)
        Row of each flat cell, ``-1`` for blocked cells.
    """
    flat = np.asarray(free, dtype=bool).ravel()
    cells = np.flatnonzero(flat).astype(np.int64)
    index = np.full(flat.size, -1, dtype=np.int64)
    index[cells] = np.arange(cells.size, dtype=np.int64)
    return cells, index


def candidate_scopes(
    evaluator, candidates, *, deadline: float | None = None
) -> tuple[list[np.ndarray | None], bool]:
    """The scope of each candidate as sorted flat cell indices, one visibility pass per point.

    Candidates sharing a point, aperture and range differ only in heading, so their line of
    sight is computed once (:func:`placement.solvers.headings.scope_cells_at_headings`, exact against
    ``placement.visibility.scope``). Points are done in order of first appearance.

    Parameters
    ----------
    evaluator
        Supplies ``grid``, ``opaque`` and ``free``.
    candidates
        Sequence of cameras.
    deadline
        ``time.perf_counter()`` value; past it the remaining points are left undone.

    Returns
    -------
    scopes : list
        Per candidate, an ``int64`` array of flat cell indices, or ``None`` if not done.
    complete : bool
        Whether every candidate was done.
    """
    from placement.visibility import ScopeCache

    from .headings import scope_cells_at_headings

    grid = evaluator.grid
    opaque = np.ascontiguousarray(np.asarray(evaluator.opaque, dtype=bool))
    free = np.ascontiguousarray(np.asarray(evaluator.free, dtype=bool))
    cache = ScopeCache(grid, opaque, free, maxsize=1)
    groups: dict[tuple, list[int]] = {}
    for k, c in enumerate(candidates):
        groups.setdefault((float(c.x), float(c.y), float(c.aperture), float(c.range)), []).append(k)
    out: list[np.ndarray | None] = [None] * len(candidates)
    for (x, y, aperture, rng_), ks in groups.items():
        if deadline is not None and time.perf_counter() > deadline:
            return out, False
        got = scope_cells_at_headings(
            grid,
            opaque,
            free,
            x,
            y,
            aperture,
            rng_,
            [candidates[k].heading for k in ks],
            cache=cache,
        )
        for k, c in zip(ks, got, strict=True):
            out[k] = c
    return out, True


def coverage_matrix(evaluator, candidates, scopes=None) -> sp.csc_matrix:
    """Which free cell each candidate sees.

    Parameters
    ----------
    evaluator
        A :class:`placement.objective.Evaluator`; its ``grid``, ``opaque`` and ``free`` masks
        are used, so the matrix agrees with what ``evaluate`` scores (``docs/model.md §3``).
    candidates
        Sequence of :class:`~placement.camera.Camera`.
    scopes
        Their scopes as flat cell indices, when already known (:func:`candidate_scopes`,
        :func:`placement.solvers.headings.heading_exact_candidates`); computed when ``None``.

    Returns
    -------
    scipy.sparse.csc_matrix, float64, shape ``(n_free, K)``
        ``A[j, k] = 1`` when free cell ``j`` (row-major order of the free cells) lies in the
        scope of candidate ``k``. Float so products count exactly (integers below 2**53).
    """
    cells, index = free_cells(evaluator.free)
    if scopes is None:
        scopes, _ = candidate_scopes(evaluator, candidates)
    K = len(candidates)
    sizes = np.array([np.asarray(scopes[k]).size for k in range(K)], dtype=np.int64)
    flat = (
        np.concatenate([scopes[k] for k in range(K)]).astype(np.int64, copy=False)
        if K
        else np.zeros(0, dtype=np.int64)
    )
    r = index[flat]
    del flat
    indptr = np.zeros(K + 1, dtype=np.int64)
    ok = r >= 0
    if ok.all():
        np.cumsum(sizes, out=indptr[1:])
    else:
        # scopes are subsets of the free cells (docs/model.md §3); drop anything else
        col = np.repeat(np.arange(K, dtype=np.int64), sizes)
        r = r[ok]
        np.cumsum(np.bincount(col[ok], minlength=K), out=indptr[1:])
    data = np.ones(r.size, dtype=np.float64)
    # each scope is sorted and the free-cell numbering is monotone: rows come out sorted
    A = sp.csc_matrix((data, r, indptr), shape=(cells.size, K))
    A.has_sorted_indices = True
    return A


@dataclass(frozen=True)
class Pruning:
    """What :func:`prune` removed.

    Attributes
    ----------
    keep
        Indices (into the original candidates, increasing) of the survivors.
    n_empty, n_duplicate, n_dominated
        How many were dropped for seeing nothing new (beyond fixed cameras), for seeing
        exactly what an earlier candidate sees, and for seeing a strict subset of another's.
    complete
        ``False`` when a deadline cut the subset tests short: the candidates not yet tested
        were kept, which is still exact (only proven-dominated ones are dropped).
    """

    keep: np.ndarray
    n_empty: int
    n_duplicate: int
    n_dominated: int
    complete: bool = True

    @property
    def n_removed(self) -> int:
        return self.n_empty + self.n_duplicate + self.n_dominated


def prune(
    matrix: sp.spmatrix,
    fixed: np.ndarray | None = None,
    *,
    min_views: int = 1,
    groups: np.ndarray | None = None,
) -> Pruning:
    """Exact dominance pruning of a candidate set.

    Candidate ``k`` is dropped when its coverage minus the fixed cameras' coverage is empty,
    equals that of a candidate with a smaller index, or is a strict subset of another
    candidate's. This is exact for at-most-N placement because the adversary's cost is
    monotone in coverage: in any layout a dominated camera can be swapped for its dominator
    (or simply removed when the dominator is already placed) without lowering the value.
    Dominance is a strict partial order, so every dropped candidate has a surviving
    dominator.

    With ``min_views = k >= 2`` and no view angle (docs/model.md §3, §7) a camera is
    replaceable only when ``k`` others see all it sees, so the rule counts: see
    :func:`_views_rule`. ``groups`` (one label per candidate, its position) applies the
    rule above within each group only, the safe rule with a view angle.

    Parameters
    ----------
    matrix
        ``(n_free, K)`` 0/1 coverage matrix (:func:`coverage_matrix`).
    fixed
        ``(n_free,)`` bool: free cells the fixed cameras already watch, or ``None``.
    min_views
        ``k`` of the view rule without angle (``1``: the rule above).
    groups
        ``(K,)`` integer labels: dominance only between candidates with one label.

    Returns
    -------
    Pruning
    """
    if groups is not None or min_views > 1:
        return _views_rule(matrix, fixed, min_views, groups, fast=False)
    A = sp.csc_matrix(matrix, dtype=np.float64)
    n, K = A.shape
    if fixed is not None:
        fixed = np.asarray(fixed, dtype=bool).ravel()
        if fixed.shape != (n,):
            raise ValueError(f"fixed has shape {fixed.shape}, expected ({n},)")
        A = sp.csc_matrix(sp.diags((~fixed).astype(np.float64)) @ A)
    A.eliminate_zeros()
    A.data[:] = 1.0
    size = np.diff(A.indptr).astype(np.int64)
    empty = size == 0
    dominated = np.zeros(K, dtype=bool)
    duplicate = np.zeros(K, dtype=bool)
    At = sp.csr_matrix(A.T)
    for j0 in range(0, K, _BLOCK):
        j1 = min(K, j0 + _BLOCK)
        # overlap[k, j] = |cover_k & cover_j|; k is inside j iff it equals |cover_k|
        ov = sp.coo_matrix(At @ A[:, j0:j1])
        k, j = ov.row, ov.col + j0
        inside = (ov.data == size[k]) & (k != j) & ~empty[k]
        k, j = k[inside], j[inside]
        equal = size[j] == size[k]
        duplicate[k[equal & (j < k)]] = True
        dominated[k[~equal]] = True
    # a duplicate that is also strictly dominated counts as dominated
    duplicate &= ~dominated
    keep = np.flatnonzero(~(empty | dominated | duplicate))
    return Pruning(
        keep=keep,
        n_empty=int(empty.sum()),
        n_duplicate=int(duplicate.sum()),
        n_dominated=int(dominated.sum()),
    )


def _masked(matrix: sp.spmatrix, fixed: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, int]:
    """The CSC pattern ``(indptr, indices, n_rows)`` of the coverage beyond the fixed cameras.

    Indices sorted, no duplicates, explicit zeros dropped; O(nnz), no sparse product.
    """
    A = sp.csc_matrix(matrix)
    n = A.shape[0]
    if not (A.has_canonical_format and A.has_sorted_indices):
        A = A.copy()
        A.sum_duplicates()
        A.sort_indices()
    keep = A.data != 0
    if fixed is not None:
        fixed = np.asarray(fixed, dtype=bool).ravel()
        if fixed.shape != (n,):
            raise ValueError(f"fixed has shape {fixed.shape}, expected ({n},)")
        keep &= ~fixed[A.indices]
    indptr = A.indptr.astype(np.int64, copy=False)
    indices = A.indices.astype(np.int64, copy=False)
    if not keep.all():
        c = np.concatenate([[0], np.cumsum(keep, dtype=np.int64)])
        indptr = c[indptr]
        indices = indices[keep]
    return indptr, indices, n


def prune_fast(
    matrix: sp.spmatrix,
    fixed: np.ndarray | None = None,
    *,
    deadline: float | None = None,
    min_views: int = 1,
    groups: np.ndarray | None = None,
) -> Pruning:
    """Exactly :func:`prune`, without comparing every pair of candidates.

    Identical coverages are found by hashing each column's cell set (exact comparison within
    equal hashes); a strict superset of a column must see the column's least-seen cells, so
    it is looked for only among the candidates that see them (the inverted index cell ->
    candidates), with an exact merge test (:mod:`placement.solvers.exact_kernels`). The cost grows
    with how many candidates overlap near each one, not with ``K^2``.

    Parameters
    ----------
    matrix, fixed, min_views, groups
        As for :func:`prune`.
    deadline
        ``time.perf_counter()`` value: past it the subset tests stop and the untested
        candidates are kept (``Pruning.complete = False``); still exact.
    """
    if groups is not None or min_views > 1:
        return _views_rule(matrix, fixed, min_views, groups, fast=True, deadline=deadline)
    from .exact_kernels import (
        column_hashes,
        duplicate_of,
        strictly_dominated,
        transpose_pattern,
    )

    cindptr, cind, n = _masked(matrix, fixed)
    K = cindptr.size - 1
    size = np.diff(cindptr)
    empty = size == 0
    rindptr, rind = transpose_pattern(cindptr, cind, n)
    hashes = column_hashes(cindptr, cind)
    order = np.lexsort((np.arange(K), hashes, size)).astype(np.int64)
    dup = duplicate_of(cindptr, cind, order, size, hashes)
    rep = ~empty & (dup < 0)
    dom = np.zeros(K, dtype=np.bool_)
    complete = True
    for k0 in range(0, K, _PRUNE_CHUNK):
        if deadline is not None and time.perf_counter() > deadline:
            complete = False
            break
        strictly_dominated(
            cindptr, cind, rindptr, rind, size, rep, k0, min(K, k0 + _PRUNE_CHUNK), dom
        )
    is_dup = (dup >= 0) & ~empty
    # a duplicate shares its representative's fate
    dominated = dom.copy()
    dominated[is_dup] = dom[dup[is_dup]]
    duplicate = is_dup & ~dominated
    keep = np.flatnonzero(~(empty | dominated | duplicate))
    return Pruning(
        keep=keep,
        n_empty=int(empty.sum()),
        n_duplicate=int(duplicate.sum()),
        n_dominated=int(dominated.sum()),
        complete=complete,
    )


def _views_rule(matrix, fixed, min_views, groups, *, fast, deadline=None) -> Pruning:
    """Pruning under the view requirement of docs/model.md §3 (``min_views``, ``min_angle``).

    *Without a view angle* (``groups is None``): a superior of candidate ``j`` is another
    candidate whose scope (beyond what the fixed cameras watch) contains ``j``'s and is
    larger, or equal with a smaller index; ``j`` is dropped when it has ``k = min_views``
    superiors. Superiority is a strict partial order and a dropped candidate's superiors
    include those of any dropped superior, so (by induction from the top) every dropped
    candidate keeps ``k`` superiors among the survivors. In a layout holding ``j``, either
    one of them is free and replaces ``j`` (no cell loses a view), or all ``k`` are placed
    and every cell ``j`` sees has ``k`` other views: ``j`` adds nothing. Of identical
    scopes the first ``k`` survive: two cameras at different points with one scope are both
    useful when ``k`` views are needed.

    *With a view angle* (``groups``: one label per candidate position): positions matter,
    so dominance is looked for only between candidates at one point. Two cameras at one
    point have the same line of sight to every cell (orientation difference 0, never
    distinct), so a pairwise-distinct set uses at most one of them, and a camera seeing a
    superset from the same point can stand in for it: the ``k = 1`` rule within each group
    is exact for every ``k``. It is realised by giving each group one extra marker row seen
    by all its members, so no scope of one group contains one of another.

    Candidates seeing nothing beyond the fixed cameras' watched cells are dropped by both.
    """
    cindptr, cind, n = _masked(matrix, fixed)
    K = cindptr.size - 1
    size = np.diff(cindptr)
    empty = size == 0
    if groups is not None:
        labels = np.unique(np.asarray(groups), return_inverse=True)[1].astype(np.int64)
        # the marker row n + label, appended at the end of each (sorted) column
        ind = np.insert(cind, cindptr[1:], n + labels)
        ptr = cindptr + np.arange(K + 1, dtype=np.int64)
        marked = sp.csc_matrix(
            (np.ones(ind.size), ind, ptr), shape=(n + int(labels.max(initial=-1)) + 1, K)
        )
        p = prune_fast(marked, deadline=deadline) if fast else prune(marked)
        drop = np.ones(K, dtype=bool)
        drop[p.keep] = False
        drop |= empty
        # duplicates and strict subsets within a point are both reported as dominated
        return Pruning(
            keep=np.flatnonzero(~drop),
            n_empty=int(empty.sum()),
            n_duplicate=0,
            n_dominated=int(drop.sum()) - int(empty.sum()),
            complete=p.complete,
        )
    need = int(min_views)
    out = np.zeros(K, dtype=np.bool_)
    complete = True
    if fast:
        from .exact_kernels import covered_k_times, transpose_pattern

        rindptr, rind = transpose_pattern(cindptr, cind, n)
        for k0 in range(0, K, _PRUNE_CHUNK):
            if deadline is not None and time.perf_counter() > deadline:
                complete = False
                break
            covered_k_times(
                cindptr, cind, rindptr, rind, size, need, k0, min(K, k0 + _PRUNE_CHUNK), out
            )
    else:
        A = sp.csc_matrix((np.ones(cind.size), cind, cindptr), shape=(n, K))
        At = sp.csr_matrix(A.T)
        count = np.zeros(K, dtype=np.int64)
        for j0 in range(0, K, _BLOCK):
            j1 = min(K, j0 + _BLOCK)
            ov = sp.coo_matrix(At @ A[:, j0:j1])
            k, j = ov.row, ov.col + j0
            sup = (ov.data == size[k]) & (k != j) & ~empty[k]
            sup &= (size[j] > size[k]) | (j < k)
            count += np.bincount(k[sup], minlength=K)
        out = count >= need
    out &= ~empty
    keep = np.flatnonzero(~(empty | out))
    return Pruning(
        keep=keep,
        n_empty=int(empty.sum()),
        n_duplicate=0,
        n_dominated=int(out.sum()),
        complete=complete,
    )


def view_rule(evaluator, candidates) -> dict:
    """The pruning keywords (``min_views``, ``groups``) for an evaluator's view model."""
    model = getattr(evaluator, "model", None)
    k = int(getattr(model, "min_views", 1))
    if k <= 1:
        return {}
    if float(getattr(model, "min_angle", 0.0)) > 0.0:
        pos = {}
        groups = np.array(
            [pos.setdefault((float(c.x), float(c.y)), len(pos)) for c in candidates],
            dtype=np.int64,
        )
        return {"groups": groups}
    return {"min_views": k}


@dataclass(frozen=True)
class CandidateSet:
    """Candidates ready for an exact solver.

    Attributes
    ----------
    cameras
        The surviving candidates (pruned unless pruning was switched off).
    matrix
        ``(n_free, len(cameras))`` coverage matrix of ``cameras`` (fixed coverage included).
    original
        Every candidate before pruning (used to pad a layout up to the requested count).
    original_matrix
        Coverage matrix of ``original``.
    pruning
        What was removed (``None`` when not pruned).
    complete
        ``False`` when a deadline stopped the scope computation: ``original`` then holds only
        the candidates whose scopes were computed, so no bound over the full set is known.
    timings
        Seconds spent per preparation step (``scopes``, ``matrix``, ``prune``).
    """

    cameras: tuple[Camera, ...]
    matrix: sp.csc_matrix
    original: tuple[Camera, ...]
    original_matrix: sp.csc_matrix
    pruning: Pruning | None
    complete: bool = True
    timings: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.cameras)


def prepare(
    evaluator,
    candidates=None,
    *,
    do_prune: bool = True,
    scopes=None,
    deadline: float | None = None,
    fast: bool = True,
) -> CandidateSet:
    """Coverage matrix and (optionally) pruning of a candidate set.

    Parameters
    ----------
    evaluator
        The evaluator of the scenario.
    candidates
        Cameras to choose from; default :func:`generate` of the evaluator's scenario.
    do_prune
        Apply dominance pruning (exact; on by default).
    scopes
        The candidates' scopes as flat cell indices when known (skips their computation).
    deadline
        ``time.perf_counter()`` value honoured by the scope computation (the candidates done
        by then are kept, ``complete = False``) and the pruning (stops early, still exact).
    fast
        :func:`prune_fast` (default) or the all-pairs :func:`prune` (the reference).

    Raises
    ------
    PlacementInputError
        When there are no candidates.
    """
    if candidates is None:
        candidates = generate(evaluator.scenario)
    candidates = tuple(candidates)
    if not candidates:
        raise PlacementInputError(
            f"{evaluator.scenario.source or evaluator.scenario.name}: the candidate set is "
            "empty (check [placement] stride/mount/headings or [[placement.candidates]])"
        )
    timings: dict[str, float] = {}
    t = time.perf_counter()
    complete = True
    if scopes is None:
        scopes, complete = candidate_scopes(evaluator, candidates, deadline=deadline)
        if not complete:
            done = [k for k, c in enumerate(scopes) if c is not None]
            if not done:  # nothing computed in time: the first point, so a layout exists
                first, _ = candidate_scopes(evaluator, candidates[:1])
                scopes[0] = first[0]
                done = [0]
            candidates = tuple(candidates[k] for k in done)
            scopes = [scopes[k] for k in done]
    timings["scopes"] = time.perf_counter() - t
    t = time.perf_counter()
    M = coverage_matrix(evaluator, candidates, scopes)
    timings["matrix"] = time.perf_counter() - t
    if not do_prune:
        return CandidateSet(candidates, M, candidates, M, None, complete, timings)
    t = time.perf_counter()
    _, index = free_cells(evaluator.free)
    fixed = np.asarray(evaluator.fixed_mask, dtype=bool).ravel()[index >= 0]
    if fast and deadline is not None and time.perf_counter() > deadline:
        # no time left to prune: keep everything (exact, only larger)
        p = Pruning(np.arange(len(candidates)), 0, 0, 0, complete=False)
    else:
        rule = view_rule(evaluator, candidates)  # docs/model.md §7: the k-view rules
        p = prune_fast(M, fixed, deadline=deadline, **rule) if fast else prune(M, fixed, **rule)
    timings["prune"] = time.perf_counter() - t
    kept = tuple(candidates[i] for i in p.keep)
    return CandidateSet(kept, sp.csc_matrix(M[:, p.keep]), candidates, M, p, complete, timings)
