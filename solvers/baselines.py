"""Baselines: random search, greedy marginal gain, and hill-climbing polish."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from placement.camera import Layout, as_layout
from placement.errors import PlacementInputError
from placement.hj.stencils import GRAPH_BACKENDS

from .annealing import check_choice, check_number, resolve_space
from .base import BudgetExhausted, Outcome, Problem, Recorder, Solver, SolverResult
from .registry import register
from .space import CandidateSpace

__all__ = ["Greedy", "HillClimb", "RandomSearch", "greedy_layout", "polish"]


@dataclass(frozen=True, kw_only=True)
class RandomOptions:
    """Options of ``random``.

    Attributes
    ----------
    space
        ``None`` (the problem's), ``continuous`` or ``candidates``.
    """

    space: str | None = None

    def validate(self) -> None:
        check_choice("random", "space", self.space, (None, "continuous", "candidates"))


@register
class RandomSearch(Solver):
    """Best of ``budget`` independent uniformly random layouts."""

    name = "random"
    is_stochastic = True
    Options = RandomOptions

    def _run(self, problem, budget, rng, recorder):
        if budget is None:
            raise PlacementInputError("random needs a finite budget (objective evaluations)")
        space = resolve_space(problem, self.options.space)
        if budget == 0:
            return Outcome(layout=space.sample_layout(problem.count, rng))
        for _ in range(budget):
            recorder.evaluate(space.sample_layout(problem.count, rng), move="random")
        return Outcome()


@dataclass(frozen=True, kw_only=True)
class GreedyOptions:
    """``greedy`` has no options: it is deterministic over the problem's candidate set."""

    def validate(self) -> None:
        pass


def greedy_layout(problem: Problem, recorder: Recorder) -> tuple[Layout, list[str]]:
    """Add candidates one at a time, each with the best marginal gain (ties: lowest index).

    Evaluates through ``recorder`` (so the budget holds). When no candidate improves ``J``
    in a round the lowest-index unused candidate is still placed (the count is what was
    asked for) and the round is reported. Returns ``(layout, notes)``; the layout may be
    short when the budget ran out mid-way (``BudgetExhausted`` is not raised).
    """
    cands = problem.candidates
    layout: Layout = ()
    used: set[int] = set()
    notes: list[str] = []
    current = None
    pairs = _pair_rounds(problem)
    r = 0
    while r < problem.count:
        best_j, best_i = -math.inf, None
        if current is None:
            # J of the empty placement is J0 (known to the evaluator, not an evaluation)
            current = float(problem.evaluator.J0)
        hot: dict[int, np.ndarray] = {}
        views = problem.evaluator.view_counts(layout).ravel() if pairs else None
        try:
            for i, cam in enumerate(cands):
                if i in used:
                    continue
                ev = recorder.evaluate(layout + (cam,), move="greedy")
                j = ev.objective
                if pairs:
                    hot[i] = _hot_cells(problem, ev, views, cam)
                if j > best_j:
                    best_j, best_i = j, i
        except BudgetExhausted:
            if best_i is None:
                notes.append(f"budget exhausted in round {r + 1} before any candidate")
                return layout, notes
            notes.append(f"budget exhausted in round {r + 1}: best candidate so far taken")
            hot = {}
        tol = 1e-12 * max(1.0, abs(current))
        if pairs and hot and best_j <= current + tol and r + 2 <= problem.count:
            # k views: no single camera helps, but two may (docs/solvers.md greedy)
            got = _best_pair(problem, recorder, layout, views, hot)
            if got is not None and got[0] > current + tol:
                value, i, k = got
                notes.append(f"round {r + 1}: no single candidate improved J; best pair {i}, {k}")
                used |= {i, k}
                layout = layout + (cands[i], cands[k])
                current = value
                r += 2
                continue
            if got is None:
                notes.append(f"budget exhausted in round {r + 1} during the pair search")
        if best_j <= current + tol:
            notes.append(
                f"round {r + 1}: no candidate improved J (stays at {current:.6g}); "
                f"placed candidate {best_i} without gain"
            )
        used.add(best_i)
        layout = layout + (cands[best_i],)
        current = max(current, best_j)
        r += 1
        if notes and notes[-1].startswith("budget exhausted"):
            break
    return layout, notes


def _pair_rounds(problem: Problem) -> bool:
    """Whether greedy searches pairs when no single camera helps: ``min_views >= 2``.

    Only for the exposure model on a graph backend, where a layout raises ``J`` only by
    watching a cell of a current best-response path (docs/model.md §4), which makes the
    path-guided pair search below exact; with ``min_views = 1`` greedy is unchanged.
    """

    ev = problem.evaluator
    model = getattr(ev, "model", None)
    return (
        int(getattr(model, "min_views", 1)) >= 2
        and getattr(model, "kind", "") == "exposure"
        and getattr(ev, "backend", getattr(model, "backend", "")) in GRAPH_BACKENDS
    )


def _path_cells(ev) -> np.ndarray:
    nx = ev.coverage.shape[1]
    flat = [np.asarray(c, dtype=np.int64).reshape(-1, 2) @ np.array([nx, 1]) for c in ev.path_cells()]
    return np.unique(np.concatenate(flat)) if flat else np.zeros(0, dtype=np.int64)


def _hot_cells(problem, ev, views, cam=None, spare: int = 1) -> np.ndarray:
    """Cells of ``ev``'s best-response paths, unwatched, that ``spare`` more views could watch.

    Watched needs at least ``k`` cameras seeing the cell (docs/model.md §3), so a cell seen
    by fewer than ``k - spare`` cameras stays unwatched whatever ``spare`` cameras are
    added. ``views`` counts the cameras of the round's layout; ``cam`` is the one added.
    """
    cells = _path_cells(ev)
    cells = cells[~np.asarray(ev.coverage).ravel()[cells]]
    n = views[cells].astype(np.int64)
    if cam is not None:
        n = n + np.asarray(problem.evaluator.scope(cam)).ravel()[cells]
    return cells[n >= int(problem.evaluator.model.min_views) - spare]


def _best_pair(problem, recorder, layout, views, hot) -> tuple[float, int, int] | None:
    """The best pair to add to ``layout`` when no single candidate raises ``J``.

    An improving pair ``{i, l}`` must newly watch a cell of the current paths: one of them,
    ``i``, sees it, and the cell has at least ``k - 2`` views now. With ``J(layout + i) =
    J(layout)``, ``l`` must then newly watch a cell of ``layout + i``'s paths with at least
    ``k - 1`` views there (``hot[i]``), and see it. So only those pairs are evaluated, which
    finds the best improving pair when one exists. ``None`` when the budget ran out before
    any pair; otherwise ``(J, i, l)`` of the best pair evaluated (ties: first found).
    """
    cands = problem.candidates
    scope = problem.evaluator.scope
    flat = {i: np.flatnonzero(np.asarray(scope(cands[i])).ravel()) for i in hot}
    best = None
    try:
        start = _hot_cells(problem, recorder.evaluate(layout, move="greedy:pair"), views, spare=2)
        first = [i for i in hot if np.intersect1d(flat[i], start, assume_unique=True).size]
        seen: set[tuple[int, int]] = set()
        for i in first:
            for m in hot:
                a, b = min(i, m), max(i, m)
                if m == i or (a, b) in seen:
                    continue
                if not np.intersect1d(flat[m], hot[i], assume_unique=True).size:
                    continue
                seen.add((a, b))
                j = recorder.evaluate(layout + (cands[a], cands[b]), move="greedy:pair").objective
                if best is None or j > best[0]:
                    best = (float(j), a, b)
    except BudgetExhausted:
        pass
    return best


@register
class Greedy(Solver):
    """Greedy marginal gain over the candidate set (deterministic; budget-capped).

    Round ``r`` evaluates every unused candidate added to the layout so far and keeps the best
    (ties: lowest candidate index). When no single candidate improves ``J`` (no camera alone
    blocks every route) the message says so and ``J`` stays where it was, e.g. at ``J0``.
    """

    name = "greedy"
    is_stochastic = False
    needs_candidates = True
    Options = GreedyOptions

    def _run(self, problem, budget, rng, recorder):
        layout, notes = greedy_layout(problem, recorder)
        if len(layout) < problem.count:
            # The budget ran out: the count asked for is still honoured, with the
            # lowest-index unused candidates. Adding a camera never lowers J (monotone
            # coverage), so this cannot hurt, and the fresh evaluation reports its value.
            short = problem.count - len(layout)
            unused = [c for c in problem.candidates if c not in layout][:short]
            layout = layout + tuple(unused)
            notes.append(f"{short} of {problem.count} cameras padded without search")
        return Outcome(layout=layout, message="; ".join(notes))


# ------------------------------------------------------------------ hill climbing
@dataclass(frozen=True, kw_only=True)
class HillClimbOptions:
    """Options of ``hillclimb``.

    Attributes
    ----------
    start
        ``random`` (a uniformly random layout) or ``greedy`` (the greedy layout, its
        evaluations charged to the budget).
    space
        ``None`` (the problem's), ``continuous`` or ``candidates``.
    sigma_xy
        Continuous space: Gaussian step of position (m); ``None``: ``2 h``.
    sigma_heading
        Continuous space: Gaussian step of heading (degrees).
    patience
        Continuous space: stop after this many consecutive non-improving perturbations.
    """

    start: str = "random"
    space: str | None = None
    sigma_xy: float | None = None
    sigma_heading: float = 30.0
    patience: int = 200

    def validate(self) -> None:
        check_choice("hillclimb", "start", self.start, ("random", "greedy"))
        check_choice("hillclimb", "space", self.space, (None, "continuous", "candidates"))
        check_number(
            "hillclimb", "sigma_xy", self.sigma_xy, low=0.0, open_low=True, allow_none=True
        )
        check_number("hillclimb", "sigma_heading", self.sigma_heading, low=0.0)
        check_number("hillclimb", "patience", self.patience, low=1, integer=True)


def _climb(problem, space, layout, recorder, rng, opts) -> tuple[Layout, str]:
    """First-improvement hill climbing from ``layout``; returns ``(layout, note)``."""
    layout = as_layout(layout)
    if not layout:
        recorder.evaluate(layout, move="polish:start")
        return layout, "empty layout: nothing to polish"
    cur = recorder.evaluate(layout, move="polish:start").objective
    recorder.decide(accepted=True, current=cur, layout=layout)
    if isinstance(space, CandidateSpace):
        # Swap moves: slot i -> candidate j. A full pass without improvement is a local
        # optimum of the swap neighbourhood.
        while True:
            improved = False
            idx = space.indices(layout) if all(c in space.index for c in layout) else None
            present = set(idx) if idx is not None else set()
            order = [
                (i, j) for i in range(len(layout)) for j in range(space.size) if j not in present
            ]
            for k in rng.permutation(len(order)):
                i, j = order[int(k)]
                trial = layout[:i] + (space.candidates[j],) + layout[i + 1 :]
                jv = recorder.evaluate(trial, move="polish:swap").objective
                ok = jv > cur + 1e-12 * max(1.0, abs(cur))
                if ok:
                    layout, cur, improved = trial, jv, True
                recorder.decide(accepted=ok, current=cur, layout=layout)
                if ok:
                    break
            if not improved:
                return layout, "local optimum of the swap neighbourhood"
    h = problem.scenario.grid.h
    sigma = opts.sigma_xy if opts.sigma_xy is not None else 2.0 * h
    fails = 0
    while fails < opts.patience:
        i = int(rng.integers(len(layout)))
        cam = space.perturb(layout[i], rng, sigma_xy=sigma, sigma_heading=opts.sigma_heading)
        if cam is None:
            fails += 1
            continue
        trial = layout[:i] + (cam,) + layout[i + 1 :]
        jv = recorder.evaluate(trial, move="polish:perturb").objective
        ok = jv > cur + 1e-12 * max(1.0, abs(cur))
        if ok:
            layout, cur, fails = trial, jv, 0
        else:
            fails += 1
        recorder.decide(accepted=ok, current=cur, layout=layout)
    return layout, f"no improvement in {opts.patience} perturbations"


@register
class HillClimb(Solver):
    """First-improvement hill climbing (candidate swaps or pose perturbations).

    Starts from a random or the greedy layout; ``polish`` runs the same climb from any
    layout (e.g. another solver's result).
    """

    name = "hillclimb"
    is_stochastic = True
    Options = HillClimbOptions

    def __init__(self, *, _start_layout: Layout | None = None, **options):
        super().__init__(**options)
        self._start_layout = _start_layout

    def _run(self, problem, budget, rng, recorder):
        o = self.options
        space = resolve_space(problem, o.space)
        note = ""
        try:
            if self._start_layout is not None:
                layout = as_layout(self._start_layout)
            elif o.start == "greedy":
                layout, notes = greedy_layout(problem, recorder)
                note = "; ".join(notes)
                if isinstance(space, CandidateSpace) and not all(c in space.index for c in layout):
                    space = problem.candidate_space
            else:
                layout = space.sample_layout(problem.count, rng)
            layout, why = _climb(problem, space, layout, recorder, rng, o)
        except BudgetExhausted:
            return Outcome(message="; ".join(m for m in (note, "budget exhausted") if m))
        return Outcome(message="; ".join(m for m in (note, why) if m))


def polish(
    problem: Problem,
    layout: Layout,
    *,
    budget: int | None,
    rng: np.random.Generator,
    callback=None,
    space: str | None = None,
    sigma_xy: float | None = None,
    sigma_heading: float = 30.0,
    patience: int = 200,
) -> SolverResult:
    """Hill-climb from ``layout`` (any solver's result) and return a ``SolverResult``.

    Parameters
    ----------
    problem, budget, rng, callback
        As for ``Solver.solve``.
    layout
        The starting layout (placed cameras).
    space
        ``candidates`` (swap moves; every camera of ``layout`` must be a candidate),
        ``continuous`` (pose perturbations) or ``None``: candidates when the problem's space
        is the candidate set and every camera of ``layout`` is a candidate, else continuous.
    sigma_xy, sigma_heading, patience
        As for ``hillclimb``.
    """
    layout = as_layout(layout)
    if space is None:
        cs = problem.candidate_space if problem.space_name == "candidates" else None
        ok = cs is not None and all(c in cs.index for c in layout)
        space = "candidates" if ok else "continuous"
    solver = HillClimb(
        _start_layout=layout,
        space=space,
        sigma_xy=sigma_xy,
        sigma_heading=sigma_heading,
        patience=patience,
    )
    return solver.solve(problem, budget=budget, rng=rng, callback=callback)
