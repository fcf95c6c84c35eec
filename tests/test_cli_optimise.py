"""``placement optimise`` (docs/cli.md): output for every solver, determinism, and bad requests."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from placement.camera import Camera
from placement.objective import Evaluator
from placement.scenario import load
from placement.solvers import registry
from placement.studies.cli import main

SMALL_BUDGET = 40


def _run(capsys, *argv):
    code = main(["optimise", *argv])
    out = capsys.readouterr()
    return code, out


def _json(capsys, *argv):
    code, out = _run(capsys, *argv, "--json")
    assert code == 0, out.err
    return json.loads(out.out)


SHIPPED = [n for n in registry.names() if registry.get(n).__module__.startswith("placement.solvers.")]


@pytest.mark.parametrize("solver", SHIPPED)
def test_every_solver_prints_the_contract_fields(capsys, solver):
    exact = registry.get(solver).is_exact
    extra = ["--time-limit", "20"] if exact else ["--budget", str(SMALL_BUDGET)]
    got = _json(capsys, "tiny-corridor", "--solver", solver, "--seed", "3", *extra)
    for key in ("solver", "objective", "gain", "cameras", "evaluations", "wall_s"):
        assert key in got, key
    assert got["solver"] == solver
    if registry.get(solver).is_exact:
        assert got["status"] in ("optimal", "time_limit", "feasible")
        assert got["bound"] >= got["objective"] - 1e-9
    for cam in got["cameras"]:
        assert set(cam) >= {"x", "y", "heading", "aperture", "range", "type"}
    # the printed objective is the evaluator's value of the printed cameras
    sc = load("tiny-corridor")
    placed = tuple(
        Camera(
            c["x"],
            c["y"],
            c["heading"],
            c["aperture"],
            float("inf") if c["range"] is None else c["range"],
            type=c["type"],
        )
        for c in got["cameras"]
        if not c.get("fixed")
    )
    assert Evaluator(sc).evaluate(placed).objective == pytest.approx(got["objective"], rel=1e-12)
    if not registry.get(solver).varies_count:
        assert len(placed) == sc.placement.count


def test_fixed_cameras_are_listed_and_marked(capsys):
    sc = load("office")
    assert sc.cameras, "office ships an installed camera"
    got = _json(capsys, "office", "--solver", "random", "--budget", "3", "--cameras", "1")
    fixed = [c for c in got["cameras"] if c.get("fixed")]
    assert len(fixed) == len(sc.cameras)
    assert len(got["cameras"]) == len(sc.cameras) + 1
    assert fixed[0]["x"] == sc.cameras[0].x and fixed[0]["y"] == sc.cameras[0].y


def test_same_seed_same_result_different_seed_differs(capsys):
    args = ("tiny-corridor", "--solver", "sa", "--budget", "60")
    a = _json(capsys, *args, "--seed", "5")
    b = _json(capsys, *args, "--seed", "5")
    c = _json(capsys, *args, "--seed", "6")
    for d in (a, b, c):
        d.pop("wall_s")
    assert a == b
    assert a["cameras"] != c["cameras"]


def test_cameras_option_sets_the_count(capsys):
    got = _json(capsys, "tiny-corridor", "--solver", "random", "--budget", "5", "--cameras", "3")
    assert len([c for c in got["cameras"] if not c.get("fixed")]) == 3


@pytest.mark.parametrize(
    "argv,needle",
    [
        (("--solver", "nope"), "nope"),
        (("--solver", "sa", "--budget", "-1"), "budget"),
        (("--solver", "sa", "--cameras", "-2"), "cameras"),
        (("--solver", "sa", "-o", "no_such_option=1"), "no_such_option"),
        (("--solver", "sa", "--schedule", "warp"), "warp"),
        (("--solver", "milp", "--cameras", "100000"), "100000"),
    ],
)
def test_bad_requests_exit_2(capsys, argv, needle):
    code, out = _run(capsys, "tiny-corridor", *argv, "--json")
    assert code == 2, out.err
    assert out.out == ""
    assert needle in out.err
    assert "Traceback" not in out.err


def test_exact_solver_on_a_non_graph_backend_is_bad_input(capsys):
    code, out = _run(capsys, "tiny-corridor", "--solver", "milp", "--backend", "fmm")
    assert code == 2
    assert "fmm" in out.err


def test_history_and_figure_files(tmp_path, capsys):
    hist = tmp_path / "h" / "history.csv"
    fig = tmp_path / "best.png"
    code, out = _run(
        capsys,
        "tiny-corridor",
        "--solver",
        "sa",
        "--budget",
        "30",
        "--history",
        str(hist),
        "--out",
        str(fig),
    )
    assert code == 0, out.err
    df = pd.read_csv(hist)
    assert len(df) == 30
    assert {"evaluation", "proposal", "current", "best", "temperature", "accepted"} <= set(df)
    assert (df["best"].diff().dropna() >= 0).all()
    assert fig.read_bytes()[:4] == b"\x89PNG"
    assert "objective" in out.out


def test_tdsa_reports_its_pareto_front(capsys):
    got = _json(
        capsys,
        "tiny-corridor",
        "--solver",
        "tdsa",
        "--budget",
        "80",
        "--price",
        "0.1",
        "--max-cameras",
        "3",
    )
    assert got["pareto"]
    counts = [p["count"] for p in got["pareto"]]
    assert counts == sorted(counts) and max(counts) <= 3
    assert got["score"] == pytest.approx(got["objective"] - 0.1 * got["count"], rel=1e-12)
