"""``placement optimise --stride/--headings/--mount``: each flag is the key written in the file."""

from __future__ import annotations

import json
import re

import pytest

from placement.scenario import load
from placement.scenarios import builtin_path
from placement.solvers.space import generate_candidates
from placement.studies.cli import main

BASE = builtin_path("tiny-corridor").read_text(encoding="utf-8")
# tiny-corridor's own rules: stride 1, 4 headings, on the walls
assert re.search(r"stride = 1\nheadings = 4\nmount = \"walls\"", BASE)


def _with_rules(tmp_path, name: str, stride, headings, mount) -> str:
    """tiny-corridor with its ``[placement]`` rules rewritten in the file itself."""
    text = re.sub(
        r"stride = 1\nheadings = 4\nmount = \"walls\"",
        f"stride = {json.dumps(stride)}\nheadings = {json.dumps(headings)}\n"
        f"mount = {json.dumps(mount)}",
        BASE,
    )
    path = tmp_path / f"{name}.toml"
    path.write_text(text, encoding="utf-8")
    return str(path)


def _optimise(capsys, *argv):
    code = main(["optimise", *argv, "--json"])
    out = capsys.readouterr()
    if code != 0:
        return code, out.err
    got = json.loads(out.out)
    got.pop("wall_s")  # the only field that depends on the clock
    return code, got


RUNS = [
    ("greedy",),  # deterministic over the candidate set: K evaluations in round 1
    ("random", "--space", "candidates", "--budget", "25", "--seed", "4"),
    ("sa", "--budget", "40", "--seed", "2"),  # continuous: the mount rule decides the poses
]


@pytest.mark.parametrize("run", RUNS, ids=[r[0] for r in RUNS])
def test_flags_equal_the_same_rules_written_in_the_file(tmp_path, capsys, run):
    solver, *rest = run
    written = _with_rules(tmp_path, "written", 2, 8, "free")
    flags = ["--stride", "2", "--headings", "8", "--mount", "free"]
    base = builtin_path("tiny-corridor")
    code_f, by_flags = _optimise(capsys, str(base), "--solver", solver, *rest, *flags)
    code_w, by_file = _optimise(capsys, written, "--solver", solver, *rest)
    code_b, untouched = _optimise(capsys, str(base), "--solver", solver, *rest)
    assert code_f == code_w == code_b == 0
    assert by_flags == by_file
    assert by_flags != untouched  # the flags did change the rules the run used


def test_flags_give_the_candidates_of_the_file(tmp_path, capsys):
    written = load(_with_rules(tmp_path, "written", 3, 2, "free"))
    from_file = generate_candidates(written)
    base = load("tiny-corridor")
    assert generate_candidates(base) != from_file
    # greedy's first round evaluates every candidate once, so its count of evaluations is
    # the number of candidates, and its history lists them in order
    hist_f, hist_w = tmp_path / "f.csv", tmp_path / "w.csv"
    flags = ["--stride", "3", "--headings", "2", "--mount", "free", "--cameras", "1"]
    code, by_flags = _optimise(
        capsys, "tiny-corridor", "--solver", "greedy", *flags, "--history", str(hist_f)
    )
    assert code == 0
    assert by_flags["evaluations"] == len(from_file)
    code, by_file = _optimise(
        capsys, written.source, "--solver", "greedy", "--cameras", "1", "--history", str(hist_w)
    )
    assert code == 0 and by_file["evaluations"] == len(from_file)
    assert hist_f.read_text() == hist_w.read_text()
    placed = [c for c in by_flags["cameras"] if not c.get("fixed")]
    assert len(placed) == 1
    assert (placed[0]["x"], placed[0]["y"], placed[0]["heading"]) in {
        (c.x, c.y, c.heading) for c in from_file
    }


@pytest.mark.parametrize(
    "flag, value",
    [
        ("--stride", "0"),
        ("--stride", "-2"),
        ("--stride", "1.5"),
        ("--stride", "two"),
        ("--headings", "0"),
        ("--headings", "2.5"),
        ("--headings", "true"),
        ("--mount", "ceiling"),
        ("--mount", "3"),
    ],
)
def test_a_bad_value_is_exit_2_naming_the_flag(capsys, flag, value):
    code = main(["optimise", "tiny-corridor", "--solver", "greedy", flag, value, "--json"])
    out = capsys.readouterr()
    assert code == 2
    assert out.out == ""
    assert flag in out.err
    assert "Traceback" not in out.err


@pytest.mark.parametrize(
    "flag, value, key",
    [("--stride", "0", "stride"), ("--headings", "0", "headings"), ("--mount", "roof", "mount")],
)
def test_a_bad_flag_says_what_the_loader_says_of_the_key(tmp_path, capsys, flag, value, key):
    rules = {"stride": 1, "headings": 4, "mount": "walls"}
    rules[key] = int(value) if value.isdigit() else value
    written = _with_rules(tmp_path, "bad", rules["stride"], rules["headings"], rules["mount"])
    assert main(["optimise", written, "--solver", "greedy"]) == 2
    file_err = capsys.readouterr().err
    assert main(["optimise", "tiny-corridor", "--solver", "greedy", flag, value]) == 2
    flag_err = capsys.readouterr().err
    reason = file_err.split(f"key 'placement.{key}': ", 1)[1]
    assert flag_err.endswith(reason)


def test_headings_exact_goes_where_the_files_value_goes(tmp_path, capsys):
    # whatever the loader makes of `headings = "exact"`, the flag gets the same answer
    written = _with_rules(tmp_path, "exact", 1, "exact", "walls")
    code_w, by_file = _optimise(capsys, written, "--solver", "greedy")
    code_f, by_flags = _optimise(
        capsys, "tiny-corridor", "--solver", "greedy", "--headings", "exact"
    )
    assert code_w == code_f
    if code_w == 0:
        assert by_flags == by_file
    else:
        assert code_w == 2
        reason = by_file.split("key 'placement.headings': ", 1)[1]
        assert by_flags.startswith("placement: error: --headings")
        assert by_flags.endswith(reason)
