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

import contextlib
import dataclasses
import math
import os
import sys
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph

from placement.camera import Camera
from placement.errors import PlacementInputError
from placement.hj.stencils import GRAPH_BACKENDS, arcs

from .base import BudgetExhausted, Outcome, Solver, Status
from .candidates import CandidateSet, candidate_scopes, free_cells, prepare
from .registry import register

__all__ = [
    "METHODS",
    "Interdiction",
    "MILP",
    "MilpOptions",
    "MipModel",
    "MipResult",
    "Network",
    "check_supported",
    "greedy",
    "solve_interdiction",
    "solve_mip",
]

METHODS = ("auto", "monolithic", "benders")

# auto: monolithic while its dual LP stays small (rows = arcs x roots); measured in
# benchmarks/bench_milp.py, see ``choose_method``
AUTO_MONOLITHIC_ROWS = 40_000

# Benders: share of the time limit the LP (row generation) phase may use
LP_PHASE_SHARE = 0.4

# heading-exact sets above this many scope entries are refused (solvers.headings)
MAX_SCOPE_ENTRIES = 30_000_000

# Shares of the time limit by which the candidates' scopes must be done, and their pruning.
# What follows the scopes (matrix, pruning, network) costs about as much again, linear in
# the scope entries, and cannot be interrupted; stopping the scopes at this share leaves
# it the time (measured on concourse: scopes 7 s, then matrix + prune + network 7 s).
PREP_SCOPES_SHARE = 0.45
PREP_PRUNE_SHARE = 0.7
# milp: share of the time left after preparation that the greedy warm start may use
GREEDY_SHARE = 0.5


class _Clock:
    """The deadline as HiGHS sees it: less the worst overrun of a solve past its own limit.

    HiGHS checks its time limit only between some phases (presolve of a master with
    millions of nonzeros ran 3.8 s past a 1.7 s limit on gallery's dense set), so each
    solve is given the time left minus the largest overrun seen so far, and none is
    started without at least that much time.
    """

    def __init__(self, deadline: float, limit: float):
        self.deadline = deadline
        self.slack = 0.02 * limit  # before any measurement

    def left(self) -> float:
        return self.deadline - time.perf_counter() - self.slack

    def solve(self, model, **kw):
        given = max(self.left(), 1e-3)
        t = time.perf_counter()
        res = solve_mip(model, time_limit=given, **kw)
        self.slack = max(self.slack, time.perf_counter() - t - given)
        return res


# ====================================================================== the graph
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
        free = np.asarray(evaluator.free, dtype=bool)
        self.shape = free.shape
        self.cells, self.index = free_cells(free)
        n = self.n = self.cells.size
        tail, head, length = arcs(free, self.backend, self.grid.h)
        self.tail = self.index[tail]
        self.head = self.index[head]
        self.length = length
        self.fixed = np.asarray(evaluator.fixed_mask, dtype=bool).ravel()[self.cells]
        f = self.fixed.astype(np.float64)
        self.base = length * (1.0 + self.eta * (f[self.tail] + f[self.head]) / 2.0)
        self.half = length * self.eta / 2.0
        C = sp.csc_matrix(matrix, dtype=np.float64)
        if C.shape[0] != n:
            raise ValueError(f"coverage matrix has {C.shape[0]} rows, expected {n} free cells")
        self.K = C.shape[1]
        # the inverted index cell -> candidates that see it (rows of A, sorted), built by
        # one linear pass rather than a general sparse conversion
        from .exact_kernels import transpose_pattern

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


# ====================================================================== the MIP engine
@dataclass
class MipModel:
    """``min c @ x`` s.t. ``row_lo <= A @ x <= row_hi``, ``col_lo <= x <= col_hi``.

    ``integer`` marks integer columns (all relaxed when solving an LP).
    """

    c: np.ndarray
    A: sp.csr_matrix
    row_lo: np.ndarray
    row_hi: np.ndarray
    col_lo: np.ndarray
    col_hi: np.ndarray
    integer: np.ndarray


@dataclass
class MipResult:
    """What a MIP solve returned (objective and bound in the model's minimisation form).

    ``status`` is ``"optimal" | "time_limit" | "infeasible" | "error"``; ``x`` is ``None``
    when no feasible point is known; ``bound`` is a proven lower bound (``-inf`` unknown).
    """

    status: str
    x: np.ndarray | None
    objective: float
    bound: float
    message: str = ""
    nodes: int = 0
    pool: list = field(default_factory=list)


def _highs_instance():
    import highspy

    # the private core class: the public wrapper enables callbacks in its constructor,
    # which prints a licence banner on the C stdout
    cls = getattr(highspy, "_Highs", None) or highspy.Highs
    h = cls()
    h.setOptionValue("output_flag", False)
    return h, highspy


def _solve_highs(
    model: MipModel,
    *,
    lp: bool,
    time_limit: float,
    rel_gap: float,
    start: np.ndarray | None,
    save_pool: bool,
    node_limit: int | None = None,
    iteration_limit: int | None = None,
) -> MipResult:
    h, hp = _highs_instance()
    h.setOptionValue("threads", 1)
    h.setOptionValue("random_seed", 0)
    h.setOptionValue("time_limit", float(max(time_limit, 1e-3)))
    # work limits: deterministic, unlike the clock
    if node_limit is not None:
        h.setOptionValue("mip_max_nodes", int(max(node_limit, 1)))
    if iteration_limit is not None:
        h.setOptionValue("simplex_iteration_limit", int(max(iteration_limit, 1)))
    h.setOptionValue("mip_rel_gap", float(rel_gap))
    h.setOptionValue("mip_abs_gap", 1e-12)
    if save_pool and not lp:
        h.setOptionValue("mip_improving_solution_save", True)
    n = model.c.size
    A = sp.csc_matrix(model.A)
    inf = hp.kHighsInf
    lpm = hp.HighsLp()
    lpm.num_col_ = n
    lpm.num_row_ = A.shape[0]
    lpm.col_cost_ = np.asarray(model.c, dtype=np.float64)
    lpm.col_lower_ = np.where(np.isfinite(model.col_lo), model.col_lo, -inf)
    lpm.col_upper_ = np.where(np.isfinite(model.col_hi), model.col_hi, inf)
    lpm.row_lower_ = np.where(np.isfinite(model.row_lo), model.row_lo, -inf)
    lpm.row_upper_ = np.where(np.isfinite(model.row_hi), model.row_hi, inf)
    lpm.a_matrix_.format_ = hp.MatrixFormat.kColwise
    lpm.a_matrix_.start_ = A.indptr.astype(np.int32)
    lpm.a_matrix_.index_ = A.indices.astype(np.int32)
    lpm.a_matrix_.value_ = A.data.astype(np.float64)
    lpm.a_matrix_.num_col_ = n
    lpm.a_matrix_.num_row_ = A.shape[0]
    if not lp and np.any(model.integer):
        lpm.integrality_ = [
            hp.HighsVarType.kInteger if b else hp.HighsVarType.kContinuous for b in model.integer
        ]
    h.passModel(lpm)
    if start is not None and not lp:
        sol = hp.HighsSolution()
        sol.col_value = [float(v) for v in start]
        sol.value_valid = True
        h.setSolution(sol)
    h.run()
    status = h.getModelStatus()
    info = h.getInfo()
    S = hp.HighsModelStatus
    has_x = info.primal_solution_status == 2  # kSolutionStatusFeasible
    x = np.array(h.getSolution().col_value) if has_x else None
    obj = float(info.objective_function_value) if has_x else math.inf
    is_mip = not lp and np.any(model.integer)
    if status == S.kOptimal:
        st = "optimal"
        bound = float(info.mip_dual_bound) if is_mip else obj
        if not math.isfinite(bound):
            bound = obj
    elif status in (
        S.kTimeLimit,
        S.kIterationLimit,
        S.kSolutionLimit,
        S.kInterrupt,
        S.kObjectiveBound,
        S.kObjectiveTarget,
        S.kMemoryLimit,
    ):
        st = "time_limit"
        bound = float(info.mip_dual_bound) if is_mip else -math.inf
        if not math.isfinite(bound):
            bound = -math.inf
    elif status in (S.kInfeasible, S.kUnboundedOrInfeasible):
        st, bound = "infeasible", math.inf
    else:
        st, bound = "error", -math.inf
    pool = []
    if save_pool and is_mip:
        with contextlib.suppress(Exception):
            pool = [np.array(s.col_value) for s in h.getSavedMipSolutions()]
    nodes = int(getattr(info, "mip_node_count", 0) or 0) if is_mip else 0
    return MipResult(st, x, obj, bound, h.modelStatusToString(status), nodes, pool)


@contextlib.contextmanager
def _stdout_to_stderr():
    """Point the C-level stdout at stderr (solver banners must not reach ``--json``)."""
    try:
        sys.stdout.flush()
        saved = os.dup(1)
    except (OSError, ValueError):  # no real file descriptor (e.g. captured)
        yield
        return
    try:
        os.dup2(2, 1)
        yield
    finally:
        with contextlib.suppress(Exception):
            sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def _solve_cvxpy(
    model: MipModel, solver: str, *, lp: bool, time_limit: float, rel_gap: float
) -> MipResult:
    import cvxpy as cp

    n = model.c.size
    # integer columns first: cvxpy's per-index ``integer=[...]`` is unreliable on vectors
    is_int = np.zeros(n, dtype=bool) if lp else np.asarray(model.integer, dtype=bool)
    perm = np.concatenate([np.flatnonzero(is_int), np.flatnonzero(~is_int)])
    ni = int(is_int.sum())
    parts = []
    if ni:
        parts.append(cp.Variable(ni, integer=True))
    if n - ni:
        parts.append(cp.Variable(n - ni))
    x = cp.hstack(parts) if len(parts) > 1 else parts[0]
    integer = ni > 0
    model = MipModel(
        model.c[perm],
        sp.csr_matrix(model.A)[:, perm],
        model.row_lo,
        model.row_hi,
        model.col_lo[perm],
        model.col_hi[perm],
        is_int[perm],
    )
    cons = []
    A = sp.csr_matrix(model.A)
    hi = np.isfinite(model.row_hi)
    lo = np.isfinite(model.row_lo)
    if hi.any():
        cons.append(A[np.flatnonzero(hi)] @ x <= model.row_hi[hi])
    if lo.any():
        cons.append(A[np.flatnonzero(lo)] @ x >= model.row_lo[lo])
    clo, chi = np.isfinite(model.col_lo), np.isfinite(model.col_hi)
    if clo.any():
        cons.append(x[np.flatnonzero(clo)] >= model.col_lo[clo])
    if chi.any():
        cons.append(x[np.flatnonzero(chi)] <= model.col_hi[chi])
    prob = cp.Problem(cp.Minimize(model.c @ x), cons)
    opts = {}
    if solver == "HIGHS":
        opts = {
            "time_limit": float(max(time_limit, 1e-3)),
            "mip_rel_gap": float(rel_gap),
            "threads": 1,
            "random_seed": 0,
        }
    try:
        with _stdout_to_stderr():
            prob.solve(solver=solver, **opts)
    except cp.error.SolverError as exc:
        return MipResult("error", None, math.inf, -math.inf, str(exc))
    status = prob.status
    xv = None
    if x.value is not None:
        xv = np.empty(n)
        xv[perm] = np.asarray(x.value, dtype=np.float64)
    obj = math.inf if prob.value is None or xv is None else float(prob.value)
    bound = -math.inf
    extra = getattr(prob.solver_stats, "extra_stats", None)
    b = getattr(extra, "mip_dual_bound", None)
    if b is None and isinstance(extra, dict):
        b = extra.get("mip_dual_bound")
    if status == cp.OPTIMAL:
        st = "optimal"
        bound = float(b) if (integer and b is not None and math.isfinite(b)) else obj
    elif status in (cp.USER_LIMIT, cp.OPTIMAL_INACCURATE):
        st = "time_limit"
        if b is not None and math.isfinite(b):
            bound = float(b)
    elif status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
        st, bound = "infeasible", math.inf
    else:
        st = "error"
    return MipResult(st, xv if st in ("optimal", "time_limit") else None, obj, bound, status)


def solve_mip(
    model: MipModel,
    *,
    solver: str = "HIGHS",
    lp: bool = False,
    time_limit: float = 60.0,
    rel_gap: float = 1e-7,
    start: np.ndarray | None = None,
    save_pool: bool = False,
    node_limit: int | None = None,
    iteration_limit: int | None = None,
) -> MipResult:
    """Solve a :class:`MipModel` (or its LP relaxation with ``lp=True``).

    Parameters
    ----------
    solver
        ``"HIGHS"`` (highspy directly), ``"cvxpy:NAME"`` or a bare cvxpy solver name other
        than ``HIGHS`` (through cvxpy; no starting point, bound only where exposed).
    time_limit
        Seconds; single thread.
    rel_gap
        Relative MIP gap at which the solver may stop.
    start
        A feasible point to start from (HiGHS only).
    save_pool
        Also return the improving solutions found on the way (HiGHS only).
    node_limit, iteration_limit
        HiGHS ``mip_max_nodes`` and ``simplex_iteration_limit`` (HiGHS only; ``None``: none).
    """
    name = solver.upper()
    if name == "HIGHS":
        return _solve_highs(
            model,
            lp=lp,
            time_limit=time_limit,
            rel_gap=rel_gap,
            start=start,
            save_pool=save_pool,
            node_limit=node_limit,
            iteration_limit=iteration_limit,
        )
    if name.startswith("CVXPY:"):
        name = name.split(":", 1)[1]
    return _solve_cvxpy(model, name, lp=lp, time_limit=time_limit, rel_gap=rel_gap)


def check_mip_solver(solver: str) -> None:
    """Raise ``PlacementInputError`` if ``solver`` is neither HiGHS nor an installed cvxpy MIP solver."""
    name = str(solver).upper()
    if name == "HIGHS":
        return
    if name.startswith("CVXPY:"):
        name = name.split(":", 1)[1]
    import cvxpy as cp

    installed = set(cp.installed_solvers())
    mip = {"HIGHS", "SCIPY", "GLPK_MI", "CBC", "SCIP", "GUROBI", "CPLEX", "MOSEK", "XPRESS", "COPT"}
    if name not in installed or name not in mip:
        ok = sorted(installed & mip)
        raise PlacementInputError(
            f"mip_solver {solver!r} is not an installed MIP-capable solver; valid: HIGHS, "
            + ", ".join(f"cvxpy:{s}" for s in ok)
        )


# ====================================================================== shared pieces
class _Budget(Exception):
    """The evaluation budget ran out inside an exact solver."""


class _Tracker:
    """Evaluates layouts of candidate indices through the recorder and keeps the incumbent."""

    def __init__(self, recorder, cameras, net: Network):
        self.recorder = recorder
        self.cameras = cameras
        self.net = net
        self.best_value = -math.inf
        self.best_set: tuple[int, ...] = ()
        self.cache: dict[tuple[int, ...], tuple[float, list]] = {}
        self.count = 0

    def evaluate(self, chosen, move: str = "") -> tuple[float, list[np.ndarray], np.ndarray]:
        """``(J, per-pair path arc ids, per-pair values)`` of a set of candidate indices."""
        key = tuple(sorted(int(k) for k in chosen))
        if key in self.cache:
            return self.cache[key]
        try:
            ev = self.recorder.evaluate(tuple(self.cameras[k] for k in key), move=move)
        except BudgetExhausted:
            raise _Budget from None
        self.count += 1
        paths = [self.net.path_arcs(self.net.path_from_cells(c)) for c in ev.path_cells()]
        out = (float(ev.objective), paths, np.asarray(ev.values, dtype=np.float64))
        self.cache[key] = out
        if out[0] > self.best_value:
            self.best_value, self.best_set = out[0], key
        return out

    def covered(self, chosen) -> np.ndarray:
        """Free cells seen by the fixed cameras and the chosen candidates."""
        cov = self.net.fixed.copy()
        if len(chosen):
            cov |= np.asarray(self.net.A[:, list(chosen)].sum(axis=1)).ravel() > 0
        return cov

    def candidate_gains(self, chosen, paths) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per-candidate upper bounds on what it adds to each pair's current path.

        Returns ``G`` (K,) (weighted sum over pairs), ``g`` (K, P) and ``cap`` (P,) (the
        most any cameras can add to each path). Only the candidates that see a cell of a
        current path are touched (through the inverted index ``Network.Ar``); the rest get
        0, so the cost grows with the candidates near the paths, not with ``K``.
        """
        net = self.net
        cov = self.covered(chosen)
        W = np.stack([net.path_gains(a, cov) for a in paths], axis=1)  # (n, P)
        rows = np.flatnonzero(W.any(axis=1))
        sub = net.Ar[rows]  # the path cells' seers, CSR
        # one pass over those entries for every pair; over-counts overlaps: a valid bound
        g = np.asarray(sub.T @ W[rows])
        return g @ net.weight, g, W.sum(axis=0)


def coverage_bound(tracker: _Tracker, chosen, paths, cand: np.ndarray, r: int) -> float:
    """An upper bound on what any ``r`` of ``cand`` add to the current paths' weighted cost.

    The added cost ``F(T)`` (each uncovered path cell's weight, summed over the pairs that
    use it, counted once if any camera of ``T`` sees it) is a weighted coverage, so it is
    submodular: for the greedy set ``S`` of ``r`` candidates,
    ``F(OPT) <= F(S) + sum of the r largest marginal gains over S``. Much tighter than the
    sum of the ``r`` largest single gains when the candidates overlap (dense sets).
    """
    net = tracker.net
    if r <= 0 or cand.size == 0:
        return 0.0
    cov = tracker.covered(chosen)
    w = np.zeros(net.n)
    for p, a in enumerate(paths):
        w += net.weight[p] * net.path_gains(a, cov)
    rows = np.flatnonzero(w > 0)
    if rows.size == 0:
        return 0.0
    sub = sp.csc_matrix(net.Ar[rows][:, cand])
    wr = w[rows]
    total = 0.0
    for _ in range(r):
        gains = sub.T @ wr
        j = int(np.argmax(gains))
        if gains[j] <= 0:
            return total
        total += float(gains[j])
        wr[sub.indices[sub.indptr[j] : sub.indptr[j + 1]]] = 0.0
    gains = sub.T @ wr
    gains = gains[gains > 0]
    if gains.size > r:
        gains = np.partition(gains, gains.size - r)[-r:]
    return total + float(gains.sum())


def root_bound(tracker: _Tracker, count: int) -> float:
    """An upper bound on ``J`` over every ``count``-subset of the tracker's candidates.

    The no-camera paths' costs plus the best ``count`` per-candidate gains on them (each
    capped per pair by the path's uncovered part): what ``pathbb`` bounds its root with.
    Costs one (cached) evaluation and one gain pass, so a solver stopped by its limit before
    any search can still report a bound.
    """
    J, paths, _ = tracker.evaluate((), "init")
    if count <= 0:
        return J
    G, g, cap = tracker.candidate_gains((), paths)
    net = tracker.net

    def topsum(v):
        v = v[v > 0]
        if v.size <= count:
            return float(v.sum())
        return float(np.partition(v, v.size - count)[-count:].sum())

    per_pair = sum(net.weight[p] * min(cap[p], topsum(g[:, p])) for p in range(net.P))
    cover = coverage_bound(tracker, (), paths, np.flatnonzero(G > 0), count)
    return J + min(topsum(G), per_pair, cover)


def greedy(
    tracker: _Tracker,
    count: int,
    allowed: np.ndarray | None = None,
    deadline: float | None = None,
) -> tuple[int, ...]:
    """Path-guided greedy: add the candidate with the best evaluated gain, ``count`` times.

    Only candidates that see an uncovered cell of a current best-response path can change
    the value, so only they are evaluated, in decreasing order of their path-gain bound
    ``G_k`` (``J(S + k) <= J(S) + G_k``); a round stops as soon as no remaining bound can
    beat the best evaluated gain, so each round still finds the best single addition. When
    none improves, the one with the largest bound is added (it may pay off with later
    cameras). Past ``deadline`` (a ``time.perf_counter`` value) a round takes the best
    candidate evaluated so far, or the one with the largest bound if none was.
    """
    chosen: list[int] = []
    K = tracker.net.K
    ok = np.ones(K, dtype=bool) if allowed is None else allowed.copy()
    J, paths, _ = tracker.evaluate((), "init")
    for _ in range(count):
        G, _, _ = tracker.candidate_gains(chosen, paths)
        G[~ok] = 0.0
        G[chosen] = 0.0
        pos = np.flatnonzero(G > 0)
        order = [int(k) for k in pos[np.argsort(-G[pos], kind="stable")]]
        if not order:
            taken = set(chosen)
            rest = next((k for k in np.flatnonzero(ok) if int(k) not in taken), None)
            if rest is None:
                break
            chosen.append(int(rest))
            J, paths, _ = tracker.evaluate(chosen, "greedy")
            continue
        best_k, best = order[0], -math.inf
        for k in order:
            if math.isfinite(best) and J + G[k] <= best + 1e-12 * max(1.0, abs(best)):
                break  # later bounds are smaller: none can beat the best of this round
            if deadline is not None and time.perf_counter() > deadline:
                break
            Jk, _, _ = tracker.evaluate((*chosen, k), "greedy")
            if Jk > best + 1e-12 * abs(best if math.isfinite(best) else 1.0):
                best_k, best = k, Jk
        chosen.append(best_k)
        J, paths, _ = tracker.evaluate(chosen, "greedy")
    return tuple(sorted(chosen))


def choose_method(net: Network, n_roots: int) -> str:
    """``auto``: monolithic while its dual LP is small, else row generation.

    The monolithic model has one row per arc and root; beyond about
    ``AUTO_MONOLITHIC_ROWS`` rows HiGHS spends most of the limit on the root LP, while the
    Benders master stays at a few hundred cuts (benchmarks/bench_milp.py).
    """
    return "monolithic" if net.tail.size * n_roots <= AUTO_MONOLITHIC_ROWS else "benders"


# ====================================================================== monolithic
def build_monolithic(net: Network, count: int):
    """The dual MILP; returns ``(model, root cells, per-pair (root, other), d column maps)``."""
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
    # linking y_u - A_u z <= 0
    AU = sp.coo_matrix(net.AU)
    rows += [1 + np.arange(nU), 1 + AU.row]
    cols += [K + np.arange(nU), AU.col.astype(np.int64)]
    vals += [np.ones(nU), -AU.data]
    row_hi = [np.array([float(count)]), np.zeros(nU)]
    nrow = 1 + nU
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
    return MipModel(c, A, row_lo, row_hi, col_lo, col_hi, integer), roots, dcols, comps


def _monolithic_start(net: Network, chosen, roots, dcols, comps, ncol) -> np.ndarray:
    x = np.zeros(ncol)
    x[list(chosen)] = 1.0
    yU = net.y_of(list(chosen)) if len(chosen) else np.zeros(net.U.size)
    x[net.K : net.K + net.U.size] = yU
    dist = np.atleast_2d(net.dijkstra(roots, yU))
    for r in range(len(roots)):
        x[dcols[r][comps[r]]] = dist[r][comps[r]]
    return x


def _run_monolithic(net, tracker, count, opts, deadline, start_set):
    model, roots, dcols, comps = build_monolithic(net, count)
    start = None
    if start_set is not None:
        start = _monolithic_start(net, start_set, roots, dcols, comps, model.c.size)
    res = _Clock(deadline, float(opts.time_limit)).solve(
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
        sub = sp.csc_matrix(sub[:, kact])
        # dominance on the priced cells only: a candidate that sees a subset of what another
        # sees there can be left out of this master (exact, as the pruning of §7)
        from .candidates import prune_fast

        keep = prune_fast(sub).keep
        kact, sub = kact[keep], sp.csr_matrix(sub[:, keep])
        nz, ny = kact.size, au.size
        umap = np.full(self.nU, -1, dtype=np.int64)
        umap[au] = np.arange(ny)
        rows = [np.zeros(nz, np.int64), 1 + np.arange(ny)]
        cols = [np.arange(nz), nz + np.arange(ny)]
        vals = [np.ones(nz), np.ones(ny)]
        coo = sub.tocoo()
        rows.append(1 + coo.row.astype(np.int64))
        cols.append(coo.col.astype(np.int64))
        vals.append(-coo.data)
        hi = [float(self.count)] + [0.0] * ny
        r = 1 + ny
        for p, const, ucols, coef in self._cuts:
            rows += [np.array([r]), np.full(ucols.size, r)]
            cols += [np.array([nz + ny + p]), nz + umap[ucols]]
            vals += [np.ones(1), -coef]
            hi.append(const)
            r += 1
        ncol = nz + ny + P
        A = sp.csr_matrix(
            (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(r, ncol)
        )
        col_lo, col_hi = np.zeros(ncol), np.ones(ncol)
        col_lo[-P:], col_hi[-P:] = self.theta_lo, self.theta_hi
        c = np.zeros(ncol)
        c[-P:] = -net.weight
        integer = np.zeros(ncol, dtype=bool)
        integer[:nz] = True
        model = MipModel(c, A, np.full(r, -np.inf), np.array(hi), col_lo, col_hi, integer)

        def expand(x):
            full = np.zeros(self.ncol)
            full[kact] = x[:nz]
            full[K + au] = x[nz : nz + ny]
            full[-P:] = x[-P:]
            return full

        start = kw.pop("start", None)
        if start is not None:
            start = np.concatenate([start[kact], start[K + au], start[-P:]])
        res = clock.solve(model, start=start, **kw)
        if res.x is not None:
            res.x = expand(res.x)
        res.pool = [expand(x) for x in res.pool]
        return res

    def model(self) -> MipModel:
        A = sp.csr_matrix(
            (np.concatenate(self._vals), (np.concatenate(self._rows), np.concatenate(self._cols))),
            shape=(self.nrow, self.ncol),
        )
        col_lo = np.zeros(self.ncol)
        col_hi = np.ones(self.ncol)
        col_lo[-self.P :] = self.theta_lo
        col_hi[-self.P :] = self.theta_hi
        c = np.zeros(self.ncol)
        c[-self.P :] = -self.net.weight
        integer = np.zeros(self.ncol, dtype=bool)
        integer[: self.K] = True
        return MipModel(
            c, A, np.full(self.nrow, -np.inf), np.array(self._hi), col_lo, col_hi, integer
        )

    def start(self, chosen, values) -> np.ndarray:
        x = np.zeros(self.ncol)
        x[list(chosen)] = 1.0
        x[self.K : self.K + self.nU] = self.net.y_of(list(chosen)) if len(chosen) else 0.0
        x[-self.P :] = np.clip(values, self.theta_lo, self.theta_hi)
        return x


def _add_layout_cuts(master: _Master, tracker: _Tracker, chosen, move: str) -> bool:
    """Evaluate a layout and add its best-response paths as cuts; True if any was new."""
    _, paths, _ = tracker.evaluate(chosen, move)
    new = False
    for p, a in enumerate(paths):
        new |= master.add_path(p, a)
    return new


def _run_benders(net, tracker, count, opts, deadline, start_set):
    master = _Master(net, count)
    clock = _Clock(deadline, float(opts.time_limit))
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
            if res.status == "optimal":
                ub = min(ub, -res.objective)
            # the subproblem of these cameras: each cell as covered as they allow (the
            # master may leave y below that on cells no cut prices yet)
            yU = np.minimum(1.0, net.AU @ res.x[: net.K])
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
                ub = min(ub, -res.objective)
                break
        info["lp_bound"] = ub
        info["lp_cuts"] = master.n_cuts
    # ---- MIP phase: re-solve the master with the incumbent until the bound meets it
    status = "time_limit"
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
            ub = min(ub, -res.bound)
        if res.status in ("infeasible", "error"):
            status = res.status
            break
        if res.x is None:
            break
        new = False
        for x in [res.x, *res.pool[-5:]]:
            z = tuple(int(k) for k in np.flatnonzero(x[: net.K] > 0.5))
            new |= _add_layout_cuts(master, tracker, z, "master")
        if res.status == "optimal" and not new:
            # the master's own optimum is already priced exactly: it is the optimum
            ub = min(ub, max(tracker.best_value, -res.objective))
        if res.status != "optimal":
            break
    if ub - tracker.best_value <= tol(tracker.best_value):
        status = "optimal"
    info["cuts"] = master.n_cuts
    return status, ub, info


# ====================================================================== the solver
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


def _pad(cset: CandidateSet, layout: tuple[Camera, ...], count: int, net: Network):
    """Fill a layout up to ``count`` cameras from the unpruned set (never lowers J)."""
    want = min(count, len(cset.original))
    if len(layout) >= want:
        return layout
    poses = {c.pose for c in layout}
    cov = net.fixed.copy()
    M = cset.original_matrix
    out = list(layout)
    if layout:
        idx = [i for i, c in enumerate(cset.original) if c.pose in poses]
        cov |= np.asarray(M[:, idx].sum(axis=1)).ravel() > 0
    while len(out) < want:
        new = np.asarray(M.T @ (~cov).astype(np.float64)).ravel()
        for i, c in enumerate(cset.original):
            if c.pose in poses:
                new[i] = -1
        i = int(np.argmax(new))
        out.append(cset.original[i])
        poses.add(cset.original[i].pose)
        cov |= M[:, i].toarray().ravel() > 0
    return tuple(out)


CANDIDATE_OPTIONS = ("headings", "stride", "wall_spacing")


def check_candidate_options(opts, solver: str) -> None:
    """Validate the candidate-set overrides ``headings``, ``stride``, ``wall_spacing``."""
    h = getattr(opts, "headings", None)
    if h is not None and h != "exact" and (isinstance(h, bool) or not isinstance(h, int) or h < 1):
        raise PlacementInputError(
            f'{solver}: headings must be "exact" or a whole number >= 1, got {h!r}'
        )
    v = getattr(opts, "stride", None)
    if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < 1):
        raise PlacementInputError(f"{solver}: stride must be a whole number >= 1, got {v!r}")
    v = getattr(opts, "wall_spacing", None)
    if v is not None and not (
        isinstance(v, int | float) and not isinstance(v, bool) and 0 < v < math.inf
    ):
        raise PlacementInputError(f"{solver}: wall_spacing must be > 0 m, got {v!r}")
    v = getattr(opts, "max_scope_entries", MAX_SCOPE_ENTRIES)
    if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < 1):
        raise PlacementInputError(
            f"{solver}: max_scope_entries must be a whole number >= 1, got {v!r}"
        )


def exact_candidates(problem, *, deadline: float | None = None, opts=None):
    """The problem's candidates and, when generated heading-exact, their scopes.

    ``opts`` may override the scenario's ``[placement]`` ``headings``, ``stride`` and
    ``wall_spacing`` for generating the candidates (options of the same names; ``None``
    keeps the scenario's; ignored when the problem or the scenario lists candidates). With
    ``headings = "exact"`` the heading-exact generator
    (:func:`solvers.headings.heading_exact_candidates`) runs here under the deadline and
    hands its scopes on, so they are not computed twice. Returns
    ``(cameras, scopes or None, complete)``.
    """
    sc = problem.scenario
    over = {k: getattr(opts, k, None) for k in CANDIDATE_OPTIONS}
    over = {k: v for k, v in over.items() if v is not None}
    if getattr(problem, "candidates_given", False) or sc.placement.candidates is not None:
        return problem.candidates, None, True
    if over:
        sc = sc.with_placement(**over)
    if sc.placement.headings == "exact":
        from .headings import forget, heading_exact_candidates

        cap = getattr(opts, "max_scope_entries", MAX_SCOPE_ENTRIES)
        hc = heading_exact_candidates(sc, deadline=deadline, max_entries=cap)
        forget()
        if len(hc) == 0:  # out of time before the first point: do one anyway
            hc = heading_exact_candidates(sc, points=_first_point(sc), max_entries=cap)
            return hc.cameras, hc.cells, False
        return hc.cameras, hc.cells, hc.complete
    if over:
        from .space import generate_candidates

        return generate_candidates(sc), None, True
    return problem.candidates, None, True


def _first_point(scenario):
    from .headings import dense_points

    rules = scenario.placement
    pts = dense_points(
        scenario, stride=int(rules.stride), mount=rules.mount, wall_spacing=rules.wall_spacing
    )
    return pts[:1]


def exact_setup(problem, recorder, opts):
    """What every exact solver starts from: the clock, the pruned candidates, the network.

    Returns ``(t0, deadline, count, cset, net, tracker, notes)``; ``opts`` needs
    ``time_limit`` and ``prune``. The deadline is honoured while the candidates are
    generated, their scopes computed and pruned: what is ready by then is used, and
    ``cset.complete`` says whether that is the whole candidate set.
    """
    t0 = time.perf_counter()
    limit = float(opts.time_limit)
    deadline = t0 + limit
    ev = problem.evaluator
    check_supported(ev)
    count = problem.count
    scopes_by = t0 + PREP_SCOPES_SHARE * limit
    cands, scopes, complete = exact_candidates(problem, deadline=scopes_by, opts=opts)
    if scopes is None:
        scopes, complete_scopes = candidate_scopes(ev, cands, deadline=scopes_by)
        if not complete_scopes:
            complete = False
            done = [k for k, c in enumerate(scopes) if c is not None] or [0]
            if scopes[0] is None:
                scopes[0] = candidate_scopes(ev, cands[:1])[0][0]
            cands = tuple(cands[k] for k in done)
            scopes = [scopes[k] for k in done]
    t_scopes = time.perf_counter() - t0
    cset = prepare(
        ev, cands, do_prune=opts.prune, scopes=scopes, deadline=t0 + PREP_PRUNE_SHARE * limit
    )
    cset.timings["scopes"] = t_scopes  # generation and scopes, before prepare
    if not complete:
        cset = dataclasses.replace(cset, complete=False)
    cset.timings["total"] = time.perf_counter() - t0
    net = Network(ev, cset.matrix)
    tracker = _Tracker(recorder, cset.cameras, net)
    notes = []
    if not cset.complete:
        notes.append(
            f"time limit reached while preparing candidates: only {len(cset.original)} "
            "prepared, no bound over the full set"
        )
    if count > len(cset.original):
        notes.append(f"count {count} exceeds the {len(cset.original)} candidates: all placed")
    return t0, deadline, count, cset, net, tracker, notes


def prep_extra(cset) -> dict:
    """What the exact solvers report about their candidates in ``extra``."""
    out = {
        "n_candidates": len(cset.original),
        "n_kept": len(cset.cameras),
        "candidates_complete": bool(cset.complete),
        "prep_s": {k: round(float(v), 4) for k, v in cset.timings.items()},
    }
    if cset.pruning is not None:
        out["pruned"] = {
            "empty": cset.pruning.n_empty,
            "duplicate": cset.pruning.n_duplicate,
            "dominated": cset.pruning.n_dominated,
            "complete": bool(cset.pruning.complete),
        }
    return out


def solve_interdiction(problem, recorder, opts: MilpOptions) -> Outcome:
    """The body of ``milp``: prepare candidates, warm start, run the chosen method."""
    t0, deadline, count, cset, net, tracker, notes = exact_setup(problem, recorder, opts)
    extra = prep_extra(cset)

    def finish(status, ub, msg=""):
        chosen = tracker.best_set
        layout = _pad(cset, tuple(cset.cameras[k] for k in chosen), count, net)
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
            pos = {c.pose: i for i, c in enumerate(cset.cameras)}
            orig = {c.pose for c in cset.original}
            idx = []
            for c in opts.incumbent:
                if c.pose not in orig:
                    raise PlacementInputError(f"milp: incumbent camera {c} is not a candidate")
                if c.pose in pos:
                    idx.append(pos[c.pose])
            start_set = tuple(sorted(set(idx)))[:count]
            tracker.evaluate(start_set, "incumbent")
        if opts.warm_start == "greedy":
            # the warm start may use half of what is left: the MIP needs the rest
            now = time.perf_counter()
            tracker.evaluate(
                greedy(tracker, count, deadline=now + GREEDY_SHARE * (deadline - now)), "greedy"
            )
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
    except _Budget:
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
    Options = MilpOptions

    def _run(self, problem, budget, rng, recorder) -> Outcome:
        return solve_interdiction(problem, recorder, self.options)
