"""The exact ``pathbb`` solver: branch and bound on the adversary's current best-response paths.

At a node with partial set ``S`` the evaluator gives each pair's best-response path. A
completion of ``S`` that beats the incumbent (which is at least ``J(S)``) must cover a
not-yet-covered cell of one of those paths, so the node branches only over the candidates
that do; child ``i`` excludes the earlier siblings, so no subset is visited twice. Any
completion's value is at most the current paths' costs under its coverage, i.e. ``J(S)``
plus the per-camera gains on those paths (overlaps over-counted, so the bound is valid):
the node is pruned when ``J(S)`` plus the best ``N - |S|`` gains cannot beat the incumbent.
Greedy, improved by single swaps, gives the first incumbent (docs/solvers.md ``pathbb``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from placement.errors import PlacementInputError

from ..base import BudgetExhausted, Outcome, Solver, Status, TimeLimitReached
from ..registry import register
from .common import (
    MAX_SCOPE_ENTRIES,
    Tracker,
    check_candidate_options,
    coverage_bound,
    exact_setup,
    greedy,
    incumbent_indices,
    local_search,
    pad_layout,
    prep_extra,
    root_bound,
)

__all__ = ["PathBB", "PathBBOptions", "solve_pathbb"]

# share of the time left after greedy that the swap search for the incumbent may use (with
# ``node_limit`` only its evaluation cap bounds it, so the run stays deterministic)
SWAP_SHARE = 0.2


@dataclass(frozen=True, kw_only=True)
class PathBBOptions:
    """Options of ``pathbb``.

    Attributes
    ----------
    time_limit
        Seconds for the whole search.
    rel_gap
        A subtree is pruned when its bound is within ``rel_gap`` (relative) of the incumbent.
    prune
        Exact dominance pruning of the candidates first.
    node_limit
        Deterministic work limit: search nodes (each one evaluation); ``None`` for none.
        With it binding before ``time_limit`` the result does not depend on the machine.
    incumbent
        Extra starting layout (cameras from the candidate set), e.g. an SA result: a
        higher first incumbent prunes more.
    snap_incumbent
        Replace each ``incumbent`` camera that is not a candidate by the kept candidate
        whose scope is most like its own (instead of refusing it).
    headings, stride, wall_spacing
        Override the scenario's ``[placement]`` keys of the same names when generating the
        candidates (``headings = "exact"``: heading-exact); ``None`` keeps the scenario's.
    max_scope_entries
        Ceiling on a heading-exact set's scope entries (as for ``milp``).
    """

    time_limit: float = 60.0
    rel_gap: float = 1e-9
    prune: bool = True
    node_limit: int | None = None
    incumbent: tuple | None = None
    snap_incumbent: bool = False
    headings: int | str | None = None
    stride: int | None = None
    wall_spacing: float | None = None
    max_scope_entries: int = MAX_SCOPE_ENTRIES

    def validate(self) -> None:
        if not (isinstance(self.time_limit, int | float) and self.time_limit > 0):
            raise PlacementInputError(f"pathbb: time_limit must be > 0 s, got {self.time_limit!r}")
        if not (isinstance(self.rel_gap, int | float) and 0 <= self.rel_gap < 1):
            raise PlacementInputError(f"pathbb: rel_gap must be in [0, 1), got {self.rel_gap!r}")
        v = self.node_limit
        if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < 1):
            raise PlacementInputError(f"pathbb: node_limit must be a whole number >= 1, got {v!r}")
        if not isinstance(self.snap_incumbent, bool):
            raise PlacementInputError(
                f"pathbb: snap_incumbent must be true or false, got {self.snap_incumbent!r}"
            )
        check_candidate_options(self, "pathbb")


def _topsum(values: np.ndarray, r: int) -> float:
    if r <= 0 or values.size == 0:
        return 0.0
    if values.size <= r:
        return float(values.sum())
    return float(np.partition(values, values.size - r)[-r:].sum())


def _search(
    tracker: Tracker,
    count: int,
    deadline: float,
    rel_gap: float,
    node_limit: int | None = None,
    time_limit: float | None = None,
) -> tuple[float, int]:
    """Depth-first branch and bound; returns ``(bound on the unexplored part, nodes)``.

    The root always runs (its bound is the first one known); then each child is entered
    only while the clock and ``node_limit`` allow. Either limit unwinds the search as
    ``TimeLimitReached(time_limit, bound=...)``, each level lifting ``bound`` to what it left
    unexplored; it is caught here, so the caller keeps its own padding, nodes and gap.
    """
    net = tracker.net
    nodes = 0
    max_nodes = math.inf if node_limit is None else int(node_limit)

    def tol() -> float:
        return rel_gap * max(1.0, abs(tracker.best_value))

    def node(chosen: tuple[int, ...], allowed: np.ndarray) -> float:
        # returns an upper bound on what this subtree left unexplored (-inf: all done)
        nonlocal nodes
        nodes += 1
        J, paths, _ = tracker.evaluate(chosen, "bb")
        r = count - len(chosen)
        if r == 0:
            return -math.inf
        G, g, cap = tracker.candidate_gains(chosen, paths, r)
        G = np.where(allowed, G, 0.0)
        branch = np.flatnonzero(G > 0)
        if branch.size == 0:
            return -math.inf
        branch = branch[np.argsort(-G[branch], kind="stable")]
        Gb = G[branch]
        # per-pair cap: a path cannot gain more than its uncovered part
        per_pair = sum(net.weight[p] * min(cap[p], _topsum(g[branch, p], r)) for p in range(net.P))
        bound = J + min(_topsum(Gb, r), per_pair)
        if bound <= tracker.best_value + tol():
            return -math.inf
        if r > 1:
            # overlapping candidates: the submodular (greedy) bound is much tighter
            bound = min(bound, J + coverage_bound(tracker, chosen, paths, branch, r))
            if bound <= tracker.best_value + tol():
                return -math.inf
        child_allowed = allowed.copy()
        for i, k in enumerate(branch):
            # completions through child i contain k and r-1 of the later siblings (the
            # earlier ones are excluded; non-branch candidates add nothing to these paths)
            pre = J + Gb[i] + float(Gb[i + 1 : i + r].sum())
            if pre <= tracker.best_value + tol():
                break  # later siblings have smaller gains and tails
            if nodes >= max_nodes or time.perf_counter() > deadline:
                rest = [J + Gb[j] + float(Gb[j + 1 : j + r].sum()) for j in range(i, branch.size)]
                # nothing below this node exceeds its own bound
                raise TimeLimitReached(time_limit, bound=min(bound, max(rest)))
            child_allowed[k] = False
            try:
                left = node(tuple(sorted((*chosen, int(k)))), child_allowed.copy())
            except TimeLimitReached as up:
                rest = [
                    J + Gb[j] + float(Gb[j + 1 : j + r].sum()) for j in range(i + 1, branch.size)
                ]
                raise TimeLimitReached(
                    time_limit, bound=min(bound, max([up.bound, *rest]))
                ) from None
            if left > -math.inf:
                return max(left, bound)
        return -math.inf

    K = net.K
    try:
        left = node((), np.ones(K, dtype=bool))
    except TimeLimitReached as up:
        return float(up.bound), nodes
    return left, nodes


def solve_pathbb(problem, recorder, opts: PathBBOptions) -> Outcome:
    """The body of ``pathbb``."""
    t0, deadline, count, cset, net, tracker, notes = exact_setup(problem, recorder, opts)
    extra = prep_extra(cset)
    status, left, msg = Status.OPTIMAL, -math.inf, ""
    try:
        if count == 0 or len(cset.cameras) <= count:
            tracker.evaluate(range(len(cset.cameras)) if count else (), "all")
        elif time.perf_counter() > deadline or not cset.complete:
            # the preparation used the limit: the greedy incumbent and the root bound only
            # (no bound at all if not every candidate could be prepared)
            tracker.evaluate(greedy(tracker, count, deadline=deadline), "greedy")
            left = root_bound(tracker, count) if cset.complete else math.inf
            status, msg = Status.TIME_LIMIT, f"time limit {opts.time_limit:g} s reached"
            extra["nodes"] = 0
        else:
            if opts.incumbent:
                snap = opts.snap_incumbent
                start = incumbent_indices(
                    tracker, cset, opts.incumbent, count, snap=snap, solver="pathbb"
                )
                tracker.evaluate(start, "incumbent")
            tracker.evaluate(greedy(tracker, count, deadline=deadline), "greedy")
            # a swap-local optimum as the incumbent: pruning starts from a better value
            now = time.perf_counter()
            by = deadline if opts.node_limit is not None else now + SWAP_SHARE * (deadline - now)
            local_search(tracker, tracker.best_set, deadline=by)
            left, nodes = _search(
                tracker, count, deadline, opts.rel_gap, opts.node_limit, opts.time_limit
            )
            extra["nodes"] = nodes
            if left > tracker.best_value + opts.rel_gap * max(1.0, abs(tracker.best_value)):
                status = Status.TIME_LIMIT
                if opts.node_limit is not None and nodes >= opts.node_limit:
                    msg = f"node limit {opts.node_limit} reached"
                else:
                    msg = f"time limit {opts.time_limit:g} s reached"
    except BudgetExhausted:
        status, left, msg = Status.FEASIBLE, math.inf, "evaluation budget exhausted"
    best = tracker.best_value
    ub = max(best, left)
    gap = (ub - best) / abs(ub) if math.isfinite(ub) and ub != 0 else math.nan
    layout = pad_layout(cset, tuple(cset.cameras[k] for k in tracker.best_set), count, net)
    extra["evaluations_in_search"] = tracker.count
    return Outcome(
        layout=layout,
        status=status,
        bound=ub,
        gap=gap,
        message="; ".join(m for m in (*notes, msg) if m),
        extra=extra,
    )


@register
class PathBB(Solver):
    """Exact placement over the candidate set by branch and bound on the adversary's paths."""

    name = "pathbb"
    is_exact = True
    is_stochastic = False
    needs_candidates = True
    models_views = True  # scores through the evaluator; bounds on watched cells (docs/solvers.md)
    Options = PathBBOptions

    def _run(self, problem, budget, rng, recorder) -> Outcome:
        return solve_pathbb(problem, recorder, self.options)
