"""placement: adversarial camera placement evaluated with Hamilton-Jacobi solvers.

The ground floor of the toolkit: scenarios, visibility, HJ value fields, the objective,
plots. It knows nothing of ``solvers`` or ``studies``. ``Evaluator``, ``load`` and
``Scenario`` are loaded on first use, so ``import placement`` stays cheap (no numba).
"""

from importlib import import_module

from .camera import Camera, Layout, as_layout
from .errors import PlacementInputError, ScenarioError, UnreachableError
from .grid import Grid

__all__ = [
    "Camera",
    "Evaluation",
    "Evaluator",
    "Grid",
    "Layout",
    "PlacementInputError",
    "Scenario",
    "ScenarioError",
    "UnreachableError",
    "as_layout",
    "load",
]

__version__ = "0.1.0"

_LAZY = {
    "Evaluator": ".objective",
    "Evaluation": ".objective",
    "Scenario": ".scenario",
    "load": ".scenario",
}


def __getattr__(name):
    if name in _LAZY:
        return getattr(import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module 'placement' has no attribute {name!r}")
