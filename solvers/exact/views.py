"""The view requirement of docs/model.md §3 (``min_views``, ``min_angle``) as linear constraints.

The integer programs of ``milp`` and ``coverage`` carry one variable ``y_u`` per cell that
some candidate sees and the fixed cameras do not already watch; with ``min_views = 1`` it
is the coverage, ``y_u <= sum_j A[u, j] x_j``. Under the view requirement ``y_u`` is the
*watched* indicator instead:

* ``min_angle = 0``: ``k y_u <= f_u + sum_j A[u, j] x_j`` with ``y_u`` binary (``f_u``
  the fixed cameras that see ``u``); with ``y`` continuous a cell seen by fewer than ``k``
  cameras would count as partly watched.
* ``min_views = 2``, ``min_angle = a > 0``: one continuous ``z_{u,s}`` per camera ``s``
  (fixed or candidate) seeing ``u`` that has some distinct partner there, with
  ``z_{u,s} <= x_s``, ``z_{u,s} <= sum of x_l over the partners l of s at u`` (a fixed
  partner counts 1) and ``2 y_u <= sum_s z_{u,s}``, ``y_u`` continuous. With ``x``
  integral, a positive ``z_{u,s}`` needs ``s`` placed and a placed partner, so ``y_u > 0``
  needs a placed distinct pair; a placed distinct pair ``(s, l)`` allows ``z_{u,s} =
  z_{u,l} = 1`` and so ``y_u = 1``. Exact, with no pair variable.
* ``min_views >= 3`` with ``min_angle > 0`` has no formulation here: refused as bad input.

Two views are distinct by :func:`placement.coverage.distinct_pair` on the orientations of
:func:`placement.coverage.view_orientations`, the arithmetic of ``watched_mask``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from placement.coverage import cell_centres, distinct_pairs, view_orientations
from placement.errors import PlacementInputError

__all__ = ["MAX_PAIR_TESTS", "Links", "ViewLinks", "refusal", "view_mode"]

# The pair form tests every two views of each cell (sum over cells of views squared); past
# this many a model could not be built in memory, let alone solved, so it is refused
MAX_PAIR_TESTS = 50_000_000


def view_mode(model) -> str:
    """``"cover"`` (``k = 1``), ``"count"`` (no angle), ``"pairs"`` (``k = 2``) or ``""``."""
    k = int(getattr(model, "min_views", 1))
    a = float(getattr(model, "min_angle", 0.0))
    if k <= 1:
        return "cover"
    if a <= 0.0:
        return "count"
    return "pairs" if k == 2 else ""


def refusal(solver: str, model) -> str | None:
    """The bad-input message of a formulation solver for a view model it cannot write."""
    if view_mode(model):
        return None
    return (
        f"model.min_views: {solver} has no exact formulation of min_views = "
        f"{int(model.min_views)} with model.min_angle = {float(model.min_angle):g} > 0 "
        "(it models min_views >= 2 without angle, and min_views = 2 with one); use pathbb, "
        "which scores through the evaluator, or a heuristic"
    )


@dataclass
class Links:
    """Linking rows of ``y`` to the candidate columns, for one model (see :meth:`ViewLinks.link`).

    ``rows, cols, vals, hi`` are COO entries and upper bounds (lower bounds are ``-inf``) of
    ``nrow`` rows; ``n_extra`` columns follow (continuous, in ``[0, 1]``); ``y_integer``
    says whether the ``y`` columns must be integer.
    """

    rows: np.ndarray
    cols: np.ndarray
    vals: np.ndarray
    hi: np.ndarray
    nrow: int
    n_extra: int
    y_integer: bool
    # for values(): the pieces of the formulation
    mode: str
    k: int
    fcount: np.ndarray  # fixed views per y row
    sub: sp.csr_matrix  # (ny, nz) candidate coverage of the y rows
    z_row: np.ndarray  # y row of each extra column
    z_cand: np.ndarray  # model column of its candidate, -1 for a fixed camera
    z_fixed_partners: np.ndarray  # fixed partners of each extra column
    partners: sp.csr_matrix  # (n_extra, nz): candidate partners of each extra column

    def values(self, x: np.ndarray, *, relaxed: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """The largest ``(y, z)`` these rows allow for candidate values ``x`` (model columns).

        With integral ``x`` that is the watched indicator (and a feasible start); with
        ``relaxed`` and fractional ``x`` it is what the LP relaxation allows.
        """
        x = np.asarray(x, dtype=np.float64)
        if self.mode == "count":
            views = self.fcount + self.sub @ x
            if relaxed:
                return np.minimum(1.0, views / self.k), np.zeros(0)
            return (views >= self.k - 1e-9).astype(np.float64), np.zeros(0)
        own = np.where(self.z_cand >= 0, x[np.maximum(self.z_cand, 0)], 1.0)
        other = np.minimum(1.0, self.z_fixed_partners + self.partners @ x)
        z = np.minimum(own, other)
        y = np.minimum(
            1.0, np.bincount(self.z_row, weights=z, minlength=self.sub.shape[0]) / 2.0
        )
        return y, z


class ViewLinks:
    """Builds the watched-indicator rows of docs/model.md §3 for the exact solvers' models.

    Parameters
    ----------
    evaluator
        Its model (``min_views``, ``min_angle``), grid and fixed cameras are read.
    net
        The :class:`~placement.solvers.exact.network.Network` (free-cell numbering).
    cameras
        The candidates, aligned with the network's coverage matrix columns.
    solver
        Name for the refusal message.

    Raises
    ------
    PlacementInputError
        ``min_views >= 3`` with ``min_angle > 0``.
    """

    def __init__(self, evaluator, net, cameras, solver: str = "milp"):
        model = evaluator.model
        self.mode = view_mode(model)
        msg = refusal(solver, model)
        if msg:
            raise PlacementInputError(msg)
        self.model = model
        self.cameras = tuple(cameras)
        self.k = int(getattr(model, "min_views", 1))
        self.a = float(getattr(model, "min_angle", 0.0))
        self.net = net
        self.grid = evaluator.grid
        if self.mode == "cover":
            return
        fixed = tuple(evaluator.fixed)
        n = net.n
        if fixed:
            cols = [np.asarray(evaluator.scope(c), dtype=bool).ravel()[net.cells] for c in fixed]
            F = sp.csr_matrix(np.column_stack(cols).astype(np.float64))
        else:
            F = sp.csr_matrix((n, 0))
        self.F = F
        self.fcount = np.asarray(F.sum(axis=1)).ravel()
        self.fx = np.array([float(c.x) for c in fixed])
        self.fy = np.array([float(c.y) for c in fixed])
        self.cx = np.array([float(c.x) for c in cameras])
        self.cy = np.array([float(c.y) for c in cameras])

    @property
    def active(self) -> bool:
        """Whether the view requirement changes the model (``min_views >= 2``)."""
        return self.mode != "cover"

    def link(self, ucells, sub, kids, *, ycol: int, r0: int, c0: int) -> Links:
        """The rows tying ``y`` (of cells ``ucells``) to the candidate columns.

        Parameters
        ----------
        ucells
            Free-cell indices of the ``y`` columns, in column order.
        sub
            ``(len(ucells), nz)`` coverage of those cells by the model's candidate columns
            (column ``m`` is candidate ``kids[m]``, at model column ``m``).
        kids
            Candidate index (into ``cameras``) of each candidate column.
        ycol, r0, c0
            Model column of the first ``y``, first row of these links, first extra column.
        """
        ucells = np.asarray(ucells, dtype=np.int64)
        kids = np.asarray(kids, dtype=np.int64)
        sub = sp.csr_matrix(sub, dtype=np.float64)
        sub.sum_duplicates()
        sub.sort_indices()
        ny, nz = sub.shape
        e0 = np.zeros(0, np.int64)
        if self.mode == "count":
            coo = sub.tocoo()
            rows = np.concatenate([r0 + np.arange(ny), r0 + coo.row.astype(np.int64)])
            cols = np.concatenate([ycol + np.arange(ny), coo.col.astype(np.int64)])
            vals = np.concatenate([np.full(ny, float(self.k)), -coo.data])
            fc = self.fcount[ucells]
            return Links(
                rows, cols, vals, fc.copy(), ny, 0, True, "count", self.k, fc, sub,
                e0, e0, np.zeros(0), sp.csr_matrix((0, nz)),
            )  # fmt: skip
        # pairs: every view of each cell, fixed ones first, with its orientation there
        nf = self.F.shape[1]
        E = sp.csr_matrix(sp.hstack([self.F[ucells], sub], format="csr"))
        E.sum_duplicates()
        E.sort_indices()
        indptr = E.indptr.astype(np.int64)
        col = E.indices.astype(np.int64)
        tests = int((np.diff(indptr) ** 2).sum())
        if tests > MAX_PAIR_TESTS:
            raise PlacementInputError(
                f"model.min_angle: the exact pair form of min_views = 2 with min_angle > 0 "
                f"would test {tests} pairs of views (more than {MAX_PAIR_TESTS}); use pathbb, "
                "or fewer candidates (stride, headings)"
            )
        erow = np.repeat(np.arange(ny, dtype=np.int64), np.diff(indptr))
        px = np.concatenate([self.fx, self.cx[kids]])
        py = np.concatenate([self.fy, self.cy[kids]])
        ccx, ccy = cell_centres(self.grid, self.net.cells[ucells])
        orient = view_orientations(px[col], py[col], ccx[erow], ccy[erow])
        e, f = distinct_pairs(indptr, np.ascontiguousarray(orient, dtype=np.float64), self.a)
        has = np.zeros(col.size, dtype=bool)
        has[e] = True
        zid = np.full(col.size, -1, dtype=np.int64)
        zid[has] = np.arange(int(has.sum()))
        nE = int(has.sum())
        z_row = erow[has]
        z_cand = np.where(col[has] >= nf, col[has] - nf, -1)
        f_fixed = col[f] < nf
        z_fixed_partners = np.bincount(zid[e[f_fixed]], minlength=nE).astype(np.float64)
        ce, cf = zid[e[~f_fixed]], col[f[~f_fixed]] - nf
        partners = sp.csr_matrix((np.ones(ce.size), (ce, cf)), shape=(nE, nz))
        rows, cols, vals, hi = [], [], [], []
        r = r0
        # z_e <= x_s for a candidate's entry
        cand = np.flatnonzero(z_cand >= 0)
        rid = r + np.arange(cand.size)
        rows += [rid, rid]
        cols += [c0 + cand, z_cand[cand]]
        vals += [np.ones(cand.size), -np.ones(cand.size)]
        hi.append(np.zeros(cand.size))
        r += cand.size
        # z_e <= fixed partners + sum of x over candidate partners (void with a fixed one)
        need = np.flatnonzero(z_fixed_partners < 1)
        rid = r + np.arange(need.size)
        pc = partners[need].tocoo()
        rows += [rid, rid[pc.row]]
        cols += [c0 + need, pc.col.astype(np.int64)]
        vals += [np.ones(need.size), -pc.data]
        hi.append(np.zeros(need.size))
        r += need.size
        # 2 y_u <= sum of the cell's z
        rid = r + np.arange(ny)
        rows += [rid, r + z_row]
        cols += [ycol + np.arange(ny), c0 + np.arange(nE)]
        vals += [np.full(ny, 2.0), -np.ones(nE)]
        hi.append(np.zeros(ny))
        r += ny
        return Links(
            np.concatenate(rows), np.concatenate(cols), np.concatenate(vals),
            np.concatenate(hi), r - r0, nE, False, "pairs", self.k, self.fcount[ucells], sub,
            z_row, z_cand, z_fixed_partners, partners,
        )  # fmt: skip

    def full(self) -> Links:
        """The links over every ``y`` cell and candidate (column layout of no model)."""
        net = self.net
        return self.link(net.U, net.AU, np.arange(net.K), ycol=0, r0=0, c0=0)
