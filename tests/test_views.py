"""k views, view angles (docs/model.md §3-§5): "watched" against brute force and closed forms."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from placement.coverage import _distinct_views, watched_mask
from placement.grid import Grid
from placement.objective import Evaluator
from placement.scenario import Model, load
from placement.studies.cli import main
from tests.bad_scenarios import document
from tests.test_goal_directed import _camera, _plan


def _brute_distinct(angles, k, a):
    # the definition itself: some k of the views pairwise at an angle in [a, 180 - a]
    for sub in itertools.combinations(angles, k):
        ok = True
        for p, q in itertools.combinations(sub, 2):
            d = abs(p - q) % 180.0  # angle between two lines of sight, folded into [0, 180)
            ang = min(d, 180.0 - d)
            if ang < a:
                ok = False
                break
        if ok:
            return True
    return False


def test_distinct_views_kernel_equals_the_brute_force_definition():
    rng = np.random.default_rng(0)
    for _ in range(3000):
        C = int(rng.integers(1, 7))
        k = int(rng.integers(2, 5))
        a = float(rng.choice([5.0, 20.0, 45.0, 60.0, 89.0, 90.0]))
        # coarse angles make ties at exactly a (the closed end of the window) common
        bearings = rng.integers(0, 36, size=(1, C)) * 5.0
        seen = rng.random((1, C)) < 0.8
        got = bool(_distinct_views(bearings, seen, k, a, 180.0)[0])
        views = [float(b) for b, s in zip(bearings[0], seen[0], strict=True) if s]
        want = _brute_distinct(views, k, a)
        assert got == want, (bearings, seen, k, a)


def test_watched_mask_counts_and_angles_on_a_grid():
    # two cameras at right angles to every cell of a small room's diagonal, one more facing
    grid = Grid.from_extent(0.0, 4.0, 0.0, 4.0, 1.0)
    from placement.camera import Camera

    cams = [Camera(0.0, 2.0, 0.0, 360.0), Camera(4.0, 2.0, 180.0, 360.0),
            Camera(2.0, 0.0, 90.0, 360.0)]  # fmt: skip
    scopes = [np.ones(grid.shape, bool)] * 3
    counts = np.full(grid.shape, 3, np.int32)
    union = np.ones(grid.shape, bool)
    assert np.array_equal(watched_mask(counts, union, cams, scopes, grid, 1, 0.0), union)
    assert watched_mask(counts, union, cams, scopes, grid, 2, 0.0).all()
    assert not watched_mask(counts, union, cams, scopes, grid, 4, 0.0).any()
    w = watched_mask(counts, union, cams, scopes, grid, 2, 30.0)
    # every cell: brute force over the three lines of sight at its centre
    for iy, ix in itertools.product(range(4), range(4)):
        cx, cy = ix + 0.5, iy + 0.5
        ang = [math.degrees(math.atan2(c.y - cy, c.x - cx)) for c in cams]
        assert w[iy, ix] == _brute_distinct(ang, 2, 30.0)
    # the two facing cameras alone are collinear with row-2 cells' ... not centred: check one
    two = watched_mask(np.full(grid.shape, 2, np.int32), union, cams[:2], scopes[:2], grid, 2,
                       90.0)  # fmt: skip
    assert not two.any()  # never exactly perpendicular at a cell centre of this grid


def test_min_views_two_with_one_camera_gives_j0():
    sc = load("tiny-corridor").with_model(min_views=2)
    ev = Evaluator(sc)
    cam = sc.make_camera(6.0, 4.0, 0.0)
    r = ev.evaluate((cam,))
    assert r.objective == ev.J0
    assert not r.coverage.any()
    # and two cameras on the same cells watch exactly their overlap
    r2 = ev.evaluate((cam, cam))
    assert np.array_equal(r2.coverage, ev.scope(cam))
    assert r2.objective == Evaluator(load("tiny-corridor")).evaluate((cam,)).objective


def test_defaults_keep_v_the_union():
    assert Model().min_views == 1 and Model().min_angle == 0.0
    sc = load("tiny-corridor")
    ev = Evaluator(sc)
    a, b = sc.make_camera(6.0, 4.0, 0.0), sc.make_camera(2.0, 2.0, 45.0)
    assert np.array_equal(ev.coverage_mask((a, b)), ev.scope(a) | ev.scope(b))


@pytest.mark.parametrize("backend", ["dijkstra4", "dijkstra8", "dijkstra16"])
def test_incremental_equals_non_incremental_under_k2_and_min_angle(backend):
    # a move changes "watched" where no count crossed zero (a second view arriving, an angle
    # lost), so the incremental search must see the watched mask's own changes
    rng = np.random.default_rng({"dijkstra4": 31, "dijkstra8": 32, "dijkstra16": 33}[backend])
    moves = kept = 0
    while moves < 600:
        ny, nx = (int(a) for a in rng.integers(10, 22, 2))
        sc = _plan(rng, ny, nx, 0.5, backend, float(rng.choice([0.5, 3.0])),
                   n_fixed=int(rng.integers(0, 3)))  # fmt: skip
        from dataclasses import replace

        a = float(rng.choice([20, 45]))
        sc = replace(sc, model=replace(sc.model, min_views=2, min_angle=a))
        inc = Evaluator(sc)
        ref = Evaluator(sc, incremental=False)
        full = Evaluator(sc, goal_directed=False, full_fields=True)
        try:
            full.J0  # noqa: B018 - unreachable pairs make a new plan
        except Exception:
            continue
        layout = [_camera(rng, sc.grid, sc.blocked) for _ in range(4)]
        for _ in range(40):
            for i in rng.choice(4, size=int(rng.integers(1, 3)), replace=False):
                layout[int(i)] = _camera(rng, sc.grid, sc.blocked)
            a, b, c = inc.evaluate(layout), ref.evaluate(layout), full.evaluate(layout)
            assert np.array_equal(a.coverage, b.coverage)
            assert np.array_equal(a.values, b.values) and np.array_equal(a.values, c.values)
            assert a.objective == b.objective == c.objective
            for pa, pb in zip(a.path_cells(), b.path_cells(), strict=True):
                assert np.array_equal(pa, pb)
            moves += 1
        kept += inc.goal_solver.reuses
    assert kept > 20


def test_headwind_drift_counts_only_watched_contributions():
    from placement.wind import headwind_drift

    sc = load("paper-headwind")
    ev = Evaluator(sc)
    cams = [sc.make_camera(*p) for p in ((1.0, 9.5, 0.0), (9.5, 18.5, 270.0))]
    scopes = [ev.scope(c) for c in cams]
    target = sc.pairs[0].target
    watched = scopes[0] & scopes[1]
    got = headwind_drift(sc.grid, sc.free, scopes, cams, target, sc.model, watched=watched)
    # second method: the plain drift of the scopes cut down to the watched cells
    want = headwind_drift(sc.grid, sc.free, [s & watched for s in scopes], cams, target, sc.model)
    assert np.array_equal(got, want)
    assert np.all(got[~watched] == 0.0)
    assert np.any(got[watched] != 0.0) and np.any(scopes[0] & ~watched)


@pytest.mark.parametrize(
    "model,key",
    [
        ("min_views = 0\n", "model.min_views"),
        ("min_views = 1.5\n", "model.min_views"),
        ("min_views = 3\n", "model.min_views"),  # 1 installed + 1 placed: 3 can never be met
        ("min_angle = -1.0\n", "model.min_angle"),
        ("min_angle = 91.0\n", "model.min_angle"),
    ],
)
def test_bad_view_settings_exit_2_naming_the_key(tmp_path, capsys, model, key):
    path = tmp_path / "bad-views.toml"
    path.write_text(document(model='[model]\nkind = "exposure"\n' + model))
    assert main(["evaluate", str(path), "--json"]) == 2
    out = capsys.readouterr()
    assert out.out == "" and key in out.err and path.name in out.err


def test_min_views_two_loads_when_enough_cameras_exist(tmp_path, capsys):
    path = tmp_path / "ok-views.toml"
    path.write_text(document(model='[model]\nmin_views = 2\nmin_angle = 30.0\n'))
    assert main(["evaluate", str(path), "--json"]) == 0


def test_headwind_min_views_two_with_one_camera_gives_j0():
    sc = load("paper-headwind")
    ev2 = Evaluator(sc.with_model(min_views=2))
    cam = sc.make_camera(1.0, 9.5, 0.0)
    assert ev2.evaluate((cam,)).objective == ev2.J0
    assert Evaluator(sc).evaluate((cam,)).objective > ev2.J0  # the camera did slow it down


@pytest.mark.parametrize("name", ["milp", "pathbb", "coverage", "exactpolish"])
def test_formulation_solvers_model_views_and_refuse_what_they_cannot_write(name):
    # milp, pathbb, coverage and exactpolish model min_views (tests/test_exact_views.py
    # checks them against brute force); milp and coverage have no exact program for
    # min_views >= 3 with an angle, and refuse it rather than prove another model's optimum
    from placement.errors import PlacementInputError
    from placement.solvers import Problem, registry

    cls = registry.get(name)
    assert cls.models_views is True
    sc = load("tiny-corridor")
    two = registry.create(name).solve(
        Problem.from_scenario(sc.with_model(min_views=2, min_angle=30.0), space="candidates"),
        budget=None,
    )
    assert two.status.value in ("optimal", "feasible")
    sc3 = sc.with_placement(count=3).with_model(min_views=3, min_angle=30.0)
    three = Problem.from_scenario(sc3, space="candidates")
    if name in ("milp", "coverage"):
        with pytest.raises(PlacementInputError, match="model.min_views.*model.min_angle"):
            registry.create(name).solve(three, budget=None)
    else:  # pathbb scores through the evaluator; exactpolish runs pathbb by default
        assert registry.create(name).solve(three, budget=None).status.value != "error"
    assert registry.get("sa").models_views and registry.get("greedy").models_views


def test_cli_optimise_refusal_is_exit_2(tmp_path, capsys):
    path = tmp_path / "views.toml"
    path.write_text(document(model="[model]\nmin_views = 3\nmin_angle = 30.0\n",
                             placement='[placement]\ncount = 3\nstride = 3\nheadings = 4\n'))
    assert main(["optimise", str(path), "--solver", "milp", "--json"]) == 2
    out = capsys.readouterr()
    assert out.out == "" and "model.min_views" in out.err and "model.min_angle" in out.err


def test_doorway_views_triangulation_changes_the_best_layout():
    # The candidate-set optima of the shipped scenario (brute force over all 480 x 481 / 2
    # pairs of its wall-mounted candidates, done once when it was written; see its docs):
    # with one view the cameras sit on either side of the wall, each on its room; with two
    # distinct views they cross at the doorway. Each is strictly better under its own model.
    sc2 = load("doorway-views")
    sc1 = sc2.with_model(min_views=1)
    one = (sc1.make_camera(8.5, 2.5, 45.0), sc1.make_camera(6.5, 7.5, 225.0))
    two = (sc2.make_camera(7.5, 4.5, 45.0), sc2.make_camera(8.5, 6.5, 270.0))
    ev1, ev2 = Evaluator(sc1), Evaluator(sc2)
    assert ev1.evaluate(one).objective > ev1.evaluate(two).objective
    assert ev2.evaluate(two).objective > ev2.evaluate(one).objective > ev2.J0 - 1e-12
    # the k = 2 layout watches only where both see the doorway region from 30 degrees apart
    w = ev2.coverage_mask(two)
    assert w.any() and np.all(w <= (ev2.scope(two[0]) & ev2.scope(two[1])))
    # and the greedy baseline, which scores through the evaluator, finds a crossing pair
    from placement.solvers import Problem, registry

    res = registry.create("greedy").solve(Problem.from_scenario(sc2, space="candidates"),
                                          budget=2000)  # fmt: skip
    assert res.objective > ev2.J0


def test_tables_show_each_points_view_model():
    from placement.studies import tables
    from tests.test_study_tables import row

    def with_model(r, **m):
        r["model"] = {"kind": "exposure", "eta": 1.0, "backend": "dijkstra8", "count": 2, **m}
        return r

    rows = [
        with_model(row("SA", 2.0, sweep={"min_views": 1}), min_views=1, min_angle=30.0),
        with_model(row("SA", 1.5, sweep={"min_views": 2}), min_views=2, min_angle=30.0,
                   quality=125.0),  # fmt: skip
    ]
    s = tables.summarise(rows)
    assert list(s["model"]) == ["min_views = 1", "min_views = 2, min_angle = 30, quality = 125"]
    md = tables.to_markdown(s)
    assert md.count("Model: ") == 1 and "Model: min_views = 2, min_angle = 30, quality = 125." in md
    runs = tables.runs_frame(rows)
    assert list(runs["model.min_views"]) == [1, 2]
    assert tables.model_settings({}) == "min_views = 1"  # rows older than the settings


def test_triangulation_study_tables_and_views_figure(tmp_path):
    # the shipped study, cut to one seed and a small budget: the k = 2 point gets a views
    # figure and a model line, the k = 1 point neither; SA scores through the view model
    from pathlib import Path

    from placement.studies.runner import run_study
    from placement.studies.spec import load_study, parse_study

    root = Path(__file__).resolve().parents[1]
    spec = load_study(root / "studies" / "triangulation.toml")
    assert list(spec.sweep_axes) == ["min_views"]  # the shipped study parses, one axis
    doc = {
        "name": "tri-small", "scenarios": ["doorway-views"], "seeds": 1, "budget": 60,
        "sweep": {"min_views": [1, 2]}, "solvers": [{"name": "sa"}],
    }  # fmt: skip
    small = parse_study(doc)
    run_study(small, tmp_path, workers=1, executor="serial", progress=False)
    figs = sorted(p.name for p in (tmp_path / "figures").glob("*.png"))
    assert [n for n in figs if n.startswith("views_")] == ["views_doorway-views_min_views=2.png"]
    md = (tmp_path / "summary.md").read_text()
    assert md.count("Model: min_views = 2, min_angle = 30.") == 1
