"""Persistent, warm study workers: per-point problem reuse and warm fork servers change no row."""

from __future__ import annotations

import numpy as np
import pytest

from placement.studies import runner
from placement.studies.executors import LocalExecutor, SerialExecutor
from placement.studies.runner import clear_problem_cache, execute_run, run_study
from placement.studies.spec import parse_study
from placement.studies.store import read_rows

TIMING = ("wall_s", "run_time_s")


def _study(**top):
    d = {
        "name": "workers-test",
        "scenarios": ["tiny-corridor", "paper-one-camera"],
        "seeds": 2,
        "budget": 30,
        "sweep": {"eta": [1.0, 3.0]},
        "solvers": [{"name": "sa"}, {"name": "random"}, {"name": "greedy"}],
    }
    d.update(top)
    return parse_study(d)


def _strip(row):
    return {k: v for k, v in row.items() if k not in TIMING}


def test_reused_problems_give_the_rows_of_fresh_ones_in_any_order():
    plan = [r.to_dict() for r in _study().expand()]
    clear_problem_cache()
    fresh = {r["key"]: _strip(execute_run(r, reuse=False)) for r in plan}
    assert not runner._problems  # reuse=False leaves nothing behind
    rng = np.random.default_rng(3)
    for _ in range(2):  # two shuffled passes: each point's problem serves runs in new orders
        for i in rng.permutation(len(plan)):
            row = _strip(execute_run(plan[i]))
            assert row == fresh[row["key"]], (row["solver"], row["seed"], row["sweep"])
    assert 1 <= len(runner._problems) <= runner._PROBLEMS_MAX
    assert all(r["status"] == "feasible" for r in fresh.values())


def test_each_run_counts_its_own_evaluations_on_a_shared_problem():
    spec = _study(scenarios=["tiny-corridor"], sweep={}, solvers=[{"name": "sa"}, {"name": "random"}])
    plan = [r.to_dict() for r in spec.expand()]
    clear_problem_cache()
    rows = [execute_run(r) for r in plan]
    # one point, so one evaluator served every run; the budget is per run, not cumulative
    assert len(runner._problems) == 1
    (spaces,) = runner._problems.values()
    assert len({id(p.evaluator) for p in spaces.values()}) == 1
    for row in rows:
        assert row["evaluations"] == 30 and row["history"]["evaluation"][-1] == 30


def test_a_failed_run_drops_the_shared_problems():
    spec = _study(
        scenarios=["tiny-corridor"], sweep={"count": [1, 500]}, seeds=1, solvers=[{"name": "random"}]
    )
    ok, bad = sorted((r.to_dict() for r in spec.expand()), key=lambda r: r["sweep"]["count"])
    clear_problem_cache()
    execute_run(ok)
    assert len(runner._problems) == 1
    row = execute_run(bad)
    assert row["status"] == "error"
    assert not runner._problems
    assert _strip(execute_run(ok)) == _strip(execute_run(ok, reuse=False))


def _warm_state(_item):
    from placement.studies import warm

    return warm._done


def test_local_workers_start_warm_and_match_serial(tmp_path):
    with LocalExecutor(2) as ex:
        states = [s for _i, s in ex.map_unordered(_warm_state, range(4))]
    # forked from a fork server that ran studies.warm: loaded before their first item
    assert all(s is not None and s > 0 for s in states)
    with LocalExecutor(1, warm=True) as ex:
        assert ex.warm
    with SerialExecutor() as ex:
        assert [i for i, _ in ex.map_unordered(_warm_state, range(2))] == [0, 1]
    spec = _study(seeds=2, budget=25)
    run_study(spec, tmp_path / "serial", executor="serial", report=False)
    run_study(spec, tmp_path / "local", executor="local", workers=2, report=False)
    a = {r["key"]: _strip(r) for r in read_rows(tmp_path / "serial" / "runs.jsonl")}
    b = {r["key"]: _strip(r) for r in read_rows(tmp_path / "local" / "runs.jsonl")}
    assert set(a) == set(b) and len(a) == len(spec.expand())
    for k in a:
        assert a[k] == b[k]


def test_warm_is_idempotent():
    from placement.studies.warm import warm

    first = warm()
    assert first >= 0.0
    assert warm() == 0.0


@pytest.mark.parametrize("bad", [0, -1])
def test_local_executor_rejects_bad_worker_counts(bad):
    with pytest.raises(ValueError):
        LocalExecutor(bad)


def _blas_threads(_item=None) -> list[int]:
    from threadpoolctl import threadpool_info

    return [d["num_threads"] for d in threadpool_info() if d.get("user_api") == "blas"]


def test_local_workers_run_one_blas_thread_each():
    # the workers share the cores: an OpenBLAS thread per core in each of them had their
    # spinning threads take each other's cores (a paper-20 sa run 30 s instead of 6 s in a
    # two-worker study); the parent keeps its own setting
    before = _blas_threads()
    with LocalExecutor(2) as ex:
        got = [threads for _item, threads in ex.map_unordered(_blas_threads, range(4))]
    assert got and all(threads and set(threads) == {1} for threads in got)
    assert _blas_threads() == before
