"""Path refinement with CasADi/IPOPT for both models, measured exactly on the raster.

The package is split by model: :mod:`placement.refine.exposure` refines exposure paths,
:mod:`placement.refine.zermelo` solves the headwind minimum-time problem, and
:mod:`placement.refine.common` holds the result type and the exact raster geometry both use.
CasADi is imported only inside the functions that need it.
"""

from __future__ import annotations

import numpy as np

from .common import RefinedPath, path_admissible, segment_admissible
from .exposure import polyline_exposure_cost, refine_exposure_path, shortcut_path
from .zermelo import polyline_raster_time, zermelo_constant_time, zermelo_min_time

__all__ = [
    "RefinedPath",
    "path_admissible",
    "polyline_exposure_cost",
    "polyline_raster_time",
    "refine_evaluation",
    "refine_exposure_path",
    "segment_admissible",
    "shortcut_path",
    "zermelo_constant_time",
    "zermelo_min_time",
]


# =========================================================================== evaluation
def refine_evaluation(evaluator, evaluation) -> list[dict]:
    """Refine every pair's optimal path of an evaluation (``placement evaluate --refine``).

    Exposure: :func:`refine_exposure_path` of the backend's path; headwind:
    :func:`zermelo_min_time` from the characteristic path.

    Parameters
    ----------
    evaluator
        The :class:`~placement.objective.Evaluator` that produced ``evaluation``.
    evaluation
        Its :class:`~placement.objective.Evaluation`.

    Returns
    -------
    list of dict
        One per pair: ``cost`` (refined), ``initial_cost`` (the backend's path measured the
        same way), ``length``, ``exposed_length`` (exposure) or ``time`` (headwind),
        ``status``, ``method``, ``solver_status``, ``message``, ``value`` (the backend's
        ``u`` or ``T``), ``points`` (list of ``[x, y]``).
    """
    model = evaluator.model
    grid = evaluator.grid
    free = evaluator.free
    out = []
    paths = evaluation.paths()
    for i, (fld, start_cell) in enumerate(
        zip(evaluation.fields, evaluation.start_cells, strict=True)
    ):
        path = np.asarray(paths[i], dtype=float)
        value = float(evaluation.values[i])
        if model.kind == "exposure":
            rp = refine_exposure_path(grid, free, evaluation.coverage, model.eta, path)
            d = {"exposed_length": float(rp.exposed_length)}
        else:
            drift = evaluation.drifts[i]
            start = grid.centre(*start_cell)
            target = grid.centre(*fld.source)
            rp = zermelo_min_time(grid, free, drift, model.speed, start, target, path)
            d = {
                "time": float(rp.time),
                "raster_time": float(rp.info.get("raster_time", rp.info["initial_raster_time"]))
                if rp.status == "refined"
                else float(rp.info["initial_raster_time"]),
                "initial_raster_time": float(rp.info["initial_raster_time"]),
            }
        out.append(
            {
                "pair": i,
                "cost": float(rp.cost),
                "initial_cost": float(rp.initial_cost),
                "length": float(rp.length),
                **d,
                "status": rp.status,
                "method": rp.method,
                "solver_status": rp.solver_status,
                "message": rp.message,
                "value": value,
                "points": [[float(x), float(y)] for x, y in rp.points],
            }
        )
    return out
