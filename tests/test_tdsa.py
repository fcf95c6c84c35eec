"""Transdimensional SA: reversible-jump stationarity, the priced optimum, the extreme prices."""

from __future__ import annotations

import itertools
import math
from collections import Counter
from types import SimpleNamespace

import numpy as np
import pytest
import scipy.stats

from placement.errors import PlacementInputError
from placement.solvers import Problem, registry
from placement.solvers.transdimensional import jump_probabilities
from tests import cases


class TableEvaluator:
    """A synthetic objective over subsets of a candidate set (fast, for the sampling test)."""

    def __init__(self, scenario, candidates, table):
        self.scenario = scenario
        self.candidates = tuple(candidates)
        self.table = table
        self.n_evaluations = 0
        self.J0 = table[frozenset()]
        self.J1 = max(table.values())
        self._index = {c: i for i, c in enumerate(self.candidates)}

    def evaluate(self, layout):
        self.n_evaluations += 1
        key = frozenset(self._index[c] for c in layout)
        j = self.table[key]
        return SimpleNamespace(
            objective=j, gain=(j - self.J0) / (self.J1 - self.J0), path_cells=lambda: []
        )


def test_jump_probabilities_renormalise_at_the_ends():
    kw = dict(k_min=0, k_max=3, p_birth=1.0, p_death=1.0, p_move=2.0)
    assert jump_probabilities(0, **kw) == (1.0, 0.0, 0.0)
    assert jump_probabilities(1, **kw) == pytest.approx((0.25, 0.25, 0.5))
    assert jump_probabilities(3, **kw) == pytest.approx((0.0, 1 / 3, 2 / 3))


@pytest.mark.parametrize("price", [0.0, 0.4])
def test_fixed_temperature_chain_samples_exp_f_over_t(price):
    sc = cases.scenario("two-routes")
    cands = sc.placement.candidates  # 4 candidates: 16 subsets
    rng = np.random.default_rng(123)
    subsets = [frozenset(s) for k in range(5) for s in itertools.combinations(range(4), k)]
    table = {s: float(rng.uniform(0.0, 2.0)) for s in subsets}
    ev = TableEvaluator(sc, cands, table)
    p = Problem(ev, count=4, space="candidates", candidates=cands)
    T = 0.8
    visits = Counter()

    def cb(row):
        if row["evaluation"] % 2 == 0:
            visits[frozenset(ev._index[c] for c in row["layout"])] += 1

    solver = registry.create(
        "tdsa", schedule="constant", t0=T, price=price, min_cameras=0, max_cameras=4
    )
    r = solver.solve(p, budget=30_000, rng=np.random.default_rng(7), callback=cb)
    f = np.array([table[s] - price * len(s) for s in subsets])
    w = np.exp((f - f.max()) / T)
    obs = np.array([visits[s] for s in subsets])
    expected = w / w.sum() * obs.sum()
    assert scipy.stats.chisquare(obs, expected).pvalue > 0.01
    # power: the same visits are far from the distribution without the proposal ratio
    # (birth/death entropy ignored), i.e. from the uniform-over-counts answer
    by_size = np.array([math.comb(4, len(s)) for s in subsets], dtype=float)
    wrong = w / by_size
    wrong = wrong / wrong.sum() * obs.sum()
    assert scipy.stats.chisquare(obs, wrong).pvalue < 1e-6
    assert set(r.history["count"]) <= {0, 1, 2, 3, 4}


@pytest.fixture(scope="module")
def priced_room():
    p = Problem.from_scenario(cases.scenario("room"), count=3, space="candidates")
    price = 1.1
    best, arg, front = cases.brute_force_priced(p.evaluator, p.candidates, price, 0, 3)
    return p, price, best, arg, front


def test_tdsa_finds_the_priced_optimum(priced_room):
    p, price, best, arg, front = priced_room
    assert len(arg) == 2  # the instance is built so that the optimum is interior
    solver = registry.create("tdsa", price=price, move="path_guided", schedule="lundy_mees")
    hits = 0
    for s in range(20):
        r = solver.solve(p, budget=300, rng=np.random.default_rng(s))
        assert r.score == pytest.approx(r.objective - price * len(r.layout))
        for k, j in r.extra["pareto"].items():
            assert j <= front[k] + 1e-12
        hits += abs(r.score - best) < 1e-9
    assert hits >= 15


def test_zero_price_ends_at_max_cameras(priced_room):
    p = priced_room[0]
    r = registry.create("tdsa", price=0.0, max_cameras=3).solve(
        p, budget=300, rng=np.random.default_rng(0)
    )
    assert len(r.layout) == 3
    assert r.score == r.objective
    assert max(r.extra["pareto"]) == 3


def test_huge_price_ends_with_no_camera(priced_room):
    p = priced_room[0]
    r = registry.create("tdsa", price=1e6, max_cameras=3).solve(
        p, budget=200, rng=np.random.default_rng(0)
    )
    assert r.layout == ()
    assert r.objective == pytest.approx(p.evaluator.J0)
    assert r.score == r.objective
    assert "count" in r.history.columns and r.history["count"].max() >= 1
    assert r.extra["pareto"][0] == pytest.approx(p.evaluator.J0)


def test_default_price_comes_from_the_scenario(priced_room):
    p = priced_room[0]  # camera_defaults price = 0.05
    r = registry.create("tdsa").solve(p, budget=80, rng=np.random.default_rng(1))
    assert r.score == pytest.approx(r.objective - 0.05 * len(r.layout))


def test_continuous_tdsa_runs_within_its_counts():
    p = Problem.from_scenario(cases.scenario("room"), count=2, space="continuous")
    r = registry.create("tdsa", min_cameras=1, max_cameras=3, move="mixed").solve(
        p, budget=120, rng=np.random.default_rng(2)
    )
    assert 1 <= len(r.layout) <= 3
    assert set(r.history["count"]) <= {1, 2, 3}
    assert {"birth", "death"} <= set(r.history["move"])


@pytest.mark.parametrize(
    "options, match",
    [
        ({"min_cameras": 3, "max_cameras": 1}, "max_cameras"),
        ({"price": -1.0}, "price"),
        ({"p_birth": 0.0}, "p_birth"),
        ({"min_cameras": -1}, "min_cameras"),
        ({"move": "birth"}, "valid: resample"),
    ],
)
def test_bad_tdsa_options_raise(options, match):
    with pytest.raises(PlacementInputError, match=match):
        registry.create("tdsa", **options)


def test_tdsa_max_beyond_candidates_raises():
    p = Problem.from_scenario(cases.scenario("two-routes"), count=1, space="candidates")
    with pytest.raises(PlacementInputError, match="max_cameras=5"):
        registry.create("tdsa", max_cameras=5).solve(p, budget=10, rng=np.random.default_rng(0))


def test_default_tdsa_polishes_the_priced_score(priced_room):
    p, price, best, arg, front = priced_room
    hits = 0
    for s in range(10):
        r = registry.create("tdsa", price=price).solve(p, budget=300, rng=np.random.default_rng(s))
        assert r.n_evaluations == 300 and r.extra["polish"] == 90
        assert r.history["move"].iloc[-90:].str.startswith("polish:").all()
        assert r.score == pytest.approx(r.objective - price * len(r.layout))
        for k, j in r.extra["pareto"].items():
            assert j <= front[k] + 1e-12
        hits += abs(r.score - best) < 1e-9
    assert hits >= 6
