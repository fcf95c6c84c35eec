"""The frozen-tree replay of ``benchmarks/bench_evaluate.py --sa``: what it records and replays.

The benchmark's ratio against an older tree is only worth something if the child process
replays the very layouts the annealing run evaluated, with the run's object identities, and
scores them as the run did.
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np

from placement.camera import Camera
from placement.objective import Evaluator
from placement.scenario import load
from placement.solvers import Problem, registry

ROOT = Path(__file__).resolve().parents[1]


def _bench():
    spec = importlib.util.spec_from_file_location(
        "bench_evaluate", ROOT / "benchmarks" / "bench_evaluate.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _recorded(name: str, budget: int):
    sc = load(name)
    log, values = [], []

    class Recorder(Evaluator):
        def evaluate(self, layout=(), **kw):
            e = super().evaluate(layout, **kw)
            log.append(tuple(layout))
            values.append(e.objective)
            return e

    registry.create("sa").solve(
        Problem(Recorder(sc), count=sc.placement.count), budget=budget, rng=np.random.default_rng(3)
    )
    return log, values


def test_log_json_keeps_poses_identities_and_the_scenario_file():
    b = _bench()
    a, c = Camera(1.5, 2.5, 30.0, 90.0, 4.0), Camera(3.5, 1.5, 400.0, 60.0, float("inf"))
    a2 = Camera(1.5, 2.5, 30.0, 90.0, 4.0)  # equal to a, another object
    data = b._log_json("tiny-corridor", [(a, c), (a, c), (a2, c), (c,)])
    assert data["scenario"].endswith("tiny-corridor.toml") and Path(data["scenario"]).is_file()
    # the raw heading (not the pose's heading mod 360), an infinite range as null
    assert data["layouts"][0] == [[1.5, 2.5, 30.0, 90.0, 4.0], [3.5, 1.5, 400.0, 60.0, None]]
    assert data["same"] == [[False, False], [True, True], [False, True], [False]]
    # a camera with optics has more pose fields than the frozen tree knows
    assert b._log_json("tiny-corridor", [(Camera(1.5, 2.5, 0.0, 90.0, 4.0, pixels=800.0),)]) is None


def test_replay_child_scores_the_recorded_layouts_as_the_run_did(tmp_path):
    b = _bench()
    log, values = _recorded("tiny-corridor", 40)
    data = b._log_json("tiny-corridor", log)
    path = tmp_path / "log.json"
    path.write_text(json.dumps(data), encoding="utf-8")
    # replay_child checks that the child imported this tree
    res = b.replay_child(path, str(ROOT), 2, tmp_path)
    assert len(res["times"]) == 2 and all(t > 0 for t in res["times"])
    # bit for bit: the same layouts, in order, scored by the same code
    assert res["objectives"] == values
