"""Simulated annealing: schedules and the acceptance rule against their formulas, and known optima."""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
import pytest
import scipy.stats

from placement.errors import PlacementInputError
from placement.solvers import Problem, registry
from placement.solvers.schedules import (
    SCHEDULES,
    Adaptive,
    acceptance_probability,
    calibrate_t0,
    make_schedule,
    metropolis,
)
from placement.solvers.space import wall_edges
from tests import cases


@pytest.fixture(scope="module")
def room():
    p = Problem.from_scenario(cases.scenario("room"), space="candidates")
    best, _ = cases.brute_force(p.evaluator, p.candidates, p.count)
    return p, best


# ------------------------------------------------------------------ formulas
def test_linear_schedule_is_the_papers():
    s = make_schedule("linear", t0=2.0, t_final=0.0, n_steps=10)
    got = [s.temperature(k) for k in range(12)]
    want = [max(0.0, 2.0 * (1 - (k + 1) / 10)) for k in range(12)]
    assert got == pytest.approx(want)
    assert got[9] == 0.0


def test_geometric_schedule():
    s = make_schedule("geometric", t0=2.0, t_final=0.02, n_steps=100)
    alpha = (0.02 / 2.0) ** (1 / 100)
    for k in (0, 1, 37, 99, 100):
        assert s.temperature(k) == pytest.approx(2.0 * alpha**k)
    assert s.temperature(100) == pytest.approx(0.02)


def test_lundy_mees_recursion_and_end_point():
    s = make_schedule("lundy_mees", t0=3.0, t_final=0.03, n_steps=50)
    beta = (3.0 - 0.03) / (50 * 3.0 * 0.03)
    T = 3.0
    for k in range(51):
        assert s.temperature(k) == pytest.approx(T)
        T = T / (1 + beta * T)
    assert s.temperature(50) == pytest.approx(0.03)


def test_logarithmic_schedule_is_hajeks():
    s = make_schedule("logarithmic", t0=1.5, t_final=0.0, n_steps=10)
    c = 1.5 * math.log(2)
    for k in (0, 1, 5, 1000):
        assert s.temperature(k) == pytest.approx(c / math.log(k + 2))
    assert s.temperature(0) == pytest.approx(1.5)


def test_constant_schedule():
    s = make_schedule("constant", t0=0.7, t_final=0.0, n_steps=5)
    assert {s.temperature(k) for k in range(20)} == {0.7}


def test_adaptive_schedule_steers_towards_the_target():
    s = Adaptive(t0=1.0, t_final=1e-6, n_steps=100, accept0=0.8, accept_final=0.0, gain=0.1)
    T = s.temperature(0)
    s.observe(True)  # accepted at target 0.8: cool by exp(0.1 (0.8 - 1))
    assert s.temperature(1) == pytest.approx(T * math.exp(0.1 * (0.8 - 1.0)))
    T1 = s.temperature(1)
    target = 0.8 + (0.0 - 0.8) * (1 / 100)
    s.observe(False)  # rejected: warm by exp(0.1 target)
    assert s.temperature(2) == pytest.approx(T1 * math.exp(0.1 * target))
    # the floor holds
    s2 = Adaptive(t0=1.0, t_final=0.5, n_steps=10, gain=5.0)
    for k in range(10):
        s2.temperature(k)
        s2.observe(True)
    assert s2.temperature(10) == 0.5


def test_every_schedule_name_is_buildable():
    for name in SCHEDULES:
        s = make_schedule(name, t0=1.0, t_final=0.01, n_steps=20)
        assert s.temperature(0) > 0
    with pytest.raises(PlacementInputError, match="valid: linear"):
        make_schedule("cubic", t0=1.0, t_final=0.1, n_steps=10)


def test_acceptance_rule_for_maximisation():
    assert acceptance_probability(0.3, 1.0) == 1.0
    assert acceptance_probability(-0.5, 2.0) == pytest.approx(math.exp(-0.25))
    assert acceptance_probability(-0.5, 2.0, log_ratio=0.1) == pytest.approx(math.exp(-0.15))
    assert acceptance_probability(0.0, 1.0, log_ratio=math.log(0.3)) == pytest.approx(0.3)
    # T = 0: only moves that are not worse
    assert acceptance_probability(0.0, 0.0) == 1.0
    assert acceptance_probability(-1e-9, 0.0) == 0.0
    assert acceptance_probability(-math.inf, 1.0) == 0.0


def test_metropolis_frequency_matches_the_formula():
    rng = np.random.default_rng(11)
    n = 20_000
    hits = sum(metropolis(-1.0, 1.0, rng) for _ in range(n))
    p = math.exp(-1.0)
    assert abs(hits / n - p) < 4 * math.sqrt(p * (1 - p) / n)


def test_t0_calibration_formula():
    assert calibrate_t0([0.2, 0.4], 0.8, 9.0) == pytest.approx(-0.3 / math.log(0.8))
    assert calibrate_t0([], 0.8, 9.0) == 9.0
    with pytest.raises(PlacementInputError):
        calibrate_t0([1.0], 1.0, 1.0)


# ------------------------------------------------------------------ the solver
def test_sa_history_follows_the_linear_schedule(room):
    p, _ = room
    budget = 40
    # the paper's algorithm, named explicitly (the defaults are no longer the paper's)
    sa = registry.create("sa", t0=0.9, schedule="linear", move="resample")
    r = sa.solve(p, budget=budget, rng=np.random.default_rng(0))
    h = r.history
    steps = h.iloc[1:]  # the first row is the initial random layout
    K = budget - 1
    want = [max(0.0, 0.9 * (1 - (k + 1) / K)) for k in range(K)]
    assert steps["temperature"].to_numpy() == pytest.approx(want)
    # acceptance: current follows accepted proposals; T = 0 accepts only non-worsening
    prev = h["current"].iloc[0]
    for _, row in steps.iterrows():
        if row["accepted"]:
            assert row["current"] == row["proposal"]
        else:
            assert row["current"] == prev
        if row["temperature"] == 0.0:
            assert row["accepted"] == (row["proposal"] >= prev)
        if row["proposal"] >= prev:
            assert row["accepted"]  # improvements are always accepted (symmetric move)
        prev = row["current"]
    assert r.final_layout is not None and len(r.final_layout) == p.count
    last_current = h["current"].iloc[-1]
    assert p.evaluator.evaluate(r.final_layout).objective == pytest.approx(last_current)


def test_sa_finds_the_brute_force_optimum_on_candidates(room):
    p, best = room
    sa = registry.create("sa", move="path_guided", schedule="lundy_mees")
    hits = sum(
        abs(sa.solve(p, budget=150, rng=np.random.default_rng(s)).objective - best) < 1e-9
        for s in range(20)
    )
    assert hits >= 17


def test_paper_sa_finds_the_optimum_most_of_the_time(room):
    p, best = room
    sa = registry.create("sa", schedule="linear", move="resample")  # the paper's SA
    hits = sum(
        abs(sa.solve(p, budget=300, rng=np.random.default_rng(s)).objective - best) < 1e-9
        for s in range(20)
    )
    assert hits >= 11


def test_mixed_kernel_with_hastings_samples_exp_j_over_t():
    """At a constant T the chain's visits follow exp(J/T)/Z; without Hastings they do not."""
    p = Problem.from_scenario(cases.scenario("room"), count=1, space="candidates")
    J = np.array([p.evaluator.evaluate((c,)).objective for c in p.candidates])
    T = 0.5
    expected = np.exp((J - J.max()) / T)
    expected /= expected.sum()
    stats = {}
    for hastings in (True, False):
        visits = Counter()

        def cb(row, visits=visits):
            if row["evaluation"] % 3 == 0:  # thinning against autocorrelation
                visits[p.candidate_space.index[row["layout"][0]]] += 1

        sa = registry.create("sa", schedule="constant", t0=T, move="mixed", hastings=hastings)
        sa.solve(p, budget=8000, rng=np.random.default_rng(0), callback=cb)
        obs = np.array([visits[i] for i in range(len(J))])
        stats[hastings] = scipy.stats.chisquare(obs, expected * obs.sum()).pvalue
    assert stats[True] > 0.01
    assert stats[False] < 1e-6  # the test has the power to see a missing Hastings term


@pytest.mark.parametrize(
    "move", ["resample", "resample_all", "perturb", "rotate", "path_guided", "mixed"]
)
@pytest.mark.parametrize("space", ["continuous", "candidates"])
def test_every_move_runs_and_keeps_layouts_valid(move, space):
    p = Problem.from_scenario(cases.scenario("room"), space=space)
    r = registry.create("sa", move=move).solve(p, budget=40, rng=np.random.default_rng(1))
    assert r.n_evaluations == 40 and len(r.layout) == 2
    moves = set(r.history["move"].iloc[1:])
    if move == "mixed":
        assert len(moves) >= 2
    elif move == "path_guided":
        assert "path_guided" in moves
    else:
        assert move in moves
    free = p.scenario.free
    for c in r.layout + r.final_layout:
        iy, ix = p.scenario.grid.cell_of(c.x, c.y)
        assert free[iy, ix]
        if space == "candidates":
            assert c in p.candidate_space.index


def test_walls_mount_keeps_continuous_cameras_on_wall_edges():
    p = Problem.from_scenario(cases.scenario("walls"), space="continuous")
    assert p.mount == "walls"
    edges = wall_edges(p.scenario)
    r = registry.create("sa", move="mixed").solve(p, budget=60, rng=np.random.default_rng(2))
    rows = []
    registry.create("random").solve(
        p, budget=30, rng=np.random.default_rng(3), callback=lambda row: rows.append(row)
    )
    cams = list(r.layout) + list(r.final_layout) + [c for row in rows for c in row["best_layout"]]
    for c in cams:
        ax, ay, bx, by = edges.T
        t = np.clip(((c.x - ax) * (bx - ax) + (c.y - ay) * (by - ay)) / p.scenario.grid.h**2, 0, 1)
        d = np.hypot(ax + t * (bx - ax) - c.x, ay + t * (by - ay) - c.y)
        assert d.min() < 1e-9


def test_restarts_split_the_budget(room):
    p, _ = room
    r = registry.create("sa", restarts=3, t0=0.5).solve(p, budget=31, rng=np.random.default_rng(4))
    assert r.n_evaluations == 31
    assert (r.history["move"] == "init").sum() == 3


def test_t0_is_calibrated_when_not_given(room):
    p, _ = room
    # one chain: with the default six, the first chain's share would cap the walk
    r = registry.create("sa", restarts=1).solve(p, budget=100, rng=np.random.default_rng(5))
    assert r.extra["t0"] > 0
    assert r.history["move"].str.startswith("calibrate").sum() == 20  # a fifth of 100


@pytest.mark.parametrize(
    "options, match",
    [
        ({"schedule": "cubic"}, "valid: linear, geometric"),
        ({"move": "teleport"}, "valid: resample, resample_all"),
        ({"t0": -1.0}, "t0"),
        ({"t0": "hot"}, "t0"),
        ({"restarts": 0}, "restarts"),
        ({"accept0": 1.0}, "accept0"),
        ({"space": "grid"}, "space"),
        ({"hastings": "yes"}, "hastings"),
        ({"p_resample": 0, "p_perturb": 0, "p_rotate": 0, "p_path": 0}, "positive"),
        ({"temperature": 1.0}, "valid options: t0, accept0, schedule"),
    ],
)
def test_bad_options_raise(options, match):
    with pytest.raises(PlacementInputError, match=match):
        registry.create("sa", **options)


def test_sa_needs_a_finite_budget(room):
    p, _ = room
    r_err = None
    with pytest.raises(PlacementInputError, match="finite budget"):
        r_err = registry.create("sa").solve(p, budget=None, rng=np.random.default_rng(0))
    assert r_err is None


# ------------------------------------------------------------------ the defaults
def test_default_sa_reaches_the_brute_force_optimum(room):
    """The default sa (geometric, mixed, 3 restarts, greedy polish) on a brute-forced case."""
    p, best = room
    sa = registry.create("sa")
    hits = sum(
        sa.solve(p, budget=200, rng=np.random.default_rng(s)).objective >= best - 1e-9
        for s in range(20)
    )
    assert hits >= 18
    # continuous poses include every candidate, so the candidate optimum is a lower bound
    pc = Problem.from_scenario(cases.scenario("room"), space="continuous")
    hits = sum(
        sa.solve(pc, budget=200, rng=np.random.default_rng(s)).objective >= best - 1e-9
        for s in range(20)
    )
    assert hits >= 18


def test_sa_with_one_final_polish_reserves_it_and_keeps_the_budget(room):
    # the previous defaults, spelled out: three chains from the best, polish at the end only
    p, _ = room
    sa = registry.create(
        "sa",
        restarts=3,
        restart_from="best",
        polish=0.3,
        chain_polish=0.0,
        p_exact=0.0,
        recombine=False,
    )
    r = sa.solve(p, budget=100, rng=np.random.default_rng(8))
    moves = r.history["move"]
    assert r.n_evaluations == 100 and r.extra["polish"] == 30
    assert moves.iloc[-30:].str.startswith("polish:").all()
    assert not moves.iloc[:-30].str.startswith("polish:").any()
    assert (moves == "init").sum() == 3  # three chains, the later ones from the best
    assert (r.history["temperature"].iloc[-30:] == 0.0).all()


def test_default_sa_polishes_each_chain_and_the_best_within_the_budget(room):
    p, _ = room
    r = registry.create("sa").solve(p, budget=200, rng=np.random.default_rng(8))
    h = r.history
    moves = h["move"]
    assert r.extra["polish"] == 40  # a fifth at the end
    # the greedy phases skip layouts they evaluated already, so on this small plan the last
    # one may run out of new proposals before its reserve is spent
    assert 160 < r.n_evaluations <= 200
    # the reserve: first the exchange over the chains' bests (``recombine``), then the polish
    tail = moves.iloc[160:]
    recombined = (tail == "recombine").to_numpy()
    assert (tail[~recombined].str.startswith("polish:")).all()
    assert not recombined[np.argmax(~recombined) :].any()  # all exchanges before the polish
    assert recombined.sum() <= 20  # at most half the reserve
    starts = np.flatnonzero((moves == "init").to_numpy())
    assert len(starts) == 6  # six chains, each from a random layout
    # each chain (160 / 6: five of 26 evaluations, the last 30) anneals for 16 (18), then
    # polishes its own best (up to 10 or 12 evaluations: it stops early when it has no new
    # layout left to try)
    shares = [26] * 5 + [30]
    for a, b, share in zip(starts, [*starts[1:], 160], shares, strict=True):
        k = share - round(0.4 * share)
        chain = moves.iloc[a:b].str.startswith("polish:").to_numpy()
        assert k < b - a <= share and not chain[:k].any() and chain[k:].all()
        assert (h["temperature"].iloc[a + k : b] == 0.0).all()


def test_explicit_paper_options_are_the_papers_algorithm(room):
    p, _ = room
    r = registry.create("sa", schedule="linear", move="resample").solve(
        p, budget=60, rng=np.random.default_rng(9)
    )
    moves = set(r.history["move"])
    assert moves <= {"init", "resample", "calibrate:resample"}
    assert r.extra["polish"] == 0 and (r.history["move"] == "init").sum() == 1


@pytest.mark.parametrize("move", ["aim", "path_cover", "snap"])
def test_new_continuous_moves_keep_layouts_valid(move):
    for name in ("room", "walls"):
        p = Problem.from_scenario(cases.scenario(name), space="continuous")
        r = registry.create("sa", move=move).solve(p, budget=60, rng=np.random.default_rng(3))
        assert r.n_evaluations == 60 and len(r.layout) == p.count
        edges = wall_edges(p.scenario)
        for c in r.layout + r.final_layout:
            assert 0.0 <= c.heading < 360.0
            if p.mount == "walls":  # on a wall edge
                ax, ay, bx, by = edges.T
                t = ((c.x - ax) * (bx - ax) + (c.y - ay) * (by - ay)) / p.scenario.grid.h**2
                t = np.clip(t, 0, 1)
                assert np.hypot(ax + t * (bx - ax) - c.x, ay + t * (by - ay) - c.y).min() < 1e-9
            else:
                iy, ix = p.scenario.grid.cell_of(c.x, c.y)
                assert p.scenario.free[iy, ix]


# ------------------------------------------------------------------ recombination
def _exchange_optimal(ev, layout, pool) -> bool:
    """Whether no single camera of ``pool`` put in any slot of ``layout`` raises ``J``."""
    j = ev.evaluate(layout).objective
    for i in range(len(layout)):
        for cam in pool:
            if cam in layout:
                continue
            trial = layout[:i] + (cam,) + layout[i + 1 :]
            if ev.evaluate(trial).objective > j:
                return False
    return True


def test_recombine_phase_ends_exchange_optimal_and_counts_its_evaluations(room):
    from placement.solvers.annealing import recombine_phase
    from placement.solvers.recorder import Recorder

    p, _ = room
    ev = p.evaluator
    rng = np.random.default_rng(0)
    for trial in range(5):
        elites = [tuple(p.candidate_space.sample_layout(p.count, rng)) for _ in range(3)]
        pool = [c for lay in elites for c in lay]
        rec = Recorder(p, 10_000)
        for lay in elites:
            rec.evaluate(lay, move="init")
        start = rec.best_score
        used = rec.n_evaluations
        recombine_phase(rec, elites, np.random.default_rng(trial), 10_000)
        h = rec.history()
        assert (h["move"] == "recombine").sum() == rec.n_evaluations - used
        # never worse than the best elite, and no single exchange from the pool improves it
        assert rec.best_score >= start
        assert _exchange_optimal(ev, rec.best_layout, pool)
        assert rec.best_score == pytest.approx(ev.evaluate(rec.best_layout).objective)


def test_recombine_phase_joins_the_optimum_from_two_elites(room):
    """Elites holding one camera of the brute-force optimum each: the exchange search finds
    it (every exchange-optimal layout over that pool at least as good as the first elite is
    the optimum, checked by enumeration, so the phase cannot stop elsewhere)."""
    import itertools

    from placement.solvers.annealing import recombine_phase
    from placement.solvers.recorder import Recorder

    p, best = room
    ev = p.evaluator
    _, arg = cases.brute_force(ev, p.candidates, p.count)
    assert len(arg) == 2
    others = [c for c in p.candidates if c not in arg]
    by_value = sorted(others, key=lambda c: ev.evaluate((c,)).objective)
    a = (arg[0], by_value[0])
    b = (by_value[1], arg[1])
    pool = [*a, *b]
    floor = max(ev.evaluate(a).objective, ev.evaluate(b).objective)
    for lay in itertools.permutations(pool, 2):
        if ev.evaluate(lay).objective >= floor - 1e-12 and _exchange_optimal(ev, lay, pool):
            assert ev.evaluate(lay).objective == pytest.approx(best)
    rec = Recorder(p, 100)
    for lay in (a, b):
        rec.evaluate(lay, move="init")
    assert rec.best_score < best - 1e-9
    gains = recombine_phase(rec, [a, b], np.random.default_rng(1), 100)
    assert gains >= 1 and rec.best_score == pytest.approx(best)
    # within the pool: 2 slots x 2 foreign cameras per pass, one pass more to see no gain
    assert rec.n_evaluations - 2 <= 2 * 4


def test_recombine_option_is_checked():
    with pytest.raises(PlacementInputError, match="recombine"):
        registry.create("sa", recombine="yes")
