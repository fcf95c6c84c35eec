"""Discrete candidate sets: the coverage matrix and exact dominance pruning."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from placement.camera import Camera
from placement.errors import PlacementInputError

__all__ = [
    "CandidateSet",
    "Pruning",
    "coverage_matrix",
    "free_cells",
    "generate",
    "prepare",
    "prune",
]

# columns of the pairwise-overlap product computed at once: bounds the dense work to
# about K * _BLOCK entries, so 10^4 candidates stay well under a gigabyte
_BLOCK = 512


def generate(scenario) -> tuple[Camera, ...]:
    """The scenario's candidate cameras (docs/model.md §7), from :mod:`solvers.space`."""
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


def coverage_matrix(evaluator, candidates) -> sp.csc_matrix:
    """Which free cell each candidate sees.

    Parameters
    ----------
    evaluator
        A :class:`placement.objective.Evaluator`; its ``scope`` (cached by pose) and ``free``
        mask are used, so the matrix agrees with what ``evaluate`` scores.
    candidates
        Sequence of :class:`~placement.camera.Camera`.

    Returns
    -------
    scipy.sparse.csc_matrix, float64, shape ``(n_free, K)``
        ``A[j, k] = 1`` when free cell ``j`` (row-major order of the free cells) lies in the
        scope of candidate ``k``. Float so products count exactly (integers below 2**53).
    """
    cells, index = free_cells(evaluator.free)
    indptr = np.zeros(len(candidates) + 1, dtype=np.int64)
    rows = []
    for k, cam in enumerate(candidates):
        mask = np.asarray(evaluator.scope(cam), dtype=bool).ravel()
        r = index[np.flatnonzero(mask)]
        # scopes are subsets of the free cells by docs/model.md §3; drop anything else defensively
        r = r[r >= 0]
        rows.append(r)
        indptr[k + 1] = indptr[k] + r.size
    ind = np.concatenate(rows) if rows else np.zeros(0, dtype=np.int64)
    data = np.ones(ind.size, dtype=np.float64)
    return sp.csc_matrix((data, ind, indptr), shape=(cells.size, len(candidates)))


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
    """

    keep: np.ndarray
    n_empty: int
    n_duplicate: int
    n_dominated: int

    @property
    def n_removed(self) -> int:
        return self.n_empty + self.n_duplicate + self.n_dominated


def prune(matrix: sp.spmatrix, fixed: np.ndarray | None = None) -> Pruning:
    """Exact dominance pruning of a candidate set.

    Candidate ``k`` is dropped when its coverage minus the fixed cameras' coverage is empty,
    equals that of a candidate with a smaller index, or is a strict subset of another
    candidate's. This is exact for at-most-N placement because the adversary's cost is
    monotone in coverage: in any layout a dominated camera can be swapped for its dominator
    (or simply removed when the dominator is already placed) without lowering the value.
    Dominance is a strict partial order, so every dropped candidate has a surviving
    dominator.

    Parameters
    ----------
    matrix
        ``(n_free, K)`` 0/1 coverage matrix (:func:`coverage_matrix`).
    fixed
        ``(n_free,)`` bool: free cells already seen by the fixed cameras, or ``None``.

    Returns
    -------
    Pruning
    """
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
    """

    cameras: tuple[Camera, ...]
    matrix: sp.csc_matrix
    original: tuple[Camera, ...]
    original_matrix: sp.csc_matrix
    pruning: Pruning | None

    def __len__(self) -> int:
        return len(self.cameras)


def prepare(evaluator, candidates=None, *, do_prune: bool = True) -> CandidateSet:
    """Coverage matrix and (optionally) pruning of a candidate set.

    Parameters
    ----------
    evaluator
        The evaluator of the scenario.
    candidates
        Cameras to choose from; default :func:`generate` of the evaluator's scenario.
    do_prune
        Apply :func:`prune` (exact; on by default).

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
    M = coverage_matrix(evaluator, candidates)
    if not do_prune:
        return CandidateSet(candidates, M, candidates, M, None)
    _, index = free_cells(evaluator.free)
    fixed = np.asarray(evaluator.fixed_mask, dtype=bool).ravel()[index >= 0]
    p = prune(M, fixed)
    kept = tuple(candidates[i] for i in p.keep)
    return CandidateSet(kept, sp.csc_matrix(M[:, p.keep]), candidates, M, p)
