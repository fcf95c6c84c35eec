"""The solver interface: the ``Solver`` template method, its options and the public types it
re-exports from `result`, `recorder` and `problem` (one import for a solver's author)."""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any, ClassVar

import numpy as np

from placement.camera import Layout, as_layout
from placement.errors import PlacementInputError

from .problem import Problem
from .recorder import BudgetExhausted, Recorder, StopRequested, TimeLimitReached, check_budget
from .result import HISTORY_COLUMNS, Outcome, SolverResult, Status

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
        msg = cls.views_refusal(model) if k > 1 else None
        if msg:
            raise PlacementInputError(msg)

    @classmethod
    def views_refusal(cls, model: Any) -> str | None:
        """Why this solver refuses a view model it otherwise handles, or ``None``.

        For a solver whose formulation covers only part of docs/model.md §3 (``milp`` and
        ``coverage`` write ``min_views >= 3`` with ``min_angle > 0`` no exact program); the
        message names ``model.min_views`` and ``model.min_angle``.
        """
        return None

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
        >>> from placement.solvers import registry
        >>> from placement.solvers.base import Problem
        >>> scenario = load("tiny-corridor")
        >>> problem = Problem.from_scenario(scenario, space="candidates")
        >>> exact = registry.create("pathbb").solve(problem, budget=None)
        >>> exact.status.value, round(exact.objective, 4), round(exact.bound, 4), exact.count
        ('optimal', 3.3554, 3.3554, 2)
        >>> sa = registry.create("sa")
        >>> res = sa.solve(Problem.from_scenario(scenario), budget=50, rng=np.random.default_rng(0))
        >>> res.status.value, res.n_evaluations, round(res.objective, 4)
        ('feasible', 50, 3.3633)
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
