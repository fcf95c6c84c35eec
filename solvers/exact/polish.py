"""The ``exactpolish`` solver: the certified candidate-set optimum, then a continuous polish.

An exact solver (``pathbb`` or ``milp``) first proves the optimum over the candidate set
(``docs/model.md §7``; with ``[placement] headings = "exact"`` and stride 1 that is the optimum
over every heading at every lattice point). Each camera's pose is then polished continuously
against the true objective, through the evaluator: a deterministic pattern search over the
heading and the position, a camera on a wall edge sliding along the walls, any other camera
moving within its own cell, accepting only strict improvements and halving the steps when a
sweep over all cameras finds none. So the layout returned is never below the certified value,
and the output says which part is proven: ``extra["certified_value"]`` (with its status and
bound) is the proven candidate-set optimum, ``extra["polished_gain"]`` what the polish added
on top (not proven optimal for the continuous problem).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from placement.camera import Camera
from placement.errors import PlacementInputError
from placement.visibility import ScopeCache

from ..base import BudgetExhausted, Outcome, Solver, Status
from ..headings import exact_heading_cells
from ..mounts import nearest_on_edges, wall_edges
from ..registry import register
from .common import MAX_SCOPE_ENTRIES, check_candidate_options
from .milp import MilpOptions, solve_interdiction
from .pathbb import PathBBOptions, solve_pathbb

__all__ = ["ExactPolish", "ExactPolishOptions", "polish_layout"]

EXACT_SOLVERS = ("pathbb", "milp")
# a point this close to a wall edge (in cells) counts as wall-mounted
_ON_WALL = 1e-9


@dataclass(frozen=True, kw_only=True)
class ExactPolishOptions:
    """Options of ``exactpolish``.

    Attributes
    ----------
    exact
        The exact solver of the first phase: ``"pathbb"`` or ``"milp"``.
    time_limit
        Seconds for the exact phase (as that solver's ``time_limit``).
    node_limit
        The exact phase's deterministic work limit (``pathbb`` nodes, ``milp`` HiGHS nodes).
    prune
        Dominance pruning in the exact phase.
    polish_evaluations
        Most evaluations the polish may use (deterministic).
    polish_time_limit
        Seconds for the polish; ``None`` for none (then only ``polish_evaluations`` stops it).
    step
        First position step in metres; ``None``: half a cell.
    min_step
        The polish stops when the position step falls below this many cells.
    aims
        Heading-exact headings tried per camera and sweep at its own point (half as many at
        each neighbouring point), those holding most cells of the current escape paths.
    headings, stride, wall_spacing, max_scope_entries
        The exact phase's candidate-set overrides and ceiling (as for ``pathbb``, ``milp``).
    """

    exact: str = "pathbb"
    time_limit: float = 60.0
    node_limit: int | None = None
    prune: bool = True
    polish_evaluations: int = 400
    polish_time_limit: float | None = None
    step: float | None = None
    min_step: float = 1.0 / 64.0
    aims: int = 6
    headings: int | str | None = None
    stride: int | None = None
    wall_spacing: float | None = None
    max_scope_entries: int = MAX_SCOPE_ENTRIES

    def validate(self) -> None:
        check_candidate_options(self, "exactpolish")
        if self.exact not in EXACT_SOLVERS:
            raise PlacementInputError(
                f"exactpolish: exact must be one of {', '.join(EXACT_SOLVERS)}, "
                f"got {self.exact!r}"
            )
        if not (isinstance(self.time_limit, int | float) and self.time_limit > 0):
            raise PlacementInputError(
                f"exactpolish: time_limit must be > 0 s, got {self.time_limit!r}"
            )
        v = self.node_limit
        if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < 1):
            raise PlacementInputError(
                f"exactpolish: node_limit must be a whole number >= 1, got {v!r}"
            )
        v = self.polish_evaluations
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            raise PlacementInputError(
                f"exactpolish: polish_evaluations must be a whole number >= 0, got {v!r}"
            )
        v = self.polish_time_limit
        if v is not None and not (isinstance(v, int | float) and v > 0):
            raise PlacementInputError(
                f"exactpolish: polish_time_limit must be > 0 s or absent, got {v!r}"
            )
        v = self.min_step
        if not (isinstance(v, int | float) and v > 0 and math.isfinite(v)):
            raise PlacementInputError(f"exactpolish: min_step must be > 0, got {v!r}")
        v = self.aims
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise PlacementInputError(f"exactpolish: aims must be a whole number >= 1, got {v!r}")
        if self.step is not None and not (
            isinstance(self.step, int | float) and self.step > 0 and math.isfinite(self.step)
        ):
            raise PlacementInputError(f"exactpolish: step must be > 0 m, got {self.step!r}")


class _Polisher:
    """Pattern search over each camera's pose; evaluations through the recorder."""

    def __init__(self, problem, recorder, *, max_evals, deadline, aims):
        self.problem = problem
        self.recorder = recorder
        sc = problem.scenario
        self.scenario = sc
        self.grid = sc.grid
        self.free = np.ascontiguousarray(~np.asarray(sc.blocked, dtype=bool))
        self.opaque = np.ascontiguousarray(np.asarray(sc.opaque, dtype=bool))
        self.cache = ScopeCache(self.grid, self.opaque, self.free, maxsize=1)
        self.edges = wall_edges(sc)
        self.max_evals = max_evals
        self.deadline = deadline
        self.aims = aims
        self.used = 0
        self.path_flat = np.zeros(0, dtype=np.int64)

    def out_of_work(self) -> bool:
        if self.used >= self.max_evals:
            return True
        return self.deadline is not None and time.perf_counter() > self.deadline

    def value(self, layout, *, keep_paths: bool = False) -> float:
        self.used += 1
        ev = self.recorder.evaluate(layout, move="polish")
        if keep_paths:
            self.remember_paths(ev)
        return float(ev.objective)

    def remember_paths(self, ev) -> None:
        nx = self.grid.nx
        cells = [np.asarray(c, dtype=np.int64).reshape(-1, 2) for c in ev.path_cells()]
        flat = np.concatenate([c[:, 0] * nx + c[:, 1] for c in cells]) if cells else []
        self.path_flat = np.unique(np.asarray(flat, dtype=np.int64))

    # ------------------------------------------------------------ geometry
    def _nearest_on_wall(self, x: float, y: float) -> tuple[float, float]:
        return nearest_on_edges(self.edges, x, y)

    def on_wall(self, x: float, y: float) -> bool:
        if self.edges.size == 0:
            return False
        px, py = self._nearest_on_wall(x, y)
        return math.hypot(px - x, py - y) <= _ON_WALL * self.grid.h

    def _valid(self, x: float, y: float) -> bool:
        g = self.grid
        if not (g.xmin <= x <= g.xmax and g.ymin <= y <= g.ymax):
            return False
        iy, ix = g.cell_of(x, y)
        return bool(self.free[iy, ix]) or self.on_wall(x, y)

    def points(self, cam: Camera, step: float):
        """Neighbouring points: along the walls for a wall camera, else within its cell."""
        g = self.grid
        out = []
        wall = self.on_wall(cam.x, cam.y)
        if not wall:
            iy, ix = g.cell_of(cam.x, cam.y)
            x0, y0 = g.xmin + ix * g.h, g.ymin + iy * g.h
        for ddx, ddy in ((step, 0.0), (-step, 0.0), (0.0, step), (0.0, -step)):
            if wall:
                x = min(max(cam.x + ddx, g.xmin), g.xmax)
                y = min(max(cam.y + ddy, g.ymin), g.ymax)
                x, y = self._nearest_on_wall(x, y)
            else:
                x = min(max(cam.x + ddx, x0), x0 + g.h)
                y = min(max(cam.y + ddy, y0), y0 + g.h)
                if not self._valid(x, y):
                    continue
            if math.hypot(x - cam.x, y - cam.y) > 1e-12:
                out.append((x, y))
        return out

    def aimed(self, cam: Camera, x: float, y: float, limit: int) -> list[Camera]:
        """Cameras at ``(x, y)`` at heading-exact headings, most current-path cells first."""
        got = exact_heading_cells(
            self.grid, self.opaque, self.free, x, y, cam.aperture, cam.range, cache=self.cache
        )
        score = [int(np.isin(c, self.path_flat, assume_unique=True).sum()) for _, c in got]
        order = sorted(range(len(got)), key=lambda k: (-score[k], k))[:limit]
        return [cam.moved(x=float(x), y=float(y), heading=got[k][0]) for k in order]


def polish_layout(
    problem,
    recorder,
    layout,
    *,
    step,
    min_step,
    max_evals,
    deadline=None,
    aims: int = 6,
) -> tuple[tuple[Camera, ...], float, int]:
    """Polish ``layout`` by pattern search; returns ``(layout, J, evaluations used)``.

    Each sweep re-aims every camera at its point (the heading-exact headings of
    :mod:`placement.solvers.headings` that hold most cells of the current escape paths, ``aims`` of
    them) and then tries its neighbouring points (a step along its wall, or within its cell)
    at its heading and re-aimed; the first strict improvement is taken. A sweep without one
    halves the step; the search ends below ``min_step`` cells or out of evaluations. The
    start itself is evaluated first, and only strict improvements are accepted, so ``J`` is
    never below the start's value.
    """
    pol = _Polisher(problem, recorder, max_evals=max_evals, deadline=deadline, aims=aims)
    current = tuple(layout)
    best = pol.value(current, keep_paths=True)
    h = problem.scenario.grid.h
    dx = float(step)

    def better(J: float) -> bool:
        return J > best + 1e-12 * max(1.0, abs(best))

    while not pol.out_of_work():
        improved = False
        for i in range(len(current)):
            cam = current[i]
            trials = pol.aimed(cam, cam.x, cam.y, aims)
            for x, y in pol.points(cam, dx):
                trials.append(cam.moved(x=float(x), y=float(y)))
                trials.extend(pol.aimed(cam, x, y, max(1, aims // 2)))
            for cand in trials:
                if pol.out_of_work():
                    break
                if cand.pose == cam.pose:
                    continue
                trial = (*current[:i], cand, *current[i + 1 :])
                J = pol.value(trial)
                if better(J):
                    best, current, improved = J, trial, True
                    pol.value(current, keep_paths=True)  # cached pose: fresh escape paths
                    break
        if pol.out_of_work():
            break
        if not improved:
            if dx < min_step * h:
                break
            dx /= 2.0
    return current, best, pol.used


@register
class ExactPolish(Solver):
    """The certified candidate-set optimum (pathbb or milp), then each pose polished continuously."""

    name = "exactpolish"
    is_exact = False  # the polished layout is not proven optimal; extra says what is
    is_stochastic = False
    needs_candidates = True
    models_views = True  # pathbb/milp under k views, polish through the evaluator
    Options = ExactPolishOptions

    def _run(self, problem, budget, rng, recorder) -> Outcome:
        o = self.options
        # the exact phase takes the same options whichever exact solver runs it
        if o.exact == "pathbb":
            options, solve = PathBBOptions, solve_pathbb
        else:
            options, solve = MilpOptions, solve_interdiction
        first = solve(
            problem,
            recorder,
            options(
                time_limit=o.time_limit,
                prune=o.prune,
                node_limit=o.node_limit,
                headings=o.headings,
                stride=o.stride,
                wall_spacing=o.wall_spacing,
                max_scope_entries=o.max_scope_entries,
            ),
        )
        certified = tuple(first.layout) if first.layout is not None else ()
        ev = problem.evaluator
        certified_value = float(ev.evaluate(certified, count=False).objective)
        extra = {
            "certified_value": certified_value,
            "certified_status": first.status.value,
            "certified_bound": first.bound,
            "certified_layout": [c.to_dict() for c in certified],
            "exact": o.exact,
            "exact_extra": dict(first.extra),
        }
        layout, value, used = certified, certified_value, 0
        if certified and o.polish_evaluations > 0:
            step = o.step if o.step is not None else 0.5 * problem.scenario.grid.h
            deadline = (
                None
                if o.polish_time_limit is None
                else time.perf_counter() + float(o.polish_time_limit)
            )
            try:
                layout, value, used = polish_layout(
                    problem,
                    recorder,
                    certified,
                    step=step,
                    min_step=o.min_step,
                    max_evals=o.polish_evaluations,
                    deadline=deadline,
                    aims=o.aims,
                )
            except BudgetExhausted:
                # the recorder's best is at least the certified layout (evaluated first)
                best = recorder.best_layout
                if best is not None and recorder.best_score >= certified_value:
                    layout, value = tuple(best), float(recorder.best_score)
        if value < certified_value:  # cannot happen (only improvements are accepted)
            layout, value = certified, certified_value
        extra["polished_gain"] = value - certified_value
        extra["polish_evaluations"] = used
        msg = f"certified {first.status.value} on the candidate set: {certified_value:.6g}"
        if first.message:
            msg += f" ({first.message})"
        msg += f"; polish +{value - certified_value:.3g}"
        return Outcome(layout=layout, status=Status.FEASIBLE, message=msg, extra=extra)
