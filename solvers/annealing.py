"""Simulated annealing (the paper's SA and its variants) over a fixed number of cameras."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from placement.errors import PlacementInputError

from .base import BudgetExhausted, Outcome, Problem, Recorder, Solver
from .moves import MOVES, MoveContext, propose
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
    """Typical size of a one-cell change of ``J`` (NOTES: differences come in ``eta h`` steps).

    Exposure: ``eta h / d`` with ``d`` the mean start-target distance (J is normalised by
    it, SPEC 6); headwind: ``(J1 - J0) h / d``.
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
    from .space import CandidateSpace

    h = problem.scenario.grid.h
    if opts.sigma_xy is not None:
        sigma = float(opts.sigma_xy)
    elif isinstance(space, CandidateSpace):
        # a ring of neighbouring candidate positions, diagonals included
        sigma = 1.5 * max(1, int(problem.scenario.placement.stride)) * h
    else:
        sigma = 2.0 * h
    weights = {
        "resample": opts.p_resample,
        "perturb": opts.p_perturb,
        "rotate": opts.p_rotate,
        "path_guided": opts.p_path,
    }
    return MoveContext(
        space=space,
        evaluator=problem.evaluator,
        sigma_xy=sigma,
        sigma_heading=float(opts.sigma_heading),
        weights={k: float(v) for k, v in weights.items() if v > 0},
        hastings=bool(opts.hastings),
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
    if o.p_resample + o.p_perturb + o.p_rotate + o.p_path <= 0:
        raise PlacementInputError(f"{name}: the mixed move needs a positive p_* weight")
    check_number(name, "n_calibration", o.n_calibration, low=1, integer=True)
    if not isinstance(o.hastings, bool):
        raise PlacementInputError(f"{name}: option hastings must be true or false")
    check_choice(name, "space", o.space, (None, "continuous", "candidates"))


@dataclass(frozen=True, kw_only=True)
class SAOptions:
    """Options of ``sa``.

    Attributes
    ----------
    t0
        Initial temperature; ``None`` calibrates it from a short random walk so that the
        mean worsening move is accepted with probability ``accept0`` (that walk's
        evaluations count against the budget).
    accept0
        Target initial acceptance of worsening moves for the calibration (and the start of
        the adaptive schedule's target).
    schedule
        ``linear`` (the paper), ``geometric``, ``lundy_mees``, ``logarithmic``, ``adaptive``
        or ``constant``.
    t_final
        Final temperature of geometric / Lundy-Mees (floor of adaptive); ``None``:
        ``0.05 x`` the one-cell change of ``J`` (NOTES), capped at ``t0``.
    move
        ``resample`` (one camera redrawn uniformly; default), ``resample_all`` (the paper's
        pseudocode), ``perturb`` (Gaussian pose step / nearby candidate), ``rotate`` (new
        heading / another heading at the same position), ``path_guided`` (a camera that sees
        a cell of the adversary's current path), ``mixed`` (weights ``p_*``).
    sigma_xy
        Perturbation step (m); for candidates the neighbour radius. ``None``: ``2 h``
        (continuous) or ``1.5 stride h`` (candidates).
    sigma_heading
        Heading perturbation (degrees, continuous space).
    p_resample, p_perturb, p_rotate, p_path
        Weights of the kernels in ``mixed``.
    restarts
        Independent chains; the budget is split evenly between them.
    space
        ``None`` (the problem's), ``continuous`` or ``candidates``.
    n_calibration
        Random-walk steps used to calibrate ``t0`` (at most a fifth of the budget).
    hastings
        Apply the Hastings correction where it is exact (candidate space: perturb, rotate,
        path_guided). The continuous path-guided kernel is always a heuristic.
    """

    t0: float | None = None
    accept0: float = 0.8
    schedule: str = "linear"
    t_final: float | None = None
    move: str = "resample"
    sigma_xy: float | None = None
    sigma_heading: float = 30.0
    p_resample: float = 0.2
    p_perturb: float = 0.2
    p_rotate: float = 0.2
    p_path: float = 0.4
    restarts: int = 1
    space: str | None = None
    n_calibration: int = 30
    hastings: bool = True

    def validate(self) -> None:
        validate_annealing_options("sa", self)
        check_choice("sa", "move", self.move, MOVES)
        check_number("sa", "restarts", self.restarts, low=1, integer=True)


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


@register
class SimulatedAnnealing(Solver):
    """Simulated annealing over a fixed camera count (the paper's SA and variants).

    Each step proposes a fixed-size move, evaluates it, and accepts with probability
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
        shares = [budget // o.restarts] * o.restarts
        shares[-1] += budget - sum(shares)
        t0 = o.t0
        final = None
        quantum = objective_quantum(problem)
        temps = []
        for share in shares:
            if share <= 0:
                continue
            stop_at = recorder.n_evaluations + share
            layout = space.sample_layout(n, rng)
            try:
                cur = recorder.evaluate(layout, move="init")
                recorder.decide(accepted=True, current=cur.objective, layout=layout)
                if t0 is None:
                    n_cal = min(o.n_calibration, max(0, share // 5))
                    deltas, layout, cur = calibrate(
                        recorder,
                        layout,
                        cur,
                        lambda lay, ev: propose(o.move, lay, ev, ctx, rng),
                        n_cal,
                    )
                    t0 = calibrate_t0(deltas, o.accept0, fallback=quantum)
                t_final = o.t_final if o.t_final is not None else 0.05 * quantum
                t_final = min(t_final, t0)
                steps = stop_at - recorder.n_evaluations
                sched = make_schedule(
                    o.schedule, t0=t0, t_final=t_final, n_steps=steps, accept0=o.accept0
                )
                temps.append((t0, t_final))
                layout, cur = self._chain(
                    recorder, layout, cur, sched, steps, stop_at, ctx, o.move, rng
                )
            except BudgetExhausted:
                pass
            final = layout
        return Outcome(
            final_layout=final,
            extra={
                "t0": temps[0][0] if temps else math.nan,
                "t_final": temps[0][1] if temps else math.nan,
            },
        )

    @staticmethod
    def _chain(recorder, layout, cur, sched, steps, stop_at, ctx, move, rng):
        """Metropolis steps until ``stop_at`` evaluations; return the final state."""
        cur_score = cur.objective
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
            delta = new.objective - cur_score
            log_ratio = prop.total_log_ratio(new) if ctx.hastings else 0.0
            accepted = metropolis(delta, T, rng, log_ratio)
            if accepted:
                layout, cur, cur_score = prop.layout, new, new.objective
            recorder.decide(accepted=accepted, current=cur_score, temperature=T, layout=layout)
            sched.observe(accepted)
            k += 1
        return layout, cur
