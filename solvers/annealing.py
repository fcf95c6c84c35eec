"""Simulated annealing (the paper's SA and its variants) over a fixed number of cameras."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from placement.errors import PlacementInputError
from placement.hj.stencils import GRAPH_BACKENDS

from .base import BudgetExhausted, Outcome, Problem, Recorder, Solver
from .moves import MOVES, MoveContext, Proposal, propose
from .registry import register
from .schedules import SCHEDULES, calibrate_t0, make_schedule, metropolis

__all__ = [
    "SAOptions",
    "SimulatedAnnealing",
    "calibrate",
    "validate_annealing_options",
    "check_choice",
    "check_number",
    "make_context",
    "objective_quantum",
    "polish_fraction",
    "polish_phase",
    "resolve_space",
]


# ------------------------------------------------------------------ option checks
def check_choice(solver: str, option: str, value, valid) -> None:
    """Raise ``PlacementInputError`` unless ``value`` is one of ``valid`` (listed)."""
    if value not in valid:
        raise PlacementInputError(
            f"{solver}: unknown {option} {value!r}; valid: {', '.join(map(str, valid))}"
        )


def check_number(
    solver: str,
    option: str,
    value,
    *,
    low: float | None = None,
    high: float | None = None,
    open_low: bool = False,
    allow_none: bool = False,
    integer: bool = False,
) -> None:
    """Raise ``PlacementInputError`` unless ``value`` is a finite number in range."""
    if value is None and allow_none:
        return
    kinds = (int, np.integer) if integer else (int, float, np.integer, np.floating)
    if isinstance(value, bool) or not isinstance(value, kinds) or not math.isfinite(value):
        what = "a whole number" if integer else "a finite number"
        raise PlacementInputError(f"{solver}: option {option} must be {what}, got {value!r}")
    if low is not None and (value < low or (open_low and value <= low)):
        rel = ">" if open_low else ">="
        raise PlacementInputError(f"{solver}: option {option} must be {rel} {low}, got {value!r}")
    if high is not None and value > high:
        raise PlacementInputError(f"{solver}: option {option} must be <= {high}, got {value!r}")


# ------------------------------------------------------------------ shared helpers
def resolve_space(problem: Problem, space: str | None):
    """The space object a stochastic solver searches: the problem's, or the one named."""
    if space is None:
        return problem.space
    if space == "candidates":
        return problem.candidate_space
    if problem.space_name == "continuous":
        return problem.space
    from .space import ContinuousSpace

    return ContinuousSpace(problem.scenario, mount=problem.mount)


def objective_quantum(problem: Problem) -> float:
    """Typical size of a one-cell change of ``J`` (costs move in ``eta h`` steps).

    Exposure: ``eta h / d`` with ``d`` the mean start-target distance (J is normalised by
    it, docs/model.md §6); headwind: ``(J1 - J0) h / d``.
    """
    sc = problem.scenario
    g = sc.grid
    d = []
    for p in sc.pairs:
        a, b = g.centre_of_point(*p.start), g.centre_of_point(*p.target)
        d.append(math.hypot(b[0] - a[0], b[1] - a[1]))
    dist = max(float(np.mean(d)), g.h)
    if sc.model.kind == "exposure":
        q = sc.model.eta * g.h / dist
    else:
        ev = problem.evaluator
        q = (ev.J1 - ev.J0) * g.h / dist
    return q if q > 0 and math.isfinite(q) else 1e-3


def make_context(problem: Problem, space, opts) -> MoveContext:
    """Move context from options with ``sigma_xy``, ``sigma_heading``, ``p_*`` and ``hastings``."""
    from .space import CandidateSpace, ContinuousSpace

    h = problem.scenario.grid.h
    if opts.sigma_xy is not None:
        sigma = float(opts.sigma_xy)
    elif isinstance(space, CandidateSpace):
        # a ring of neighbouring candidate positions, diagonals included
        sigma = 1.5 * max(1, int(problem.scenario.placement.stride)) * h
    else:
        sigma = 2.0 * h
    # p_snap, p_aim and p_cover are the shares of the perturb, rotate and path-guided
    # weights that go to their sharper variants (snap, aim, best-of-m path cover)
    snap = min(1.0, float(getattr(opts, "p_snap", 0.0)))
    aim = min(1.0, float(getattr(opts, "p_aim", 0.0)))
    cover = min(1.0, float(getattr(opts, "p_cover", 0.0)))
    weights = {
        "resample": opts.p_resample,
        "perturb": opts.p_perturb * (1.0 - snap),
        "snap": opts.p_perturb * snap,
        "rotate": opts.p_rotate * (1.0 - aim),
        "aim": opts.p_rotate * aim,
        "path_guided": opts.p_path * (1.0 - cover),
        "path_cover": opts.p_path * cover,
    }
    # p_exact: the heading-exact kernels (continuous space), a third each
    exact = float(getattr(opts, "p_exact", 0.0))
    for name in ("exact_aim", "exact_slide", "exact_cover"):
        weights[name] = exact / 3.0
    pool = None
    uses_exact = exact > 0 or float(getattr(opts, "polish_exact", 0.0)) > 0
    if uses_exact and isinstance(space, ContinuousSpace) and _graph_exposure(problem):
        from .moves import PathPool

        pool = PathPool(problem.scenario)
    sites = None
    relocates = float(getattr(opts, "polish_relocate", 0.0)) + float(
        getattr(opts, "polish_pair", 0.0)
    )
    if relocates > 0 and isinstance(space, ContinuousSpace):
        from .moves import RelocationSites

        sites = RelocationSites(space)
    return MoveContext(
        space=space,
        evaluator=problem.evaluator,
        sigma_xy=sigma,
        sigma_heading=float(opts.sigma_heading),
        weights={k: float(v) for k, v in weights.items() if v > 0},
        hastings=bool(opts.hastings),
        pool=pool,
        sites=sites,
    )


def _graph_exposure(problem) -> bool:
    """Whether pooled path costs are exact upper bounds: exposure model, graph backend."""

    ev = problem.evaluator
    return problem.scenario.model.kind == "exposure" and getattr(ev, "backend", None) in (
        GRAPH_BACKENDS
    )


def validate_annealing_options(name: str, o) -> None:
    """Checks shared by ``sa`` and ``tdsa`` options."""
    check_number(name, "t0", o.t0, low=0.0, allow_none=True)
    check_number(name, "t_final", o.t_final, low=0.0, allow_none=True)
    check_number(name, "accept0", o.accept0, low=0.0, high=1.0, open_low=True)
    if o.accept0 >= 1.0:
        raise PlacementInputError(f"{name}: option accept0 must be < 1, got {o.accept0!r}")
    check_choice(name, "schedule", o.schedule, tuple(SCHEDULES))
    check_number(name, "sigma_xy", o.sigma_xy, low=0.0, open_low=True, allow_none=True)
    check_number(name, "sigma_heading", o.sigma_heading, low=0.0)
    for p in ("p_resample", "p_perturb", "p_rotate", "p_path"):
        check_number(name, p, getattr(o, p), low=0.0)
    for p in ("p_aim", "p_cover", "p_snap"):
        check_number(name, p, getattr(o, p), low=0.0, high=1.0)
    check_number(name, "polish", o.polish, low=0.0, high=0.9, allow_none=True)
    if o.p_resample + o.p_perturb + o.p_rotate + o.p_path <= 0:
        raise PlacementInputError(f"{name}: the mixed move needs a positive p_* weight")
    check_number(name, "n_calibration", o.n_calibration, low=1, integer=True)
    if not isinstance(o.hastings, bool):
        raise PlacementInputError(f"{name}: option hastings must be true or false")
    check_choice(name, "space", o.space, (None, "continuous", "candidates"))


@dataclass(frozen=True, kw_only=True)
class AnnealingOptions:
    """Options that ``sa`` and ``tdsa`` share: the schedule, the fixed-size moves and polish.

    Each is described under `SAOptions`; ``tdsa`` reads them the same way (its ``move`` and
    its own options are its own, `TDSAOptions`).
    """

    t0: float | None = None
    accept0: float = 0.8
    schedule: str = "geometric"
    t_final: float | None = None
    sigma_xy: float | None = None
    sigma_heading: float = 30.0
    p_resample: float = 0.2
    p_perturb: float = 0.4
    p_rotate: float = 0.3
    p_path: float = 0.7
    p_aim: float = 0.3
    p_cover: float = 0.4
    p_snap: float = 0.5
    polish: float | None = None
    space: str | None = None
    n_calibration: int = 30
    hastings: bool = True


@dataclass(frozen=True, kw_only=True)
class SAOptions(AnnealingOptions):
    """Options of ``sa``.

    The defaults are the tuned search; ``schedule="linear", move="resample"`` is exactly the
    paper's algorithm (one chain from a random layout, no polish phase: ``restarts`` and
    ``polish`` resolve to 1 and 0 for it unless given).

    Measured with a budget of 2,000 evaluations, 10 seeds, continuous space, on the
    built-ins tiny-corridor, paper-20, gallery and office (see the report of the change):
    the previous study setting (``mixed`` + Lundy-Mees, one chain, no polish) froze after
    about 200 steps (Lundy-Mees with ``t_final = 0.05`` quantum spends most of the run near
    ``t_final``) and stopped in the nearest basin; the optima of these scenarios are
    "needles" (a camera behind the adversary's start or target, looking along its path,
    with the heading on a breakpoint within a degree or two), which uniform or
    single-draw proposals reach rarely. Hence: path-cover proposals, snapping, three chains
    reheated from the best, and a greedy polish phase reserved at the end.

    The next step (measured the same way, ``benchmarks/bench_sa_hits.py``): those needles
    have a cell centre exactly on a sector edge, and which of a camera's maximal scopes is
    best depends on how the adversary reroutes. Hence heading-exact kernels (``p_exact``,
    ``polish_exact``) whose poses are pruned and ranked by a pool of the adversary's earlier
    paths (``placement.solvers.moves.PathPool``), four chains from random layouts (distinct basins)
    that each polish their own best (``chain_polish``), then the final polish of the best.

    Then (same benchmark, with the compare study's ``mixed`` + Lundy-Mees): the misses had
    all but one camera of the best layout, or its cameras spread over different chains.
    Hence ``exact_relocate`` in the greedy phases (``polish_relocate``), an exchange of
    cameras between the chains' bests (``recombine``), and six chains instead of four.

    Then the last misses (tiny-corridor) were two-camera basins: hence ``exact_relocate_pair``
    (``polish_pair``), two cameras relocated at once, ranked by the pooled-path bound of the
    pair.

    Attributes
    ----------
    t0
        Initial temperature; ``None`` calibrates it from a short random walk so that the
        mean worsening move is accepted with probability ``accept0`` (that walk's
        evaluations count against the budget; the later chains reheat to the same ``t0``).
    accept0
        Target initial acceptance of worsening moves for the calibration (and the start of
        the adaptive schedule's target).
    schedule
        ``geometric`` (default), ``linear`` (the paper), ``lundy_mees``, ``logarithmic``,
        ``adaptive`` or ``constant``. Geometric cools evenly in log T, so every restart
        spends time at the temperatures (about 0.3-3 one-cell quanta of ``J``) where basins
        are chosen; Lundy-Mees with the same end points leaves that range within the first
        fifth of the run (measured on paper-20).
    t_final
        Final temperature of geometric / Lundy-Mees (floor of adaptive); ``None``:
        ``0.05 x`` the one-cell change of ``J`` (docs/solvers.md, Measured facts), capped at ``t0``: the end of each
        chain is greedy.
    move
        ``mixed`` (default; weights ``p_*``), ``resample`` (one camera redrawn uniformly; the
        paper), ``resample_all`` (the paper's pseudocode), ``perturb`` (Gaussian pose step /
        nearby candidate), ``rotate`` (new heading / another heading at the same position),
        ``path_guided`` (a camera that sees a cell of the adversary's current path),
        ``aim`` (continuous: turn a camera to face a path cell; candidates: ``rotate``),
        ``path_cover`` (continuous: the best of 12 path-guided draws by how many uncovered
        path cells they see, some drawn behind a start or target looking along the path;
        candidates: ``path_guided``), ``snap`` (continuous: heading to the next breakpoint,
        or pose to the candidate lattice; candidates: ``rotate``), ``exact_aim``,
        ``exact_slide``, ``exact_cover`` (see ``p_exact``).
    sigma_xy
        Perturbation step (m); for candidates the neighbour radius. ``None``: ``2 h``
        (continuous) or ``1.5 stride h`` (candidates).
    sigma_heading
        Heading perturbation (degrees, continuous space).
    p_resample, p_perturb, p_rotate, p_path
        Weights of the kernel families in ``mixed`` (defaults 0.2, 0.4, 0.3, 0.7).
    p_snap, p_aim, p_cover
        Shares in [0, 1] of the perturb, rotate and path weights given to ``snap``, ``aim``
        and ``path_cover`` (defaults 0.5, 0.3, 0.4; 0 gives the plain kernels). On a
        candidate set all of them are exact kernels, so ``mixed`` with ``hastings`` still
        samples ``exp(J/T)`` at a constant ``T``.
    p_exact
        Weight in ``mixed`` of the heading-exact kernels (default 1.5, a third each):
        ``exact_aim`` (turn a camera to one of its maximal heading-exact scopes that could
        raise ``J``), ``exact_slide`` (a small step, then the same) and ``exact_cover`` (a
        ``path_cover`` draw, then the same). Continuous space; on a candidate set they are
        ``rotate``, ``perturb`` and ``path_guided``. 0 disables them.
    polish
        Share of the budget reserved for the final greedy phase (``polish_phase``: from the
        best layout seen, small pose steps, breakpoint turns, snapping, path-guided swaps,
        two-camera steps and the heading-exact kernels, accepting ties). ``None``: 0.2
        (0.3 before ``chain_polish`` existed), but 0 for the paper's algorithm and for the
        ``constant`` schedule (a sampler).
    polish_exact
        Share in [0, 1] of the greedy phases' kernel weight given to the heading-exact
        kernels (default 0.5): mostly ``exact_sweep``, which evaluates the best-ranked
        heading-exact poses of one camera at its position and at four small steps away
        (at most 4 evaluations). 0 gives the previous greedy phase. When positive, the
        greedy phases skip layouts they evaluated already (``J`` is deterministic), so on a
        small plan they may end before their share is spent.
    chain_polish
        Share of each chain's budget spent on a greedy phase from that chain's best layout
        at its end. ``None``: 0.4, but 0 for the paper's algorithm and for the ``constant``
        schedule.
    restarts
        Chains; the annealing budget is split evenly between them. ``None``: 6 (4 before
        ``recombine``), but 1 for the paper's algorithm and for the ``constant`` schedule.
    restart_from
        Where chains after the first start: ``random`` (default; a uniform layout, so the
        chains explore distinct basins) or ``best`` (the best layout seen with one camera
        redrawn, i.e. reheating from the incumbent; the default before ``chain_polish``).
    recombine
        Before the final polish, an exchange search over the chains' best layouts
        (``recombine_phase``: every camera of another chain's best tried in every slot of the
        best layout, first strict improvement taken, until a pass gains nothing), on at most
        half of the final reserve. Default ``True``; it needs ``polish > 0`` and two chains.
    polish_relocate
        Share in [0, 1] of the greedy phases' heading-exact kernel weight given to
        ``exact_relocate`` (default 0.5): one camera moved anywhere on the plan, to the
        best-ranked heading-exact poses over mount points ``h`` apart on the walls (or the
        half-cell lattice, free mount), ranked by the adversary's pooled paths (at most 4
        evaluations). Continuous space; needs ``polish_exact > 0``. 0 disables it.
    polish_pair
        Share in [0, 1] of the greedy phases' heading-exact kernel weight (after
        ``polish_relocate`` took its own) given to ``exact_relocate_pair`` (default 0.2): two
        cameras moved at once to the pair of heading-exact site poses with the highest
        pooled-path bound, one proposal at a time (at most 6), each evaluated and its paths
        pooled before the pairs are ranked again. Why: tiny-corridor's misses are layouts that
        no one-camera move improves (each camera blocks one side; the better pair blocks it
        differently). Continuous space, exposure model with a graph backend; needs
        ``polish_exact > 0``. 0 disables it.
    space
        ``None`` (the problem's), ``continuous`` or ``candidates``.
    n_calibration
        Random-walk steps used to calibrate ``t0`` (at most a fifth of the budget, per
        restart when ``restarts`` is given).
    hastings
        Apply the Hastings correction where it is exact (candidate space: every kernel but
        ``resample_all``). The continuous path-guided kernels are heuristics.
    """

    move: str = "mixed"
    p_exact: float = 1.5
    polish_exact: float = 0.5
    chain_polish: float | None = None
    restarts: int | None = None
    restart_from: str = "random"
    recombine: bool = True
    polish_relocate: float = 0.5
    polish_pair: float = 0.2

    def validate(self) -> None:
        validate_annealing_options("sa", self)
        check_number("sa", "p_exact", self.p_exact, low=0.0)
        check_number("sa", "polish_exact", self.polish_exact, low=0.0, high=1.0)
        check_number("sa", "polish_relocate", self.polish_relocate, low=0.0, high=1.0)
        check_number("sa", "polish_pair", self.polish_pair, low=0.0, high=1.0)
        check_number("sa", "chain_polish", self.chain_polish, low=0.0, high=0.9, allow_none=True)
        check_choice("sa", "move", self.move, MOVES)
        check_number("sa", "restarts", self.restarts, low=1, integer=True, allow_none=True)
        check_choice("sa", "restart_from", self.restart_from, ("random", "best"))
        if not isinstance(self.recombine, bool):
            raise PlacementInputError("sa: option recombine must be true or false")


def calibrate(
    recorder: Recorder,
    layout,
    evaluation,
    step,
    n: int,
) -> tuple[list[float], tuple, object]:
    """Random walk of ``n`` accepted proposals from ``layout``; return the worsening deltas.

    ``step(layout, evaluation) -> Proposal | None``. Returns ``(deltas, layout, evaluation)``
    with the walk's end state (another random state to start annealing from).
    """
    deltas = []
    cur_score = recorder.score_of(layout, evaluation.objective)
    for _ in range(n):
        prop = step(layout, evaluation)
        if prop is None:
            continue
        new = recorder.evaluate(prop.layout, move=f"calibrate:{prop.move}")
        new_score = recorder.score_of(prop.layout, new.objective)
        if new_score < cur_score:
            deltas.append(cur_score - new_score)
        layout, evaluation, cur_score = prop.layout, new, new_score
        recorder.decide(accepted=True, current=cur_score, temperature=math.inf, layout=layout)
    return deltas, layout, evaluation


PAPER_SCHEDULE, PAPER_MOVE = "linear", "resample"
T_FINAL_QUANTA = 0.05
DEFAULT_POLISH = 0.3
SA_POLISH = 0.2  # sa polishes each chain's best too (chain_polish), so less at the end


def polish_fraction(o, default: float = DEFAULT_POLISH) -> float:
    """Share of the budget kept for the final greedy phase (``polish`` option resolved).

    ``None`` (auto) gives ``DEFAULT_POLISH`` except for the paper's algorithm (``schedule =
    "linear"`` with ``move = "resample"``, kept exactly as published) and the ``constant``
    schedule (a sampler: a greedy tail would bias what it samples), which get 0.
    """
    if o.polish is not None:
        return float(o.polish)
    if o.schedule == "constant" or is_paper(o):
        return 0.0
    return default


DEFAULT_RESTARTS = 6
DEFAULT_CHAIN_POLISH = 0.4


def chain_polish_fraction(o) -> float:
    """Share of each chain's budget spent polishing that chain's best (``chain_polish``
    resolved): ``None`` gives ``DEFAULT_CHAIN_POLISH``, but 0 for the paper's algorithm and
    the ``constant`` schedule (as ``polish_fraction``)."""
    if o.chain_polish is not None:
        return float(o.chain_polish)
    if o.schedule == "constant" or is_paper(o):
        return 0.0
    return DEFAULT_CHAIN_POLISH


def is_paper(o) -> bool:
    """Whether the options name the paper's algorithm (linear schedule, uniform resampling)."""
    return o.schedule == PAPER_SCHEDULE and o.move == PAPER_MOVE


def restart_count(o) -> int:
    """``restarts`` resolved: ``None`` gives 1 for the paper's algorithm and the constant
    schedule (one chain, as published / as a sampler), else ``DEFAULT_RESTARTS``."""
    if o.restarts is not None:
        return int(o.restarts)
    return 1 if (is_paper(o) or o.schedule == "constant") else DEFAULT_RESTARTS


EXACT_SWEEP_LIMIT = 4
PAIR_ROUNDS = 6  # proposals (row-generation rounds) of one exact_relocate_pair call


def _exact_polish_kernels(ctx, relocate: float = 0.0, pair: float = 0.0):
    """The heading-exact kernels of the greedy phase (continuous space only).

    ``exact_sweep`` returns several proposals for one camera at one position (its own, or a
    step of 0.5 to 4 cells away), each a maximal heading-exact scope that could raise ``J``;
    the phase evaluates them all and keeps the best. ``exact_aim`` and ``exact_slide`` are
    single draws of the same kind. Why: the built-ins' best layouts have cell centres exactly
    on sector edges, and which maximal scope is best is decided by the adversary's rerouting,
    which only the objective knows.
    """
    from .moves import c_exact_aim, c_exact_slide, exact_sweep
    from .space import CandidateSpace

    if isinstance(ctx.space, CandidateSpace):
        return []
    h = ctx.space.grid.h
    scales = np.array([0.5, 1.0, 2.0, 4.0]) * h

    def sweep(lay, ev, rng):
        sigma = float(scales[int(rng.integers(scales.size))])
        return exact_sweep(lay, ev, ctx, rng, sigma_xy=sigma, limit=EXACT_SWEEP_LIMIT)

    kernels = [
        (0.6, sweep),
        (0.2, lambda lay, ev, rng: c_exact_aim(lay, ev, ctx, rng)),
        (0.2, lambda lay, ev, rng: c_exact_slide(lay, ev, ctx, rng)),
    ]
    if ctx.sites is None:
        return kernels
    from .moves import exact_relocate, exact_relocate_pair

    if relocate > 0:

        def move_far(lay, ev, rng):
            return exact_relocate(lay, ev, ctx, rng, limit=EXACT_SWEEP_LIMIT)

        kernels = [(w * (1.0 - relocate), f) for w, f in kernels] + [(relocate, move_far)]
    if pair > 0:

        def move_two(lay, ev, rng):
            return exact_relocate_pair(lay, ev, ctx, rng, limit=PAIR_ROUNDS)

        kernels = [(w * (1.0 - pair), f) for w, f in kernels] + [(pair, move_two)]
    return kernels


def _polish_kernels(ctx, exact_share: float = 0.0, relocate: float = 0.0, pair: float = 0.0):
    """``[(weight, propose(layout, evaluation, rng) -> Proposal | None)]`` of the greedy phase.

    Small steps around the incumbent: pose jitter at two scales (sub-cell and a couple of
    cells), heading-only turns (Gaussian, or "aim" at a path cell), and path-guided
    replacements (a camera that sees a cell of the adversary's current path). On a candidate
    set: neighbouring positions, other headings at the same position, path-guided swaps.
    """
    sp = ctx.space

    def fixed_size(f):  # the fixed-size kernels need a camera to move
        return lambda lay, ev, rng: f(lay, ev, rng) if lay else None

    kernels = [(w, fixed_size(f)) for w, f in _fixed_size_polish_kernels(ctx, sp)]
    exact = _exact_polish_kernels(ctx, relocate, pair) if exact_share > 0 else []
    if not exact:
        return kernels
    a = sum(w for w, _ in kernels)
    b = sum(w for w, _ in exact)
    return [(w * (1.0 - exact_share) / a, f) for w, f in kernels] + [
        (w * exact_share / b, fixed_size(f)) for w, f in exact
    ]


def _fixed_size_polish_kernels(ctx, sp):
    from .moves import CONTINUOUS_KERNELS, DISCRETE_KERNELS, MoveContext
    from .space import CandidateSpace

    if isinstance(sp, CandidateSpace):
        t = DISCRETE_KERNELS
        return [
            (0.4, lambda lay, ev, rng: t["path_guided"](lay, ev, ctx, rng)),
            (0.3, lambda lay, ev, rng: t["perturb"](lay, ev, ctx, rng)),
            (0.3, lambda lay, ev, rng: t["rotate"](lay, ev, ctx, rng)),
        ]
    t = CONTINUOUS_KERNELS
    h = sp.grid.h

    def scaled(sxy, shd):
        c = MoveContext(sp, ctx.evaluator, sxy, shd, ctx.weights, ctx.hastings)
        return lambda lay, ev, rng: t["perturb"](lay, ev, c, rng)

    tiny = MoveContext(sp, ctx.evaluator, 1e-6 * h, 10.0, ctx.weights, ctx.hastings)
    small = MoveContext(sp, ctx.evaluator, 0.5 * h, 10.0, ctx.weights, ctx.hastings)

    def joint(lay, ev, rng):
        """Two cameras stepped at once (each a small pose step, then maybe a breakpoint
        turn): optima where the cameras trade off which route each one blocks are reached
        only by such coupled moves from the nearby local optima."""
        if len(lay) < 2:
            return None
        from .moves import edge_step

        out = list(lay)
        for i in rng.choice(len(lay), size=2, replace=False):
            cam = sp.perturb(out[int(i)], rng, sigma_xy=small.sigma_xy, sigma_heading=10.0)
            if cam is None:
                return None
            if rng.random() < 0.5:
                cam = edge_step(sp, cam, rng) or cam
            out[int(i)] = cam
        from .moves import Proposal

        return Proposal(tuple(out), "joint")

    return [
        (0.15, joint),
        (0.10, lambda lay, ev, rng: t["path_guided"](lay, ev, ctx, rng)),
        (0.10, lambda lay, ev, rng: t["path_cover"](lay, ev, ctx, rng)),
        (0.10, lambda lay, ev, rng: t["aim"](lay, ev, ctx, rng)),
        (0.25, lambda lay, ev, rng: t["snap"](lay, ev, ctx, rng)),
        (0.10, lambda lay, ev, rng: t["perturb"](lay, ev, tiny, rng)),  # turn only
        (0.20, scaled(0.5 * h, 10.0)),
        (0.15, scaled(2.0 * h, 20.0)),
    ]


def recombine_phase(recorder, elites, rng, stop_at):
    """Exchange search over the cameras of the chains' best layouts, until ``stop_at``.

    From the best layout seen, every camera of every other elite layout is tried in every
    slot (one objective evaluation each, in random order); the first strict improvement is
    taken and the pass starts again; the phase ends when a whole pass improves nothing (or
    at ``stop_at`` counted evaluations). Why: on the built-ins the chains' local optima share
    cameras with the best known layout without holding all of them (gallery: the best's
    three cameras were all found, by different chains), and a chain cannot trade a camera
    of its own for one another chain placed; an exchange over that small pool (``n`` slots
    times the pooled cameras) costs a few dozen evaluations. Strict improvements only, so it
    ends. Returns the number of improvements.
    """
    layout = recorder.best_layout
    if layout is None or len(elites) < 2:
        return 0
    cur = recorder.best_score
    pool = []
    for lay in elites:
        for cam in lay:
            if cam not in pool:
                pool.append(cam)
    seen = {layout}
    gains = 0
    while recorder.n_evaluations < stop_at:
        trials = [(i, c) for i in range(len(layout)) for c in pool if c not in layout]
        order = rng.permutation(len(trials))
        improved = False
        for k in order:
            if recorder.n_evaluations >= stop_at:
                break
            i, cam = trials[int(k)]
            new_layout = layout[:i] + (cam,) + layout[i + 1 :]
            if new_layout in seen:
                continue
            seen.add(new_layout)
            new = recorder.evaluate(new_layout, move="recombine")
            score = recorder.score_of(new_layout, new.objective)
            ok = score > cur
            if ok:
                layout, cur = new_layout, score
                gains += 1
            recorder.decide(accepted=ok, current=cur, temperature=0.0, layout=layout)
            if ok:
                improved = True
                break
        if not improved:
            break
    return gains


def polish_phase(
    recorder,
    layout,
    evaluation,
    ctx,
    rng,
    stop_at,
    *,
    extra_kernels=(),
    observe=None,
    exact_share: float = 0.0,
    relocate: float = 0.0,
    pair: float = 0.0,
):
    """First-improvement local search until ``stop_at`` counted evaluations.

    Starts from ``layout`` (normally the best seen) and accepts a proposal whose score is at
    least the current one: ties are accepted because ``J`` is piecewise constant in the
    poses, so a plateau is crossed by a random walk rather than mistaken for a summit.
    ``extra_kernels`` adds ``(weight, kernel)`` pairs (``tdsa``'s births and deaths);
    ``observe(layout, evaluation)`` is called after each evaluation. ``exact_share`` is the
    share of the kernel weight given to the heading-exact kernels (``_exact_polish_kernels``;
    0: none), ``relocate`` the share of those given to ``exact_relocate`` (moves one camera
    anywhere on the plan; needs ``ctx.sites``), ``pair`` the share given to
    ``exact_relocate_pair`` (two cameras at once). A kernel may return a list of proposals,
    or an iterator of them (drawn one at a time, after the previous one was evaluated and
    pooled): they are evaluated in turn, each accepted when it is at least as good as the
    current state. Returns the final ``(layout, evaluation)``.
    """
    kernels = _polish_kernels(ctx, exact_share, relocate, pair) + list(extra_kernels)
    w = np.array([k[0] for k in kernels], dtype=float)
    w /= w.sum()
    cur_score = recorder.score_of(layout, evaluation.objective)
    tries = 0
    limit = 20 * max(1, stop_at - recorder.n_evaluations) + 20
    # layouts this phase evaluated: J is deterministic and the phase never moves to a worse
    # state, so evaluating one again cannot help (the heading-exact kernels often propose
    # the same maximal scopes again); skipping them saves budget, not only time
    seen = {layout}
    while recorder.n_evaluations < stop_at and tries < limit:
        tries += 1
        kernel = kernels[int(rng.choice(len(kernels), p=w))][1]
        got = kernel(layout, evaluation, rng)
        if got is None:
            continue
        # a list, or an iterator whose next proposal may depend on the pool as updated by
        # the evaluations before it (exact_relocate_pair)
        for prop in [got] if isinstance(got, Proposal) else got:
            if recorder.n_evaluations >= stop_at:
                break
            if exact_share > 0:
                if prop.layout in seen:
                    continue
                seen.add(prop.layout)
            new = recorder.evaluate(prop.layout, move=f"polish:{prop.move}")
            if ctx.pool is not None:
                ctx.pool.add(new)
            if observe is not None:
                observe(prop.layout, new)
            new_score = recorder.score_of(prop.layout, new.objective)
            ok = new_score >= cur_score
            if ok:
                layout, evaluation, cur_score = prop.layout, new, new_score
            recorder.decide(accepted=ok, current=cur_score, temperature=0.0, layout=layout)
    return layout, evaluation


@register
class SimulatedAnnealing(Solver):
    """Simulated annealing over a fixed camera count (the paper's SA and variants).

    A run is: the calibration walk (``t0=None``), ``restarts`` annealing chains sharing the
    budget left after the polish reserve (each from a random layout by default, each ending
    with a greedy phase from its own best), then on the reserve the exchange of cameras
    between the chains' bests (``recombine_phase``) and the greedy ``polish_phase`` from the
    best layout. Each
    annealing step proposes a fixed-size move, evaluates it, and accepts with probability
    ``min(1, exp((J_new - J_old)/T) * Hastings ratio)`` (maximisation; at ``T = 0`` only
    moves that are not worse). ``layout`` is the best layout seen, ``final_layout`` the
    chain's last state. Unmoved cameras keep their ``Camera`` objects, so the evaluator's
    pose-keyed scope cache recomputes only the moved camera's scope.
    """

    name = "sa"
    is_stochastic = True
    Options = SAOptions

    def _run(self, problem, budget, rng, recorder):
        o = self.options
        if budget is None:
            raise PlacementInputError("sa needs a finite budget (objective evaluations)")
        space = resolve_space(problem, o.space)
        n = problem.count
        if n > getattr(space, "n_positions", space.size):
            raise PlacementInputError(f"sa: cannot place {n} cameras in this space")
        ctx = make_context(problem, space, o)
        if n == 0 or budget == 0:
            layout = space.sample_layout(n, rng)
            if budget > 0:
                recorder.evaluate(layout, move="init")
            return Outcome(layout=layout if budget == 0 else None, message="nothing to anneal")
        reserve = int(round(polish_fraction(o, SA_POLISH) * budget))
        anneal = budget - reserve
        restarts = restart_count(o)
        shares = [anneal // restarts] * restarts
        shares[-1] += anneal - sum(shares)
        t0 = o.t0
        final = None
        quantum = objective_quantum(problem)
        temps = []
        elites = []  # each chain's best layout after its own polish
        for share in shares:
            if share <= 0:
                continue
            stop_at = recorder.n_evaluations + share
            # the chain anneals until anneal_at, then polishes its own best until stop_at
            anneal_at = stop_at - int(round(chain_polish_fraction(o) * share))
            if o.restart_from == "best" and recorder.best_layout is not None:
                # reheat from the incumbent with one camera redrawn (an iterated-local-search
                # kick): cameras that already block a route are kept
                best = recorder.best_layout
                i = int(rng.integers(n))
                layout = best[:i] + space.sample_layout(1, rng) + best[i + 1 :]
            else:
                layout = space.sample_layout(n, rng)
            try:
                cur = recorder.evaluate(layout, move="init")
                recorder.decide(accepted=True, current=cur.objective, layout=layout)
                if t0 is None:
                    # sized on the whole budget (per explicit restart, as before), so neither
                    # the polish reserve nor the default restarts shrink it
                    n_cal = min(
                        o.n_calibration,
                        max(0, (budget // (o.restarts or 1)) // 5),
                        anneal_at - recorder.n_evaluations - 1,
                    )
                    deltas, layout, cur = calibrate(
                        recorder,
                        layout,
                        cur,
                        lambda lay, ev: propose(o.move, lay, ev, ctx, rng),
                        n_cal,
                    )
                    t0 = calibrate_t0(deltas, o.accept0, fallback=quantum)
                t_final = o.t_final if o.t_final is not None else T_FINAL_QUANTA * quantum
                t_final = min(t_final, t0)
                steps = max(1, anneal_at - recorder.n_evaluations)
                sched = make_schedule(
                    o.schedule, t0=t0, t_final=t_final, n_steps=steps, accept0=o.accept0
                )
                temps.append((t0, t_final))
                layout, cur, best_lay, best_ev = self._chain(
                    recorder, layout, cur, sched, steps, anneal_at, ctx, o.move, rng
                )
                elites.append(best_lay)
                if recorder.n_evaluations < stop_at:
                    layout, cur = polish_phase(
                        recorder,
                        best_lay,
                        best_ev,
                        ctx,
                        rng,
                        stop_at,
                        exact_share=float(o.polish_exact),
                        relocate=float(o.polish_relocate),
                        pair=float(o.polish_pair),
                    )
                    elites[-1] = layout
            except BudgetExhausted:
                pass
            final = layout
        gains = 0
        if reserve > 0 and recorder.best_layout is not None:
            try:
                if o.recombine:
                    gains = recombine_phase(
                        recorder, elites, rng, recorder.n_evaluations + reserve // 2
                    )
                final, _ = polish_phase(
                    recorder,
                    recorder.best_layout,
                    recorder.best_evaluation,
                    ctx,
                    rng,
                    budget,
                    exact_share=float(o.polish_exact),
                    relocate=float(o.polish_relocate),
                    pair=float(o.polish_pair),
                )
            except BudgetExhausted:
                pass
        return Outcome(
            final_layout=final,
            extra={
                "t0": temps[0][0] if temps else math.nan,
                "t_final": temps[0][1] if temps else math.nan,
                "polish": reserve,
                "recombined": gains,
            },
        )

    @staticmethod
    def _chain(recorder, layout, cur, sched, steps, stop_at, ctx, move, rng):
        """Metropolis steps until ``stop_at`` evaluations.

        Returns ``(layout, evaluation, best_layout, best_evaluation)``: the final state and
        the best state the chain visited (its starting state included).
        """
        cur_score = cur.objective
        best = (layout, cur, cur_score)
        k = 0
        # `tries` bounds the proposals that yield nothing to evaluate, so the loop ends
        tries = 0
        while recorder.n_evaluations < stop_at and tries < 10 * steps + 10:
            tries += 1
            T = sched.temperature(min(k, steps - 1))
            prop = propose(move, layout, cur, ctx, rng)
            if prop is None:
                sched.observe(False)
                continue
            new = recorder.evaluate(prop.layout, move=prop.move)
            if ctx.pool is not None:
                ctx.pool.add(new)
            delta = new.objective - cur_score
            log_ratio = prop.total_log_ratio(new) if ctx.hastings else 0.0
            accepted = metropolis(delta, T, rng, log_ratio)
            if accepted:
                layout, cur, cur_score = prop.layout, new, new.objective
                if cur_score > best[2]:
                    best = (layout, cur, cur_score)
            recorder.decide(accepted=accepted, current=cur_score, temperature=T, layout=layout)
            sched.observe(accepted)
            k += 1
        return layout, cur, best[0], best[1]
