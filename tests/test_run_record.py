"""One run record: ``placement optimise --json`` and a study row share every field of it."""

from __future__ import annotations

import contextlib
import io
import json
import math

import numpy as np
import pandas as pd
import pytest

from placement.camera import Camera
from placement.solvers.base import Solver
from placement.solvers.result import (
    HISTORY_COLUMNS,
    RECORD_SCHEMA,
    SolverResult,
    Status,
    pareto_list,
    record_problem,
    run_record,
)
from placement.studies.cli import main
from placement.studies.runner import execute_run
from placement.studies.spec import parse_study
from placement.studies.store import ROW_SCHEMA, STUDY_FIELDS, row_problem

LAYOUT = (
    Camera(1.25, 0.5, 30.0, aperture=80.0, range=6.0),
    Camera(3.0, 0.75, 200.0, aperture=90.0),  # infinite range: null in JSON
)


def canned(*, status=Status.FEASIBLE, message="stopped: budget", bound=2.0, gap=0.375):
    """A result no solver computed, so both paths must copy its numbers, not recompute them."""
    history = pd.DataFrame(
        {
            "evaluation": [1, 2],
            "proposal": [1.0, 1.25],
            "current": [1.0, 1.25],
            "best": [1.0, 1.25],
            "temperature": [math.nan, math.nan],
            "accepted": [True, True],
            "count": [2, 2],
            "move": ["init", "resample"],
        },
        columns=list(HISTORY_COLUMNS),
    )
    return SolverResult(
        solver="random",
        layout=LAYOUT,
        objective=1.25,
        gain=0.4,
        score=1.2,
        status=status,
        message=message,
        n_evaluations=7,
        wall_time_s=0.5,
        history=history,
        bound=bound,
        gap=gap,
        final_layout=LAYOUT,
        extra={"pareto": {2: 1.25, 0: 1.0, 1: math.inf}},
    )


def _cli_json(argv) -> dict:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(argv) == 0
    return json.loads(out.getvalue())


def _study_row(seed: int, budget: int) -> dict:
    spec = parse_study(
        {
            "name": "record",
            "scenarios": ["tiny-corridor"],
            "seeds": [seed],
            "budget": budget,
            "sweep": {"count": 2},
            "solvers": [{"name": "random"}],
        }
    )
    (run,) = spec.expand()
    return execute_run(run.to_dict(), reuse=False)


@pytest.mark.parametrize(
    "result",
    [canned(), canned(status=Status.ERROR, message="boom", bound=math.nan, gap=math.nan)],
    ids=["feasible", "error"],
)
def test_cli_json_and_study_row_share_every_record_field(monkeypatch, result):
    calls = []

    def solve(self, problem, *, budget, rng=None, callback=None):
        calls.append((problem.count, budget))
        return result

    monkeypatch.setattr(Solver, "solve", solve)
    cli = _cli_json(
        ["optimise", "tiny-corridor", "--solver", "random", "--cameras", "2", "--seed", "3"]
        + ["--budget", "7", "--json"]
    )
    row = _study_row(3, 7)
    assert calls == [(2, 7), (2, 7)]  # both paths solved the same problem, once each
    # the CLI prints the record and the cameras of the whole layout; a row is the record
    # and the study's fields; neither has a field the schema does not describe
    assert set(cli) == set(RECORD_SCHEMA) | {"cameras"}
    assert list(row) == list(ROW_SCHEMA)  # every field, in the schema's order
    assert record_problem(cli) is None and row_problem(row) is None
    shared = {k: cli[k] for k in RECORD_SCHEMA}
    assert shared == {k: row[k] for k in RECORD_SCHEMA}
    # the values are the result's own, under the settled names
    expected = {
        "solver": "random",
        "scenario": "tiny-corridor",
        "status": result.status.value,
        "message": result.message,
        "error": "boom" if result.status is Status.ERROR else None,
        "objective": 1.25,
        "gain": 0.4,
        "score": 1.2,
        "bound": None if math.isnan(result.bound) else 2.0,
        "gap": None if math.isnan(result.gap) else 0.375,
        "evaluations": 7,
        "wall_s": 0.5,
        "count": 2,
        "layout": [c.to_dict() for c in LAYOUT],
        "seed": 3,
        "budget": 7,
        "pareto": [
            {"count": 0, "objective": 1.0},
            {"count": 1, "objective": None},
            {"count": 2, "objective": 1.25},
        ],
    }
    assert shared == json.loads(json.dumps(expected))
    assert shared["layout"][1]["range"] is None
    # count is what was placed, model.count what the point asked for
    assert row["model"]["count"] == 2 and row["count"] == len(result.layout)
    installed = [c for c in cli["cameras"] if c.get("fixed")]
    assert cli["cameras"][len(installed) :] == shared["layout"]


def test_the_row_schema_is_the_record_schema_plus_the_study_fields():
    assert not set(RECORD_SCHEMA) & set(STUDY_FIELDS)
    assert set(ROW_SCHEMA) == set(RECORD_SCHEMA) | set(STUDY_FIELDS)
    assert all(ROW_SCHEMA[k] == RECORD_SCHEMA[k] for k in RECORD_SCHEMA)  # same types
    assert not {"wall_time_s", "n_cameras"} & set(ROW_SCHEMA)


def test_record_of_a_real_solve_matches_the_result():
    row = _study_row(0, 12)  # a real random search on tiny-corridor
    assert row["status"] == "feasible" and row_problem(row) is None
    assert row["count"] == len(row["layout"]) == row["model"]["count"] == 2
    assert row["evaluations"] == 12 == row["history"]["evaluation"][-1]
    assert row["wall_s"] >= 0 and row["run_time_s"] >= row["wall_s"]
    assert row["pareto"] is None and row["bound"] is None


def test_to_dict_uses_the_record_names():
    r = canned()
    d = r.to_dict(history=True)
    assert {k: d[k] for k in RECORD_SCHEMA} == run_record(r)
    assert "n_evaluations" not in d and "wall_time_s" not in d
    assert d["evaluations"] == 7 and d["wall_s"] == 0.5 and d["count"] == 2
    assert d["history"]["best"] == [1.0, 1.25] and d["extra"]["pareto"]["1"] is None
    json.dumps(d, allow_nan=False)


def test_pareto_list_sorts_counts_and_accepts_every_old_spelling():
    want = [{"count": 0, "objective": 1.0}, {"count": 3, "objective": 2.5}]
    assert pareto_list({3: 2.5, 0: 1.0}) == want
    assert pareto_list({"3": 2.5, "0": 1.0}) == want  # JSON object keys of an old row
    assert pareto_list(list(reversed(want))) == want
    assert pareto_list({}) is None and pareto_list(None) is None
    assert pareto_list({1: np.float64(-np.inf)}) == [{"count": 1, "objective": None}]


@pytest.mark.parametrize(
    ("change", "reason"),
    [
        ({"count": 2.5}, "'count' has the wrong type"),
        ({"wall_s": "fast"}, "'wall_s' has the wrong type"),
        ({"evaluations": True}, "'evaluations' has the wrong type"),
        ({"pareto": {"0": 1.0}}, "'pareto' has the wrong type"),
        ({"solver": None}, "'solver' has the wrong type"),
    ],
)
def test_record_problem_names_the_bad_field(change, reason):
    record = run_record(canned(), scenario="s")
    assert record_problem(record) is None
    bad = {**record, **change}
    assert reason in record_problem(bad)
    del record["status"]
    assert record_problem(record) == "field 'status' is missing"
