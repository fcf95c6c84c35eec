"""Study files: validation errors name file and key; expansion counts; stable run keys."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from placement.errors import PlacementInputError
from placement.studies.spec import RunSpec, StudyError, load_study, parse_study

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ("smoke", "paper", "compare", "tune-eta", "tune-schedule")

BASE = """
name = "t"
scenarios = ["tiny-corridor"]
seeds = 2
budget = 50

[[solvers]]
name = "random"
"""


def write(tmp_path, text, name="study.toml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text), encoding="utf-8")
    return p


def base(**top):
    d = {
        "name": "t",
        "scenarios": ["tiny-corridor"],
        "seeds": 2,
        "budget": 50,
        "solvers": [{"name": "random"}],
    }
    d.update(top)
    return d


# ---------------------------------------------------------------------- validation
@pytest.mark.parametrize(
    "text, key, words",
    [
        ("colour = 1\n" + BASE, "colour", "unknown key"),
        (BASE.replace("budget = 50", 'budget = "many"'), "budget", "integer"),
        (BASE.replace("budget = 50", "budget = -1"), "budget", "positive"),
        (BASE.replace("seeds = 2", "seeds = 0"), "seeds", "at least 1"),
        (BASE.replace("seeds = 2", "seeds = []"), "seeds", "empty"),
        (BASE.replace("seeds = 2", "seeds = [1, 1]"), "seeds", "twice"),
        (BASE.replace("seeds = 2", "seeds = [0, -3]"), "seeds[1]", "non-negative"),
        (BASE.replace("seeds = 2", "seeds = 2.5"), "seeds", "count"),
        (
            BASE.replace('name = "random"', 'name = "no-such-solver"'),
            "solvers[0].name",
            "unknown solver",
        ),
        (BASE + "bogus_option = 3\n", "solvers[0].bogus_option", "bogus_option"),
        (BASE + "[sweep]\neta = []\n", "sweep.eta", "empty axis"),
        (BASE + "[sweep]\nspeed_of_light = [1]\n", "sweep.speed_of_light", "unknown axis"),
        (BASE + "[sweep]\neta = [1.0, 1]\n", "sweep.eta", "twice"),
        (BASE + '[sweep]\neta = ["high"]\n', "sweep.eta[0]", "number"),
        (BASE + "[sweep]\ncount = [1, 2.5]\n", "sweep.count[1]", "integer"),
        (BASE + '[sweep]\nbackend = ["dijkstra9"]\n', "sweep.backend[0]", "unknown backend"),
        (BASE + "space = []\n", "solvers[0].space", "empty axis"),
        (
            BASE.replace('["tiny-corridor"]', '["no-such-scenario"]'),
            "scenarios[0]",
            "unknown built-in",
        ),
        (BASE.replace('["tiny-corridor"]', '["missing/plan.toml"]'), "scenarios[0]", "not found"),
        (BASE.replace('["tiny-corridor"]', "[]"), "scenarios", "non-empty"),
        (BASE + 'backend = "warp"\n', "solvers[0].backend", "unknown option"),
        (
            BASE.replace("budget = 50", 'budget = 50\nbackend = "warp"'),
            "backend",
            "unknown backend",
        ),
    ],
)
def test_bad_study_names_file_and_key(tmp_path, text, key, words):
    path = write(tmp_path, text)
    with pytest.raises(StudyError) as ei:
        load_study(path)
    e = ei.value
    assert isinstance(e, PlacementInputError)
    assert str(path) in str(e)
    assert e.key == key, str(e)
    assert f"key '{key}'" in str(e)
    assert words.lower() in str(e).lower(), str(e)


def test_missing_required_keys_and_broken_toml(tmp_path):
    with pytest.raises(StudyError, match="key 'solvers'"):
        load_study(write(tmp_path, BASE.split("[[solvers]]")[0]))
    with pytest.raises(StudyError, match="key 'budget'"):
        load_study(write(tmp_path, BASE.replace("budget = 50", "")))
    with pytest.raises(StudyError, match="not valid TOML"):
        load_study(write(tmp_path, BASE + "[[[\n"))
    with pytest.raises(StudyError, match="cannot read"):
        load_study(tmp_path / "absent.toml")


def test_duplicate_solver_entries_are_rejected():
    with pytest.raises(StudyError, match="same run|label"):
        parse_study(base(solvers=[{"name": "random"}, {"name": "random"}]))


def test_scenario_paths_resolve_beside_the_study_file(tmp_path):
    src = Path(__import__("placement.scenarios", fromlist=["x"]).builtin_path("tiny-corridor"))
    (tmp_path / "plans").mkdir()
    (tmp_path / "plans" / "hall.toml").write_text(src.read_text())
    path = write(tmp_path, BASE.replace('["tiny-corridor"]', '["plans/hall.toml"]'))
    spec = load_study(path)
    assert spec.scenarios == ("plans/hall.toml",)  # as given: keys do not depend on the checkout
    assert Path(spec.scenario_sources[0]) == (tmp_path / "plans" / "hall.toml").resolve()


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_studies_parse(name):
    # solver names are checked where every solver is registered; coverage may still be missing
    spec = load_study(ROOT / "studies" / f"{name}.toml", check_solvers=False)
    assert spec.name == name
    assert len(spec.expand()) > 0


def test_smoke_study_checks_against_the_registry():
    spec = load_study(ROOT / "studies" / "smoke.toml")
    assert spec.labels() == ["SA", "random search", "greedy"]


# ---------------------------------------------------------------------- expansion
def test_expansion_counts_and_deterministic_solvers():
    spec = parse_study(
        base(
            scenarios=["tiny-corridor", "paper-20"],
            seeds=3,
            sweep={"eta": [0.5, 2.0], "count": [1, 2, 3]},
            solvers=[
                {"name": "sa", "label": "SA", "t0": [0.05, 0.2], "schedule": "linear"},
                {"name": "greedy"},
            ],
        )
    )
    runs = spec.expand()
    points = 2 * 2 * 3
    assert len(runs) == points * (2 * 3 + 1)
    greedy = [r for r in runs if r.solver == "greedy"]
    assert len(greedy) == points and all(r.seed is None for r in greedy)
    sa = [r for r in runs if r.solver == "sa"]
    assert sorted({r.seed for r in sa}) == [0, 1, 2]
    assert {r.label for r in sa} == {"SA (t0=0.05)", "SA (t0=0.2)"}
    assert all(r.params["schedule"] == "linear" for r in sa)
    assert len({r.key for r in runs}) == len(runs)
    assert spec.labels() == ["SA (t0=0.05)", "SA (t0=0.2)", "greedy"]


def test_seed_list_label_template_and_solver_budget_axis():
    spec = parse_study(
        base(
            seeds=[7, 11],
            solvers=[
                {
                    "name": "sa",
                    "label": "SA t0={t0} M={budget}",
                    "t0": [0.1, 0.3],
                    "budget": [10, 20],
                }
            ],
        )
    )
    runs = spec.expand()
    assert len(runs) == 2 * 2 * 2
    assert {r.seed for r in runs} == {7, 11}
    assert {r.budget for r in runs} == {10, 20}
    assert "SA t0=0.1 M=20" in {r.label for r in runs}
    with pytest.raises(StudyError, match="label"):  # a template that hides an axis is ambiguous
        parse_study(
            base(solvers=[{"name": "sa", "label": "SA {t0}", "t0": [0.1], "budget": [1, 2]}])
        )


def test_scalar_sweep_value_is_a_one_point_axis_and_ints_become_floats():
    a = parse_study(base(sweep={"eta": 2})).expand()
    b = parse_study(base(sweep={"eta": [2.0]})).expand()
    assert [r.key for r in a] == [r.key for r in b]
    assert a[0].sweep == {"eta": 2.0}


# ---------------------------------------------------------------------- keys and generators
def test_key_is_sha256_of_canonical_json():
    run = parse_study(base(sweep={"eta": [1.5]})).expand()[0]
    payload = {
        "backend": None,
        "budget": 50,
        "params": {},
        "scenario": "tiny-corridor",
        "seed": 0,
        "solver": "random",
        "sweep": {"eta": 1.5},
    }
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"))
    assert run.key == hashlib.sha256(text.encode()).hexdigest()


def test_key_changes_with_every_parameter_but_not_the_label():
    r = parse_study(base()).expand()[0]
    changed = [
        RunSpec(**{**r.__dict__, "seed": 1}),
        RunSpec(**{**r.__dict__, "budget": 51}),
        RunSpec(**{**r.__dict__, "backend": "dijkstra4"}),
        RunSpec(**{**r.__dict__, "sweep": {"eta": 1.0}}),
        RunSpec(**{**r.__dict__, "params": {"space": "candidates"}}),
        RunSpec(**{**r.__dict__, "scenario": "paper-20"}),
        RunSpec(**{**r.__dict__, "solver": "sa"}),
    ]
    assert len({c.key for c in changed} | {r.key}) == len(changed) + 1
    assert RunSpec(**{**r.__dict__, "label": "other", "study": "x"}).key == r.key


def test_keys_and_generators_are_the_same_in_another_process():
    spec = parse_study(base(seeds=3, sweep={"eta": [0.5, 2.0]}))
    here = [(r.key, r.rng().integers(0, 2**62, 3).tolist()) for r in spec.expand()]
    code = textwrap.dedent(
        """
        import json, sys
        from placement.studies.spec import parse_study
        d = json.loads(sys.argv[1])
        print(json.dumps([(r.key, r.rng().integers(0, 2**62, 3).tolist())
                          for r in parse_study(d).expand()]))
        """
    )
    data = base(seeds=3, sweep={"eta": [0.5, 2.0]})
    out = subprocess.run(
        [sys.executable, "-c", code, json.dumps(data)],
        capture_output=True,
        text=True,
        check=True,
        cwd=ROOT,
        env={**__import__("os").environ, "PYTHONHASHSEED": "12345"},
    )
    there = [tuple(x) for x in json.loads(out.stdout)]
    assert there == [(k, v) for k, v in here]


def test_generator_depends_on_the_key_only():
    runs = parse_study(base(seeds=2)).expand()
    a, b = runs
    assert np.array_equal(a.rng().random(5), a.rng().random(5))
    assert not np.array_equal(a.rng().random(5), b.rng().random(5))
    roundtrip = RunSpec.from_dict(json.loads(json.dumps(a.to_dict())))
    assert roundtrip.key == a.key


def test_exact_solvers_get_no_evaluation_budget_unless_their_entry_sets_one():
    from placement.studies.spec import parse_study

    spec = parse_study(
        {
            "name": "b",
            "scenarios": ["tiny-corridor"],
            "seeds": 2,
            "budget": 50,
            "solvers": [
                {"name": "sa"},
                {"name": "pathbb"},
                {"name": "milp", "budget": 30},
            ],
        }
    )
    budgets = {(r.solver, r.seed): r.budget for r in spec.expand()}
    assert budgets == {("sa", 0): 50, ("sa", 1): 50, ("pathbb", None): None, ("milp", None): 30}
