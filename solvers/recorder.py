"""Counting evaluations: the ``Recorder`` (budget, best layout, history) and the public stop signals."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pandas as pd

from placement.camera import Layout, as_layout
from placement.errors import PlacementInputError

from .problem import Problem
from .result import HISTORY_COLUMNS

__all__ = ["BudgetExhausted", "Recorder", "StopRequested", "TimeLimitReached", "check_budget"]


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
