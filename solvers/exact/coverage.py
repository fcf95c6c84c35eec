"""The ``coverage`` baseline: the art-gallery MILP that maximises covered free cells with N cameras."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from placement.errors import PlacementInputError

from ..base import Outcome, Solver, Status
from ..candidates import prepare
from ..registry import register
from .common import pad_layout
from .mip import MipModel, check_mip_solver, solve_mip
from .network import Network
from .views import ViewLinks, refusal

__all__ = ["CoverageIP", "CoverageOptions", "WEIGHTS", "cell_weights"]

WEIGHTS = ("uniform", "routes")


def cell_weights(net: Network, kind: str) -> np.ndarray:
    """Weight of each free cell in the coverage objective.

    ``"uniform"``: 1 per cell (the classic art-gallery count). ``"routes"``: cells on cheap
    routes count more, ``sum_p max(0, 1 - detour_p(j) / u_p)`` with ``detour`` the extra
    cost of the cheapest start-to-target path through cell ``j`` (no placed cameras) and
    ``u_p`` the pair's cost: a cell on a shortest path weighs 1 per pair, a cell reachable
    only by doubling the cost weighs 0.
    """
    if kind == "uniform":
        return np.ones(net.n)
    if kind == "routes":
        ds = np.atleast_2d(net.dijkstra(net.starts))
        dt = np.atleast_2d(net.dijkstra(net.targets))
        w = np.zeros(net.n)
        for p in range(net.P):
            u = ds[p, net.targets[p]]
            detour = ds[p] + dt[p] - u
            share = np.where(np.isfinite(detour), 1.0 - detour / u, 0.0)
            w += np.clip(share, 0.0, None)
        return w
    raise PlacementInputError(f"coverage: unknown weights {kind!r}; valid: {', '.join(WEIGHTS)}")


@dataclass(frozen=True, kw_only=True)
class CoverageOptions:
    """Options of ``coverage``.

    Attributes
    ----------
    weights
        ``"uniform"`` (count covered free cells) or ``"routes"`` (see :func:`cell_weights`).
    time_limit
        Seconds for the MILP.
    mip_solver
        As for ``milp``: ``"HIGHS"`` (highspy), ``"cvxpy:HIGHS"`` or another cvxpy solver.
    prune
        Exact dominance pruning first (coverage is monotone too, so it is exact here).
    """

    weights: str = "uniform"
    time_limit: float = 60.0
    mip_solver: str = "HIGHS"
    prune: bool = True

    def validate(self) -> None:
        if self.weights not in WEIGHTS:
            raise PlacementInputError(
                f"coverage: unknown weights {self.weights!r}; valid: {', '.join(WEIGHTS)}"
            )
        if not (isinstance(self.time_limit, int | float) and self.time_limit > 0):
            raise PlacementInputError(
                f"coverage: time_limit must be > 0 s, got {self.time_limit!r}"
            )
        check_mip_solver(self.mip_solver)


def _coverage_model(net: Network, w: np.ndarray, count: int) -> MipModel:
    """``max sum_u w_u y_u`` s.t. ``y_u <= sum_k A[u, k] z_k``, ``sum z <= N``.

    Under the view requirement (``net.views`` active) ``y_u`` is the watched indicator of
    docs/model.md §3, tied to ``z`` by :mod:`placement.solvers.exact.views`.
    """
    K, nU = net.K, net.U.size
    views = net.views
    if views is not None and views.active:
        links = views.link(net.U, net.AU, np.arange(K), ycol=K, r0=1, c0=K + nU)
        ncol = K + nU + links.n_extra
        rows = np.concatenate([np.zeros(K, np.int64), links.rows])
        cols = np.concatenate([np.arange(K), links.cols])
        vals = np.concatenate([np.ones(K), links.vals])
        nrow = 1 + links.nrow
        A = sp.csr_matrix((vals, (rows, cols)), shape=(nrow, ncol))
        c = np.concatenate([np.zeros(K), -w[net.U], np.zeros(links.n_extra)])
        integer = np.zeros(ncol, dtype=bool)
        integer[:K] = True
        integer[K : K + nU] = links.y_integer
        row_hi = np.concatenate([[float(count)], links.hi])
        return MipModel(
            c, A, np.full(nrow, -np.inf), row_hi, np.zeros(ncol), np.ones(ncol), integer
        )
    AU = sp.coo_matrix(net.AU)
    rows = np.concatenate([np.zeros(K, np.int64), 1 + np.arange(nU), 1 + AU.row])
    cols = np.concatenate([np.arange(K), K + np.arange(nU), AU.col.astype(np.int64)])
    vals = np.concatenate([np.ones(K), np.ones(nU), -AU.data])
    A = sp.csr_matrix((vals, (rows, cols)), shape=(1 + nU, K + nU))
    c = np.concatenate([np.zeros(K), -w[net.U]])
    integer = np.zeros(K + nU, dtype=bool)
    integer[:K] = True
    row_hi = np.concatenate([[float(count)], np.zeros(nU)])
    return MipModel(
        c, A, np.full(1 + nU, -np.inf), row_hi, np.zeros(K + nU), np.ones(K + nU), integer
    )


@register
class CoverageIP(Solver):
    """Art-gallery baseline: the N candidates that see the most free cells (MILP)."""

    name = "coverage"
    is_exact = False  # exact for coverage, not for J: it proves nothing about the adversary
    is_stochastic = False
    needs_candidates = True
    models_views = True  # watched cells per docs/model.md §3 (solvers/exact/views.py)
    Options = CoverageOptions

    @classmethod
    def views_refusal(cls, model) -> str | None:
        return refusal(cls.name, model)

    def _run(self, problem, budget, rng, recorder) -> Outcome:
        t0 = time.perf_counter()
        opts = self.options
        ev = problem.evaluator
        cset = prepare(ev, problem.candidates, do_prune=opts.prune)
        # the coverage model needs no graph, but Network also validates the model kind
        net = Network(ev, cset.matrix)
        net.views = ViewLinks(ev, net, cset.cameras, self.name)
        w = cell_weights(net, opts.weights)
        count = min(problem.count, len(cset.cameras))
        extra = {
            "n_candidates": len(cset.original),
            "n_kept": len(cset.cameras),
            "weights": opts.weights,
        }
        if count == 0:
            chosen, cov_status = (), "optimal"
            extra["covered"] = float(w[net.fixed].sum())
        else:
            res = solve_mip(
                _coverage_model(net, w, count),
                solver=opts.mip_solver,
                time_limit=opts.time_limit - (time.perf_counter() - t0),
                rel_gap=1e-9,
            )
            if res.x is None:
                return Outcome(
                    layout=(),
                    status=Status.ERROR,
                    message=f"coverage MILP ended without a solution ({res.message})",
                )
            chosen = tuple(int(k) for k in np.flatnonzero(res.x[: net.K] > 0.5))
            cov_status = res.status
            base = float(w[net.fixed].sum())
            extra["covered"] = base - res.objective
            extra["covered_bound"] = base - res.bound if math.isfinite(res.bound) else math.inf
        extra["coverage_status"] = cov_status
        layout = pad_layout(cset, tuple(cset.cameras[k] for k in chosen), problem.count, net)
        recorder.evaluate(layout, move="coverage")  # the interdiction value, for comparison
        return Outcome(
            layout=layout,
            status=Status.FEASIBLE,
            message=f"coverage MILP {cov_status}",
            extra=extra,
        )
