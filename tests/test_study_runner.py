"""The study runner: resume after SIGKILL, torn lines, error rows, Ctrl-C, local vs Dask."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
import pytest

from placement.solvers import registry
from placement.solvers.base import Outcome, Solver
from placement.studies.runner import execute_run, rebuild_report, run_study
from placement.studies.spec import StudyError, parse_study
from placement.studies.store import RunLog, StoreError, read_rows

ROOT = Path(__file__).resolve().parents[1]
THIS = "tests.test_study_runner"  # workers import it to register the test solver
TIMING = ("wall_s", "run_time_s")


# ---------------------------------------------------------------------- a test solver
@dataclass(frozen=True, kw_only=True)
class SlowOptions:
    """``delay``: seconds to sleep first; ``fail``: raise; ``gate``/``free``: see `wait_at_gate`."""

    delay: float = 0.0
    fail: bool = False
    gate: str = ""
    free: int = 0


def wait_at_gate(gate: str, free: int, timeout: float = 300.0) -> None:
    """Let the first ``free`` runs through, then block until ``gate/open`` exists.

    Each run takes a numbered ticket (an exclusive file create, so it holds across worker
    processes). A test that must interrupt a study part-way waits for the free runs to be
    logged and then signals it: the study cannot finish first, however fast the machine.
    """
    folder = Path(gate)
    ticket = 0
    while True:
        try:
            os.close(os.open(folder / f"ticket-{ticket}", os.O_CREAT | os.O_EXCL | os.O_WRONLY))
            break
        except FileExistsError:
            ticket += 1
    if ticket < free:
        return
    deadline = time.monotonic() + timeout
    while not (folder / "open").exists():
        if time.monotonic() > deadline:
            raise RuntimeError(f"the test gate {folder} never opened")
        time.sleep(0.02)


class SlowRandom(Solver):
    """Random search that can be slowed down or made to fail; for runner tests only."""

    name = "study-test-slow"
    is_stochastic = True
    Options = SlowOptions

    def _run(self, problem, budget, rng, recorder):
        if self.options.fail:
            raise RuntimeError("deliberate failure")
        time.sleep(self.options.delay)
        if self.options.gate:
            wait_at_gate(self.options.gate, self.options.free)
        for _ in range(budget):
            recorder.evaluate(problem.space.sample_layout(problem.count, rng), move="random")
        return Outcome()


try:
    registry.register(SlowRandom)
except ValueError:  # imported twice under two names (pytest and a worker's import)
    pass


def study(**top):
    d = {
        "name": "runner-test",
        "scenarios": ["tiny-corridor"],
        "seeds": 2,
        "budget": 40,
        "solvers": [{"name": "random"}, {"name": "greedy"}],
    }
    d.update(top)
    return parse_study(d)


def log_keys(out: Path) -> list[str]:
    return [r["key"] for r in read_rows(out / "runs.jsonl")]


def strip(rows, drop=TIMING):
    return {r["key"]: {k: v for k, v in r.items() if k not in drop} for r in rows}


def summary_without_timing(out: Path) -> pd.DataFrame:
    s = pd.read_csv(out / "summary.csv")
    return s.drop(columns=[c for c in s.columns if "wall" in c])


def subprocess_env():
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    return env


SCRIPT = textwrap.dedent(
    """
    import json, signal, sys
    import tests.test_study_runner  # registers the test solver here and in the workers
    from placement.studies.runner import StudyInterrupted, run_study
    from placement.studies.spec import parse_study

    if __name__ == "__main__":
        # Ctrl-C must raise here even when this process inherited SIGINT ignored (a shell
        # starts background jobs that way): the test is about the runner, not the parent shell
        signal.signal(signal.SIGINT, signal.default_int_handler)
        spec = parse_study(json.loads(sys.argv[1]))
        try:
            run_study(spec, sys.argv[2], workers=int(sys.argv[3]), executor="local",
                      progress=False, report=False, imports=("tests.test_study_runner",))
        except StudyInterrupted:
            sys.exit(130)
    """
)


def start_study(tmp_path, spec_dict, out, workers=1):
    script = tmp_path / "run_it.py"
    script.write_text(SCRIPT)
    return subprocess.Popen(
        [sys.executable, str(script), json.dumps(spec_dict), str(out), str(workers)],
        cwd=ROOT,
        env=subprocess_env(),
        start_new_session=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )


def wait_for_lines(path: Path, n: int, proc, timeout=120.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists() and path.read_bytes().count(b"\n") >= n:
            return
        if proc.poll() is not None:
            raise AssertionError(f"study ended early: {proc.stderr.read().decode()[-2000:]}")
        time.sleep(0.05)
    raise AssertionError("the study logged nothing in time")


# ---------------------------------------------------------------------- basic run
def test_serial_study_writes_every_file_and_every_field(tmp_path):
    spec = study(sweep={"eta": [1.0, 3.0]})
    df = run_study(spec, tmp_path, executor="serial", figures=False)
    plan = spec.expand()
    assert len(df) == len(plan) == 2 * (2 + 1)
    for name in (
        "runs.jsonl",
        "runs.csv",
        "summary.csv",
        "summary.md",
        "summary.tex",
        "study.json",
        "ranks.csv",
    ):
        assert (tmp_path / name).is_file(), name
    rows = read_rows(tmp_path / "runs.jsonl")
    assert [r["key"] for r in rows] == [r.key for r in plan]  # serial: plan order
    for r in rows:
        assert r["status"] in ("feasible", "optimal")
        for k in (
            "key",
            "scenario",
            "sweep",
            "solver",
            "label",
            "params",
            "seed",
            "budget",
            "objective",
            "gain",
            "evaluations",
            "wall_s",
            "status",
            "bound",
            "error",
            "layout",
            "history",
            "J0",
            "J1",
        ):
            assert k in r, k
        assert r["evaluations"] <= 40
        assert r["history"]["evaluation"][-1] == r["evaluations"]
        assert r["history"]["best"] == sorted(r["history"]["best"])  # best-so-far never drops
        if r["solver"] == "random":
            assert len(r["layout"]) == 2 and {"x", "y", "heading", "aperture", "range"} <= set(
                r["layout"][0]
            )
    md = (tmp_path / "summary.md").read_text()
    assert "tiny-corridor" in md and "greedy" in md and "eta = 3" in md
    # the report is a view of the log: rebuilding gives the same table
    before = (tmp_path / "summary.csv").read_text()
    rebuild_report(tmp_path, figures=False)
    assert (tmp_path / "summary.csv").read_text() == before


def test_same_run_same_row(tmp_path):
    run = study().expand()[0].to_dict()
    a, b = execute_run(run), execute_run(run)
    assert strip([a]) == strip([b])


def test_failing_runs_become_error_rows_and_the_study_completes(tmp_path):
    spec = study(
        sweep={"count": [1, 500]},  # 500 cameras do not fit on tiny-corridor's walls
        solvers=[{"name": "random"}, {"name": "study-test-slow", "fail": True}],
    )
    df = run_study(spec, tmp_path, executor="serial", imports=(THIS,), figures=False)
    assert len(df) == len(spec.expand()) == 2 * 2 * 2
    err = df[df["status"] == "error"]
    ok = df[df["status"] != "error"]
    assert set(ok["solver"]) == {"random"} and (ok["sweep.count"] == 1).all()
    assert len(err) == 6
    assert err[err["sweep.count"] == 500]["error"].str.contains("500").all()
    assert err[(err["sweep.count"] == 1)]["error"].str.contains("deliberate failure").all()
    s = pd.read_csv(tmp_path / "summary.csv")
    assert set(s["errors"]) == {0, 2}
    assert "## Errors" in (tmp_path / "summary.md").read_text()


def test_unknown_solver_in_a_spec_built_in_memory_is_an_error_row(tmp_path):
    spec = parse_study(
        {
            "name": "x",
            "scenarios": ["tiny-corridor"],
            "seeds": 1,
            "budget": 5,
            "solvers": [{"name": "not-registered"}],
        },
        check_solvers=False,
    )
    df = run_study(spec, tmp_path, executor="serial", report=False)
    assert list(df["status"]) == ["error"] and "not-registered" in df["error"][0]


# ---------------------------------------------------------------------- resume
def test_resume_runs_only_the_missing_and_keeps_the_log_prefix(tmp_path):
    spec = study(seeds=3)
    run_study(spec, tmp_path, executor="serial", max_runs=3, report=False)
    first = (tmp_path / "runs.jsonl").read_bytes()
    assert first.count(b"\n") == 3
    run_study(spec, tmp_path, executor="serial", report=False)
    data = (tmp_path / "runs.jsonl").read_bytes()
    assert data.startswith(first)
    keys = log_keys(tmp_path)
    assert len(keys) == len(set(keys)) == len(spec.expand())
    run_study(spec, tmp_path, executor="serial", report=False)  # nothing left to do
    assert (tmp_path / "runs.jsonl").read_bytes() == data


def test_torn_last_line_is_cut_and_its_run_redone(tmp_path):
    spec = study()
    run_study(spec, tmp_path, executor="serial", report=False)
    log = tmp_path / "runs.jsonl"
    whole = log.read_bytes()
    lines = whole.splitlines(keepends=True)
    torn_key = json.loads(lines[-1])["key"]
    log.write_bytes(whole[: len(whole) - len(lines[-1]) // 2])  # the writer died mid-line
    assert torn_key not in log_keys(tmp_path)
    run_study(spec, tmp_path, executor="serial", report=False)
    data = log.read_bytes()
    assert data.endswith(b"\n")
    rows = [json.loads(x) for x in data.splitlines()]  # every line whole again
    assert [r["key"] for r in rows].count(torn_key) == 1
    assert len(rows) == len(spec.expand())
    assert strip(rows) == strip(read_rows(tmp_path / "runs.jsonl"))
    redone = next(r for r in rows if r["key"] == torn_key)
    assert strip([redone]) == strip([json.loads(lines[-1])])  # same key, same result


def test_a_killed_study_resumes_to_the_same_summary(tmp_path):
    gate = tmp_path / "gate"
    gate.mkdir()
    spec_dict = {
        "name": "killed",
        "scenarios": ["tiny-corridor"],
        "seeds": 4,
        "budget": 30,
        "solvers": [
            {"name": "study-test-slow", "gate": str(gate), "free": 3},
            {"name": "random"},
        ],
    }
    spec = parse_study(spec_dict)
    killed, clean = tmp_path / "killed", tmp_path / "clean"
    proc = start_study(tmp_path, spec_dict, killed, workers=1)
    try:
        wait_for_lines(killed / "runs.jsonl", 3, proc)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the parent and its workers, no clean-up at all
        proc.wait(timeout=30)
    (gate / "open").touch()  # the reruns below must not block
    n_logged = len(log_keys(killed))
    assert 3 <= n_logged < len(spec.expand())
    run_study(spec, killed, executor="serial", imports=(THIS,), figures=False)
    keys = log_keys(killed)
    assert len(keys) == len(set(keys)) == len(spec.expand())
    run_study(spec, clean, executor="serial", imports=(THIS,), figures=False)
    pd.testing.assert_frame_equal(summary_without_timing(killed), summary_without_timing(clean))
    assert strip(read_rows(killed / "runs.jsonl")) == strip(read_rows(clean / "runs.jsonl"))


def test_ctrl_c_stops_cleanly_and_keeps_finished_runs(tmp_path):
    # Runs after the first two block at a gate that never opens, so the study is still
    # running when the signal arrives, however fast or loaded the machine is.
    gate = tmp_path / "gate"
    gate.mkdir()
    spec_dict = {
        "name": "interrupted",
        "scenarios": ["tiny-corridor"],
        "seeds": 8,
        "budget": 10,
        "solvers": [{"name": "study-test-slow", "gate": str(gate), "free": 2}],
    }
    out = tmp_path / "out"
    proc = start_study(tmp_path, spec_dict, out, workers=2)
    try:
        wait_for_lines(out / "runs.jsonl", 2, proc)
        os.kill(proc.pid, signal.SIGINT)  # the parent only, as a terminal's Ctrl-C would
        # communicate, not wait: it drains the pipes, so a chatty child cannot block on them
        _, err = proc.communicate(timeout=60)
        code = proc.returncode
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert code == 130, err.decode()[-2000:]
    data = (out / "runs.jsonl").read_bytes()
    assert data.endswith(b"\n")
    rows = [json.loads(x) for x in data.splitlines()]
    assert 2 <= len(rows) < 8
    assert all(r["status"] == "feasible" for r in rows)


def test_a_second_study_on_the_same_log_is_refused(tmp_path):
    with RunLog(tmp_path / "runs.jsonl"):
        with pytest.raises(StoreError):
            RunLog(tmp_path / "runs.jsonl").open()
        with pytest.raises(StudyError, match="another study"):
            run_study(study(), tmp_path, executor="serial", report=False)


def record(key: str, **fields) -> dict:
    """The smallest row the log's schema accepts, plus ``fields``."""
    row = {"key": key, "status": "feasible", "solver": "random", "label": "random"}
    row.update(scenario="tiny-corridor", sweep={}, **fields)
    return row


def line(row: dict) -> bytes:
    return json.dumps(row).encode() + b"\n"


def test_store_skips_a_garbled_middle_line_and_later_rows_win(tmp_path):
    p = tmp_path / "runs.jsonl"
    p.write_bytes(
        line(record("a", v=1))
        + b"not json\n"
        + line(record("a", v=2))
        + line(record("b"))
        + line(record("c"))[:-20]
    )
    with pytest.warns(RuntimeWarning, match="line 2"):
        log = RunLog(p).open()
    try:
        assert log.rows["a"]["v"] == 2 and set(log.rows) == {"a", "b"}
        assert log.n_torn_bytes == len(line(record("c"))[:-20])
        log.append(record("c", v=float("nan")))
    finally:
        log.close()
    last = p.read_bytes().splitlines()[-1]
    assert json.loads(last) == record("c", v=None)  # strict JSON: nan is null


# ---------------------------------------------------------------------- executors agree
@pytest.mark.slow
def test_local_processes_and_dask_give_identical_rows(tmp_path):
    pytest.importorskip("distributed")
    spec = study(
        sweep={"eta": [1.0, 3.0], "count": [1, 500]},
        solvers=[{"name": "sa"}, {"name": "random"}, {"name": "greedy"}],
        budget=60,
    )
    local = run_study(spec, tmp_path / "local", workers=2, executor="local", report=False)
    dask = run_study(spec, tmp_path / "dask", workers=2, executor="dask", report=False)
    assert len(local) == len(dask) == len(spec.expand())
    a = strip(read_rows(tmp_path / "local" / "runs.jsonl"))
    b = strip(read_rows(tmp_path / "dask" / "runs.jsonl"))
    assert set(a) == set(b)
    for k in a:
        assert a[k] == b[k], (a[k]["solver"], a[k]["seed"])
    assert sum(r["status"] == "error" for r in a.values()) == 10  # count = 500, both etas


def test_fresh_redoes_every_run_and_keeps_the_old_log(tmp_path):
    from placement.studies.store import RunLog

    spec = study(seeds=2, budget=5, solvers=[{"name": "random"}])
    run_study(spec, tmp_path, executor="serial", figures=False)
    first = (tmp_path / "runs.jsonl").read_bytes()
    run_study(spec, tmp_path, executor="serial", figures=False, fresh=True)
    assert (tmp_path / "runs.previous.jsonl").read_bytes() == first
    rows = RunLog(tmp_path / "runs.jsonl").open().rows
    assert len(rows) == len(spec.expand())
    # the redone runs give the same results (seeded by their keys)
    old = {json.loads(line)["key"]: json.loads(line) for line in first.splitlines()}
    for k, r in rows.items():
        assert r["objective"] == old[k]["objective"]
