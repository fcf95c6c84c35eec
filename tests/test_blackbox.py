"""Black-box peers (nevergrad, optuna): the unit-cube encoding and the solvers' contract."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from placement.errors import PlacementInputError
from placement.scenario import load
from placement.solvers import Problem, registry
from placement.solvers.blackbox import UnitCubeEncoding
from placement.solvers.space import ContinuousSpace
from tests import cases

NAMES = ["ng-cma", "ng-ngopt", "optuna-cmaes", "optuna-tpe"]


def _on_a_wall(space, cam) -> bool:
    e = space.edges
    ax, ay, bx, by = e[:, 0], e[:, 1], e[:, 2], e[:, 3]
    dx, dy = bx - ax, by - ay
    t = np.clip(((cam.x - ax) * dx + (cam.y - ay) * dy) / (dx * dx + dy * dy), 0.0, 1.0)
    return bool(np.min(np.hypot(ax + t * dx - cam.x, ay + t * dy - cam.y)) < 1e-9)


@pytest.mark.parametrize("name", ["walls", "room"])
def test_encoding_round_trips_continuous_layouts(name):
    sc = cases.scenario(name)
    space = ContinuousSpace(sc, mount=sc.placement.mount)
    enc = UnitCubeEncoding(space, 3)
    rng = np.random.default_rng(0)
    for _ in range(50):
        lay = space.sample_layout(3, rng)
        u = enc.encode(lay)
        assert u.shape == (enc.dim,) and np.all((u >= 0) & (u <= 1))
        back = enc.decode(u)
        for a, b in zip(lay, back, strict=True):
            assert (b.x, b.y) == pytest.approx((a.x, a.y), abs=1e-9)
            d = (b.heading - a.heading + 180.0) % 360.0 - 180.0
            assert abs(d) < 1e-9
            assert (b.aperture, b.range, b.type) == (a.aperture, a.range, a.type)


def test_encoding_round_trips_camera_types():
    sc = load("gallery")  # two camera types: a fourth coordinate per camera
    space = ContinuousSpace(sc, mount=sc.placement.mount)
    enc = UnitCubeEncoding(space, 2)
    assert enc.per_camera == 4 and len(space.types) == 2
    rng = np.random.default_rng(1)
    seen = set()
    for _ in range(30):
        lay = space.sample_layout(2, rng)
        back = enc.decode(enc.encode(lay))
        assert [c.type for c in back] == [c.type for c in lay]
        assert [(c.aperture, c.range) for c in back] == [(c.aperture, c.range) for c in lay]
        seen.update(c.type for c in lay)
    assert len(seen) == 2


@pytest.mark.parametrize("name", ["walls", "room", "two-routes"])
def test_every_point_of_the_cube_decodes_into_the_mount_space(name):
    sc = cases.scenario(name)
    space = ContinuousSpace(sc, mount=sc.placement.mount)
    enc = UnitCubeEncoding(space, 2)
    rng = np.random.default_rng(2)
    pts = np.vstack([rng.random((300, enc.dim)), np.zeros(enc.dim), np.ones(enc.dim)])
    for u in pts:
        for cam in enc.decode(u):
            if space.mount == "walls":
                assert _on_a_wall(space, cam)
            else:
                assert space.valid_point(cam.x, cam.y)
            assert 0.0 <= cam.heading < 360.0


def test_candidate_encoding_is_exact_and_lands_on_candidates():
    problem = Problem.from_scenario(cases.scenario("room"), space="candidates")
    sp = problem.space
    enc = UnitCubeEncoding(sp, 2)
    rng = np.random.default_rng(3)
    for _ in range(30):
        lay = sp.sample_layout(2, rng)
        assert enc.decode(enc.encode(lay)) == lay
        assert all(c in sp.index for c in enc.decode(rng.random(enc.dim)))


def _run(problem, name, seed, budget=25):
    return registry.create(name).solve(problem, budget=budget, rng=np.random.default_rng(seed))


@pytest.fixture(scope="module")
def problem():
    return Problem.from_scenario(cases.scenario("walls"), space="continuous")


@pytest.mark.parametrize("name", NAMES)
def test_deterministic_per_seed_and_seeds_differ(problem, name):
    a, b, c = _run(problem, name, 5), _run(problem, name, 5), _run(problem, name, 6)
    assert a.layout == b.layout and a.objective == b.objective
    assert a.history.equals(b.history)
    assert not (a.history.equals(c.history) and a.layout == c.layout)


@pytest.mark.parametrize("name", NAMES)
def test_reports_a_fresh_evaluation_within_the_budget(problem, name):
    before = problem.evaluator.n_evaluations
    r = _run(problem, name, 7, budget=30)
    assert r.n_evaluations == 30 == len(r.history)
    assert problem.evaluator.n_evaluations - before == 30
    fresh = problem.evaluator.evaluate(r.layout)
    assert r.objective == fresh.objective and r.gain == fresh.gain
    # the returned layout is the best one evaluated, and cameras never lower J
    assert r.objective == pytest.approx(r.history["proposal"].max(), abs=1e-12)
    assert r.objective >= problem.evaluator.J0 - 1e-12
    assert len(r.layout) == problem.count
    assert all(_on_a_wall(problem.space, c) for c in r.layout)


def test_a_missing_library_is_a_clear_input_error(problem, monkeypatch):
    monkeypatch.setitem(sys.modules, "nevergrad", None)  # import nevergrad now fails
    with pytest.raises(PlacementInputError, match=r"placement\[blackbox\]"):
        _run(problem, "ng-cma", 0)


def test_unknown_start_option_is_rejected():
    with pytest.raises(PlacementInputError, match="valid: random, centre"):
        registry.create("ng-cma", start="middle")


def test_the_libraries_load_lazily():
    code = (
        "import sys; from solvers import registry; registry.names(); "
        "print(any(m in sys.modules for m in ('nevergrad', 'optuna', 'cma', 'cmaes')))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd="."
    )
    assert out.stdout.strip() == "False"


def test_ngopt_through_its_surrogate_is_reproducible_and_leaves_numpy_alone():
    # with one camera (3 dimensions) and 200 evaluations NGOpt runs its surrogate
    # MetaModel over nevergrad's recast CMA, which calls cma.fmin without a seed: cma would
    # seed NumPy's global generator from the clock (nevergrad issue 1572). Same seed, same
    # run; another seed, another run; NumPy's global state and cma's defaults as before
    ng = pytest.importorskip("nevergrad")
    param = ng.p.Array(shape=(3,), lower=0.0, upper=1.0)
    chosen = ng.optimizers.registry["NGOpt"](parametrization=param, budget=200, num_workers=1)
    assert "MetaModel" in getattr(chosen.optim, "name", "")  # the path this test is about
    from cma import options_parameters

    one = Problem.from_scenario(cases.scenario("walls"), space="continuous", count=1)
    outer = np.random.get_state()  # noqa: NPY002 - this test process's own, put back below
    try:
        np.random.seed(99)  # noqa: NPY002 - the global state the run must not disturb
        before = np.random.get_state()[1].copy()  # noqa: NPY002
        default = options_parameters.cma_default_options["seed"]
        runs = [_run(one, "ng-ngopt", s, budget=200) for s in (5, 5, 6)]
        assert np.array_equal(np.random.get_state()[1], before)  # noqa: NPY002
        assert options_parameters.cma_default_options["seed"] == default
    finally:
        np.random.set_state(outer)  # noqa: NPY002
    a, b, c = runs
    assert a.history.equals(b.history) and a.layout == b.layout
    assert not a.history.equals(c.history)
