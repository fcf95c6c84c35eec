"""placement: adversarial camera placement evaluated with Hamilton-Jacobi solvers.

The ground floor of the toolkit: scenarios, visibility, HJ value fields, the objective,
plots. It knows nothing of ``solvers`` or ``studies``.
"""

from .camera import Camera, Layout, as_layout
from .errors import PlacementInputError, ScenarioError, UnreachableError
from .grid import Grid

__all__ = [
    "Camera",
    "Grid",
    "Layout",
    "PlacementInputError",
    "ScenarioError",
    "UnreachableError",
    "as_layout",
]

__version__ = "0.1.0"
