"""The exact ``milp`` solver: the adversary's shortest path dualised into one MILP, or row generation.

Model (docs/model.md §4, exposure on graph backends; docs/solvers.md, Measured facts). For a root cell
``r`` the potentials ``d`` over the free cells satisfy, for every arc ``(i, j)`` of the
graph (both directions, :func:`placement.hj.stencils.arcs`),

    d[j] - d[i] <= len_ij * (1 + eta * (Y_i + Y_j) / 2),    d[r] = 0,

where ``Y = 1`` on cells the fixed cameras see, ``Y = y`` (continuous in ``[0, 1]``,
``y_j <= sum_k A[j, k] z_k``) on cells some candidate sees, ``0`` elsewhere; ``z`` are the
binary candidate choices, ``sum z <= N``. ``max d[t]`` is the shortest-path cost from ``r``
to ``t``, so maximising the mean normalised ``d`` over the pairs maximises ``J``. Cameras
enter only the right-hand side: no big-M. The graph is undirected, so a pair may be rooted
at its start or its target; pairs that share an endpoint share one set of potentials.

``method="benders"`` keeps only ``z, y`` and one ``theta_p`` per pair, bounded by the cost
of each path generated so far (a path's cost is linear in ``y``); the best-response paths
of each master solution (from the evaluator for integer masters, from a fractional
Dijkstra in the LP phase) become the cuts.

The MILPs are handed to HiGHS through ``highspy`` directly by default rather than through
cvxpy, because cvxpy (1.9) cannot pass a starting incumbent to HiGHS (its warm start only
replays the previous solution of the same problem), recompiles the whole problem at every
master re-solve, and creates ``highspy.Highs`` objects whose licence banner goes to the
process's stdout (which would corrupt ``--json`` output). ``mip_solver="cvxpy:HIGHS"`` or
any other MIP-capable solver installed for cvxpy (``"SCIPY"``, ``"GLPK_MI"``, ...) goes
through cvxpy instead; the HiGHS dual bound is read from ``solver_stats.extra_stats``.
"""


from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from placement.camera import Camera
from placement.errors import PlacementInputError

from ..base import BudgetExhausted, Outcome, Solver, Status
from ..candidates import prune_fast, view_rule
from ..registry import register
from .common import (
    GREEDY_SHARE,
    MAX_SCOPE_ENTRIES,
    Clock,
    Tracker,
    check_candidate_options,
    exact_setup,
    greedy,
    incumbent_indices,
    local_search,
    pad_layout,
    prep_extra,
    root_bound,
)
from .mip import MipModel, MipResult, check_mip_solver
from .network import Network
from .views import ViewLinks, refusal

__all__ = [
    "METHODS",
    "Interdiction",
    "MILP",
    "MilpOptions",
    "solve_interdiction",
]

METHODS = ("auto", "monolithic", "benders")

# auto: monolithic while its dual LP stays small (rows = arcs x roots); measured in
# benchmarks/bench_milp.py, see ``choose_method``
AUTO_MONOLITHIC_ROWS = 40_000

# Benders: share of the time limit the LP (row generation) phase may use
LP_PHASE_SHARE = 0.4
# share of the time left after greedy that the swap search for the incumbent may use (with
# a work limit only its evaluation cap bounds it, so the run stays deterministic)
SWAP_SHARE = 0.2


def choose_method(net: Network, n_roots: int) -> str:
    """``auto``: monolithic while its dual LP is small, else row generation.

    The monolithic model has one row per arc and root; beyond about
    ``AUTO_MONOLITHIC_ROWS`` rows HiGHS spends most of the limit on the root LP, while the
    Benders master stays at a few hundred cuts (benchmarks/bench_milp.py).
    """
    return "monolithic" if net.tail.size * n_roots <= AUTO_MONOLITHIC_ROWS else "benders"


# ====================================================================== monolithic
def _views(net: Network):
    views = getattr(net, "views", None)
    return views if views is not None and views.active else None


def build_monolithic(net: Network, count: int):
    """The dual MILP; returns ``(model, root cells, per-pair (root, other), d column maps)``.

    Under the view requirement (docs/model.md §3) ``y`` is the watched indicator, tied to
    the cameras by :mod:`placement.solvers.exact.views`; its extra columns follow the
    potentials, and ``model.links = (links, first extra column)``.
    """
    K, nU = net.K, net.U.size
    roots, assign = net.roots()
    lo, hi = net.bounds(roots)
    ncol = K + nU
    dcols, comps = [], []
    for r in range(len(roots)):
        comp = np.flatnonzero(np.isfinite(lo[r]))
        dcol = np.full(net.n, -1, dtype=np.int64)
        dcol[comp] = ncol + np.arange(comp.size)
        ncol += comp.size
        dcols.append(dcol)
        comps.append(comp)
    rows, cols, vals = [], [], []
    # cardinality
    rows.append(np.zeros(K, np.int64))
    cols.append(np.arange(K))
    vals.append(np.ones(K))
    views = _views(net)
    links = None
    if views is None:
        # linking y_u - A_u z <= 0
        AU = sp.coo_matrix(net.AU)
        rows += [1 + np.arange(nU), 1 + AU.row]
        cols += [K + np.arange(nU), AU.col.astype(np.int64)]
        vals += [np.ones(nU), -AU.data]
        row_hi = [np.array([float(count)]), np.zeros(nU)]
        nrow = 1 + nU
    else:
        links = views.link(net.U, net.AU, np.arange(K), ycol=K, r0=1, c0=ncol)
        extra0 = ncol
        ncol += links.n_extra
        rows.append(links.rows)
        cols.append(links.cols)
        vals.append(links.vals)
        row_hi = [np.array([float(count)]), links.hi]
        nrow = 1 + links.nrow
    ucol_t = np.where(net.uindex[net.tail] >= 0, K + net.uindex[net.tail], -1)
    ucol_h = np.where(net.uindex[net.head] >= 0, K + net.uindex[net.head], -1)
    for r in range(len(roots)):
        dcol = dcols[r]
        sel = np.flatnonzero(dcol[net.tail] >= 0)  # components are closed under arcs
        m = sel.size
        rid = nrow + np.arange(m)
        t, hd = net.tail[sel], net.head[sel]
        rows += [rid, rid]
        cols += [dcol[hd], dcol[t]]
        vals += [np.ones(m), -np.ones(m)]
        for uc in (ucol_t[sel], ucol_h[sel]):
            k = uc >= 0
            rows.append(rid[k])
            cols.append(uc[k])
            vals.append(-net.half[sel][k])
        row_hi.append(net.base[sel])
        nrow += m
    A = sp.csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(nrow, ncol)
    )
    row_hi = np.concatenate(row_hi)
    row_lo = np.full(nrow, -np.inf)
    col_lo = np.zeros(ncol)
    col_hi = np.ones(ncol)
    for r in range(len(roots)):
        comp = comps[r]
        col_lo[dcols[r][comp]] = 0.0
        # no coverage can push a cost beyond "all of U covered": a bound that helps the LP
        col_hi[dcols[r][comp]] = hi[r][comp] * (1 + 1e-9) + 1e-9
        col_hi[dcols[r][roots[r]]] = 0.0
    c = np.zeros(ncol)
    for p, (r, other) in enumerate(assign):
        if dcols[r][other] < 0:
            raise PlacementInputError(f"pairs[{p}]: the target is unreachable from the start")
        c[dcols[r][other]] -= net.weight[p]
    integer = np.zeros(ncol, dtype=bool)
    integer[:K] = True
    model = MipModel(c, A, row_lo, row_hi, col_lo, col_hi, integer)
    model.links = None
    if links is not None:
        integer[K : K + nU] = links.y_integer
        model.links = (links, extra0)
    return model, roots, dcols, comps


def watched_y(net: Network, chosen) -> np.ndarray:
    """``y`` on ``U`` of a set of candidate indices: covered, or watched under k views."""
    views = _views(net)
    if views is None:
        return net.y_of(list(chosen)) if len(chosen) else np.zeros(net.U.size)
    x = np.zeros(net.K)
    x[list(chosen)] = 1.0
    return _full_links(net).values(x)[0]


def _full_links(net: Network):
    cached = getattr(net, "_full_links", None)
    if cached is None:
        cached = net._full_links = net.views.full()
    return cached


def _monolithic_start(net: Network, chosen, roots, dcols, comps, model) -> np.ndarray:
    ncol = model.c.size
    x = np.zeros(ncol)
    x[list(chosen)] = 1.0
    if model.links is None:
        yU = net.y_of(list(chosen)) if len(chosen) else np.zeros(net.U.size)
    else:
        links, extra0 = model.links
        yU, zE = links.values(x[: net.K])
        x[extra0 : extra0 + zE.size] = zE
    x[net.K : net.K + net.U.size] = yU
    dist = np.atleast_2d(net.dijkstra(roots, yU))
    for r in range(len(roots)):
        x[dcols[r][comps[r]]] = dist[r][comps[r]]
    return x


def _run_monolithic(net, tracker, count, opts, deadline, start_set):
    model, roots, dcols, comps = build_monolithic(net, count)
    start = None
    if start_set is not None:
        start = _monolithic_start(net, start_set, roots, dcols, comps, model)
    res = Clock(deadline, float(opts.time_limit)).solve(
        model,
        solver=opts.mip_solver,
        rel_gap=opts.rel_gap / 10,
        start=start,
        node_limit=opts.node_limit,
        iteration_limit=opts.lp_iteration_limit,
    )
    info = {
        "rows": int(model.A.shape[0]),
        "cols": int(model.c.size),
        "nodes": res.nodes,
        "mip_status": res.message,
    }
    if res.x is not None:
        z = np.flatnonzero(res.x[: net.K] > 0.5)
        tracker.evaluate(z, "milp")
        info["mip_objective"] = -res.objective
    ub = -res.bound if math.isfinite(res.bound) else math.inf
    if res.status == "infeasible":
        return "infeasible", ub, info
    if res.status == "error":
        return "error", ub, info
    return ("optimal" if res.status == "optimal" else "time_limit"), ub, info


# ====================================================================== benders
class _Master:
    """The row-generation master: ``z``, ``y`` and one ``theta`` per pair, plus path cuts."""

    def __init__(self, net: Network, count: int):
        self.net = net
        K, nU, P = net.K, net.U.size, net.P
        self.K, self.nU, self.P = K, nU, P
        self.ncol = K + nU + P
        lo, hi = net.bounds(net.starts)
        self.theta_lo = lo[np.arange(P), net.targets]
        self.theta_hi = hi[np.arange(P), net.targets]
        AU = sp.coo_matrix(net.AU)
        self._rows = [np.zeros(K, np.int64), 1 + np.arange(nU), 1 + AU.row]
        self._cols = [np.arange(K), K + np.arange(nU), AU.col.astype(np.int64)]
        self._vals = [np.ones(K), np.ones(nU), -AU.data]
        self._hi = [float(count)] + [0.0] * nU
        self.nrow = 1 + nU
        self.seen: set = set()
        self.n_cuts = 0
        self.count = count
        self._cuts: list[tuple[int, float, np.ndarray, np.ndarray]] = []
        self._active = np.zeros(nU, dtype=bool)  # cells of U that some cut prices
        # candidates fixed out by reduced cost (:meth:`fix`): no layout with one of them
        # beats ``floor``, so every master leaves them out and its bound counts as at least
        # ``floor``
        self.out = np.zeros(K, dtype=bool)
        self.floor = -math.inf
        self.rc_ub: np.ndarray | None = None  # per candidate, from the last LP's duals

    def add_path(self, p: int, arc_ids: np.ndarray) -> bool:
        """Add ``theta_p <= cost of the path`` unless it is already there."""
        key = (p, arc_ids.tobytes())
        if key in self.seen:
            return False
        self.seen.add(key)
        const, ucols, coef = self.net.cut(arc_ids)
        r = self.nrow
        self._rows += [np.array([r]), np.full(ucols.size, r)]
        self._cols += [np.array([self.K + self.nU + p]), self.K + ucols]
        self._vals += [np.ones(1), -coef]
        self._hi.append(const)
        self.nrow += 1
        self.n_cuts += 1
        self._cuts.append((p, const, ucols, coef))
        self._active[ucols] = True
        return True

    def solve(self, clock, **kw) -> MipResult:
        """Solve the master restricted to what the cuts can see; solutions in full form.

        Only the cells some cut prices carry a ``y`` (the others appear in no cut and no
        objective term), and only the candidates that see one of them carry a ``z`` (the
        others could only cover unpriced cells, so ``z = 0`` is as good): an exact
        restriction, which on dense candidate sets shrinks the master from millions of
        nonzeros to thousands (HiGHS's presolve otherwise spends seconds, uninterruptibly,
        finding the same). Columns enter as new cuts price new cells.
        """
        net, K, P = self.net, self.K, self.P
        au = np.flatnonzero(self._active)
        sub = net.AU[au]
        kact = np.unique(sub.indices).astype(np.int64)
        kact = kact[~self.out[kact]]
        sub = sp.csc_matrix(sub[:, kact])
        # dominance on the priced cells only: a candidate that sees a subset of what another
        # sees there can be left out of this master (exact, as the pruning of §7, with the
        # same rule under k views; the priced cells the fixed cameras watch are not in U)
        views = _views(net)
        rule = {} if views is None else view_rule(net.views, [net.views.cameras[k] for k in kact])
        keep = prune_fast(sub, **rule).keep if kact.size else np.zeros(0, dtype=np.int64)
        kact, sub = kact[keep], sp.csr_matrix(sub[:, keep])
        nz, ny = kact.size, au.size
        umap = np.full(self.nU, -1, dtype=np.int64)
        umap[au] = np.arange(ny)
        rows = [np.zeros(nz, np.int64)]
        cols = [np.arange(nz)]
        vals = [np.ones(nz)]
        links = None
        if views is None:
            rows.append(1 + np.arange(ny))
            cols.append(nz + np.arange(ny))
            vals.append(np.ones(ny))
            coo = sub.tocoo()
            rows.append(1 + coo.row.astype(np.int64))
            cols.append(coo.col.astype(np.int64))
            vals.append(-coo.data)
            hi = [float(self.count)] + [0.0] * ny
            r = 1 + ny
        else:
            links = views.link(net.U[au], sub, kact, ycol=nz, r0=1, c0=nz + ny + P)
            rows.append(links.rows)
            cols.append(links.cols)
            vals.append(links.vals)
            hi = [float(self.count), *links.hi.tolist()]
            r = 1 + links.nrow
        for p, const, ucols, coef in self._cuts:
            rows += [np.array([r]), np.full(ucols.size, r)]
            cols += [np.array([nz + ny + p]), nz + umap[ucols]]
            vals += [np.ones(1), -coef]
            hi.append(const)
            r += 1
        th = nz + ny  # the thetas; the views' extra columns (if any) follow them
        ncol = th + P + (links.n_extra if links is not None else 0)
        A = sp.csr_matrix(
            (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(r, ncol)
        )
        col_lo, col_hi = np.zeros(ncol), np.ones(ncol)
        col_lo[th : th + P], col_hi[th : th + P] = self.theta_lo, self.theta_hi
        c = np.zeros(ncol)
        c[th : th + P] = -net.weight
        integer = np.zeros(ncol, dtype=bool)
        integer[:nz] = True
        if links is not None:
            integer[nz : nz + ny] = links.y_integer
        model = MipModel(c, A, np.full(r, -np.inf), np.array(hi), col_lo, col_hi, integer)

        def expand(x):
            full = np.zeros(self.ncol)
            full[kact] = x[:nz]
            full[K + au] = x[nz : nz + ny]
            full[-P:] = x[th : th + P]
            return full

        start = kw.pop("start", None)
        if start is not None:
            parts = [start[kact], start[K + au], start[-P:]]
            if links is not None:
                # the watched cells and the views' variables of this restricted model
                yv, zv = links.values(start[kact])
                parts[1] = yv
                parts.append(zv)
            start = np.concatenate(parts)
        res = clock.solve(model, start=start, **kw)
        if kw.get("lp"):
            # kept through the integer masters: the bounds stay valid as the incumbent
            # rises, so :meth:`fix` can use them again
            self.rc_ub = None
            if views is None and res.status == "optimal":
                self.rc_ub = self._lagrange(model, res, au, kact, ny)
        if res.x is not None:
            res.x = expand(res.x)
        res.pool = [expand(x) for x in res.pool]
        return res

    def _lagrange(self, model, res, au, kact, ny) -> np.ndarray | None:
        """Per candidate, an upper bound on ``J`` of any layout that contains it.

        Lagrangian duality on this LP (a relaxation of the whole problem, whatever its
        cuts): with multipliers ``lam >= 0`` on the ``<=`` rows, ``c x >= -lam @ hi +
        sum_j min(r_j lo_j, r_j hi_j)`` for every ``x`` in the box, ``r = c + A^T lam``.
        The bound is computed from the duals rather than read off the solver, so it is
        valid for any multipliers; forcing ``z_k = 1`` adds ``max(0, r_k)``. Candidates
        outside this master (they see no priced cell) get ``r_k`` from the full linking
        rows, whose multipliers are 0 on the cells no cut prices. ``None`` if the duals
        do not give a bound at least as low as the LP's own value (a sign mishap).
        """
        if res.row_dual is None or res.row_dual.size != model.A.shape[0]:
            return None
        lam = np.maximum(0.0, -res.row_dual)
        r = model.c + model.A.T @ lam
        low = np.minimum(r * model.col_lo, r * model.col_hi)
        lb = float(-lam @ model.row_hi + low.sum())
        if not lb <= res.objective + 1e-7 * max(1.0, abs(res.objective)):
            return None
        rk = np.full(self.K, lam[0])
        rk -= np.asarray(self.net.AU[au].T @ lam[1 : 1 + ny]).ravel()
        rest = np.ones(self.K, dtype=bool)
        rest[kact] = False
        rest &= ~self.out
        lb += float(np.minimum(0.0, rk[rest]).sum())
        ub = -(lb + np.maximum(0.0, rk))
        ub[self.out] = -math.inf
        return ub

    def fix(self, best: float) -> int:
        """Leave out, from now on, every candidate whose bound is below ``best``."""
        if self.rc_ub is None or not math.isfinite(best):
            return 0
        new = (self.rc_ub < best - 1e-9 * max(1.0, abs(best))) & ~self.out
        if new.any():
            self.out |= new
            self.floor = max(self.floor, best)
        return int(new.sum())

    def start(self, chosen, values) -> np.ndarray:
        x = np.zeros(self.ncol)
        x[list(chosen)] = 1.0
        x[self.K : self.K + self.nU] = watched_y(self.net, chosen)
        x[-self.P :] = np.clip(values, self.theta_lo, self.theta_hi)
        return x


def _add_layout_cuts(master: _Master, tracker: Tracker, chosen, move: str) -> bool:
    """Evaluate a layout and add its best-response paths as cuts; True if any was new."""
    _, paths, _ = tracker.evaluate(chosen, move)
    new = False
    for p, a in enumerate(paths):
        new |= master.add_path(p, a)
    return new


def _run_benders(net, tracker, count, opts, deadline, start_set):
    master = _Master(net, count)
    clock = Clock(deadline, float(opts.time_limit))
    info = {"lp_rounds": 0, "mip_rounds": 0}
    for s in {(), tuple(start_set or ())}:
        _add_layout_cuts(master, tracker, s, "cut")
    tol = lambda v: opts.rel_gap * max(1.0, abs(v))  # noqa: E731
    ub = math.inf
    # ---- LP phase: cuts from fractional coverage, plus rounded layouts as incumbents
    if opts.lp_phase:
        starts = np.unique(net.starts)
        srow = {int(s): i for i, s in enumerate(starts)}
        # the LP phase may take at most this share of the time: the integer master needs
        # the rest, and late LP rounds tighten the bound only slowly
        lp_deadline = time.perf_counter() + LP_PHASE_SHARE * (deadline - time.perf_counter())
        if opts.node_limit is not None or opts.lp_iteration_limit is not None:
            # a work-limited run must not depend on the clock: max_lp_rounds bounds the phase
            lp_deadline = deadline
        for rnd in range(opts.max_lp_rounds):
            if time.perf_counter() > lp_deadline or clock.left() <= 0:
                break
            res = master.solve(
                clock,
                solver=opts.mip_solver,
                lp=True,
                iteration_limit=opts.lp_iteration_limit,
            )
            if res.x is None:
                break
            info["lp_rounds"] = rnd + 1
            # every master is a relaxation (it has a subset of the paths): a valid bound
            # (over the candidates not fixed out; those stay below ``master.floor``)
            if res.status == "optimal":
                ub = min(ub, max(-res.objective, master.floor))
            info["fixed_out"] = info.get("fixed_out", 0) + master.fix(tracker.best_value)
            # the subproblem of these cameras: each cell as covered as they allow (the
            # master may leave y below that on cells no cut prices yet)
            if _views(net) is None:
                yU = np.minimum(1.0, net.AU @ res.x[: net.K])
            else:  # watched as far as the fractional cameras allow (docs/model.md §3)
                yU = _full_links(net).values(res.x[: net.K], relaxed=True)[0]
            theta = res.x[-net.P :]
            dist, pred = net.dijkstra(starts, yU, predecessors=True)
            dist, pred = np.atleast_2d(dist), np.atleast_2d(pred)
            new = False
            for p in range(net.P):
                i = srow[int(net.starts[p])]
                cost = dist[i, net.targets[p]]
                if theta[p] > cost + 1e-9 * max(1.0, cost):
                    path = net.path_from_predecessors(
                        pred[i], int(net.starts[p]), int(net.targets[p])
                    )
                    new |= master.add_path(p, net.path_arcs(path))
            if not new or rnd % 10 == 9:
                # round the fractional cameras: a cheap incumbent and more integer cuts
                zf = res.x[: net.K]
                top = [int(k) for k in np.argsort(-zf, kind="stable")[:count] if zf[k] > 1e-6]
                _add_layout_cuts(master, tracker, top, "lp-round")
            if not new:
                ub = min(ub, max(-res.objective, master.floor))
                break
        info["lp_bound"] = ub
        info["lp_cuts"] = master.n_cuts
    # ---- MIP phase: re-solve the master with the incumbent until the bound meets it
    status = "time_limit"
    work = opts.node_limit is not None or opts.lp_iteration_limit is not None
    if master.rc_ub is not None:
        # the LP's best rounded layout, improved by swaps: a higher incumbent fixes more
        # candidates out by the last LP's reduced costs before the integer master starts
        top = tuple(int(k) for k in np.argsort(-master.rc_ub, kind="stable")[:count])
        by = deadline if work else time.perf_counter() + SWAP_SHARE * clock.left()
        local_search(tracker, top, deadline=by)
        info["fixed_out"] = info.get("fixed_out", 0) + master.fix(tracker.best_value)
    nodes_used = 0
    info["nodes"] = 0
    last_master = 0.0
    while True:
        remaining = clock.left()
        # a master re-solve that cannot get a quarter of the previous one's time would
        # mostly be presolve, which HiGHS does not interrupt: keep the time instead
        if remaining <= 0 or remaining < 0.25 * last_master:
            break
        if ub - tracker.best_value <= tol(tracker.best_value):
            status = "optimal"
            break
        node_budget = None
        if opts.node_limit is not None:
            node_budget = opts.node_limit - nodes_used
            if node_budget <= 0:
                break
        start = master.start(tracker.best_set, tracker.evaluate(tracker.best_set)[2])
        t_master = time.perf_counter()
        res = master.solve(
            clock,
            solver=opts.mip_solver,
            rel_gap=opts.rel_gap / 10,
            start=start,
            save_pool=True,
            node_limit=node_budget,
            iteration_limit=opts.lp_iteration_limit,
        )
        info["mip_rounds"] += 1
        last_master = time.perf_counter() - t_master
        # a master that stops at once still costs a node of the budget
        nodes_used += max(1, res.nodes)
        info["nodes"] = nodes_used
        if math.isfinite(res.bound):
            ub = min(ub, max(-res.bound, master.floor))
        if res.status in ("infeasible", "error"):
            status = res.status
            break
        if res.x is None:
            break
        new = False
        for x in [res.x, *res.pool[-5:]]:
            z = tuple(int(k) for k in np.flatnonzero(x[: net.K] > 0.5))
            new |= _add_layout_cuts(master, tracker, z, "master")
        # the master's layout improved by swaps (its own value is only the cuts' bound)
        z = tuple(int(k) for k in np.flatnonzero(res.x[: net.K] > 0.5))
        by = deadline if work else time.perf_counter() + SWAP_SHARE * clock.left()
        local_search(tracker, z, deadline=by)
        info["fixed_out"] = info.get("fixed_out", 0) + master.fix(tracker.best_value)
        if res.status == "optimal" and not new:
            # the master's own optimum is already priced exactly: it is the optimum
            ub = min(ub, max(tracker.best_value, -res.objective))
        if res.status != "optimal":
            break
    if ub - tracker.best_value <= tol(tracker.best_value):
        status = "optimal"
    info["cuts"] = master.n_cuts
    return status, ub, info




@dataclass(frozen=True, kw_only=True)
class MilpOptions:
    """Options of ``milp``.

    Attributes
    ----------
    method
        ``"auto"`` (by size, see :func:`choose_method`), ``"monolithic"`` or ``"benders"``.
    time_limit
        Seconds for the whole solve (model building included).
    mip_solver
        ``"HIGHS"`` (highspy directly, default), ``"cvxpy:HIGHS"``, or another installed
        cvxpy MIP solver name.
    rel_gap
        Relative gap at which the bound counts as met (``OPTIMAL``).
    prune
        Exact dominance pruning of the candidates first.
    warm_start
        ``"greedy"`` (path-guided greedy incumbent) or ``"none"``.
    incumbent
        Extra starting layout (cameras from the candidate set), e.g. an SA result.
    snap_incumbent
        Replace each ``incumbent`` camera that is not a candidate by the kept candidate
        whose scope is most like its own (instead of refusing it).
    lp_phase
        Benders: solve the LP relaxation by row generation before the integer master.
    max_lp_rounds
        Benders: cap on LP-phase rounds.
    node_limit
        Deterministic work limit: branch-and-bound nodes of HiGHS in total (Benders: over
        all master solves); ``None`` for none. With it (and ``lp_iteration_limit``) binding
        before ``time_limit``, the result does not depend on the machine's speed; Benders'
        LP phase is then bounded by ``max_lp_rounds`` instead of a share of the time limit.
    lp_iteration_limit
        Deterministic work limit: simplex iterations per HiGHS solve (HiGHS
        ``simplex_iteration_limit``); ``None`` for none.
    headings, stride, wall_spacing
        Override the scenario's ``[placement]`` keys of the same names when generating the
        candidates (``headings = "exact"``: heading-exact); ``None`` keeps the scenario's.
    max_scope_entries
        Ceiling on a heading-exact set's scope entries (candidate x cell pairs, about 60-80
        bytes each at the preparation's peak); above it the run is refused as bad input.
    """

    method: str = "auto"
    time_limit: float = 60.0
    mip_solver: str = "HIGHS"
    rel_gap: float = 1e-7
    prune: bool = True
    warm_start: str = "greedy"
    incumbent: tuple | None = None
    snap_incumbent: bool = False
    lp_phase: bool = True
    max_lp_rounds: int = 500
    node_limit: int | None = None
    lp_iteration_limit: int | None = None
    headings: int | str | None = None
    stride: int | None = None
    wall_spacing: float | None = None
    max_scope_entries: int = MAX_SCOPE_ENTRIES

    def validate(self) -> None:
        if self.method not in METHODS:
            raise PlacementInputError(
                f"milp: unknown method {self.method!r}; valid: {', '.join(METHODS)}"
            )
        if not (isinstance(self.time_limit, int | float) and self.time_limit > 0):
            raise PlacementInputError(f"milp: time_limit must be > 0 s, got {self.time_limit!r}")
        if not (isinstance(self.rel_gap, int | float) and 0 <= self.rel_gap < 1):
            raise PlacementInputError(f"milp: rel_gap must be in [0, 1), got {self.rel_gap!r}")
        if self.warm_start not in ("greedy", "none"):
            raise PlacementInputError(
                f"milp: warm_start must be 'greedy' or 'none', got {self.warm_start!r}"
            )
        if not isinstance(self.snap_incumbent, bool):
            raise PlacementInputError(
                f"milp: snap_incumbent must be true or false, got {self.snap_incumbent!r}"
            )
        if not isinstance(self.max_lp_rounds, int) or self.max_lp_rounds < 0:
            raise PlacementInputError("milp: max_lp_rounds must be a whole number >= 0")
        for name in ("node_limit", "lp_iteration_limit"):
            v = getattr(self, name)
            if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < 1):
                raise PlacementInputError(f"milp: {name} must be a whole number >= 1, got {v!r}")
        check_candidate_options(self, "milp")
        check_mip_solver(self.mip_solver)


@dataclass(frozen=True)
class Interdiction:
    """Result of :func:`solve_interdiction`: candidate indices (into ``cset.cameras``)."""

    chosen: tuple[int, ...]
    layout: tuple[Camera, ...]
    objective: float
    bound: float
    status: Status
    message: str
    extra: dict



def solve_interdiction(problem, recorder, opts: MilpOptions) -> Outcome:
    """The body of ``milp``: prepare candidates, warm start, run the chosen method."""
    msg = refusal("milp", problem.evaluator.model)
    if msg:  # before the candidates are prepared (exactpolish calls this directly)
        raise PlacementInputError(msg)
    t0, deadline, count, cset, net, tracker, notes = exact_setup(problem, recorder, opts)
    net.views = ViewLinks(problem.evaluator, net, cset.cameras, "milp")
    extra = prep_extra(cset)

    def finish(status, ub, msg=""):
        chosen = tracker.best_set
        layout = pad_layout(cset, tuple(cset.cameras[k] for k in chosen), count, net)
        best = tracker.best_value
        ub = max(ub, best) if math.isfinite(best) else ub
        gap = (ub - best) / abs(ub) if math.isfinite(ub) and ub != 0 else math.nan
        extra["wall_model_s"] = time.perf_counter() - t0
        extra["mip_objective_of_incumbent"] = best
        return Outcome(
            layout=layout,
            status=status,
            bound=ub,
            gap=gap,
            message="; ".join(m for m in (*notes, msg) if m),
            extra=extra,
        )

    try:
        if count == 0 or len(cset.cameras) <= count:
            # nothing to choose: every useful candidate fits (value is monotone)
            tracker.evaluate(range(len(cset.cameras)) if count else (), "all")
            return finish(Status.OPTIMAL, tracker.best_value)
        start_set: tuple[int, ...] | None = None
        if opts.incumbent:
            start_set = incumbent_indices(
                tracker, cset, opts.incumbent, count, snap=opts.snap_incumbent, solver="milp"
            )
            tracker.evaluate(start_set, "incumbent")
        if opts.warm_start == "greedy":
            # the warm start may use half of what is left: the MIP needs the rest
            now = time.perf_counter()
            tracker.evaluate(
                greedy(tracker, count, deadline=now + GREEDY_SHARE * (deadline - now)), "greedy"
            )
            # then single swaps to a local optimum: a better incumbent for the master's
            # start and for fixing candidates by reduced cost (``_fix_by_reduced_cost``)
            now = time.perf_counter()
            work = opts.node_limit is not None or opts.lp_iteration_limit is not None
            by = deadline if work else now + SWAP_SHARE * (deadline - now)
            local_search(tracker, tracker.best_set, deadline=by)
        if start_set is None or tracker.best_set != start_set:
            start_set = tracker.best_set
        if time.perf_counter() > deadline or not cset.complete:
            # preparing the candidates and the warm start used the whole limit: keep the
            # incumbent rather than start a model that cannot be solved in no time; the
            # root bound holds when every candidate was prepared
            ub = root_bound(tracker, count) if cset.complete else math.inf
            return finish(
                Status.TIME_LIMIT,
                ub,
                f"time limit {opts.time_limit:g} s reached before the MIP (candidates and "
                "warm start)" + ("" if math.isfinite(ub) else "; no bound"),
            )
        method = opts.method
        if method == "auto":
            method = choose_method(net, len(net.roots()[0]))
        extra["method"] = method
        run = _run_monolithic if method == "monolithic" else _run_benders
        st, ub, info = run(net, tracker, count, opts, deadline, start_set)
        extra.update(info)
    except BudgetExhausted:
        return finish(Status.FEASIBLE, math.inf, "evaluation budget exhausted")
    if st == "optimal":
        return finish(Status.OPTIMAL, ub)
    if st == "infeasible":
        return finish(Status.INFEASIBLE, ub, "the MIP reported infeasibility")
    if st == "error":
        return finish(Status.ERROR, ub, "the MIP solver failed")
    if time.perf_counter() < deadline and (opts.node_limit or opts.lp_iteration_limit):
        return finish(Status.TIME_LIMIT, ub, "work limit (node_limit / lp_iteration_limit) reached")
    return finish(Status.TIME_LIMIT, ub, f"time limit {opts.time_limit:g} s reached")


@register
class MILP(Solver):
    """Exact placement over the candidate set: dualised shortest-path MILP or row generation."""

    name = "milp"
    is_exact = True
    is_stochastic = False
    needs_candidates = True
    models_views = True  # watched cells per docs/model.md §3 (solvers/exact/views.py)
    Options = MilpOptions

    @classmethod
    def views_refusal(cls, model) -> str | None:
        return refusal(cls.name, model)

    def _run(self, problem, budget, rng, recorder) -> Outcome:
        return solve_interdiction(problem, recorder, self.options)
