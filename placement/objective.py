"""The objective of docs/model.md §6: J, J0, J1 and the gain of a layout, and the evaluator.

``Evaluator.evaluate`` is the one thing optimisers call. It counts evaluations (the budget
unit of every comparison), caches every camera's scope by pose, updates the coverage
``v(x)`` only by the cameras that changed since the previous call, and solves the HJ
problem once per distinct target, however many pairs share it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .camera import Camera, Layout, as_layout
from .coverage import Coverage, watched_mask
from .errors import PlacementInputError, UnreachableError
from .hj import EXPOSURE_BACKENDS, HEADWIND_BACKENDS, solve_exposure, solve_headwind
from .hj.field import ValueField
from .hj.stencils import GRAPH_BACKENDS
from .scenario_types import Pair, Scenario
from .visibility import ScopeCache
from .wind import full_drift, headwind_drift

__all__ = ["Evaluation", "Evaluator", "EXPOSURE_BACKENDS", "HEADWIND_BACKENDS", "PREFIX_MAX_CELLS"]

PREFIX_MAX_CELLS = 2_500
"""Largest plan (cells) on which ``Evaluator(search="auto")`` uses the prefix solver.

Measured on SA replays (``benchmarks/bench_evaluate.py --sa``, 300 evaluations, medians of
5 alternating repeats, load 1-2), the prefix solver's time against ``GoalSolver``'s (A* with
its reuse rules): paper-20's plan at finer cells (one pair, corner to corner, the layout
where A* helps least) 0.76 at 25 x 25, 0.84 at 40 x 40, 0.88 at 50 x 50, 0.92 at 64 x 64,
1.11 at 80 x 80; tiny-corridor (96 cells) 0.71, paper-20 (400) 0.75; gallery (4800 cells,
four pairs) 1.47, dxf-office (5520) 1.14, office (6000) 1.05. Plans with several pairs
lose with it well before the one-pair plan does, hence the limit below them."""

SEARCH_CHOICES = ("auto", "astar", "prefix")

_NO_MASK = np.zeros((0, 0), np.bool_)  # PrefixSolver.step without a scope to swap
_MAX_DIRTY = 4  # placement.hj.graph.MAX_BOXES


def _dirty_add(dirty, box):
    # the boxes of changed cells (see Evaluator._dirty) with ``box`` (r0, r1, c0, c1) added:
    # an empty box adds nothing; past _MAX_DIRTY boxes they merge into the least box holding
    # them all; None (not known) stays None
    if dirty is None:
        return None
    if box[0] == box[1] or box[2] == box[3]:
        return dirty
    if len(dirty) < _MAX_DIRTY:
        return (*dirty, box)
    r0, r1, c0, c1 = box
    for b in dirty:
        r0, r1, c0, c1 = min(r0, b[0]), max(r1, b[1]), min(c0, b[2]), max(c1, b[3])
    return ((r0, r1, c0, c1),)


@dataclass(frozen=True, eq=False)
class Evaluation:
    """The adversary's best response to one layout.

    Attributes
    ----------
    objective
        ``J``: the mean over pairs of the normalised values (docs/model.md §6).
    gain
        ``(J - J0) / (J1 - J0)``; 0 when ``J1 == J0`` (nothing can be interdicted).
    values
        ``u(s_i -> t_i)`` (exposure) or ``T(s_i -> t_i)`` (headwind), one per pair.
    normalised
        The per-pair terms whose mean is ``J``.
    layout
        The placed cameras evaluated (fixed cameras excluded).
    fields
        One value field per pair (pairs with one target share the same object).
    coverage
        ``(ny, nx)`` bool: ``v(x)``, fixed and placed cameras together.
    """

    objective: float
    gain: float
    values: np.ndarray
    normalised: np.ndarray
    layout: Layout
    fields: tuple
    coverage: np.ndarray
    pairs: tuple[Pair, ...]
    start_cells: tuple[tuple[int, int], ...]
    backend: str
    drifts: tuple = field(default=(), repr=False)
    # graph backends: each pair's canonical path as flat cell indices (goal-directed solves
    # fill it in; otherwise it is walked from the fields on first use), and what the walk
    # needs: (GraphPlan, eta, target cells)
    _cells: tuple | None = field(default=None, repr=False, compare=False)
    _graph: tuple | None = field(default=None, repr=False, compare=False)
    # goal-directed solves: (all paths one after another, pointers, slot of each pair), or
    # for the prefix solver's fused step (its packed float64 output, (offset of the
    # pointers, number of starts), slot of each pair)
    _split: tuple | None = field(default=None, repr=False, compare=False)

    def _flat_cells(self) -> tuple:
        if self._cells is None and self._split is not None:
            flat, ptr, order = self._split
            if flat.dtype == np.float64:
                # a prefix-solver step's packed output (PrefixSolver.step_packed) and where
                # its m + 1 path pointers start
                from .hj.prefix import unpack_paths

                flat, ptr = unpack_paths(flat, *ptr)
            cells = tuple(flat[ptr[j] : ptr[j + 1]] for j in order)
            object.__setattr__(self, "_cells", cells)
        if self._cells is None:
            from .hj.graph import canonical_path

            plan, eta, targets, _ = self._graph
            cells = tuple(
                canonical_path(f.values, self.coverage, plan, eta, t, s)
                for f, s, t in zip(self.fields, self.start_cells, targets, strict=True)
            )
            object.__setattr__(self, "_cells", cells)
        return self._cells

    def paths(self) -> list[np.ndarray]:
        """Each pair's optimal path: ``(k, 2)`` world points from start cell centre to target.

        Graph backends give the canonical path (see :func:`placement.hj.graph.canonical_path`):
        the same, bit for bit, whichever exact solve produced the values.
        """
        if self._graph is not None:
            g = self._graph[3]
            return [
                np.column_stack([g.xmin + (c[:, 1] + 0.5) * g.h, g.ymin + (c[:, 0] + 0.5) * g.h])
                for c in self.path_cells()
            ]
        return [f.path(s) for f, s in zip(self.fields, self.start_cells, strict=True)]

    def path_cells(self) -> list[np.ndarray]:
        """Each pair's optimal path as ``(k, 2)`` int arrays of ``(iy, ix)`` cells."""
        if self._graph is not None:
            nx = self._graph[0].shape[1]
            out = []
            for i, flat in enumerate(self._flat_cells()):
                if flat.size == 0:  # only an evaluation of an unreachable pair gets here
                    raise UnreachableError(f"pairs[{i}]: the start cannot reach the target")
                f = flat.astype(np.int64)
                out.append(np.column_stack([f // nx, f % nx]))
            return out
        out = []
        for f, s, pts in zip(self.fields, self.start_cells, self._maybe_paths(), strict=True):
            if hasattr(f, "path_cells") and f.backend in GRAPH_BACKENDS:
                out.append(np.asarray(f.path_cells(s), dtype=np.int64))
            else:
                out.append(_cells_along(f.grid, pts))
        return out

    def _maybe_paths(self):
        # graph fields answer path_cells directly; the others need their world path
        return [
            None if f.backend in GRAPH_BACKENDS else f.path(s)
            for f, s in zip(self.fields, self.start_cells, strict=True)
        ]

    def to_dict(self) -> dict:
        """JSON-ready summary (docs/cli.md ``evaluate --json`` without the cameras)."""
        return {
            "objective": float(self.objective),
            "gain": float(self.gain),
            "backend": self.backend,
            "pairs": [
                {
                    "start": [float(p.start[0]), float(p.start[1])],
                    "target": [float(p.target[0]), float(p.target[1])],
                    "value": float(v),
                    "normalised": float(n),
                }
                for p, v, n in zip(self.pairs, self.values, self.normalised, strict=True)
            ],
        }


class _LazyFields(Sequence):
    """The value fields of a goal-directed evaluation, solved only when first asked for.

    A goal-directed solve knows the values at the starts only; figures, paths of other cells
    and the refiners need fields, which are then solved as the early-exit (or full) Dijkstra
    of before on the evaluation's own coverage, with canonical predecessors, so that every
    field's ``path`` from a pair's start is the evaluation's path. Pickles as a plain tuple.
    """

    __slots__ = ("_args", "_v", "_tuple")

    def __init__(self, args: tuple, v: np.ndarray):
        # ``args``: the evaluator's constant part (see Evaluator._field_args), shared
        self._args = args
        self._v = v
        self._tuple = None

    def _get(self) -> tuple:
        if self._tuple is None:
            from .hj.graph import canonical_predecessors, solve_graph

            free, eta, grid, backend, keys, targets, stop, plan = self._args
            v = self._v
            solved = {}
            for key in targets:
                f = solve_graph(
                    free, v, eta, grid, key, backend, stop_cells=None if stop is None else stop[key]
                )
                pred = canonical_predecessors(f.values, v, plan, eta, key, f.predecessors)
                solved[key] = ValueField(
                    f.values, f.source, backend, grid, predecessors=pred, data=f.data, copy=False
                )
            self._tuple = tuple(solved[k] for k in keys)
            self._args = self._v = None
        return self._tuple

    def __getitem__(self, i):
        return self._get()[i]

    def __len__(self) -> int:
        return len(self._args[4]) if self._tuple is None else len(self._tuple)

    def __iter__(self):
        return iter(self._get())

    def __reduce__(self):
        return (tuple, (self._get(),))

    def __repr__(self) -> str:
        return repr(self._get())


def _not_a_camera(entry) -> None:
    raise TypeError(f"layout entries must be Camera, got {type(entry).__name__}")


def _cells_along(grid, points) -> np.ndarray:
    """Distinct consecutive cells visited by a polyline (sampled at h/4: for proposals only)."""
    if points is None or len(points) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    pts = np.asarray(points, dtype=float)
    seg = np.diff(pts, axis=0)
    n = np.maximum(1, np.ceil(np.hypot(seg[:, 0], seg[:, 1]) / (0.25 * grid.h)).astype(int))
    samples = [pts[:1]]
    for a, d, k in zip(pts[:-1], seg, n, strict=True):
        t = (np.arange(1, k + 1) / k)[:, None]
        samples.append(a + t * d)
    s = np.concatenate(samples)
    ix = np.clip(np.floor((s[:, 0] - grid.xmin) / grid.h).astype(np.int64), 0, grid.nx - 1)
    iy = np.clip(np.floor((s[:, 1] - grid.ymin) / grid.h).astype(np.int64), 0, grid.ny - 1)
    cells = np.stack([iy, ix], axis=1)
    keep = np.ones(len(cells), dtype=bool)
    keep[1:] = np.any(cells[1:] != cells[:-1], axis=1)
    return cells[keep]


class Evaluator:
    """Scores layouts of one scenario (docs/model.md §6) and counts how often it was asked.

    Parameters
    ----------
    scenario
        A validated scenario.
    backend
        Overrides ``scenario.model.backend``.
    cache_size
        How many camera scopes to keep (keyed by pose).
    full_fields
        Solve the whole plan for every target (value maps for figures). By default the
        graph backends stop once the target's start cells are settled: the pairs' values
        and paths are then exactly those of the full solve, at a fraction of the cost, but
        other cells hold upper bounds only.
    goal_directed
        Graph backends, exposure model, without ``full_fields``: find the values at the
        starts by A* from each target (:class:`placement.hj.graph.GoalSolver`), bit-identical
        to the full solve, and solve ``Evaluation.fields`` only when they are asked for.
        ``False`` runs the early-exit Dijkstra of every target on every call, as before.
        Paths are the canonical ones either way (same cells, bit for bit).
    incremental
        With ``goal_directed``: keep a target's previous search when no cell whose coverage
        changed since the previous call was popped by it or lies next to a popped cell (the
        search would repeat itself step for step). Exact; ``False`` searches every target on
        every call. ``Evaluator.goal_solver.searches`` / ``.reuses`` count both outcomes.
    search
        With ``goal_directed``: how the values at the starts are found. ``"astar"``: A* from
        each target (:class:`placement.hj.graph.GoalSolver`). ``"prefix"``: Dial's early-exit
        Dijkstra that restarts from the unchanged prefix of its previous search
        (:class:`placement.hj.prefix.PrefixSolver`; needs an arc-cost span Dial's queue
        takes). ``"auto"`` (default): ``"prefix"`` on plans of at most
        :data:`PREFIX_MAX_CELLS` cells, where the early-exit Dijkstra settles most of the
        plan anyway, else ``"astar"``. Same values and paths, bit for bit, either way.

    Examples
    --------
    Score the built-in ``tiny-corridor`` plan with no camera, then with one camera in the
    wall's gap looking east; ``J0`` and ``J1`` bracket every layout and are not counted:

    >>> from placement.objective import Evaluator
    >>> from placement.scenario import load
    >>> scenario = load("tiny-corridor")
    >>> ev = Evaluator(scenario)
    >>> round(ev.J0, 4), round(ev.J1, 4)
    (1.2226, 3.6678)
    >>> camera = scenario.make_camera(6.0, 4.0, 0.0)
    >>> result = ev.evaluate((camera,))
    >>> round(result.objective, 4), round(result.gain, 4), int(result.coverage.sum())
    (1.912, 0.2819, 32)
    >>> ev.n_evaluations
    1
    """

    def __init__(
        self,
        scenario: Scenario,
        *,
        backend: str | None = None,
        cache_size: int = 4096,
        full_fields: bool = False,
        goal_directed: bool = True,
        incremental: bool = True,
        search: str = "auto",
    ):
        for name, flag in (("goal_directed", goal_directed), ("incremental", incremental)):
            if not isinstance(flag, bool):
                raise PlacementInputError(f"{name} must be True or False, got {flag!r}")
        if search not in SEARCH_CHOICES:
            raise PlacementInputError(
                f"search must be one of {', '.join(SEARCH_CHOICES)}, got {search!r}"
            )
        self.incremental = incremental
        self.scenario = scenario
        model = scenario.model
        self.model = model
        self.backend = backend or model.backend
        allowed = EXPOSURE_BACKENDS if model.kind == "exposure" else HEADWIND_BACKENDS
        if self.backend not in allowed:
            raise PlacementInputError(
                f"backend {self.backend!r} does not solve the {model.kind} model; "
                f"choose from {', '.join(allowed)}"
            )
        self.grid = scenario.grid
        self.free = np.ascontiguousarray(~scenario.blocked)
        self.opaque = np.ascontiguousarray(scenario.opaque)
        self._scopes = ScopeCache(
            self.grid, self.opaque, self.free, maxsize=cache_size,
            quality=model.quality, target_height=model.target_height,
        )  # fmt: skip
        self.fixed: Layout = tuple(scenario.cameras)
        fixed_cov = Coverage(self.grid.shape)
        for c in self.fixed:
            fixed_cov.add(self._scopes.get(c))
        # docs/model.md §3: with min_views >= 2, "watched" needs k distinct views per cell
        self._views = model.min_views >= 2
        # what the fixed cameras alone watch: every layout watches at least that (adding a
        # camera never removes a distinct view), which the A* heuristic relies on
        if self._views:
            self.fixed_mask = self._watched(fixed_cov, self.fixed)
        else:
            self.fixed_mask = fixed_cov.union.copy()
        self.fixed_mask.setflags(write=False)
        # coverage of fixed + currently placed cameras, updated by difference: ``_cov`` holds
        # the fixed scopes plus ``_masks[i]``, the scope of ``_last[i]``, for every slot
        self._cov = fixed_cov
        self._last: Layout = ()
        self._masks: list = []
        # the boxes of the cells of _cov changed since the A* solver last solved its union
        # (None: not known), and that solver, that coverage and the solver's call count
        # after that solve (see _evaluate_goal)
        self._dirty: tuple | None = None
        self._solved_at: tuple | None = None

        self.pairs = tuple(scenario.pairs)
        if not self.pairs:
            raise PlacementInputError(f"{scenario.source or scenario.name}: no pairs")
        self.start_cells = tuple(self.grid.cell_of(*p.start) for p in self.pairs)
        self.target_cells = tuple(self.grid.cell_of(*p.target) for p in self.pairs)
        norms = []
        for i, (s, t) in enumerate(zip(self.start_cells, self.target_cells, strict=True)):
            if s == t:
                raise UnreachableError(
                    f"{scenario.source or scenario.name}: pairs[{i}]: start and target share cell {s}"
                )
            cs, ct = self.grid.centre(*s), self.grid.centre(*t)
            norms.append(math.hypot(ct[0] - cs[0], ct[1] - cs[1]))
        self._norm = np.array(norms)
        # one solve per distinct target: its cell for the exposure model; for the headwind
        # model the drift points at the target *point* (docs/model.md §5), so pairs whose targets
        # share a cell but not a point need solves of their own
        if model.kind == "exposure":
            self._keys = self.target_cells
        else:
            self._keys = tuple(
                (t, tuple(p.target)) for t, p in zip(self.target_cells, self.pairs, strict=True)
            )
        self._targets = tuple(dict.fromkeys(self._keys))
        self.full_fields = bool(full_fields)
        self._stop = {}
        for key, s in zip(self._keys, self.start_cells, strict=True):
            self._stop.setdefault(key, []).append(s)
        self._stop = {k: np.array(v, dtype=np.int64) for k, v in self._stop.items()}
        self.goal_directed = goal_directed
        # graph backends: move tables built once per grid (canonical paths, A*)
        self._graph_backend = model.kind == "exposure" and self.backend in GRAPH_BACKENDS
        self._plan = None
        self._goal = None
        self._use_goal = self._graph_backend and goal_directed and not self.full_fields
        if self._graph_backend:
            from .hj.graph import GraphPlan

            self._plan = GraphPlan(self.free, self.backend, self.grid.h)
            self._graph_info = (self._plan, float(model.eta), self.target_cells, self.grid)
        if self._use_goal:
            groups = {}
            for t, s in zip(self.target_cells, self.start_cells, strict=True):
                groups.setdefault(t, {})[s] = None
            groups = [(t, list(ss)) for t, ss in groups.items()]
            # built on the first evaluation: its heuristic costs one full solve per start
            self._goal_args = (self._plan, groups, model.eta, self.fixed_mask)
            self._pair_order = self._pair_slot = None  # set with the solver (its grouping)
            # what every evaluation's lazy fields need besides its coverage
            self._field_args = (self.free, model.eta, self.grid, self.backend, self._keys,
                                self._targets, None if self.full_fields else self._stop,
                                self._plan)  # fmt: skip
        self._search = search
        if self._use_goal and search == "auto":
            self._search = "astar"
            if self.grid.size <= PREFIX_MAX_CELLS:
                from .hj.prefix import PrefixSolver

                if PrefixSolver.fits(self._plan, model.eta):
                    self._search = "prefix"
        # the lean path of ``evaluate``: goal-directed solves on the plain union of scopes
        self._lean = self._use_goal and not self._views
        # the annealing step in one compiled call (coverage update and search): the prefix
        # solver's ``step``, on the coverage's own flat arrays
        self._fused = self._lean and self._search == "prefix" and incremental
        self._flat_cov = self._flat_coverage()
        self._npairs = len(self.pairs)
        self.n_evaluations = 0
        self._J0: float | None = None
        self._J1: float | None = None
        self._gs: tuple | None = None  # see _step

    # ------------------------------------------------------------------ scopes / coverage
    def scope(self, camera: Camera) -> np.ndarray:
        """The read-only scope mask of one camera (cached by pose)."""
        return self._scopes.get(camera)

    def sees(self, camera: Camera, cell) -> bool:
        """Whether ``camera``'s scope holds ``cell`` (``(iy, ix)``): ``scope(camera)[cell]``,
        without computing the whole scope when it is not cached (``ScopeCache.holds``)."""
        return self._scopes.holds(camera, cell)

    def seen_count(self, camera: Camera, cells) -> int:
        """How many of the flat ``cells`` ``camera``'s scope holds (repeats counted), without
        computing the whole scope when it is not cached (``ScopeCache.count``)."""
        return self._scopes.count(camera, cells)

    @property
    def goal_solver(self):
        """The solver of goal-directed evaluations, or None.

        A :class:`placement.hj.graph.GoalSolver` or (``search="prefix"``) a
        :class:`placement.hj.prefix.PrefixSolver`. Built on first use (here or by the first
        evaluation).
        """
        if self._goal is None and self._use_goal:
            if self._search == "prefix":
                from .hj.prefix import PrefixSolver

                plan, groups, eta, _ = self._goal_args
                goal = PrefixSolver(plan, groups, eta)
            else:
                from .hj.graph import SPLIT_RATIO, GoalSolver

                goal = GoalSolver(*self._goal_args, split=SPLIT_RATIO)
            # where each pair's value and path come out of the solver
            slot = {}
            j = 0
            for t, ss in goal.groups:
                for s in ss:
                    slot[(t, s)] = j
                    j += 1
            self._pair_order = tuple(
                slot[(t, s)] for t, s in zip(self.target_cells, self.start_cells, strict=True)
            )
            # None when the solver's order already is the pairs' (no gather needed)
            self._pair_slot = (
                None
                if self._pair_order == tuple(range(len(self.pairs)))
                else np.array(self._pair_order, dtype=np.int64)
            )
            if self._search == "prefix":
                # the fused step's output carries each pair's value and normalised value
                goal.set_pairs(self._pair_order, self._norm)
                # where _step reads the pairs' values, and what the record unpacks the paths by
                self._step_at = (goal.pairs_at, (goal.paths_at, goal.n_starts))
            self._goal = goal
        return self._goal

    @property
    def scope_cache(self) -> ScopeCache:
        return self._scopes

    def coverage_mask(self, layout=()) -> np.ndarray:
        """``v(x)`` (watched, docs/model.md §3) for fixed cameras plus ``layout`` (not counted)."""
        layout = as_layout(layout)
        self._set_layout(layout)
        if self._views:
            return self._watched(self._cov, self.fixed + layout)
        return self._cov.union  # a new array

    def view_counts(self, layout=()) -> np.ndarray:
        """How many cameras (fixed plus ``layout``) see each cell: ``int32 (ny, nx)``, a copy."""
        self._set_layout(as_layout(layout))
        return np.array(self._cov.counts, dtype=np.int32)

    def _watched(self, cov: Coverage, cams) -> np.ndarray:
        # recomputed on every call, not updated by difference: a move changes "watched" on
        # cells whose count did not cross 1 (a second view arriving, a view angle lost), so
        # the scopes' union change is not the changed set. The incremental A* finds the
        # changed cells by comparing this mask with the previous call's, which is exact.
        m = self.model
        if m.min_angle > 0.0:
            scopes = [self._scopes.get(c) for c in cams]
        else:
            scopes = ()
            cams = ()
        union = cov.union if m.min_views <= 1 else None
        return watched_mask(cov.counts, union, cams, scopes, self.grid, m.min_views, m.min_angle)

    def _set_layout(self, layout: Layout) -> None:
        # hot path (an annealing step): the layout shares most Camera objects, slot by slot,
        # with the previous one; only the slots holding another object are looked at, and a
        # slot whose scope is the same mask (an equal pose) costs nothing. Slots are compared
        # by position, so a permutation of the same cameras costs a few mask swaps but stays
        # exact: the counts are those of the fixed scopes plus one scope per slot.
        prev = self._last
        if layout is prev:
            return
        masks = self._masks
        get = self._scopes.stored
        n = min(len(prev), len(layout))
        # every new scope first: a scope that raises (a camera off the plan) leaves the
        # coverage and the slots as they were
        swaps = [(i, get(b)) for i, b in enumerate(layout[:n]) if prev[i] is not b]
        added = [get(b) for b in layout[n:]]
        cov = self._cov
        box = self._scopes.box
        dirty = self._dirty
        for i, mb in swaps:
            ma = masks[i]
            # the cache's stored (read-only) masks: the same object, the same scope
            if ma is not mb:
                # only the cells in the two scopes' boxes can change (masks[i] is the scope
                # of prev[i])
                ba, bb = box(prev[i], ma), box(layout[i], mb)
                cov.replace_in(ma, mb, ba, bb)
                masks[i] = mb
                dirty = _dirty_add(_dirty_add(dirty, ba), bb)
        while len(masks) > n:
            ma = masks.pop()
            cov.remove(ma)
            dirty = _dirty_add(dirty, box(prev[len(masks)], ma))
        for j, mb in enumerate(added, n):
            cov.add(mb)
            masks.append(mb)
            dirty = _dirty_add(dirty, box(layout[j], mb))
        self._dirty = dirty
        self._last = layout

    # ------------------------------------------------------------------ solving
    def _solve_all(self, v: np.ndarray | None, drift_fn) -> tuple[dict, dict]:
        fields, drifts = {}, {}
        for key in self._targets:
            if self.model.kind == "exposure":
                stop = None if self.full_fields else self._stop[key]
                fields[key] = solve_exposure(
                    self.free, v, self.model.eta, self.grid, key, self.backend, stop_cells=stop
                )
            else:
                cell, point = key
                d = drift_fn(point)
                drifts[key] = d
                fields[key] = solve_headwind(
                    self.free, d, self.model.speed, self.grid, cell, self.backend
                )
        return fields, drifts

    def _score(self, fields: dict, values=None) -> tuple[np.ndarray, np.ndarray]:
        given = values is not None
        if not given:
            values = np.empty(len(self.pairs))
        for i, (s, t) in enumerate(zip(self.start_cells, self._keys, strict=True)):
            if not given:
                values[i] = fields[t].values[s]
            if not np.isfinite(values[i]):
                raise UnreachableError(
                    f"{self.scenario.source or self.scenario.name}: pairs[{i}]: "
                    f"target {self.pairs[i].target} is unreachable from {self.pairs[i].start}"
                )
        if self.model.kind == "exposure":
            normalised = values / self._norm
        else:
            normalised = self.model.speed * values / self._norm
        return values, normalised

    def _drift_for(self, layout: Layout, watched=None):
        cams = self.fixed + layout
        scopes = [self._scopes.get(c) for c in cams]

        def make(point):
            return headwind_drift(
                self.grid, self.free, scopes, cams, point, self.model, watched=watched
            )

        return make

    def _evaluate_goal(self, v_bool: np.ndarray, layout: Layout, *, own: bool = False):
        # values at the starts only; fields on request (see _LazyFields). ``own``: v_bool is
        # the union of self._cov, so the A* solver need scan only the boxes of the cells
        # changed since it last solved that union (_dirty), if it is the same solver and
        # coverage and no other call came in between
        goal = self._goal if self._goal is not None else self.goal_solver
        if self._search == "prefix":
            return self._goal_result(goal.solve(v_bool, reuse=self.incremental), v_bool, layout)
        boxes = None
        at = self._solved_at
        if own and at is not None and at[0] is goal and at[1] is self._cov and at[2] == goal.calls:
            boxes = self._dirty
        solved = goal.solve(v_bool, reuse=self.incremental, boxes=boxes)
        if own:
            self._dirty = ()
            self._solved_at = (goal, self._cov, goal.calls)
        return self._goal_result(solved, v_bool, layout)

    def _goal_result(self, solved: tuple, v_bool: np.ndarray, layout: Layout) -> Evaluation:
        at_starts, flat, ptr = solved
        slot = self._pair_slot
        values = at_starts if slot is None else at_starts[slot]
        normalised = values / self._norm
        J = self._mean(values, normalised)
        gain = self._gain(J) if self._J1 is not None and self._J0 is not None else math.nan
        return self._record(J, gain, values, normalised, layout, v_bool, (flat, ptr))

    def _mean(self, values: np.ndarray, normalised: np.ndarray) -> float:
        # J, np.mean of the normalised values with the same bits; raises, naming the first
        # unreachable pair, when one is
        if normalised.size == 1:
            # np.mean of one term is that term: the same bits without two numpy calls
            J = float(normalised[0])
            if not math.isfinite(J):
                self._score({}, values)
            return J
        # np.mean's own arithmetic (pairwise sum, then one division)
        total = np.add.reduce(normalised)
        if not math.isfinite(total):
            self._score({}, values)
        return float(total / normalised.size)

    def _evaluate_v(
        self, v_bool: np.ndarray, layout: Layout, drift_fn=None, *, has_fixed: bool = True
    ) -> Evaluation:
        # the solvers take the bool mask as it is: the graph kernels read it as 0.0 / 1.0
        # themselves and fmm converts it, so no float copy of the plan is made here.
        # ``has_fixed``: v contains the fixed cameras' coverage, which the A* heuristic
        # assumes (it is the distance under exactly that coverage)
        if self._use_goal and has_fixed:
            return self._evaluate_goal(v_bool, layout)
        fields, drifts = self._solve_all(v_bool, drift_fn)
        values, normalised = self._score(fields)
        J = float(np.mean(normalised))
        return Evaluation(
            objective=J,
            gain=self._gain(J) if self._J0 is not None and self._J1 is not None else math.nan,
            values=values,
            normalised=normalised,
            layout=layout,
            fields=tuple(fields[t] for t in self._keys),
            coverage=v_bool,
            pairs=self.pairs,
            start_cells=self.start_cells,
            backend=self.backend,
            drifts=tuple(drifts.get(t) for t in self._keys) if drifts else (),
            _graph=self._graph_info if self._graph_backend else None,
        )

    def _gain(self, J: float) -> float:
        span = self._J1 - self._J0
        if span <= 1e-12 * max(1.0, abs(self._J1)):
            return 0.0
        return (J - self._J0) / span

    # ------------------------------------------------------------------ public
    def evaluate(self, layout=(), *, count: bool = True) -> Evaluation:
        """Score ``layout`` (placed cameras; the scenario's fixed ones are added).

        Counts one evaluation, unless ``count=False`` (a re-scoring of a known layout,
        e.g. the fresh evaluation a solver's result reports).
        """
        if self._J1 is None or self._J0 is None:
            self._ensure_bounds()
        last = self._last
        if self._lean and type(layout) is tuple and len(layout) == len(last):
            # an annealing step: only the slots holding new objects are checked (the others
            # hold objects checked before), just their scopes are swapped, and one compiled
            # call searches every target (see _step and _evaluate_goal)
            if self._fused:
                if count:
                    self.n_evaluations += 1
                return self._step(layout, last)
            moved = [i for i, cam in enumerate(layout) if cam is not last[i]]
            for i in moved:
                if not isinstance(layout[i], Camera):
                    _not_a_camera(layout[i])
            if count:
                self.n_evaluations += 1
            self._set_layout(layout)
            return self._evaluate_goal(self._cov.union, layout, own=True)
        layout = as_layout(layout)
        if count:
            self.n_evaluations += 1
        if self._lean:
            self._set_layout(layout)
            return self._evaluate_goal(self._cov.union, layout, own=True)
        return self._evaluate_layout(layout)

    def _flat_coverage(self) -> tuple:
        # what PrefixSolver.step updates in place: the coverage's counts and union, flat
        return self._cov.flat_views()

    def _step(self, layout: Layout, last: Layout) -> Evaluation:
        # the annealing step of the prefix solver: the moved slots' scopes swapped, the last
        # swap and every target's search in one compiled call (PrefixSolver.step_packed) on
        # the coverage's own arrays. As _set_layout: every new scope first, so a scope that
        # raises (or an entry that is no Camera) leaves the coverage and the slots as they
        # were. Only the slots holding another object than ``last`` are looked at.
        get = self._scopes.stored
        masks = self._masks
        swaps = []
        for i, cam in enumerate(layout):
            if cam is not last[i]:
                if not isinstance(cam, Camera):
                    _not_a_camera(cam)
                mb = get(cam)
                ma = masks[i]
                # the cache's stored (read-only) masks: the same object, the same scope
                if ma is not mb:
                    swaps.append((i, ma, mb))
        self._last = layout
        old = new = _NO_MASK
        if swaps:
            for i, ma, mb in swaps[:-1]:
                self._cov.replace_trusted(ma, mb)
                masks[i] = mb
            i, ma, mb = swaps[-1]
            masks[i] = mb
            old, new = ma, mb
        goal = self._goal if self._goal is not None else self.goal_solver
        counts, union = self._flat_cov
        if counts.base is not self._cov._counts:  # a copied evaluator: views of its own
            counts, union = self._flat_cov = self._flat_coverage()
        out = goal.step_packed(counts, union, old, new)
        # out: [status, searched, values (m), pair values (P), normalised (P), paths...]
        P = self._npairs
        a, at = self._step_at
        values = out[a : a + P]
        normalised = out[a + P : a + 2 * P]
        if P == 1:  # as _mean, without its call: np.mean of one term is that term
            J = float(out[a + 1])
            if not math.isfinite(J):
                self._score({}, values)
        else:
            J = self._mean(values, normalised)
        v = self._cov.union  # a copy
        gs = self._gs
        if gs is None:
            # _gain's operands, once (evaluate has set the bounds): (J0, J1 - J0), the span
            # None where _gain gives 0 (a degenerate span: _gain(J1) is 1 otherwise)
            span = self._J1 - self._J0
            gs = self._gs = (self._J0, span if self._gain(self._J1) != 0.0 else None)
        gain = (J - gs[0]) / gs[1] if gs[1] is not None else 0.0
        return self._record(J, gain, values, normalised, layout, v, (out, at))

    def _record(self, J, gain, values, normalised, layout, v, paths) -> Evaluation:
        # the goal-directed paths build the frozen record directly (its __init__ would set
        # each field through object.__setattr__): the fields of __init__, the evaluator's
        # constant ones copied from a template; ``paths`` the solver's (paths, pointers) or
        # the prefix step's (packed output, where its paths start)
        d = self._step_record.copy()
        d["objective"] = J
        d["gain"] = gain
        d["values"] = values
        d["normalised"] = normalised
        d["layout"] = layout
        d["fields"] = _LazyFields(self._field_args, v)
        d["coverage"] = v
        d["_split"] = (*paths, self._pair_order)
        e = object.__new__(Evaluation)
        object.__setattr__(e, "__dict__", d)
        return e

    @cached_property
    def _step_record(self) -> dict:
        # the fields every goal-directed record shares (see _record), in __init__'s order;
        # the others are set per record
        return dict(
            objective=None, gain=None, values=None, normalised=None, layout=None, fields=None,
            coverage=None, pairs=self.pairs, start_cells=self.start_cells, backend=self.backend,
            drifts=(), _cells=None, _graph=self._graph_info, _split=None,
        )  # fmt: skip

    def _evaluate_layout(self, layout: Layout) -> Evaluation:
        self._set_layout(layout)
        if self._views:
            v = self._watched(self._cov, self.fixed + layout)
        else:
            v = self._cov.union  # a new array on every call
        drift_fn = None
        if self.model.kind == "headwind":
            drift_fn = self._drift_for(layout, v if self._views else None)
        return self._evaluate_v(v, layout, drift_fn)

    def _ensure_bounds(self) -> None:
        if self._J0 is None:
            self._J0 = float(np.mean(self._evaluate_layout(()).normalised))
        if self._J1 is None:
            if self.model.kind == "exposure":
                ev = self._evaluate_v(self.free.copy(), ())
            else:

                def make(point):
                    return full_drift(self.grid, self.free, point, self.model)

                ev = self._evaluate_v(self.free.copy(), (), make)
            self._J1 = float(np.mean(ev.normalised))

    @property
    def J0(self) -> float:
        """J with no placed cameras (fixed ones kept). Not counted as an evaluation."""
        self._ensure_bounds()
        return self._J0

    @property
    def J1(self) -> float:
        """The bound no placement can exceed (docs/model.md §6). Not counted as an evaluation."""
        self._ensure_bounds()
        return self._J1

    def gain(self, objective: float) -> float:
        """The gain of an objective value."""
        self._ensure_bounds()
        return self._gain(objective)

    def evaluate_coverage(self, v_bool: np.ndarray) -> Evaluation:
        """Score an arbitrary exposure mask ``v`` (exposure model only; not counted).

        Used by exact solvers and tests to evaluate coverage patterns directly.
        """
        if self.model.kind != "exposure":
            raise PlacementInputError("evaluate_coverage needs the exposure model")
        self._ensure_bounds()
        v = np.asarray(v_bool, dtype=bool) & self.free
        return self._evaluate_v(v, (), has_fixed=not np.any(self.fixed_mask & ~v))
