"""Hamilton-Jacobi value fields: graph Dijkstra, fast marching and the ordered upwind method.

Backends load lazily: importing this package pulls in neither numba kernels nor
scikit-fmm until a solve asks for them.
"""

from __future__ import annotations

from .field import ValueField
from .fmm import solve_fmm
from .stencils import GRAPH_BACKENDS

__all__ = [
    "BACKENDS",
    "BACKENDS_FOR_KIND",
    "EXPOSURE_BACKENDS",
    "GRAPH_BACKENDS",
    "HEADWIND_BACKENDS",
    "MODEL_KINDS",
    "ValueField",
    "solve_exposure",
    "solve_headwind",
]

EXPOSURE_BACKENDS = (*GRAPH_BACKENDS, "fmm")
HEADWIND_BACKENDS = ("oum", "randers")
BACKENDS_FOR_KIND = {"exposure": EXPOSURE_BACKENDS, "headwind": HEADWIND_BACKENDS}
"""Backends that can solve each model kind (docs/model.md §4 and §5): the one home of the
backend and model names, which the loader, the study spec and the command line read."""
BACKENDS = (*EXPOSURE_BACKENDS, *HEADWIND_BACKENDS)
MODEL_KINDS = tuple(BACKENDS_FOR_KIND)
"""Backends of the exposure model (docs/model.md §4)."""


def solve_exposure(free, v, eta, grid, target_cell, backend="dijkstra8", *, stop_cells=None):
    """Exposure-model value field toward one target cell (docs/model.md §4).

    Parameters
    ----------
    free
        ``(ny, nx)`` bool mask of walkable cells.
    v
        ``(ny, nx)`` visibility indicator (bool or float), 1 in scope.
    eta
        Exposure weight, finite and ``>= 0``.
    grid
        :class:`~placement.grid.Grid` of the plan.
    target_cell
        ``(iy, ix)`` of the target; must be free.
    backend
        ``"dijkstra4"``, ``"dijkstra8"``, ``"dijkstra16"`` or ``"fmm"``.
    stop_cells
        Graph backends only: stop once these cells are settled (their values are then
        final, others only upper bounds; see :func:`placement.hj.graph.dijkstra_grid`).
        Ignored by ``fmm``, which always solves the whole plan.

    Returns
    -------
    ValueField
        ``values[s]`` is ``u(s -> target)``; ``inf`` where blocked or unreachable.
    """
    if backend in GRAPH_BACKENDS:
        # lazy: numba kernels (`import placement.hj` stays numba-free)
        from .graph import solve_graph

        return solve_graph(free, v, eta, grid, target_cell, backend, stop_cells=stop_cells)
    if backend == "fmm":
        return solve_fmm(free, v, eta, grid, target_cell)
    raise ValueError(
        f"unknown exposure backend {backend!r}; choose from {', '.join(EXPOSURE_BACKENDS)}"
    )


def solve_headwind(free, drift, speed, grid, target_cell, backend="oum"):
    """Headwind-model arrival-time field toward one target cell (docs/model.md §5).

    ``backend`` is ``"oum"`` (the ordered upwind method, the reference) or ``"randers"``
    (adaptive-stencil Randers fast marching, :mod:`placement.hj.randers`: several times faster
    under strong drift, same accuracy on the constant-wind benchmark).

    Parameters
    ----------
    free
        ``(ny, nx)`` bool mask of walkable cells.
    drift
        ``(ny, nx, 2)`` float64 drift ``W`` at the cell centres.
    speed
        Own speed ``V`` (m/s).
    grid
        :class:`~placement.grid.Grid` of the plan.
    target_cell
        ``(iy, ix)`` of the target.

    Returns
    -------
    ValueField
    """
    if backend == "randers":
        from .randers import solve_randers  # lazy: numba kernels

        return solve_randers(free, drift, speed, grid, target_cell)
    if backend != "oum":
        raise ValueError(f"unknown headwind backend {backend!r}; choose from oum, randers")
    from .oum import solve_oum  # lazy: numba kernels

    return solve_oum(free, drift, speed, grid, target_cell)
