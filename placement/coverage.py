"""Incremental coverage: how many cameras see each cell, updated one scope at a time."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from numba import njit

__all__ = ["Coverage"]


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
    # remove(old) then add(new) in one pass over each mask
    for i in range(old.size):
        if old[i]:
            c = counts[i] - 1
            counts[i] = c
            union[i] = c > 0
    for i in range(new.size):
        if new[i]:
            c = counts[i] + 1
            counts[i] = c
            union[i] = c > 0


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
