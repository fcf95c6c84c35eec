"""What a solver returns: ``SolverResult`` (every field always present), ``Status``, ``Outcome``."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from enum import Enum

import pandas as pd

from placement.camera import Layout
from placement.io import json_ready

__all__ = ["HISTORY_COLUMNS", "Outcome", "SolverResult", "Status"]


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
