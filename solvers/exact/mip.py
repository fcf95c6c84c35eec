"""The MIP engine of the exact solvers: a matrix model, solved by HiGHS (highspy) or via cvxpy.

highspy and cvxpy load only when a model is solved or a cvxpy solver name is checked, so
importing this module (and creating a solver) stays cheap. HiGHS is driven directly by
default; why, and what the cvxpy route cannot do, is in :mod:`placement.solvers.exact.milp`.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from placement.errors import PlacementInputError

__all__ = ["MipModel", "MipResult", "check_mip_solver", "solve_mip"]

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
    # LP solves through highspy: the row duals (HiGHS's sign convention: ``<= 0`` on a row
    # at its upper bound in this minimisation form), for bounds by Lagrangian duality
    row_dual: np.ndarray | None = None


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
    row_dual = None
    if not is_mip and info.dual_solution_status == 2:  # kSolutionStatusFeasible
        row_dual = np.array(h.getSolution().row_dual)
    return MipResult(st, x, obj, bound, h.modelStatusToString(status), nodes, pool, row_dual)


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

