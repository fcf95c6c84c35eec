"""``ValueField``: the value of every cell toward one target cell, and its optimal paths."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..errors import UnreachableError
from ..grid import Grid
from ..paths import polyline_cells

__all__ = ["ValueField"]


class ValueField:
    """Cheapest cost (exposure) or arrival time (headwind) from every cell to one target.

    Fields are solved *from* the target, so one solve serves every start cell.

    Parameters
    ----------
    values
        ``(ny, nx)`` float64, ``inf`` where blocked or unreachable. Stored read-only.
    source
        ``(iy, ix)`` of the target cell.
    backend
        ``"dijkstra4" | "dijkstra8" | "dijkstra16" | "fmm" | "oum"``.
    grid
        The grid the values live on.
    predecessors
        Graph backends: ``(ny, nx)`` int64, the row-major flat index of the next cell toward
        the target (``-1`` at the target and where there is no path).
    tracer
        Continuous backends: ``tracer(field, start_cell) -> ndarray (k, 2)`` of world points
        from the start cell centre to the target cell centre. ``fmm`` uses gradient
        descent; ``oum`` supplies its own (characteristics).
    data
        Any further backend-private data (e.g. the inputs a tracer needs).
    copy
        Copy ``values`` and ``predecessors`` (default). ``False`` adopts them without a copy
        when they already are C-contiguous of the right dtype; for arrays nobody else holds.

    Notes
    -----
    Immutable by convention: the arrays are flagged read-only; the object caches derived
    data (gradients for tracing) privately.
    """

    __slots__ = ("values", "source", "backend", "grid", "predecessors", "tracer", "data", "_cache")

    def __init__(
        self,
        values: np.ndarray,
        source: tuple[int, int],
        backend: str,
        grid: Grid,
        *,
        predecessors: np.ndarray | None = None,
        tracer: Callable[[ValueField, tuple[int, int]], np.ndarray] | None = None,
        data: dict[str, Any] | None = None,
        copy: bool = True,
    ):
        # copy by default: the array is flagged read-only below, which must not leak back
        # into the caller's array; backends that own a fresh array pass copy=False
        values = np.array(values, dtype=np.float64, order="C", copy=True if copy else None)
        if values.shape != grid.shape:
            raise ValueError(f"values have shape {values.shape}, grid is {grid.shape}")
        values.flags.writeable = False
        self.values = values
        self.source = (int(source[0]), int(source[1]))
        self.backend = str(backend)
        self.grid = grid
        if predecessors is not None:
            predecessors = np.array(
                predecessors, dtype=np.int64, order="C", copy=True if copy else None
            )
            if predecessors.shape != grid.shape:
                raise ValueError("predecessors must have the grid's shape")
            predecessors.flags.writeable = False
        self.predecessors = predecessors
        self.tracer = tracer
        self.data = dict(data or {})
        self._cache: dict[str, Any] = {}

    def __getstate__(self) -> dict[str, Any]:
        # the cache (e.g. a descent's gradient arrays) is cheap to rebuild: do not ship it
        return {k: getattr(self, k) for k in self.__slots__ if k != "_cache"}

    def __setstate__(self, state: dict[str, Any]) -> None:
        for k, val in state.items():
            object.__setattr__(self, k, val)
        self.values.flags.writeable = False
        if self.predecessors is not None:
            self.predecessors.flags.writeable = False
        self._cache = {}

    def __repr__(self) -> str:
        ny, nx = self.grid.shape
        return f"ValueField(backend={self.backend!r}, source={self.source}, shape=({ny}, {nx}))"

    # ------------------------------------------------------------------ values
    def value_at(self, cell) -> float:
        """Value of cell ``(iy, ix)`` (``inf`` if blocked or unreachable)."""
        iy, ix = self._check_cell(cell)
        return float(self.values[iy, ix])

    def _check_cell(self, cell) -> tuple[int, int]:
        iy, ix = int(cell[0]), int(cell[1])
        ny, nx = self.grid.shape
        if not (0 <= iy < ny and 0 <= ix < nx):
            raise ValueError(f"cell {tuple(cell)!r} lies outside the {ny}x{nx} grid")
        return iy, ix

    def _check_reachable(self, cell) -> tuple[int, int]:
        iy, ix = self._check_cell(cell)
        if not np.isfinite(self.values[iy, ix]):
            raise UnreachableError(
                f"cell ({iy}, {ix}) cannot reach the target cell {self.source} (blocked or cut off)"
            )
        return iy, ix

    # ------------------------------------------------------------------ paths
    def path_cells(self, start_cell) -> np.ndarray:
        """Cells ``(iy, ix)`` of an optimal path, start cell first, target cell last.

        Graph backends: the predecessor chain (consecutive cells are one move apart).
        Continuous backends: the cells the traced polyline passes through, in order,
        without repeats of consecutive cells (pieces along a shared edge give the first
        of the two cells).

        Returns
        -------
        int64 array (k, 2)

        Raises
        ------
        UnreachableError
            If the start cell is blocked or cannot reach the target.
        """
        iy, ix = self._check_reachable(start_cell)
        if self.predecessors is None:
            pts = self.path((iy, ix))
            ca, _, _ = polyline_cells(pts, self.grid)
            cells = np.vstack([[iy, ix], ca, list(self.source)]).astype(np.int64)
            keep = np.ones(len(cells), bool)
            keep[1:] = np.any(cells[1:] != cells[:-1], axis=1)
            return cells[keep]
        nx = self.grid.nx
        pred = self.predecessors.ravel()
        q = iy * nx + ix
        target = self.source[0] * nx + self.source[1]
        chain = [q]
        # a predecessor chain is acyclic and at most one visit per cell long
        for _ in range(pred.size):
            if q == target:
                break
            q = int(pred[q])
            if q < 0:
                raise UnreachableError(f"cell ({iy}, {ix}) has no path to {self.source}")
            chain.append(q)
        else:  # pragma: no cover - guards against a corrupt predecessor array
            raise RuntimeError("predecessor chain does not reach the target")
        flat = np.asarray(chain, dtype=np.int64)
        return np.column_stack([flat // nx, flat % nx])

    def path(self, start_cell) -> np.ndarray:
        """World points ``(x, y)`` of an optimal path from the start cell centre to the target
        cell centre.

        Returns
        -------
        float64 array (k, 2)
            ``k == 1`` when the start is the target cell.

        Raises
        ------
        UnreachableError
            If the start cell is blocked or cannot reach the target.
        NotImplementedError
            If the backend supplied neither predecessors nor a tracer.
        """
        iy, ix = self._check_reachable(start_cell)
        if self.predecessors is not None:
            cells = self.path_cells((iy, ix))
            g = self.grid
            return np.column_stack(
                [g.xmin + (cells[:, 1] + 0.5) * g.h, g.ymin + (cells[:, 0] + 0.5) * g.h]
            )
        if self.tracer is None:
            raise NotImplementedError(f"backend {self.backend!r} provides no path tracer")
        if (iy, ix) == self.source:
            return np.array([self.grid.centre(iy, ix)], dtype=np.float64)
        return np.asarray(self.tracer(self, (iy, ix)), dtype=np.float64)
