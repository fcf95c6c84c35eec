"""What a solver returns (``SolverResult``, ``Status``, ``Outcome``) and its one dict form, the run record.

The run record (:func:`run_record`, described field by field by :data:`RECORD_SCHEMA`) is
what ``placement optimise --json`` prints and what every row of a study's ``runs.jsonl``
is built around (docs/cli.md, docs/study-format.md): both call :func:`run_record`, so a
field has one name and one meaning everywhere.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import pandas as pd

from placement.camera import Layout
from placement.io import json_ready

__all__ = [
    "HISTORY_COLUMNS",
    "RECORD_SCHEMA",
    "Outcome",
    "SolverResult",
    "Status",
    "pareto_list",
    "record_problem",
    "run_record",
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

        The run record of :func:`run_record` (``scenario``, ``seed`` and ``budget`` unknown
        here, so ``None``), plus ``final_layout`` and ``extra``: the same names as
        ``placement optimise --json`` and a study row, never the attribute names
        ``n_evaluations`` and ``wall_time_s``.

        Parameters
        ----------
        history
            Include the history table as a dict of column lists (off by default: it can
            hold one row per evaluation).
        """
        out = run_record(self)
        out["final_layout"] = _json_ready(self.final_layout)
        out["extra"] = _json_ready(self.extra)
        if history:
            out["history"] = _json_ready(self.history)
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


# ---------------------------------------------------------------------- the run record
_NUMBER = (int, float)
# field: (allowed JSON types, required). ``None`` is allowed for every optional field.
RECORD_SCHEMA: dict[str, tuple[tuple[type, ...], bool]] = {
    "solver": ((str,), True),
    "scenario": ((str,), True),
    "status": ((str,), True),
    "message": ((str,), False),
    "error": ((str,), False),
    "objective": (_NUMBER, False),
    "gain": (_NUMBER, False),
    "score": (_NUMBER, False),
    "bound": (_NUMBER, False),
    "gap": (_NUMBER, False),
    "evaluations": ((int,), False),
    "wall_s": (_NUMBER, False),
    "count": ((int,), False),
    "layout": ((list,), False),
    "seed": ((int,), False),
    "budget": ((int,), False),
    "pareto": ((list,), False),
}
"""The fields of a run record (:func:`run_record` writes every one) and their JSON types.

``count`` is the number of cameras in ``layout``, the cameras the solver *placed* (the
scenario's installed cameras are in neither); how many were *asked for* is the scenario's
``placement.count``, which a study row keeps as ``model.count``. ``evaluations`` are the
counted objective evaluations (``SolverResult.n_evaluations``), ``wall_s`` the seconds of the
solve (``SolverResult.wall_time_s``). ``layout`` is a list of ``Camera.to_dict()``;
``pareto`` is ``None`` or ``[{"count": k, "objective": best J with k cameras}, ...]`` by
increasing ``k`` (``tdsa``). Non-finite numbers are ``None``.
"""


def pareto_list(pareto) -> list[dict] | None:
    """``{count: J}`` (integer or string counts) as the record's ``[{count, objective}]``.

    ``None`` for no front (``None`` or empty); a list already in that shape is returned
    sorted by count. Non-finite values become ``None``.
    """
    if not pareto:
        return None
    if isinstance(pareto, dict):
        items = [(int(k), v) for k, v in pareto.items()]
    else:
        items = [(int(p["count"]), p["objective"]) for p in pareto]
    out = []
    for k, v in sorted(items, key=lambda kv: kv[0]):
        v = None if v is None else float(v)
        out.append({"count": k, "objective": v if v is not None and math.isfinite(v) else None})
    return out


def run_record(
    result: SolverResult,
    *,
    scenario: str | None = None,
    seed: int | None = None,
    budget: int | None = None,
) -> dict:
    """The run record of ``result``: the fields of :data:`RECORD_SCHEMA`, JSON-ready.

    ``placement optimise --json`` prints it (with the CLI's ``cameras`` beside it) and a
    study row is it plus the study's fields, so both spell and compute every shared field
    here, once.

    Parameters
    ----------
    result
        What ``Solver.solve`` returned.
    scenario
        The scenario's name as the caller knows it (the CLI: the scenario's name; a study:
        the scenario as written in the study file).
    seed
        The seed the run's generator came from (``None``: none, or a deterministic solver).
    budget
        The evaluation budget the solve got (``None``: none).

    Returns
    -------
    dict
        Every field of :data:`RECORD_SCHEMA`, in that order.
    """
    status = getattr(result.status, "value", str(result.status))
    extra = result.extra if isinstance(result.extra, dict) else {}
    record = {
        "solver": result.solver,
        "scenario": scenario,
        "status": status,
        "message": result.message,
        "error": result.message if status == Status.ERROR.value else None,
        "objective": result.objective,
        "gain": result.gain,
        "score": result.score,
        "bound": result.bound,
        "gap": result.gap,
        "evaluations": int(result.n_evaluations),
        "wall_s": float(result.wall_time_s),
        "count": len(result.layout),
        "layout": [c.to_dict() for c in result.layout],
        "seed": None if seed is None else int(seed),
        "budget": None if budget is None else int(budget),
        "pareto": pareto_list(extra.get("pareto")),
    }
    return _json_ready(record)


def record_problem(record, schema: dict = RECORD_SCHEMA) -> str | None:
    """Why ``record`` does not fit ``schema`` (``None`` when it does).

    The required fields must be present and every present field of the schema of its type
    (or ``null`` when optional); booleans never pass for numbers. Extra fields pass.
    ``placement.studies.store.row_problem`` adds the checks of a study row on top.
    """
    if not isinstance(record, dict):
        return "not a JSON object"
    for name, (types, required) in schema.items():
        if name not in record:
            if required:
                return f"field {name!r} is missing"
            continue
        v = record[name]
        if v is None and not required:
            continue
        if isinstance(v, bool) or not isinstance(v, types):
            return f"field {name!r} has the wrong type ({type(v).__name__})"
    return None
