"""The solver interface: ``Problem``, ``Solver`` (template method), ``SolverResult``, ``Status``."""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from enum import Enum
from typing import Any, ClassVar

import numpy as np
import pandas as pd

from placement.camera import Camera, Layout, as_layout
from placement.errors import PlacementInputError
from placement.io import json_ready

__all__ = [
    "HISTORY_COLUMNS",
    "BudgetExhausted",
    "Outcome",
    "Problem",
    "Recorder",
    "Solver",
    "SolverResult",
    "Status",
    "StopRequested",
    "TimeLimitReached",
    "check_budget",
    "check_options",
]

HISTORY_COLUMNS = (
    "evaluation",
    "proposal",
    "current",
    "best",
    "temperature",
    "accepted",
    "count",
    "move",
)
"""Columns of ``SolverResult.history``: one row per counted objective evaluation.

``evaluation`` is 1-based; ``proposal``, ``current`` and ``best`` are *scores* (``J`` for
fixed-size solvers, ``J - price * count`` for ``tdsa``) of the evaluated proposal, of the
chain's state after the accept/reject decision, and of the best layout seen so far;
``temperature`` is ``nan`` for solvers without one; ``accepted`` is whether the proposal
became the current state; ``count`` is the number of placed cameras of the proposal;
``move`` names the proposal kind (``"init"``, ``"resample"``, ``"birth"``, ...).
"""


class Status(Enum):
    """How a solve ended. Failure is a value, never a state left on an object."""

    OPTIMAL = "optimal"
    FEASIBLE = "feasible"
    TIME_LIMIT = "time_limit"
    INFEASIBLE = "infeasible"
    ERROR = "error"


# one JSON cleaner for every layer (numpy, enums, cameras, frames; NaN and inf to None)
_json_ready = json_ready


@dataclass(frozen=True, kw_only=True)
class SolverResult:
    """What every solver returns; every field is always present.

    Attributes
    ----------
    solver
        Registry name of the solver.
    layout
        The returned placed cameras (the scenario's fixed cameras are not included).
    objective
        ``J`` of ``layout`` from a *fresh* evaluation made after the run (never a number
        remembered from inside the search). This evaluation is not counted in
        ``n_evaluations`` and not charged to the budget.
    gain
        ``(J - J0) / (J1 - J0)`` of ``layout`` from the same fresh evaluation.
    score
        ``objective - sum of prices`` for solvers that vary the count (``tdsa``), else
        ``objective``.
    status
        ``Status.OPTIMAL`` only for exact solvers that proved it; heuristics report
        ``Status.FEASIBLE``.
    message
        Human-readable remark (why the run stopped, a zero-gain greedy, an error).
    n_evaluations
        Objective evaluations charged to the budget (never more than the budget).
    wall_time_s
        Wall-clock seconds of the whole ``solve`` call.
    history
        Tidy ``pandas.DataFrame`` with the columns ``HISTORY_COLUMNS``.
    bound
        Proven upper bound on ``J`` (exact solvers), else ``nan``.
    gap
        Relative optimality gap ``(bound - objective) / |bound|`` when known, else ``nan``.
    final_layout
        Last state of a Markov chain (``sa``, ``tdsa``); ``layout`` for other solvers.
    extra
        Solver-specific details, e.g. ``tdsa``'s ``{"pareto": {count: best J}}``.
    """

    solver: str
    layout: Layout
    objective: float
    gain: float
    score: float
    status: Status
    message: str
    n_evaluations: int
    wall_time_s: float
    history: pd.DataFrame
    bound: float
    gap: float
    final_layout: Layout
    extra: dict

    @property
    def count(self) -> int:
        """Number of placed cameras in ``layout``."""
        return len(self.layout)

    def to_dict(self, *, history: bool = False) -> dict:
        """JSON-ready dict of the result (``nan``/``inf`` become ``None``).

        Parameters
        ----------
        history
            Include the history table as a dict of column lists (off by default: it can
            hold one row per evaluation).
        """
        out = {}
        for f in fields(self):
            if f.name == "history" and not history:
                continue
            out[f.name] = _json_ready(getattr(self, f.name))
        out["count"] = self.count
        return out


@dataclass(frozen=True, kw_only=True)
class Outcome:
    """What a solver's ``_run`` hook hands back to the template method.

    ``layout=None`` means "the best layout the recorder saw"; ``final_layout=None`` means
    ``layout``. Exact solvers set ``status``, ``bound`` and ``gap``.
    """

    layout: Layout | None = None
    final_layout: Layout | None = None
    status: Status = Status.FEASIBLE
    message: str = ""
    bound: float = math.nan
    gap: float = math.nan
    extra: dict = field(default_factory=dict)


class BudgetExhausted(Exception):
    """Raised by ``Recorder.evaluate`` when the budget is spent; ``Solver.solve`` catches it."""


class StopRequested(Exception):
    """Raised when the callback returns ``True``; ``Solver.solve`` catches it."""


class TimeLimitReached(Exception):
    """Raised by a solver's search when its wall-clock limit passes; ``Solver.solve`` catches it.

    The run then ends with ``Status.TIME_LIMIT`` and the best layout the recorder saw.

    Parameters
    ----------
    limit_s
        The limit that was reached, seconds (``None``: not said).
    bound
        Upper bound on ``J`` of what the search left unexplored (``nan``: unknown). The
        result's ``bound`` is the larger of it and the best ``J`` seen.
    """

    def __init__(self, limit_s: float | None = None, *, bound: float = math.nan):
        super().__init__(limit_s, bound)
        self.limit_s = limit_s
        self.bound = float(bound)


def check_budget(budget: Any) -> int | None:
    """Validate a budget in objective evaluations (``None`` = no cap, for exact solvers).

    A budget is ``>= 1``: a search that may not evaluate anything has nothing to return
    but an unscored guess, so ``0`` is bad input for every solver alike (docs/solvers.md).
    """
    if budget is None:
        return None
    if isinstance(budget, bool) or not isinstance(budget, int | np.integer):
        raise PlacementInputError(f"budget must be a whole number of evaluations, got {budget!r}")
    if budget < 1:
        raise PlacementInputError(f"budget must be >= 1 evaluation, got {budget}")
    return int(budget)


class Recorder:
    """Counts and logs the evaluations of one run; keeps the best layout; enforces the budget.

    Solvers evaluate *only* through ``evaluate``: it raises ``BudgetExhausted`` instead of
    ever exceeding the budget, appends a history row and tracks the best score. After the
    accept/reject decision a solver may call ``decide`` to fill the row's ``current``,
    ``accepted`` and ``temperature``; rows left undecided take ``current = best``,
    ``accepted = (the proposal became the best)``.

    Parameters
    ----------
    problem
        The problem being solved.
    budget
        Maximum counted evaluations (``None``: no cap).
    callback
        Called after every decided row with a dict (the row plus ``"layout"``, the current
        layout when the solver reported it, and ``"best_layout"``); returning ``True`` stops
        the run cleanly.
    penalty
        ``layout -> float`` subtracted from ``J`` to make the score (``tdsa``'s prices);
        ``None`` means score = ``J``.
    """

    def __init__(
        self,
        problem: Problem,
        budget: int | None,
        callback: Callable[[dict], Any] | None = None,
        penalty: Callable[[Layout], float] | None = None,
    ):
        self.problem = problem
        self.budget = budget
        self.callback = callback
        self.penalty = penalty
        self.n_evaluations = 0
        self.best_layout: Layout | None = None
        self.best_evaluation = None
        self.best_score = -math.inf
        self._rows: list[list] = []
        self._pending: list | None = None
        self._pending_layout: Layout | None = None

    # ---------------------------------------------------------------- budget
    @property
    def remaining(self) -> int | float:
        """Evaluations left (``math.inf`` without a cap)."""
        if self.budget is None:
            return math.inf
        return self.budget - self.n_evaluations

    @property
    def exhausted(self) -> bool:
        return self.remaining <= 0

    def score_of(self, layout: Layout, objective: float) -> float:
        """Score of a layout with known ``J``."""
        return objective - (self.penalty(layout) if self.penalty is not None else 0.0)

    # ---------------------------------------------------------------- evaluation
    def evaluate(self, layout: Layout, *, move: str = "") -> Any:
        """Evaluate a layout (counted), log a row, update the best; return the ``Evaluation``.

        Raises
        ------
        BudgetExhausted
            When the budget is already spent (nothing is evaluated then).
        """
        self._flush()
        if self.exhausted:
            raise BudgetExhausted
        layout = as_layout(layout)
        evaluation = self.problem.evaluator.evaluate(layout)
        self.n_evaluations += 1
        score = self.score_of(layout, float(evaluation.objective))
        improved = score > self.best_score
        if improved or self.best_layout is None:
            self.best_score = score
            self.best_layout = layout
            self.best_evaluation = evaluation
        self._pending = [
            self.n_evaluations,
            score,
            math.nan,
            self.best_score,
            math.nan,
            bool(improved),
            len(layout),
            move,
        ]
        self._pending_layout = None
        return evaluation

    def decide(
        self,
        *,
        accepted: bool,
        current: float,
        temperature: float = math.nan,
        layout: Layout | None = None,
    ) -> None:
        """Fill in the last row after the accept/reject decision (and run the callback)."""
        if self._pending is None:
            return
        self._pending[2] = float(current)
        self._pending[4] = float(temperature)
        self._pending[5] = bool(accepted)
        self._pending_layout = layout
        self._flush()

    def _flush(self) -> None:
        if self._pending is None:
            return
        row = self._pending
        if math.isnan(row[2]):
            row[2] = row[3]
        self._pending = None
        self._rows.append(row)
        if self.callback is not None:
            info = dict(zip(HISTORY_COLUMNS, row, strict=True))
            info["layout"] = self._pending_layout
            info["best_layout"] = self.best_layout
            if self.callback(info) is True:
                raise StopRequested

    def _flush_quietly(self) -> None:
        """Log a pending row at the end of a run; a late stop request changes nothing."""
        try:
            self._flush()
        except StopRequested:
            pass

    def history(self) -> pd.DataFrame:
        """The tidy history table (see ``HISTORY_COLUMNS``)."""
        df = pd.DataFrame(self._rows, columns=list(HISTORY_COLUMNS))
        return df.astype(
            {
                "evaluation": "int64",
                "proposal": "float64",
                "current": "float64",
                "best": "float64",
                "temperature": "float64",
                "accepted": "bool",
                "count": "int64",
                "move": "object",
            }
        )


class Problem:
    """An evaluator coupled with a search space: what a solver sees.

    Parameters
    ----------
    evaluator
        A ``placement.objective.Evaluator`` (or anything with its interface).
    count
        Number of cameras to place (beside the scenario's fixed ones).
    space
        ``"continuous"`` (poses by the mount rule) or ``"candidates"`` (docs/model.md §7 set).
    candidates
        The candidate set; ``None`` generates it from the scenario (docs/model.md §7) when needed.
    mount
        ``"free"`` or ``"walls"``; ``None`` takes ``scenario.placement.mount``.

    Notes
    -----
    Solvers that need a candidate set (``greedy``, ``milp``) use ``problem.candidates``
    whatever ``space`` says; ``space`` only decides how stochastic searches draw poses.
    """

    SPACES = ("continuous", "candidates")

    def __init__(
        self,
        evaluator: Any,
        *,
        count: int,
        space: str = "continuous",
        candidates: tuple[Camera, ...] | None = None,
        mount: str | None = None,
    ):
        from .space import ContinuousSpace  # space.py holds the geometry

        if space not in self.SPACES:
            raise PlacementInputError(
                f"unknown search space {space!r}; valid: {', '.join(self.SPACES)}"
            )
        if isinstance(count, bool) or not isinstance(count, int | np.integer):
            raise PlacementInputError(f"count must be a whole number, got {count!r}")
        if count < 0:
            raise PlacementInputError(f"count must be >= 0 cameras, got {count}")
        self.evaluator = evaluator
        self.count = int(count)
        scenario = evaluator.scenario
        self.mount = scenario.placement.mount if mount is None else mount
        if self.mount not in ("free", "walls"):
            raise PlacementInputError(f"unknown mount {self.mount!r}; valid: free, walls")
        self.space_name = space
        self._candidates = None if candidates is None else as_layout(candidates)
        # exact solvers may regenerate generated candidates (e.g. heading-exact), never given ones
        self.candidates_given = candidates is not None
        self._candidate_space = None
        self._continuous_space = None
        if space == "candidates":
            self.space = self.candidate_space
            if self.count > self.space.size:
                raise PlacementInputError(
                    f"cannot place {self.count} cameras: only {self.space.size} candidates"
                )
        else:
            self._continuous_space = ContinuousSpace(scenario, mount=self.mount)
            self.space = self._continuous_space
            if self.count > self.space.n_positions:
                raise PlacementInputError(
                    f"cannot place {self.count} cameras: only {self.space.n_positions} "
                    f"mount positions ({self.mount})"
                )

    @classmethod
    def from_scenario(
        cls,
        scenario: Any,
        *,
        count: int | None = None,
        backend: str | None = None,
        space: str = "continuous",
        mount: str | None = None,
    ) -> Problem:
        """Build the evaluator and the problem from a ``Scenario``.

        ``count=None`` takes ``scenario.placement.count``; ``backend=None`` the scenario's.
        """
        from placement.objective import Evaluator  # lazy: the evaluation layer is heavy

        if count is None:
            count = scenario.placement.count
        return cls(Evaluator(scenario, backend=backend), count=count, space=space, mount=mount)

    # ---------------------------------------------------------------- views
    @property
    def scenario(self) -> Any:
        return self.evaluator.scenario

    @property
    def candidates(self) -> Layout:
        """The candidate set (explicit or generated, docs/model.md §7), built on first use."""
        if self._candidates is None:
            from .space import generate_candidates

            self._candidates = generate_candidates(self.scenario)
        return self._candidates

    @property
    def candidate_space(self) -> Any:
        """A ``CandidateSpace`` over ``candidates`` (built on first use)."""
        if self._candidate_space is None:
            from .space import CandidateSpace

            self._candidate_space = CandidateSpace(self.scenario, self.candidates, self.evaluator)
        return self._candidate_space

    def with_count(self, count: int) -> Problem:
        """The same evaluator and space with another camera count."""
        p = Problem(
            self.evaluator,
            count=count,
            space=self.space_name,
            candidates=self._candidates,
            mount=self.mount,
        )
        p.candidates_given = self.candidates_given
        return p

    def __repr__(self) -> str:
        return (
            f"Problem(scenario={getattr(self.scenario, 'name', '?')!r}, count={self.count}, "
            f"space={self.space_name!r}, mount={self.mount!r})"
        )


def check_options(options_cls: type, solver_name: str, given: dict) -> Any:
    """Build a frozen options dataclass, rejecting unknown names with the valid ones listed."""
    valid = [f.name for f in fields(options_cls)]
    unknown = sorted(set(given) - set(valid))
    if unknown:
        raise PlacementInputError(
            f"unknown option(s) {', '.join(map(repr, unknown))} for solver {solver_name!r}; "
            f"valid options: {', '.join(valid) if valid else '(none)'}"
        )
    try:
        opts = options_cls(**given)
    except TypeError as exc:  # e.g. a dataclass-level type problem
        raise PlacementInputError(f"bad options for solver {solver_name!r}: {exc}") from exc
    validate = getattr(opts, "validate", None)
    if validate is not None:
        validate()
    return opts


@dataclass(frozen=True, kw_only=True)
class NoOptions:
    """A solver without options."""


class Solver(ABC):
    """Base class of every optimiser: the template method ``solve`` plus a ``_run`` hook.

    Subclasses set the class attributes and implement ``_run``. ``solve`` does the timing,
    budget, callback, result assembly and the fresh evaluation of the returned layout.

    Class attributes
    ----------------
    name
        Stable registry name (the ``solver`` column of every table).
    is_exact
        Proves optimality (reports ``bound``/``gap``).
    is_stochastic
        Uses ``rng``; deterministic solvers must ignore it.
    varies_count
        Chooses the number of cameras itself (``tdsa``).
    needs_candidates
        Works on the candidate set whatever the problem's space.
    models_views
        Scores the view requirement of docs/model.md §3 (``min_views >= 2``) correctly: true
        of every solver that scores through the evaluator. A solver with a formulation of
        its own that does not model it sets ``False`` and ``solve`` refuses such a problem
        (bad input, exit 2) rather than prove an optimum of another model.
    Options
        Frozen keyword-only dataclass of the options, with defaults.
    """

    name: ClassVar[str] = ""
    is_exact: ClassVar[bool] = False
    is_stochastic: ClassVar[bool] = True
    varies_count: ClassVar[bool] = False
    needs_candidates: ClassVar[bool] = False
    models_views: ClassVar[bool] = True
    Options: ClassVar[type] = NoOptions

    @classmethod
    def check_model(cls, model: Any) -> None:
        """Reject a model this solver cannot score exactly (see ``models_views``).

        Raises
        ------
        PlacementInputError
            Naming the solver and the key ``model.min_views``.
        """
        k = int(getattr(model, "min_views", 1))
        if k > 1 and not cls.models_views:
            raise PlacementInputError(
                f"model.min_views: {cls.name} does not model min_views yet (min_views = {k}); "
                "use a solver that scores through the evaluator (sa, tdsa, greedy, random, "
                "hillclimb)"
            )

    def __init__(self, **options: Any):
        # Explicit named options only: check_options rejects anything the dataclass lacks.
        self.options = check_options(self.Options, self.name, options)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.options})"

    # ---------------------------------------------------------------- capabilities
    @classmethod
    def supported_spaces(cls) -> tuple[str, ...]:
        """The search spaces a caller may ask this solver for.

        A solver that ``needs_candidates`` works on the candidate set whatever the space,
        so asking it for the continuous space would be silently ignored: only
        ``"candidates"`` is offered.
        """
        return ("candidates",) if cls.needs_candidates else Problem.SPACES

    @classmethod
    def check_space(cls, space: Any, *, key: str = "space") -> str:
        """Reject a requested search space this solver cannot use; return it.

        The one check behind ``placement optimise --space`` and a study's ``space``.

        Parameters
        ----------
        space
            The requested space.
        key
            How the caller names the request in messages (``"--space"``, ``"space"``).

        Raises
        ------
        PlacementInputError
            Naming the solver and ``key``, with the valid spaces.
        """
        if space not in Problem.SPACES:
            raise PlacementInputError(
                f"{key}: unknown search space {space!r}; valid: {', '.join(Problem.SPACES)}"
            )
        valid = cls.supported_spaces()
        if space not in valid:
            raise PlacementInputError(
                f"solver {cls.name!r} cannot use {key} {space!r}: it works on the candidate "
                f"set only; valid: {', '.join(valid)}"
            )
        return space

    # ---------------------------------------------------------------- hooks
    def _penalty(self, problem: Problem) -> Callable[[Layout], float] | None:
        """Score penalty for the recorder (``tdsa`` overrides); ``None`` = score is ``J``."""
        return None

    @abstractmethod
    def _run(
        self, problem: Problem, budget: int | None, rng: np.random.Generator, recorder: Recorder
    ) -> Outcome | None:
        """Search; evaluate only through ``recorder.evaluate``. ``BudgetExhausted`` may escape."""

    # ---------------------------------------------------------------- template
    def solve(
        self,
        problem: Problem,
        *,
        budget: int | None,
        rng: np.random.Generator | None = None,
        callback: Callable[[dict], Any] | None = None,
    ) -> SolverResult:
        """Run the solver on ``problem`` and return a ``SolverResult``.

        Parameters
        ----------
        problem
            Evaluator plus search space.
        budget
            Maximum objective evaluations charged to the run (never exceeded), ``>= 1``
            for every solver (``0`` is bad input). ``None`` means no cap (only exact
            solvers accept it). The final fresh evaluation of the returned layout is not
            charged.
        rng
            Source of every random choice; required for stochastic solvers, ignored by
            deterministic ones.
        callback
            ``callback(row: dict)`` after every evaluation; return ``True`` to stop early.

        Raises
        ------
        PlacementInputError
            Bad budget, options or problem. Other exceptions inside the search become a
            result with ``Status.ERROR`` and the best layout seen so far. The stop
            signals ``BudgetExhausted``, ``StopRequested`` and ``TimeLimitReached`` end the
            search with the best layout seen (the last with ``Status.TIME_LIMIT``).

        Examples
        --------
        The exact path branch and bound proves the best pair of cameras of
        ``tiny-corridor`` over its candidate set; simulated annealing with 50 evaluations
        and a fixed seed gives the same answer every time:

        >>> import numpy as np
        >>> from placement.scenario import load
        >>> from solvers import registry
        >>> from solvers.base import Problem
        >>> scenario = load("tiny-corridor")
        >>> problem = Problem.from_scenario(scenario, space="candidates")
        >>> exact = registry.create("pathbb").solve(problem, budget=None)
        >>> exact.status.value, round(exact.objective, 4), round(exact.bound, 4), exact.count
        ('optimal', 3.3554, 3.3554, 2)
        >>> sa = registry.create("sa")
        >>> res = sa.solve(Problem.from_scenario(scenario), budget=50, rng=np.random.default_rng(0))
        >>> res.status.value, res.n_evaluations, round(res.objective, 4)
        ('feasible', 50, 2.9327)
        """
        budget = check_budget(budget)
        self.check_model(getattr(problem.evaluator, "model", None))
        if self.is_stochastic and not isinstance(rng, np.random.Generator):
            raise PlacementInputError(
                f"solver {self.name!r} is stochastic: pass rng=numpy.random.Generator"
            )
        if not self.is_stochastic:
            rng = None  # deterministic solvers must not depend on it
        start = time.perf_counter()
        recorder = Recorder(problem, budget, callback, self._penalty(problem))
        outcome = Outcome()
        note = ""
        try:
            outcome = self._run(problem, budget, rng, recorder) or Outcome()
        except BudgetExhausted:
            note = "budget exhausted"
        except StopRequested:
            note = "stopped by callback"
        except TimeLimitReached as exc:
            best = recorder.best_score if recorder.best_layout is not None else -math.inf
            bound = max(exc.bound, best) if not math.isnan(exc.bound) else math.nan
            limit = f" {exc.limit_s:g} s" if exc.limit_s is not None else ""
            gap = math.nan
            if math.isfinite(bound) and bound != 0 and recorder.best_layout is not None:
                gap = (bound - best) / abs(bound)
            outcome = Outcome(status=Status.TIME_LIMIT, bound=bound, gap=gap)
            note = f"time limit{limit} reached"
        except PlacementInputError:
            raise
        except Exception as exc:  # failure is a value (docs/architecture.md)
            outcome = Outcome(status=Status.ERROR, message=f"{type(exc).__name__}: {exc}")
        recorder._flush_quietly()
        layout = outcome.layout if outcome.layout is not None else recorder.best_layout
        status = outcome.status
        message = "; ".join(m for m in (outcome.message, note) if m)
        if layout is None:
            layout = ()
            if status is not Status.ERROR:
                status = Status.ERROR
                message = "; ".join(m for m in (message, "no layout was evaluated") if m)
        layout = as_layout(layout)
        final = as_layout(outcome.final_layout) if outcome.final_layout is not None else layout
        try:
            fresh = problem.evaluator.evaluate(layout, count=False)  # fresh, uncounted
            objective, gain = float(fresh.objective), float(fresh.gain)
        except Exception as exc:
            objective, gain = math.nan, math.nan
            status = Status.ERROR
            message = "; ".join(m for m in (message, f"final evaluation failed: {exc}") if m)
        score = recorder.score_of(layout, objective)
        return SolverResult(
            solver=self.name,
            layout=layout,
            objective=objective,
            gain=gain,
            score=float(score),
            status=status,
            message=message,
            n_evaluations=recorder.n_evaluations,
            wall_time_s=time.perf_counter() - start,
            history=recorder.history(),
            bound=float(outcome.bound),
            gap=float(outcome.gap),
            final_layout=final,
            extra=dict(outcome.extra),
        )
