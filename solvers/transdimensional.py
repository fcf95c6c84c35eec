"""Transdimensional (reversible-jump) annealing: choose how many cameras as well as where."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from placement.errors import PlacementInputError

from .annealing import (
    T_FINAL_QUANTA,
    AnnealingOptions,
    calibrate,
    check_choice,
    check_number,
    make_context,
    objective_quantum,
    polish_fraction,
    polish_phase,
    resolve_space,
    validate_annealing_options,
)
from .base import BudgetExhausted, Outcome, Solver
from .moves import FIXED_SIZE_MOVES, MOVES, Proposal, propose
from .registry import register
from .schedules import calibrate_t0, make_schedule, metropolis
from .space import CandidateSpace

__all__ = ["TransdimensionalSA", "jump_probabilities"]


def jump_probabilities(
    k: int,
    *,
    k_min: int,
    k_max: int,
    p_birth: float,
    p_death: float,
    p_move: float,
    k_full: int | None = None,
) -> tuple[float, float, float]:
    """``(b_k, d_k, m_k)``: birth, death and fixed-size move probabilities at size ``k``.

    Impossible kinds get probability 0 (no birth at ``k_max``, no death at ``k_min``, no
    move with no camera, or with every one of ``k_full`` candidates placed) and the rest is
    renormalised, so the reversible-jump ratio uses the probabilities actually in force at
    each size, and every step proposes something (a step that could not would be a hidden
    rejection, uncounted in the history).
    """
    full = k_full is not None and k >= k_full
    w = (
        p_birth if k < k_max else 0.0,
        p_death if k > k_min else 0.0,
        p_move if 0 < k and not full else 0.0,
    )
    s = sum(w)
    if s <= 0.0:  # k_min == k_max == 0: only the empty layout; propose "moves" that stay
        return (0.0, 0.0, 0.0)
    return (w[0] / s, w[1] / s, w[2] / s)


@dataclass(frozen=True, kw_only=True)
class TDSAOptions(AnnealingOptions):
    """Options of ``tdsa``.

    Attributes
    ----------
    price
        Price of one camera in units of ``J``; ``None``: each camera's
        ``scenario.price_of(camera)`` (type price, else ``[camera_defaults] price``).
    min_cameras, max_cameras
        Range of placed-camera counts; ``max_cameras=None`` takes the problem's count.
    p_birth, p_death, p_move
        Proposal probabilities (renormalised where a kind is impossible).
    move
        The fixed-size kernel used by "move" steps (as ``sa``'s ``move``); ``None``:
        ``mixed``, but ``resample`` for the ``constant`` schedule (``tdsa_move``).
    schedule
        As for ``sa`` (default ``geometric``; measured on gallery, price 0.01, at most 3
        cameras, 2,000 evaluations: median regret 6 % against 10 % with ``linear``).
    polish
        Share of the budget for ``sa``'s greedy finish on the priced score, with births
        and deaths added to its kernels; ``None``: 0.3, but 0 for ``linear`` +
        ``resample`` (the paper's kernel) and for the ``constant`` schedule.
    t0, accept0, t_final, sigma_xy, sigma_heading, p_resample, p_perturb, p_rotate,
    p_path, p_aim, p_cover, p_snap, space, n_calibration, hastings
        As for ``sa``. The calibration walk only measures the worsening steps: the chain
        starts from the initial layout of the problem's count.
    """

    price: float | None = None
    min_cameras: int = 0
    max_cameras: int | None = None
    p_birth: float = 1.0 / 3.0
    p_death: float = 1.0 / 3.0
    p_move: float = 1.0 / 3.0
    move: str | None = None

    def validate(self) -> None:
        validate_annealing_options("tdsa", self)
        check_number("tdsa", "price", self.price, low=0.0, allow_none=True)
        check_number("tdsa", "min_cameras", self.min_cameras, low=0, integer=True)
        check_number("tdsa", "max_cameras", self.max_cameras, low=0, integer=True, allow_none=True)
        if self.max_cameras is not None and self.max_cameras < self.min_cameras:
            raise PlacementInputError(
                f"tdsa: max_cameras ({self.max_cameras}) < min_cameras ({self.min_cameras})"
            )
        for p in ("p_birth", "p_death", "p_move"):
            check_number("tdsa", p, getattr(self, p), low=0.0)
        if self.p_birth <= 0 or self.p_death <= 0:
            raise PlacementInputError("tdsa: p_birth and p_death must be > 0 (reversibility)")
        if self.move is not None:
            check_choice("tdsa", "move", self.move, MOVES)


def tdsa_move(o) -> str:
    """``move`` resolved: ``None`` gives ``mixed`` when annealing and ``resample`` for the
    ``constant`` schedule. A sampler needs exact stationarity, and on a small candidate set
    the mixed kernel is not exact (its local kernels often find no free neighbour and fall
    back to resampling, a state-dependent choice); uniform resampling always is."""
    if o.move is not None:
        return o.move
    return "resample" if o.schedule == "constant" else "mixed"


@register
class TransdimensionalSA(Solver):
    """Reversible-jump annealing of ``J - price * count`` over counts ``min..max_cameras``.

    Births add a camera drawn from the mount rule or the candidate set (type included when
    the scenario has camera types), deaths remove one uniformly, moves are ``sa``'s
    fixed-size kernels. With ``K`` options (candidates, or the continuous space's nominal
    ``mount cells x headings x types``), a birth from ``k`` cameras is accepted with
    ``min{1, exp(df/T) (d_{k+1}/(k+1)) / (b_k/(K-k))}`` and a death with
    ``min{1, exp(df/T) (b_{k-1}/(K-k+1)) / (d_k/k)}``: at a fixed ``T`` the chain samples
    layouts with probability proportional to ``exp(f/T)``.
    ``extra["pareto"]`` maps each count to the best ``J`` seen with that many cameras.
    """

    name = "tdsa"
    is_stochastic = True
    varies_count = True
    Options = TDSAOptions

    def _penalty(self, problem):
        price = self.options.price
        if price is not None:
            return lambda layout: price * len(layout)
        scenario = problem.scenario
        return lambda layout: float(sum(scenario.price_of(c) for c in layout))

    def _run(self, problem, budget, rng, recorder):
        o = self.options
        if budget is None:
            raise PlacementInputError("tdsa needs a finite budget (objective evaluations)")
        space = resolve_space(problem, o.space)
        K = space.size
        k_min = o.min_cameras
        k_max = problem.count if o.max_cameras is None else o.max_cameras
        if k_max < k_min:
            raise PlacementInputError(f"tdsa: max_cameras ({k_max}) < min_cameras ({k_min})")
        if k_max > getattr(space, "n_positions", K):
            raise PlacementInputError(
                f"tdsa: max_cameras={k_max} exceeds the {getattr(space, 'n_positions', K)} "
                "mount positions/candidates"
            )
        ctx = make_context(problem, space, o)
        move = tdsa_move(o)
        discrete = isinstance(space, CandidateSpace)
        pareto: dict[int, float] = {}
        probs = {
            k: jump_probabilities(
                k,
                k_min=k_min,
                k_max=k_max,
                p_birth=o.p_birth,
                p_death=o.p_death,
                p_move=o.p_move,
                k_full=K if discrete else None,
            )
            for k in range(k_min, k_max + 1)
        }

        def note(layout, evaluation):
            c = len(layout)
            pareto[c] = max(pareto.get(c, -math.inf), float(evaluation.objective))

        def step(layout, evaluation):
            """One reversible-jump proposal, with its log proposal ratio."""
            k = len(layout)
            b, d, m = probs[k]
            u = rng.random()
            if u < b:
                if discrete:
                    j = space.sample_absent(set(space.indices(layout)), rng)
                    cam = space.candidates[j]
                else:
                    cam = space.sample(rng)
                b_rev = probs[k + 1][1]
                log_ratio = math.log(b_rev / (k + 1)) - math.log(b / (K - k))
                return Proposal(layout + (cam,), "birth", log_ratio)
            if u < b + d:
                i = int(rng.integers(k))
                b_rev = probs[k - 1][0]
                log_ratio = math.log(b_rev / (K - k + 1)) - math.log(d / k)
                return Proposal(layout[:i] + layout[i + 1 :], "death", log_ratio)
            if m > 0.0:
                return propose(move, layout, evaluation, ctx, rng)
            return None

        reserve = int(round(polish_fraction(o) * budget))
        anneal = budget - reserve
        k0 = min(max(problem.count, k_min), k_max)
        layout = space.sample_layout(k0, rng)
        final = layout
        try:
            cur = recorder.evaluate(layout, move="init")
            note(layout, cur)
            cur_score = recorder.score_of(layout, cur.objective)
            recorder.decide(accepted=True, current=cur_score, layout=layout)
            quantum = objective_quantum(problem)
            t0 = o.t0
            if t0 is None:
                n_cal = min(o.n_calibration, max(0, budget // 5), max(0, anneal - 1))

                def walk(lay, ev):
                    p = step(lay, ev)
                    return p

                # the walk only measures the worsening steps; the chain starts from the
                # initial layout of the problem's count, not from wherever the walk (which
                # accepts everything, deaths too) ended
                deltas, _, _ = calibrate(recorder, layout, cur, walk, n_cal)
                t0 = calibrate_t0(deltas, o.accept0, fallback=quantum)
            t_final = min(o.t_final if o.t_final is not None else T_FINAL_QUANTA * quantum, t0)
            steps = max(1, anneal - recorder.n_evaluations)
            sched = make_schedule(
                o.schedule, t0=t0, t_final=t_final, n_steps=steps, accept0=o.accept0
            )
            cur_score = recorder.score_of(layout, cur.objective)
            final = layout
            k = 0
            tries = 0
            while recorder.n_evaluations < anneal and tries < 10 * steps + 10:
                tries += 1
                T = sched.temperature(min(k, steps - 1))
                prop = step(layout, cur)
                if prop is None:
                    sched.observe(False)
                    continue
                new = recorder.evaluate(prop.layout, move=prop.move)
                note(prop.layout, new)
                new_score = recorder.score_of(prop.layout, new.objective)
                log_ratio = prop.total_log_ratio(new)
                if not o.hastings and prop.move in FIXED_SIZE_MOVES:
                    log_ratio = 0.0
                accepted = metropolis(new_score - cur_score, T, rng, log_ratio)
                if accepted:
                    layout, cur, cur_score = prop.layout, new, new_score
                final = layout
                recorder.decide(accepted=accepted, current=cur_score, temperature=T, layout=layout)
                sched.observe(accepted)
                k += 1
        except BudgetExhausted:
            pass
        if reserve > 0 and recorder.best_layout is not None:
            final = self._polish(problem, space, recorder, ctx, rng, budget, k_min, k_max, note)
        return Outcome(
            final_layout=final,
            extra={
                "pareto": dict(sorted(pareto.items())),
                "polish": reserve,
                "min_cameras": k_min,
                "max_cameras": k_max,
            },
        )

    @staticmethod
    def _polish(problem, space, recorder, ctx, rng, budget, k_min, k_max, note):
        """``sa``'s greedy finish on the priced score, with births and deaths as well.

        Births add a camera that sees the adversary's current path (a path-guided draw, or
        a uniform one), deaths drop one; like the fixed-size steps they are kept when the
        score ``J - price * count`` does not fall. Returns the last state.
        """
        from .moves import DISCRETE_KERNELS

        discrete = isinstance(space, CandidateSpace)

        def birth(lay, ev, rng):
            if len(lay) >= k_max:
                return None
            if discrete:
                j = space.sample_absent(set(space.indices(lay)), rng)
                if j is None:
                    return None
                cam = space.candidates[j]
                if lay and rng.random() < 0.5:
                    prop = DISCRETE_KERNELS["path_guided"](lay, ev, ctx, rng)
                    if prop is not None:  # the path-guided camera, added instead of swapped
                        cam = next(c for c in prop.layout if c not in lay)
            else:
                cam = None
                if rng.random() < 0.7:
                    flat = [np.asarray(c).reshape(-1, 2) for c in ev.path_cells()]
                    flat = np.concatenate(flat) if flat else np.zeros((0, 2), int)
                    if len(flat):
                        iy, ix = flat[int(rng.integers(len(flat)))]
                        cam = space.seeing((int(iy), int(ix)), ctx.evaluator, rng)
                if cam is None:
                    cam = space.sample(rng)
            return Proposal(lay + (cam,), "birth")

        def death(lay, ev, rng):
            if len(lay) <= k_min:
                return None
            i = int(rng.integers(len(lay)))
            return Proposal(lay[:i] + lay[i + 1 :], "death")

        layout, evaluation = recorder.best_layout, recorder.best_evaluation
        try:
            layout, evaluation = polish_phase(
                recorder,
                layout,
                evaluation,
                ctx,
                rng,
                budget,
                extra_kernels=[(0.1, birth), (0.1, death)],
                observe=note,
            )
        except BudgetExhausted:
            pass
        return layout
