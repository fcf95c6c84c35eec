"""The adversary's graph for the exact solvers: arcs, Dijkstra, paths, cuts and gains.

Shared by ``milp``, ``pathbb`` and ``coverage`` (docs/solvers.md). Exposure model on a graph
backend only (docs/model.md §4): :func:`check_supported` refuses the others.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph

from placement.errors import PlacementInputError
from placement.hj.stencils import GRAPH_BACKENDS, arcs

from ..candidates import free_cells

__all__ = ["Network", "check_supported"]


def check_supported(evaluator) -> None:
    """Raise ``PlacementInputError`` unless the evaluator is exposure on a graph backend."""
    model = evaluator.scenario.model
    backend = getattr(evaluator, "backend", model.backend)
    if model.kind != "exposure" or backend not in GRAPH_BACKENDS:
        raise PlacementInputError(
            f"the exact solvers need the exposure model on a graph backend "
            f"({', '.join(GRAPH_BACKENDS)}); got model {model.kind!r} with backend "
            f"{backend!r} (fmm, oum and the headwind model have no finite graph to dualise)"
        )



class Network:
    """The adversary's graph over the free cells, with the candidates' coverage.

    Parameters
    ----------
    evaluator
        Exposure-model evaluator on a graph backend (its backend, free mask, fixed
        coverage, pairs and ``eta`` are read).
    matrix
        ``(n_free, K)`` coverage matrix of the candidates (:func:`coverage_matrix`).

    Notes
    -----
    Cells are numbered ``0..n-1`` in row-major order of the free cells. ``U`` are the cells
    a candidate can cover that no fixed camera covers: the only cells with a ``y`` variable.
    """

    def __init__(self, evaluator, matrix: sp.spmatrix):
        check_supported(evaluator)
        sc = evaluator.scenario
        self.grid = evaluator.grid
        self.backend = getattr(evaluator, "backend", sc.model.backend)
        self.eta = float(sc.model.eta)
        # docs/model.md §3: with k >= 2 views ``fixed`` is what the fixed cameras watch (the
        # evaluator's fixed_mask) and the solvers' "covered" is "watched"; ``views`` is the
        # integer programs' formulation of it (milp, coverage set it)
        self.min_views = int(getattr(sc.model, "min_views", 1))
        self.views = None
        self.fixed_views = None
        free = np.asarray(evaluator.free, dtype=bool)
        self.shape = free.shape
        self.cells, self.index = free_cells(free)
        n = self.n = self.cells.size
        tail, head, length = arcs(free, self.backend, self.grid.h)
        self.tail = self.index[tail]
        self.head = self.index[head]
        self.length = length
        self.fixed = np.asarray(evaluator.fixed_mask, dtype=bool).ravel()[self.cells]
        if self.min_views >= 2:
            # how many fixed cameras see each free cell (seen is not yet watched)
            counts = np.asarray(evaluator.view_counts(()), dtype=np.float64)
            self.fixed_views = counts.ravel()[self.cells]
        f = self.fixed.astype(np.float64)
        self.base = length * (1.0 + self.eta * (f[self.tail] + f[self.head]) / 2.0)
        self.half = length * self.eta / 2.0
        C = sp.csc_matrix(matrix, dtype=np.float64)
        if C.shape[0] != n:
            raise ValueError(f"coverage matrix has {C.shape[0]} rows, expected {n} free cells")
        self.K = C.shape[1]
        # the inverted index cell -> candidates that see it (rows of A, sorted), built by
        # one linear pass rather than a general sparse conversion
        from ..exact_kernels import transpose_pattern

        C.sum_duplicates()
        rptr, rind = transpose_pattern(
            C.indptr.astype(np.int64), C.indices.astype(np.int64), n
        )
        A = sp.csr_matrix((np.ones(rind.size), rind, rptr), shape=C.shape)
        A.has_sorted_indices = True
        coverable = (np.diff(rptr) > 0) & ~self.fixed
        self.U = np.flatnonzero(coverable)
        self.uindex = np.full(n, -1, dtype=np.int64)
        self.uindex[self.U] = np.arange(self.U.size)
        self.AU = sp.csr_matrix(A[self.U])
        self.A = C
        self.Ar = A
        # pairs
        g = self.grid
        self.starts = np.array([self.index[g.flat(*g.cell_of(*p.start))] for p in sc.pairs])
        self.targets = np.array([self.index[g.flat(*g.cell_of(*p.target))] for p in sc.pairs])
        norms = []
        for p in sc.pairs:
            (ax, ay), (bx, by) = g.centre_of_point(*p.start), g.centre_of_point(*p.target)
            norms.append(math.hypot(bx - ax, by - ay))
        self.norm = np.array(norms)
        self.P = len(norms)
        self.weight = 1.0 / (self.P * self.norm)
        # one CSR pattern for every Dijkstra: only the weights change
        m = self.tail.size
        G = sp.csr_matrix(
            (np.arange(1, m + 1, dtype=np.float64), (self.tail, self.head)), shape=(n, n)
        )
        self._perm = G.data.astype(np.int64) - 1
        self._G = G
        key = self.tail * n + self.head
        self._arc_order = np.argsort(key, kind="stable")
        self._arc_keys = key[self._arc_order]

    # ---------------------------------------------------------------- coverage
    def y_of(self, chosen) -> np.ndarray:
        """``y`` on ``U`` of a set of candidate indices."""
        z = np.zeros(self.K)
        z[np.asarray(chosen, dtype=np.int64)] = 1.0
        return np.minimum(1.0, self.AU @ z)

    def full(self, yU: np.ndarray | None) -> np.ndarray:
        """Coverage beyond the fixed cameras on every free cell, from ``y`` on ``U``."""
        Y = np.zeros(self.n)
        if yU is not None:
            Y[self.U] = yU
        return Y

    def arc_costs(self, yU: np.ndarray | None = None) -> np.ndarray:
        """Arc costs ``len * (1 + eta * (v_i + v_j) / 2)`` with ``v = fixed + y``."""
        if yU is None:
            return self.base.copy()
        Y = self.full(yU)
        return self.base + self.half * (Y[self.tail] + Y[self.head])

    def dijkstra(self, roots, yU=None, *, predecessors=False):
        """Shortest-path costs from ``roots`` under coverage ``y`` (fractional allowed)."""
        w = self.arc_costs(yU)
        self._G.data = w[self._perm]
        return csgraph.dijkstra(
            self._G, directed=True, indices=np.asarray(roots), return_predecessors=predecessors
        )

    def bounds(self, roots) -> tuple[np.ndarray, np.ndarray]:
        """Costs from ``roots`` with no placed camera and with every cell of ``U`` covered."""
        lo = np.atleast_2d(self.dijkstra(roots))
        hi = np.atleast_2d(self.dijkstra(roots, np.ones(self.U.size)))
        return lo, hi

    # ---------------------------------------------------------------- paths and cuts
    def path_arcs(self, path: np.ndarray) -> np.ndarray:
        """Arc ids along a path given as free-cell indices (raises if a step is no arc)."""
        path = np.asarray(path, dtype=np.int64)
        key = path[:-1] * self.n + path[1:]
        pos = np.searchsorted(self._arc_keys, key)
        pos = np.minimum(pos, self._arc_keys.size - 1)
        if np.any(self._arc_keys[pos] != key):
            raise ValueError("path contains a step that is not an arc of the graph")
        return self._arc_order[pos]

    def path_from_cells(self, cells_iyix: np.ndarray) -> np.ndarray:
        """Free-cell indices of a ``(k, 2)`` array of ``(iy, ix)`` cells."""
        c = np.asarray(cells_iyix, dtype=np.int64).reshape(-1, 2)
        return self.index[c[:, 0] * self.shape[1] + c[:, 1]]

    @staticmethod
    def path_from_predecessors(pred: np.ndarray, root: int, end: int) -> np.ndarray:
        """Cells from ``root`` to ``end`` along a csgraph predecessor row."""
        out = [int(end)]
        while out[-1] != root:
            p = int(pred[out[-1]])
            if p < 0:
                raise ValueError("no path in the predecessor tree")
            out.append(p)
        return np.array(out[::-1], dtype=np.int64)

    def cut(self, arc_ids: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        """A path's cost as ``const + coef @ y[cols]`` (``cols`` index ``U``)."""
        const = float(self.base[arc_ids].sum())
        ends = np.concatenate([self.tail[arc_ids], self.head[arc_ids]])
        w = np.concatenate([self.half[arc_ids], self.half[arc_ids]])
        u = self.uindex[ends]
        keep = u >= 0
        coef = np.bincount(u[keep], weights=w[keep], minlength=self.U.size)
        cols = np.flatnonzero(coef)
        return const, cols, coef[cols]

    def path_gains(self, arc_ids: np.ndarray, covered: np.ndarray) -> np.ndarray:
        """Per-cell weight of a path: what covering each still-uncovered cell would add."""
        ends = np.concatenate([self.tail[arc_ids], self.head[arc_ids]])
        w = np.concatenate([self.half[arc_ids], self.half[arc_ids]])
        keep = ~covered[ends]
        return np.bincount(ends[keep], weights=w[keep], minlength=self.n)

    def roots(self) -> tuple[list[int], list[tuple[int, int]]]:
        """Root cells for the potentials and, per pair, ``(root position, other endpoint)``.

        Greedy set cover of the pairs by their endpoints: pairs sharing a start or a target
        share one root, since the graph is undirected.
        """
        remaining = set(range(self.P))
        chosen: list[int] = []
        assign: dict[int, tuple[int, int]] = {}
        while remaining:
            count: dict[int, int] = {}
            for p in sorted(remaining):
                for c in (int(self.starts[p]), int(self.targets[p])):
                    count[c] = count.get(c, 0) + 1
            best = max(sorted(count), key=lambda c: count[c])
            pos = len(chosen)
            chosen.append(best)
            for p in sorted(remaining):
                s, t = int(self.starts[p]), int(self.targets[p])
                if best in (s, t):
                    assign[p] = (pos, t if best == s else s)
                    remaining.discard(p)
        return chosen, [assign[p] for p in range(self.P)]

