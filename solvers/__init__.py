"""solvers: interchangeable optimisers behind one interface (``Solver.solve -> SolverResult``).

Importing the package is cheap; the built-in solvers register themselves on the first registry
lookup (``placement.solvers.registry.get/names/create/describe``).
"""

from .base import (
    HISTORY_COLUMNS,
    BudgetExhausted,
    Outcome,
    Problem,
    Recorder,
    Solver,
    SolverResult,
    Status,
    StopRequested,
    TimeLimitReached,
)
from .registry import create, describe, get, names, register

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
    "create",
    "describe",
    "get",
    "names",
    "register",
]
