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


# ------------------------------------------------------------------ runs of a point together
def _take_all(queue, order):
    """Items handed out when workers ask in ``order`` (cycled until none is left)."""
    got = []
    i = 0
    while len(queue):
        w = order[i % len(order)]
        got.append((w, queue.take(w)))
        i += 1
    return got


def test_affinity_queue_gives_a_worker_more_of_its_group_then_a_fresh_one():
    from placement.studies.executors import _AffinityQueue

    items = [("a", i) for i in range(3)] + [("b", i) for i in range(2)] + [("c", i) for i in range(2)]
    q = _AffinityQueue(items, lambda it: it[0], workers=2, held=2)
    assert len(q) == 7
    got = _take_all(q, [0, 1])
    # worker 0 starts the first group and keeps to it, worker 1 the next one not started;
    # worker 1 runs out first and starts "c"; worker 0, done with "a", shares what is left
    assert got == [
        (0, ("a", 0)), (1, ("b", 0)), (0, ("a", 1)), (1, ("b", 1)),
        (0, ("a", 2)), (1, ("c", 0)), (0, ("c", 1)),
    ]
    assert sorted(it for _w, it in got) == sorted(items)  # each exactly once
    with pytest.raises(IndexError):
        q.take(0)


def test_affinity_queue_shares_the_largest_group_when_none_is_fresh():
    from placement.studies.executors import _AffinityQueue

    items = [("a", i) for i in range(2)] + [("b", i) for i in range(5)]
    q = _AffinityQueue(items, lambda it: it[0], workers=3, held=2)
    assert q.take(0) == ("a", 0)
    assert q.take(1) == ("b", 0)
    # worker 2 has no group and none is fresh: it joins "b", which has the most left (4 > 1)
    assert q.take(2) == ("b", 1)
    assert q.take(0) == ("a", 1)
    # "a" is done: worker 0 joins "b" too; items of a group keep their order
    assert [q.take(w) for w in (0, 1, 2)] == [("b", 2), ("b", 3), ("b", 4)]
    assert not len(q)


def test_affinity_queue_returns_to_the_newest_group_it_holds():
    from placement.studies.executors import _AffinityQueue

    items = ["a1", "b1", "a2", "b2", "c1"]
    q = _AffinityQueue(items, lambda it: it[0], workers=1, held=2)
    # the first item of each group in the items' order, then the group held
    assert [q.take(0) for _ in range(5)] == ["a1", "a2", "b1", "b2", "c1"]
    # with one group per item it is first come, first served
    q = _AffinityQueue(items, id, workers=2, held=1)
    assert _take_all(q, [1, 0, 0, 1, 1]) == [
        (1, "a1"), (0, "b1"), (0, "a2"), (1, "b2"), (1, "c1"),
    ]


def _pid(item):
    import os
    import time

    time.sleep(0.05)
    return item, os.getpid()


def test_local_executor_sends_the_first_runs_of_a_group_to_one_worker():
    from placement.studies.executors import LocalExecutor

    items = [("a", i) for i in range(4)] + [("b", i) for i in range(4)]
    with LocalExecutor(2, window=2) as ex:
        got = dict(ex.map_unordered(_pid, items, group=lambda it: it[0]))
    assert sorted(got) == sorted(items)
    assert all(got[it][0] == it for it in items)  # each item's own result
    pid = {it: got[it][1] for it in items}
    # the first fill is made before anything finishes: a window of each group per worker
    assert pid[("a", 0)] == pid[("a", 1)]
    assert pid[("b", 0)] == pid[("b", 1)]
    assert pid[("a", 0)] != pid[("b", 0)]


def test_warm_imports_every_solver_module():
    import subprocess
    import sys

    code = (
        "import sys\n"
        "from placement.studies.warm import warm\n"
        "warm()\n"
        "from placement.solvers import registry\n"
        "mods = registry._BUILTIN_MODULES + registry._OPTIONAL_MODULES\n"
        "missing = [m for m in mods if m not in sys.modules]\n"
        "print(missing, 'scipy.sparse' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    # a worker forked from the warmed server imports none of them on its first run
    assert out.stdout.split() == ["[]", "True"]


def _die_on_three(item):
    import os
    import time

    if item == 3:
        os._exit(7)  # a worker killed outright (out of memory, say)
    time.sleep(0.05)
    return item


def test_a_dead_worker_stops_the_map_and_abort_ends_the_others():
    from concurrent.futures.process import BrokenProcessPool

    ex = LocalExecutor(2)
    got = []
    with pytest.raises(BrokenProcessPool):
        for item, result in ex.map_unordered(_die_on_three, range(8), group=lambda i: i % 2):
            got.append((item, result))
    assert all(item == result for item, result in got)
    procs = [p for pool in ex._pools for p in pool._processes.values()]
    ex.abort()  # the study runner's answer to a failed map: the other worker ends too
    assert ex._pools is None
    assert procs and not any(p.is_alive() for p in procs)
