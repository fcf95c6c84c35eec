"""General-purpose black-box optimisers (nevergrad, optuna) as solvers over a unit-cube encoding.

These are the peers a user would try before a specialised method: each camera's pose is a
point of the unit cube (``UnitCubeEncoding``), the library proposes points, and every point is
decoded through the mount rule and evaluated through the run's ``Recorder`` (one counted
evaluation per point, so budgets compare with ``sa``'s). The libraries are optional: install
the ``blackbox`` extra (``pip install placement[blackbox]``); they are imported only when
such a solver runs.
"""

from __future__ import annotations

import warnings
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from placement.camera import Layout
from placement.errors import PlacementInputError

from .annealing import check_choice
from .base import Outcome, Solver
from .registry import register
from .space import CandidateSpace

__all__ = [
    "NevergradCMA",
    "NevergradNGOpt",
    "OptunaCmaEs",
    "OptunaTPE",
    "UnitCubeEncoding",
]


class UnitCubeEncoding:
    """Layouts of ``count`` cameras as points of ``[0, 1]^(count * dims)``, through the mount rule.

    Per camera: ``(u_x, u_y, u_heading)``, plus ``u_type`` when the scenario has several
    camera types. ``u_x``, ``u_y`` scale onto the region's bounding box and ``u_heading``
    onto ``[0, 360)`` degrees. Decoding always lands in the search space:

    * continuous space, ``mount = "free"``: a point outside the free area moves into the
      free cell nearest to it (by cell centre; just inside that cell's closure);
    * continuous space, ``mount = "walls"``: the point moves to the nearest point of a wall
      edge (``ContinuousSpace.snap_to_wall``);
    * candidate space: the candidate nearest in position, then in heading, among those.

    ``encode`` is the inverse on the space (``decode(encode(layout)) == layout`` up to
    floating-point round-off for continuous layouts, exactly for candidates); off the space
    ``decode`` is a projection, so a box optimiser sees plateaus over walls and rooms
    without mount points. ``u_type`` selects ``types[floor(u_type * T)]``.
    """

    def __init__(self, space, count: int):
        self.space = space
        self.count = int(count)
        g = space.scenario.grid
        self.grid = g
        self.x0, self.y0 = float(g.xmin), float(g.ymin)
        self.w, self.hgt = float(g.xmax - g.xmin), float(g.ymax - g.ymin)
        self.discrete = isinstance(space, CandidateSpace)
        types = () if self.discrete else tuple(space.types)
        self.types = types if len(types) > 1 else ()
        self.per_camera = 3 + (1 if self.types else 0)
        self._nearest_free = None
        self._tree = None

    @property
    def dim(self) -> int:
        """Dimension of the unit cube."""
        return self.count * self.per_camera

    # ---------------------------------------------------------------- decode
    def _free_point(self, x: float, y: float) -> tuple[float, float]:
        sp = self.space
        if sp.valid_point(x, y):
            return x, y
        g = self.grid
        if self._nearest_free is None:
            from scipy.ndimage import distance_transform_edt

            _, idx = distance_transform_edt(~sp.free, return_indices=True)
            self._nearest_free = idx
        iy, ix = g.cell_of(min(max(x, g.xmin), g.xmax), min(max(y, g.ymin), g.ymax))
        fy, fx = int(self._nearest_free[0][iy, ix]), int(self._nearest_free[1][iy, ix])
        h = g.h
        # just inside the free cell's closure, so that cell_of puts it in that cell
        lo_x, lo_y = g.xmin + fx * h, g.ymin + fy * h
        eps = 1e-6 * h  # beyond the 1e-9 edge snapping of Grid.cell_of
        x = min(max(x, lo_x + eps), lo_x + h - eps)
        y = min(max(y, lo_y + eps), lo_y + h - eps)
        return x, y

    def _candidate(self, x: float, y: float, heading: float):
        sp = self.space
        if self._tree is None:
            from scipy.spatial import cKDTree

            self._tree = cKDTree(sp.xy)
        _, k = self._tree.query((x, y))
        same = sp.same_position(int(k))
        hd = np.array([sp.candidates[int(j)].heading for j in same], dtype=float)
        diff = np.abs((hd - heading + 180.0) % 360.0 - 180.0)
        return sp.candidates[int(same[int(np.argmin(diff))])]

    def decode(self, u) -> Layout:
        """The layout of a point of the unit cube (coordinates are clipped to ``[0, 1]``)."""
        u = np.clip(np.asarray(u, dtype=float).reshape(self.count, self.per_camera), 0.0, 1.0)
        out = []
        for row in u:
            x = self.x0 + float(row[0]) * self.w
            y = self.y0 + float(row[1]) * self.hgt
            heading = (360.0 * float(row[2])) % 360.0
            if self.discrete:
                out.append(self._candidate(x, y, heading))
                continue
            if self.space.mount == "walls":
                x, y = self.space.snap_to_wall(x, y)
            else:
                x, y = self._free_point(x, y)
            type_ = None
            if self.types:
                type_ = self.types[min(int(float(row[3]) * len(self.types)), len(self.types) - 1)]
            elif self.space.types != (None,):
                type_ = self.space.types[0]
            out.append(self.space.scenario.make_camera(float(x), float(y), heading, type_))
        return tuple(out)

    def encode(self, layout: Layout) -> np.ndarray:
        """The point of the unit cube of a layout in the space (inverse of ``decode``)."""
        if len(layout) != self.count:
            raise ValueError(f"expected {self.count} cameras, got {len(layout)}")
        u = np.zeros((self.count, self.per_camera))
        for i, c in enumerate(layout):
            u[i, 0] = (c.x - self.x0) / self.w if self.w > 0 else 0.0
            u[i, 1] = (c.y - self.y0) / self.hgt if self.hgt > 0 else 0.0
            u[i, 2] = (c.heading % 360.0) / 360.0
            if self.types:
                u[i, 3] = (self.types.index(c.type) + 0.5) / len(self.types)
        return np.clip(u.ravel(), 0.0, 1.0)


def _seed(rng: np.random.Generator) -> int:
    """A library seed drawn from the run's generator (so the run is reproducible per seed)."""
    return int(rng.integers(0, 2**31 - 1))


@contextmanager
def _library_seeded(seed: int):
    """NumPy's global generator, and ``cma``'s default seed, drawn from ``seed`` while a
    nevergrad run lasts; both put back afterwards.

    nevergrad seeds most of its methods from the parametrization's own ``random_state``, but
    not all. Its recast CMA (``CmaFmin2``) calls ``cma.fmin`` without a seed. ``NGOpt``
    picks that method, inside its surrogate ``MetaModel``, for the comparison study's
    encodings (6 to 9 dimensions, 2000 evaluations). ``cma`` then seeds NumPy's global
    generator from the clock (nevergrad issue 1572), and the restarts and parts of the
    library draw from that global generator. So two runs with the same seed differed.

    The caller's global state is unchanged afterwards. Without ``cma``, or with a ``cma``
    that keeps its defaults elsewhere, only the global generator is seeded.
    """
    state = np.random.get_state()  # noqa: NPY002 - the libraries' global state, put back below
    np.random.seed(seed % 2**32)  # noqa: NPY002
    defaults = old = None
    try:
        from cma import options_parameters

        defaults = options_parameters.cma_default_options
        old = defaults["seed"]
        defaults["seed"] = 1 + seed % (2**31 - 2)  # cma reads 0 as "seed from the clock"
    except (ImportError, AttributeError, KeyError, TypeError):
        defaults = None
    try:
        yield
    finally:
        if defaults is not None:
            defaults["seed"] = old
        np.random.set_state(state)  # noqa: NPY002


def _require(module: str, solver: str):
    import importlib

    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name is not None and exc.name.split(".")[0] != module.split(".")[0]:
            raise
        raise PlacementInputError(
            f"solver {solver!r} needs the optional package {module.split('.')[0]!r}: "
            "pip install 'placement[blackbox]'"
        ) from None


@dataclass(frozen=True, kw_only=True)
class BlackBoxOptions:
    """Options of the black-box solvers.

    Attributes
    ----------
    start
        ``random`` (default: the first point is a uniform layout drawn from the run's
        generator, so seeds differ even for deterministic local methods such as the COBYLA
        that ``NGOpt`` picks for small budgets) or ``centre`` (the library's own default
        start: the centre of the cube).
    """

    start: str = "random"

    def validate(self) -> None:
        check_choice(self.solver_name, "start", self.start, ("random", "centre"))

    solver_name = "black-box"


class _BlackBox(Solver):
    """Shared driver: encode, ask/tell until the budget is spent, keep the best seen."""

    is_stochastic = True
    Options = BlackBoxOptions

    def _run(self, problem, budget, rng, recorder):
        if budget is None:
            raise PlacementInputError(f"{self.name} needs a finite budget (objective evaluations)")
        n = problem.count
        space = problem.space
        if n == 0 or budget == 0:
            layout = space.sample_layout(n, rng)
            if budget > 0:
                recorder.evaluate(layout, move="init")
            return Outcome(layout=layout if budget == 0 else None, message="nothing to optimise")
        enc = UnitCubeEncoding(space, n)
        x0 = rng.random(enc.dim) if self.options.start == "random" else None
        with warnings.catch_warnings():
            # the libraries warn about their own internals (e.g. cma's "orphanated injected
            # solution" under ask(1)); nothing a user of this solver can act on
            warnings.simplefilter("ignore")
            self._optimise(enc, budget, x0, _seed(rng), recorder)
        return Outcome(extra={"dim": enc.dim, "library": self.library})

    def _evaluate(self, enc, u, recorder) -> float:
        layout = enc.decode(u)
        ev = recorder.evaluate(layout, move="ask")
        J = float(ev.objective)
        recorder.decide(accepted=True, current=J, layout=layout)
        return J

    def _optimise(self, enc, budget, x0, seed, recorder) -> None:  # pragma: no cover
        raise NotImplementedError


class _Nevergrad(_BlackBox):
    library = "nevergrad"
    optimizer = ""

    def _optimise(self, enc, budget, x0, seed, recorder):
        ng = _require("nevergrad", self.name)
        with _library_seeded(seed):
            param = ng.p.Array(shape=(enc.dim,), lower=0.0, upper=1.0)
            param.random_state = np.random.RandomState(seed)
            if x0 is not None:
                param.value = np.clip(x0, 0.0, 1.0)
            opt = ng.optimizers.registry[self.optimizer](
                parametrization=param, budget=int(budget), num_workers=1
            )
            while recorder.remaining > 0:
                cand = opt.ask()
                J = self._evaluate(enc, cand.value, recorder)
                opt.tell(cand, -J)  # nevergrad minimises
            del opt  # its recast thread, if any, ends inside the seeded span


@register
class NevergradNGOpt(_Nevergrad):
    """nevergrad's NGOpt (its algorithm selector) over the unit-cube encoding of the poses."""

    name = "ng-ngopt"
    optimizer = "NGOpt"


@register
class NevergradCMA(_Nevergrad):
    """nevergrad's CMA-ES over the unit-cube encoding of the poses."""

    name = "ng-cma"
    optimizer = "CMA"


class _Optuna(_BlackBox):
    library = "optuna"

    def _sampler(self, optuna, seed):  # pragma: no cover
        raise NotImplementedError

    def _optimise(self, enc, budget, x0, seed, recorder):
        optuna = _require("optuna", self.name)
        optuna.logging.set_verbosity(optuna.logging.WARNING)
        study = optuna.create_study(direction="maximize", sampler=self._sampler(optuna, seed))
        keys = [f"u{i}" for i in range(enc.dim)]
        dist = {k: optuna.distributions.FloatDistribution(0.0, 1.0) for k in keys}
        if x0 is not None:
            study.enqueue_trial({k: float(v) for k, v in zip(keys, x0, strict=True)})
        while recorder.remaining > 0:
            trial = study.ask(dist)
            u = np.array([trial.params[k] for k in keys])
            study.tell(trial, self._evaluate(enc, u, recorder))


@register
class OptunaTPE(_Optuna):
    """optuna's tree-structured Parzen estimator over the unit-cube encoding of the poses."""

    name = "optuna-tpe"

    def _sampler(self, optuna, seed):
        return optuna.samplers.TPESampler(seed=seed)


@register
class OptunaCmaEs(_Optuna):
    """optuna's CMA-ES sampler (package ``cmaes``) over the unit-cube encoding of the poses."""

    name = "optuna-cmaes"

    def _sampler(self, optuna, seed):
        _require("cmaes", self.name)
        return optuna.samplers.CmaEsSampler(seed=seed)
