"""The command-line contract (docs/cli.md): output shapes, exit statuses, messages on bad input."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from placement.studies.cli import main
from tests.bad_scenarios import CASES


@pytest.mark.parametrize("case_id,text,key", CASES, ids=[c[0] for c in CASES])
def test_bad_scenarios_exit_2_naming_the_key(tmp_path, capsys, case_id, text, key):
    path = tmp_path / f"bad-{case_id}.toml"
    path.write_text(text)
    code = main(["evaluate", str(path), "--json"])
    out = capsys.readouterr()
    assert code == 2
    assert out.out == ""
    assert path.name in out.err
    assert key in out.err
    assert "Traceback" not in out.err


def test_missing_file_and_unknown_builtin(tmp_path, capsys):
    assert main(["evaluate", str(tmp_path / "nope.toml")]) == 2
    err = capsys.readouterr().err
    assert "nope.toml" in err
    assert main(["evaluate", "no-such-builtin"]) == 2
    assert "no-such-builtin" in capsys.readouterr().err


def test_subprocess_has_no_traceback_on_bad_input(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("name = 'x'\n[region\n")
    r = subprocess.run(
        [sys.executable, "-m", "placement.studies.cli", "evaluate", str(path)],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2
    assert r.stdout == ""
    assert "broken.toml" in r.stderr
    assert "Traceback" not in r.stderr


def test_scenarios_lists_builtins(capsys):
    from placement.scenarios import builtin_names

    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    for name in builtin_names():
        assert name in out
    for required in ("paper-20", "paper-one-camera", "office", "gallery", "concourse"):
        assert required in builtin_names()


def test_evaluate_json_shape(capsys):
    assert main(["evaluate", "paper-one-camera", "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    for key in ("objective", "gain", "backend", "pairs", "cameras"):
        assert key in got
    for row in got["pairs"]:
        assert set(row) >= {"start", "target", "value", "normalised"}
    assert got["objective"] == pytest.approx(
        sum(r["normalised"] for r in got["pairs"]) / len(got["pairs"])
    )


def test_evaluate_backend_override_and_table(capsys):
    assert main(["evaluate", "paper-20", "--backend", "dijkstra4"]) == 0
    out = capsys.readouterr().out
    assert "dijkstra4" in out and "objective" in out
    assert main(["evaluate", "paper-20", "--backend", "oum"]) == 2
    assert "oum" in capsys.readouterr().err


def test_show_writes_png(tmp_path, capsys):
    out = tmp_path / "fig" / "plan.png"
    assert main(["show", "paper-20", "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_evaluate_reports_what_the_installed_cameras_achieve(capsys):
    from dataclasses import replace

    from placement.objective import Evaluator
    from placement.scenario import load

    assert main(["evaluate", "office", "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    sc = load("office")
    bare = Evaluator(replace(sc, cameras=()))
    assert got["gain"] == 0.0  # docs/model.md §6: J0 keeps the fixed cameras
    assert got["J_none"] == pytest.approx(bare.J0, rel=1e-12)
    expected = (got["objective"] - bare.J0) / (bare.J1 - bare.J0)
    assert got["installed_gain"] == pytest.approx(expected, rel=1e-12)
    assert 0.0 < got["installed_gain"] < 1.0


def test_show_refine_overlays_the_refined_paths(tmp_path, capsys):
    out = tmp_path / "refined.png"
    assert main(["show", "paper-one-camera", "--refine", "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_unwritable_figure_format_is_bad_input_before_any_work(tmp_path, capsys):
    assert main(["show", "tiny-corridor", "--out", str(tmp_path / "x.txt")]) == 2
    err = capsys.readouterr().err
    assert "x.txt" in err and ".png" in err
    code = main(
        [
            "optimise",
            "tiny-corridor",
            "--solver",
            "random",
            "--budget",
            "2",
            "--out",
            str(tmp_path / "y.nope"),
            "--json",
        ]
    )
    out = capsys.readouterr()
    assert code == 2 and out.out == "" and "y.nope" in out.err


def test_figures_get_the_ordinary_file_mode(tmp_path, capsys):
    import os
    import stat

    out = tmp_path / "plan.png"
    assert main(["show", "tiny-corridor", "--out", str(out)]) == 0
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(out.stat().st_mode) == 0o666 & ~umask


def _blas_threads() -> set[int]:
    from threadpoolctl import threadpool_info

    return {d["num_threads"] for d in threadpool_info() if d.get("user_api") == "blas"}


@pytest.fixture
def two_blas_threads():
    # a known starting point whatever the machine: NumPy's BLAS on two threads
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=2):
        if _blas_threads() != {2}:
            pytest.skip("this BLAS cannot be set to two threads")
        yield


def test_commands_run_one_blas_thread_and_restore_the_setting(monkeypatch, two_blas_threads):
    # a command does the arithmetic of a study worker (one BLAS thread): the polish's small
    # matrix products gain nothing from more, and cost 1.7x the CPU time on two cores
    import placement.studies.cli as cli

    seen = []
    monkeypatch.setattr(cli, "cmd_scenarios", lambda args: seen.append(_blas_threads()) or 0)
    for name in cli.THREAD_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    assert main(["scenarios"]) == 0
    assert seen == [{1}]
    assert _blas_threads() == {2}


@pytest.mark.parametrize("name", ["OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"])
def test_a_thread_count_the_user_set_is_left_alone(monkeypatch, two_blas_threads, name):
    import placement.studies.cli as cli

    seen = []
    monkeypatch.setattr(cli, "cmd_scenarios", lambda args: seen.append(_blas_threads()) or 0)
    for other in cli.THREAD_VARIABLES:
        monkeypatch.delenv(other, raising=False)
    monkeypatch.setenv(name, "2")
    assert main(["scenarios"]) == 0
    assert seen == [{2}]
