"""Hostile but fair input: one regression case per fault of issue 15, each exit 0 or 2, never 1.

``CASES`` is a table ``(id, files, argv, exit, stderr_words)``: the files are written into a
temporary folder (``{tmp}`` in a path or argument is that folder), the command line runs
in this process through ``placement.studies.cli.main``, and the exit status and the words of the
message are checked, with nothing on stdout for an exit 2. The cases that used to take
gigabytes run again in a subprocess under an address-space ceiling
(``test_memory_hogs_are_refused_under_a_ceiling``).
"""

from __future__ import annotations

import errno
import json
import os
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from placement.floorplan import (
    _self_intersects_indexed,
    polygon_self_intersects,
    polygon_self_intersects_bruteforce,
)
from placement.io import atomic_write, json_ready, limit
from placement.studies.cli import main
from placement.studies.runner import rebuild_report, run_study
from placement.studies.spec import parse_study
from placement.studies.store import REJECTED_FILE, RunLog, StoreError, read_rows
from tests.bad_scenarios import document

ROOT = Path(__file__).resolve().parents[1]
R = "[region]\nxmin = 0.0\nxmax = {xmax}\nymin = 0.0\nymax = {ymax}\ncell = {cell}\n"
HW = '[model]\nkind = "headwind"\nbackend = "oum"\n'
GOOD = document()


def _study(extra: str = "", scenarios: str = '["tiny-corridor"]', seeds: str = "1") -> str:
    return (
        f'name = "s"\nscenarios = {scenarios}\nseeds = {seeds}\nbudget = 5\n{extra}'
        '\n[[solvers]]\nname = "random"\n'
    )


def _polygon(k: int) -> str:
    a = np.linspace(0.0, 2.0 * np.pi, k, endpoint=False)
    pts = ", ".join(f"[{5 + 3 * np.cos(t):.9f}, {5 + 3 * np.sin(t):.9f}]" for t in a)
    return f"[[obstacles]]\npolygon = [{pts}]\n"


SMALL_HW = document(
    region=R.format(xmax=4.0, ymax=4.0, cell=1.0),
    obstacles=None,
    pairs="[[pairs]]\nstart = [0.5, 0.5]\ntarget = [3.5, 3.5]\n",
    cameras="[[cameras]]\nx = 2.0\ny = 2.0\nheading = 0.0\n",
    model=HW + "wind_cap = 0.9999\n",
)

# (id, {name: text or bytes}, argv, exit status, words the stderr message must hold)
CASES: list[tuple[str, dict, list[str], int, tuple[str, ...]]] = [
    # ---- overflowing grids and numbers
    ("cell-1e-308", {"s.toml": document(region=R.format(xmax=10.0, ymax=10.0, cell="1e-308"))},
     ["evaluate", "{tmp}/s.toml"], 2, ("region.cell", "overflows")),
    ("xmax-1e308", {"s.toml": document(region=R.format(xmax="1e308", ymax=10.0, cell=1.0))},
     ["evaluate", "{tmp}/s.toml"], 2, ("region.cell", "PLACEMENT_MAX_CELLS")),
    ("huge-integer", {"s.toml": document(region=R.format(xmax="1" + "0" * 400, ymax=10.0, cell=1.0))},
     ["evaluate", "{tmp}/s.toml"], 2, ("region.xmax",)),
    ("nested-5000", {"s.toml": "x = " + "[" * 5000 + "]" * 5000 + "\n"},
     ["evaluate", "{tmp}/s.toml"], 2, ("nested too deeply",)),
    ("speed-1e-300", {"s.toml": document(model=HW + "speed = 1e-300\n", cameras=None)},
     ["evaluate", "{tmp}/s.toml"], 2, ("model.speed",)),
    ("speed-1e300", {"s.toml": document(model=HW + "speed = 1e300\n", cameras=None)},
     ["evaluate", "{tmp}/s.toml"], 2, ("model.speed",)),
    ("eta-1e308", {"s.toml": document(model="[model]\neta = 1e308\n")},
     ["evaluate", "{tmp}/s.toml"], 2, ("model.eta", "overflow")),
    # ---- bounded resources
    ("wind-cap-0.9999", {"s.toml": SMALL_HW},
     ["evaluate", "{tmp}/s.toml"], 2, ("model.wind_cap", "PLACEMENT_MAX_WIND_CAP")),
    ("headings-1e8", {"s.toml": document(placement="[placement]\nheadings = 100000000\n")},
     ["evaluate", "{tmp}/s.toml"], 2, ("placement.headings", "PLACEMENT_MAX_HEADINGS")),
    ("count-1e6", {"s.toml": document(placement="[placement]\ncount = 1000000\n")},
     ["evaluate", "{tmp}/s.toml"], 2, ("placement.count",)),
    ("vertices-10^4", {"s.toml": document(obstacles=_polygon(10_000), cameras=None)},
     ["evaluate", "{tmp}/s.toml", "--json"], 0, ()),
    ("vertices-over-limit", {"s.toml": document(obstacles=_polygon(100_001), cameras=None)},
     ["evaluate", "{tmp}/s.toml"], 2, ("obstacles[0].polygon", "PLACEMENT_MAX_VERTICES")),
    ("dev-zero", {}, ["evaluate", "/dev/zero"], 2, ("/dev/zero", "not a regular file")),
    ("scenario-dir", {}, ["evaluate", "{tmp}"], 2, ("is a directory",)),
    ("image-dev-zero", {"s.toml": document(obstacles='[floorplan]\nimage = "/dev/zero"\n')},
     ["evaluate", "{tmp}/s.toml"], 2, ("floorplan.image", "not a regular file")),
    ("image-dir", {"s.toml": document(obstacles='[floorplan]\nimage = "."\n')},
     ["evaluate", "{tmp}/s.toml"], 2, ("floorplan.image", "is a directory")),
    ("image-missing", {"s.toml": document(obstacles='[floorplan]\nimage = "no.png"\n')},
     ["evaluate", "{tmp}/s.toml"], 2, ("floorplan.image", "does not exist")),
    ("image-not-image", {"s.toml": document(obstacles='[floorplan]\nimage = "s.toml"\n')},
     ["evaluate", "{tmp}/s.toml"], 2, ("floorplan.image", "cannot read image")),
    ("dxf-dev-zero", {"s.toml": document(obstacles='[floorplan]\ndxf = "/dev/zero"\nwalls = ["W"]\n')},
     ["evaluate", "{tmp}/s.toml"], 2, ("floorplan.dxf", "not a regular file")),
    ("dxf-dir", {"s.toml": document(obstacles='[floorplan]\ndxf = "."\nwalls = ["W"]\n')},
     ["evaluate", "{tmp}/s.toml"], 2, ("floorplan.dxf", "is a directory")),
    # ---- cameras must touch a free cell
    ("camera-on-wall-vertex", {"s.toml": document(cameras="[[cameras]]\nx = 5.0\ny = 5.0\nheading = 0.0\n")},
     ["evaluate", "{tmp}/s.toml"], 2, ("cameras[0]", "touches no free cell")),
    ("camera-on-internal-edge", {"s.toml": document(cameras="[[cameras]]\nx = 5.0\ny = 4.5\nheading = 0.0\n")},
     ["evaluate", "{tmp}/s.toml"], 2, ("cameras[0]", "touches no free cell")),
    ("candidate-on-wall-vertex",
     {"s.toml": document(extra="[[placement.candidates]]\nx = 5.0\ny = 5.0\nheading = 0.0\n")},
     ["evaluate", "{tmp}/s.toml"], 2, ("placement.candidates[0]", "touches no free cell")),
    ("camera-on-wall-face", {"s.toml": document(cameras="[[cameras]]\nx = 4.0\ny = 4.5\nheading = 0.0\n")},
     ["evaluate", "{tmp}/s.toml", "--json"], 0, ()),
    # ---- command-line values
    ("seed-minus-1", {}, ["optimise", "tiny-corridor", "--solver", "random", "--seed", "-1"], 2,
     ("--seed",)),
    ("seed-2^63", {}, ["optimise", "tiny-corridor", "--solver", "random", "--seed", str(2**63)],
     2, ("--seed",)),
    ("budget-1e12", {}, ["optimise", "tiny-corridor", "--solver", "random", "--budget",
     "1000000000000"], 2, ("--budget", "PLACEMENT_MAX_BUDGET")),
    ("study-budget-1e12", {"st.toml": _study().replace("budget = 5", "budget = 1000000000000")},
     ["study", "{tmp}/st.toml"], 2, ("budget", "PLACEMENT_MAX_BUDGET")),
    ("time-limit-nan", {}, ["optimise", "tiny-corridor", "--solver", "milp", "--time-limit", "nan"],
     2, ("--time-limit",)),
    ("workers-0", {"st.toml": _study()}, ["study", "{tmp}/st.toml", "--workers", "0", "--out",
     "{tmp}/o"], 2, ("--workers",)),
    ("workers-2^64", {"st.toml": _study()}, ["study", "{tmp}/st.toml", "--workers", str(2**64),
     "--out", "{tmp}/o"], 2, ("--workers", "PLACEMENT_MAX_WORKERS")),
    # ---- output paths, checked before any work
    ("out-is-dir", {}, ["optimise", "tiny-corridor", "--solver", "random", "--out", "{tmp}"], 2,
     ("--out", "is a directory")),
    ("out-under-file", {"f": "x"}, ["optimise", "tiny-corridor", "--solver", "random", "--out",
     "{tmp}/f/x.png"], 2, ("--out", "is a file")),
    ("history-is-dir", {}, ["optimise", "tiny-corridor", "--solver", "random", "--history",
     "{tmp}"], 2, ("--history", "is a directory")),
    ("history-under-file", {"f": "x"}, ["optimise", "tiny-corridor", "--solver", "random",
     "--history", "{tmp}/f/h.csv"], 2, ("--history", "is a file")),
    ("history-device", {}, ["optimise", "tiny-corridor", "--solver", "random", "--history",
     "/dev/null"], 2, ("--history", "not a regular file")),
    ("show-out-dir", {}, ["show", "tiny-corridor", "--out", "{tmp}"], 2, ("--out",)),
    ("study-out-file", {"st.toml": _study(), "f": "x"}, ["study", "{tmp}/st.toml", "--out",
     "{tmp}/f"], 2, ("--out", "is a file")),
    ("study-out-under-file", {"st.toml": _study(), "f": "x"}, ["study", "{tmp}/st.toml",
     "--out", "{tmp}/f/o"], 2, ("--out", "is a file")),
    ("study-log-is-dir", {"st.toml": _study(), "o/runs.jsonl/x": "x"},
     ["study", "{tmp}/st.toml", "--out", "{tmp}/o"], 2, ("run log", "Is a directory")),
    ("study-lock-is-dir", {"st.toml": _study(), "o/runs.lock/x": "x"},
     ["study", "{tmp}/st.toml", "--out", "{tmp}/o"], 2, ("cannot lock", "Is a directory")),
    ("report-on-file", {"f": "x"}, ["report", "{tmp}/f"], 2, ("is not a folder",)),
    ("report-on-missing", {}, ["report", "{tmp}/none"], 2, ("does not exist",)),
    ("report-not-a-study", {}, ["report", "{tmp}"], 2, ("study.json",)),
    ("report-broken-study-json", {"study.json": '{"spec": 3}'}, ["report", "{tmp}"], 2,
     ("broken study.json",)),
    # ---- study files
    ("study-random-bytes", {"st.toml": bytes(range(128, 256)) * 8}, ["study", "{tmp}/st.toml"],
     2, ("not UTF-8",)),
    ("study-nested", {"st.toml": "x = " + "[" * 5000 + "]" * 5000 + "\n"},
     ["study", "{tmp}/st.toml"], 2, ("nested too deeply",)),
    ("study-dev-zero", {}, ["study", "/dev/zero"], 2, ("not a regular file",)),
    ("seeds-1e9", {"st.toml": _study(seeds="1000000000")}, ["study", "{tmp}/st.toml"], 2,
     ("seeds", "PLACEMENT_MAX_SEEDS")),
    ("seed-2^64", {"st.toml": _study(seeds=f"[{2**64 - 1}]")}, ["study", "{tmp}/st.toml"], 2,
     ("seeds[0]",)),
    ("sweep-eta-minus-1", {"st.toml": _study("[sweep]\neta = [-1.0]\n")},
     ["study", "{tmp}/st.toml"], 2, ("sweep.eta", "eta must be >= 0")),
    ("sweep-count-1e6", {"st.toml": _study("[sweep]\ncount = [1000000]\n")},
     ["study", "{tmp}/st.toml"], 2, ("sweep.count",)),
    ("sweep-wind-cap-1.5", {"st.toml": _study("[sweep]\nwind_cap = [1.5]\n")},
     ["study", "{tmp}/st.toml"], 2, ("sweep.wind_cap",)),
    ("backend-oum-on-exposure", {"st.toml": _study('backend = "oum"\n')},
     ["study", "{tmp}/st.toml"], 2, ("backend", "cannot solve")),
    ("sweep-backend-oum", {"st.toml": _study('[sweep]\nbackend = ["dijkstra8", "oum"]\n')},
     ["study", "{tmp}/st.toml"], 2, ("sweep.backend",)),
    ("scenario-not-a-scenario", {"st.toml": _study(scenarios='["junk.toml"]'),
                                 "junk.toml": "a = 1\n"},
     ["study", "{tmp}/st.toml"], 2, ("scenarios[0]", "not a usable scenario")),
    ("label-huge-width", {"st.toml": _study() + 'label = "{budget:>999999999999}"\n'},
     ["study", "{tmp}/st.toml"], 2, ("solvers[0].label",)),
    ("sweep-integer-beyond-float", {"st.toml": _study("[sweep]\nspeed = [1" + "0" * 400 + "]\n")},
     ["study", "{tmp}/st.toml"], 2, ("sweep.speed[0]", "finite")),
    ("option-integer-beyond-int64", {"st.toml": _study() + f"restarts = {2**70}\n"},
     ["study", "{tmp}/st.toml"], 2, ("solvers[0].restarts", "64 bits")),
    ("scenario-is-dir", {"st.toml": _study(scenarios='["sub/x.toml"]'), "sub/x.toml/k": "x"},
     ["study", "{tmp}/st.toml"], 2, ("scenarios[0]", "is a directory")),
]


def _materialise(tmp: Path, files: dict, argv: list[str]) -> list[str]:
    for name, content in files.items():
        p = tmp / name
        p.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, bytes):
            p.write_bytes(content)
        else:
            p.write_text(content)
    return [a.replace("{tmp}", str(tmp)) for a in argv]


@pytest.mark.parametrize(
    ("files", "argv", "code", "words"),
    [pytest.param(f, a, c, w, id=i) for i, f, a, c, w in CASES],
)
def test_case_exits_as_listed(tmp_path, capsys, monkeypatch, files, argv, code, words):
    monkeypatch.chdir(tmp_path)
    args = _materialise(tmp_path, files, argv)
    got = main(args)
    out, err = capsys.readouterr()
    assert got == code, err
    if code == 2:
        assert out == ""
        assert "internal error" not in err
        for w in words:
            assert w in err, err


def test_unreachable_scheduler_is_bad_input_within_its_timeout(tmp_path, capsys, monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.setenv("PLACEMENT_SCHEDULER_TIMEOUT", "0.5")
    (tmp_path / "st.toml").write_text(_study())
    argv = ["study", str(tmp_path / "st.toml"), "--out", str(tmp_path / "o"), "--quiet"]
    assert main(argv + ["--scheduler", "tcp://127.0.0.1:9"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and "--scheduler tcp://127.0.0.1:9" in err and "0.5 s" in err


def test_bad_limit_variable_is_bad_input(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("PLACEMENT_MAX_CELLS", "lots")
    assert main(["evaluate", "tiny-corridor"]) == 2
    assert "PLACEMENT_MAX_CELLS" in capsys.readouterr().err


def test_a_raised_limit_admits_what_the_default_refuses(tmp_path, capsys, monkeypatch):
    text = document(placement="[placement]\nheadings = 4000\n")
    (tmp_path / "s.toml").write_text(text)
    assert main(["evaluate", str(tmp_path / "s.toml"), "--json"]) == 2
    capsys.readouterr()
    monkeypatch.setenv("PLACEMENT_MAX_HEADINGS", "5000")
    monkeypatch.setenv("PLACEMENT_MAX_CANDIDATES", "10000000")
    assert main(["evaluate", str(tmp_path / "s.toml"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["scenario"] == "bad"


def test_wind_cap_just_under_the_ceiling_is_evaluated(tmp_path, capsys):
    text = SMALL_HW.replace("wind_cap = 0.9999", f"wind_cap = {limit('wind_cap')}")
    (tmp_path / "s.toml").write_text(text)
    assert main(["evaluate", str(tmp_path / "s.toml"), "--json"]) == 0
    assert np.isfinite(json.loads(capsys.readouterr().out)["objective"])


def test_oum_refuses_a_near_front_beyond_the_memory_limit(monkeypatch):
    # the ceiling raised, the memory estimate still stops 0.9999 before any allocation
    import tomllib

    from placement.errors import PlacementInputError
    from placement.objective import Evaluator
    from placement.scenario_io import parse_scenario

    monkeypatch.setenv("PLACEMENT_MAX_WIND_CAP", "0.99999")
    scenario = parse_scenario(tomllib.loads(SMALL_HW))
    with pytest.raises(PlacementInputError, match="near front .* would need about .* GiB"):
        Evaluator(scenario).evaluate(())


# ---------------------------------------------------------------------- environment faults
def _enospc(*_a, **_k):
    raise OSError(errno.ENOSPC, "No space left on device")


def test_full_disk_on_history_names_the_file_and_keeps_the_result(tmp_path, capsys, monkeypatch):
    import placement.io

    monkeypatch.setattr(placement.io.os, "fsync", _enospc)
    hist = tmp_path / "h.csv"
    argv = ["optimise", "tiny-corridor", "--solver", "random", "--budget", "5", "--history"]
    assert main(argv + [str(hist)]) == 2
    out, err = capsys.readouterr()
    assert str(hist) in err and "No space left" in err and "stdout" in err
    result = json.loads(out)
    assert result["solver"] == "random" and result["evaluations"] == 5
    assert not hist.exists() and list(tmp_path.iterdir()) == []  # no temporary left behind


def test_full_disk_in_a_study_names_the_log_and_prints_the_row(tmp_path, capsys, monkeypatch):
    import placement.studies.store

    (tmp_path / "st.toml").write_text(_study())
    real = os.fsync

    def fsync(fd):  # the disk fills up when the first row is appended to the log
        if os.readlink(f"/proc/self/fd/{fd}").endswith("runs.jsonl"):
            _enospc()
        real(fd)

    monkeypatch.setattr(placement.studies.store.os, "fsync", fsync)
    argv = ["study", str(tmp_path / "st.toml"), "--out", str(tmp_path / "o"), "--quiet"]
    assert main(argv + ["--executor", "serial"]) == 2
    out, err = capsys.readouterr()
    assert "runs.jsonl" in err and "No space left" in err
    row = json.loads(out.splitlines()[0])
    assert row["solver"] == "random" and row["status"] == "feasible"


# ---------------------------------------------------------------------- a folder that heals
def _folder(tmp_path) -> tuple[Path, object]:
    spec = parse_study(
        {"name": "heal", "scenarios": ["tiny-corridor"], "seeds": 3, "budget": 5,
         "solvers": [{"name": "random"}]}
    )
    out = tmp_path / "o"
    run_study(spec, out, executor="serial", figures=False)
    return out, spec


@pytest.mark.parametrize(
    "mutate",
    [
        pytest.param(lambda row: {"key": row["key"]}, id="key-only"),
        pytest.param(lambda row: {**row, "objective": "high"}, id="objective-a-string"),
        pytest.param(lambda row: {**row, "seed": 2**64}, id="seed-beyond-int64"),
        pytest.param(lambda row: {**row, "status": "great"}, id="unknown-status"),
        pytest.param(lambda row: [row], id="not-an-object"),
    ],
)
def test_a_bad_middle_row_is_set_aside_and_its_run_redone(tmp_path, capsys, mutate):
    out, spec = _folder(tmp_path)
    log = out / "runs.jsonl"
    lines = log.read_bytes().splitlines(keepends=True)
    good = json.loads(lines[1])
    lines[1] = json.dumps(mutate(good)).encode() + b"\n"
    log.write_bytes(b"".join(lines))
    # the report is rebuilt without it, with a warning naming its line
    with pytest.warns(RuntimeWarning, match="line 2"):
        assert main(["report", str(out), "--no-figures"]) == 0
    capsys.readouterr()
    rejected = [json.loads(x) for x in (out / REJECTED_FILE).read_text().splitlines()]
    assert [r["line"] for r in rejected] == [2]
    import pandas as pd

    assert good["key"] not in set(pd.read_csv(out / "runs.csv")["key"])
    # and the next study redoes that run, to the same result (seeded by its key)
    run_study(spec, out, executor="serial", figures=False)
    rows = {r["key"]: r for r in read_rows(log)}
    assert set(rows) == {r.key for r in spec.expand()}
    assert rows[good["key"]]["objective"] == good["objective"]
    assert good["key"] in set(pd.read_csv(out / "runs.csv")["key"])


def test_the_lock_is_held_through_the_report(tmp_path, monkeypatch):
    import placement.studies.report as report

    seen = []
    real = report.write_report

    def spy(rows, spec, out, **kw):
        with pytest.raises(StoreError):
            RunLog(Path(out) / "runs.jsonl").open()
        seen.append(True)
        return real(rows, spec, out, **kw)

    monkeypatch.setattr(report, "write_report", spy)
    _folder(tmp_path)
    assert seen == [True]


def test_concurrent_reports_all_succeed(tmp_path):
    out, _spec = _folder(tmp_path)
    errors = []

    def one():
        try:
            rebuild_report(out, figures=False)
        except Exception as e:  # noqa: BLE001 - collected and asserted below
            errors.append(e)

    threads = [threading.Thread(target=one) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]


def test_atomic_writes_of_one_path_never_share_a_temporary(tmp_path):
    target = tmp_path / "f.txt"
    errors = []

    def writer(i):
        try:
            for _ in range(30):
                atomic_write(target, f"{i}\n" * 1000)
        except Exception as e:  # noqa: BLE001
            errors.append(e)

    threads = [threading.Thread(target=writer, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    text = target.read_text()
    assert len(set(text.splitlines())) == 1 and len(text.splitlines()) == 1000


def test_json_ready_is_one_cleaner_for_numpy_enums_and_nonfinite():
    from placement.camera import Camera
    from placement.solvers.base import Status

    got = json_ready(
        {1: np.float64("nan"), "a": (np.int64(3), np.bool_(True)), "s": Status.OPTIMAL,
         "c": Camera(1.0, 2.0, 3.0, 90.0, float("inf")), "arr": np.array([1.5, np.inf])}
    )
    assert got["1"] is None and got["a"] == [3, True] and got["s"] == "optimal"
    assert got["arr"] == [1.5, None] and got["c"]["x"] == 1.0
    json.dumps(got, allow_nan=False)


# ---------------------------------------------------------------------- the simplicity test
def _random_polygon(rng, k: int) -> np.ndarray:
    kind = rng.integers(3)
    if kind == 0:  # lattice points: many touching vertices and collinear edges
        return rng.integers(0, 5, size=(k, 2)).astype(float)
    if kind == 1:  # star-shaped, hence simple, with random radii
        a = np.sort(rng.uniform(0, 2 * np.pi, k))
        r = rng.uniform(0.5, 1.0, k)
        return np.c_[r * np.cos(a), r * np.sin(a)]
    return rng.uniform(0, 1, size=(k, 2))


def test_fast_simplicity_test_agrees_with_every_pair_of_edges():
    rng = np.random.default_rng(15)
    n_simple = n_not = 0
    for _ in range(1500):
        v = _random_polygon(rng, int(rng.integers(3, 14)))
        if np.any(np.all(v == np.roll(v, -1, axis=0), axis=1)):
            continue
        want = polygon_self_intersects_bruteforce(v)
        assert _self_intersects_indexed(v) == want, v.tolist()  # the path of k > 64
        assert polygon_self_intersects(v) == want
        n_not += want
        n_simple += not want
    assert n_simple > 100 and n_not > 100  # both answers were exercised


def test_simplicity_test_scales_to_10_5_vertices():
    k = 100_000
    a = np.linspace(0, 2 * np.pi, k, endpoint=False)
    v = np.c_[np.cos(a), np.sin(a)]
    assert not polygon_self_intersects(v)
    w = v.copy()
    w[[1, k // 2]] = w[[k // 2, 1]]  # two far spikes: crossings
    assert polygon_self_intersects(w)


# ---------------------------------------------------------------------- under a memory ceiling
HOGS = {
    "wind-cap": SMALL_HW,
    "headings": document(placement="[placement]\nheadings = 100000000\n"),
    "cells": document(region=R.format(xmax="1e5", ymax="1e5", cell=1.0), obstacles=None),
}


def test_memory_hogs_are_refused_under_a_ceiling(tmp_path):
    for name, text in HOGS.items():
        (tmp_path / f"{name}.toml").write_text(text)
    argv_all = [["evaluate", str(tmp_path / f"{name}.toml")] for name in HOGS]
    # one interpreter for all three: each main() returns, the ceiling holds for all
    code = (
        "import resource, sys\n"
        "lim = int(3 * 2**30)\n"
        "resource.setrlimit(resource.RLIMIT_AS, (lim, lim))\n"
        "from placement.studies.cli import main\n"
        f"print([main(a) for a in {argv_all!r}])\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.strip().splitlines()[-1] == "[2, 2, 2]", proc.stderr[-2000:]
    assert "internal error" not in proc.stderr and "MemoryError" not in proc.stderr


def test_fast_rasterisation_agrees_with_point_in_polygon():
    # vertices on half- and quarter-cell lattices put many centres exactly on edges
    import shapely

    from placement.floorplan import _BOUNDARY_TOL, _polygon_mask, point_in_polygon
    from placement.grid import Grid

    rng = np.random.default_rng(7)
    n_boundary = 0
    for t in range(400):
        h = float(rng.choice([1.0, 0.5, 0.25]))
        grid = Grid.from_extent(0.0, 6.0, 0.0, 6.0, h)
        k = int(rng.integers(3, 10))
        step = (0.5, 0.25, None)[t % 3]
        if step is None:
            v = rng.uniform(0.0, 6.0, size=(k, 2))
        else:
            v = rng.integers(0, int(6 / step) + 1, size=(k, 2)) * step
        if np.any(np.all(v == np.roll(v, -1, axis=0), axis=1)):
            continue
        X, Y = grid.centres()
        tol = _BOUNDARY_TOL * grid.cell
        want = point_in_polygon(X, Y, v, tol=tol)
        n_boundary += int(np.sum(shapely.intersects_xy(shapely.LinearRing(v), X, Y)))
        assert np.array_equal(_polygon_mask(grid, v), want), (h, v.tolist())
    assert n_boundary > 50  # the on-boundary rule was exercised


def test_evaluate_of_small_polygons_does_not_import_shapely():
    # shapely serves polygons of more than 64 vertices only: `placement evaluate office`
    # must not pay for it (built-in polygons are small)
    code = (
        "import sys\nfrom studies.cli import main\n"
        "assert main(['evaluate', 'office', '--json']) == 0\n"
        "print('shapely' in sys.modules, file=sys.stderr)\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stderr.strip().splitlines()[-1] == "False"


@pytest.mark.parametrize("flag", ["--out", "--history"])
def test_read_only_folder_is_refused_before_any_work(tmp_path, capsys, monkeypatch, flag):
    # the folder refuses new files (as a read-only mount would, even for root); the check
    # must come before the solver is even built, so the optimisation is never thrown away
    import placement.io
    import placement.solvers.registry

    def refuse(*_a, **_k):
        raise OSError(errno.EROFS, "Read-only file system")

    def no_work(*_a, **_k):
        raise AssertionError("the solver was built before the output path was checked")

    monkeypatch.setattr(placement.io.tempfile, "mkstemp", refuse)
    monkeypatch.setattr(placement.solvers.registry, "create", no_work)
    name = "o.png" if flag == "--out" else "h.csv"
    argv = ["optimise", "tiny-corridor", "--solver", "random", flag, str(tmp_path / name)]
    assert main(argv) == 2
    out, err = capsys.readouterr()
    assert out == "" and flag in err and "not writable" in err and "Read-only" in err
