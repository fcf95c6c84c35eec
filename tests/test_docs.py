"""docs/ stays true: links resolve, examples load, every key, flag and option is documented."""

from __future__ import annotations

import contextlib
import io
import json
import re
import subprocess
import tempfile
import tomllib
from pathlib import Path

import pandas as pd
import pytest

from placement.errors import ScenarioError
from placement.objective import Evaluator
from placement.scenario_io import parse_scenario
from placement.solvers import registry
from placement.studies.cli import main
from placement.studies.runner import run_study
from placement.studies.spec import SWEEP_AXES, TOP_KEYS, StudyError, parse_study

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
PAGES = ("model", "scenario-format", "study-format", "cli", "solvers", "architecture")
MODEL_SECTIONS = (
    "§1 The question",
    "§2 Grid",
    "§3 Cameras and scope",
    "§4 Exposure model",
    "§5 Headwind model",
    "§6 Objective and gain",
    "§7 Candidates",
    "§8 How each solver relates to the model",
)


def _text(name: str) -> str:
    return (DOCS / f"{name}.md").read_text(encoding="utf-8")


def _slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    s = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return s.replace(" ", "-")


def _anchors(text: str) -> set[str]:
    return {_slug(m.group(1)) for m in re.finditer(r"^#+ (.+)$", text, re.M)}


def _code_spans(text: str) -> set[str]:
    return set(re.findall(r"`([^`\n]+)`", text))


def _toml_block(text: str, after: str) -> str:
    m = re.search(re.escape(after) + r".*?```toml\n(.*?)```", text, re.S)
    assert m, f"no TOML block after {after!r}"
    return m.group(1)


# ------------------------------------------------------------------ structure
def test_every_page_exists_and_the_old_contract_is_gone():
    for name in PAGES:
        assert (DOCS / f"{name}.md").is_file(), name
    assert not (DOCS / "internal-api.md").exists()
    assert (ROOT / "LICENSE").read_text().startswith("MIT License")


def test_model_sections_are_numbered_once_in_order():
    headings = re.findall(r"^## (§\d+ .+)$", _text("model"), re.M)
    assert tuple(headings) == MODEL_SECTIONS


# Words that would point outside the repository, at the files the model was first written
# in. Spelled in pieces so that this file does not match its own pattern.
_OUTSIDE_WORDS = ("SP" "EC", "DE" "SIGN", "NO" "TES")
OUTSIDE = re.compile("|".join([r"\.\./" + "shared", *(rf"\b{w}\b" for w in _OUTSIDE_WORDS)]))
# "docs/model.md §2", "model.md §2, §3 and §4", "docs/model.md §4 + §6": every § after the name
MODEL_CITATION = re.compile(r"model\.md((?:[ ,;:+\-]*(?:and |or )?§\d+)+)")


def _tracked_text_files() -> list[Path]:
    """The repository's files (tracked by git when it is a checkout), without ``reports/``."""
    try:
        out = subprocess.run(
            ["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True, text=True
        ).stdout
        names = [n for n in out.split("\0") if n]
    except (OSError, subprocess.CalledProcessError):
        skip = {".git", "reports", "__pycache__", ".pytest_cache", ".ruff_cache"}
        names = [
            str(f.relative_to(ROOT))
            for f in ROOT.rglob("*")
            if f.is_file()
            and not skip.intersection(f.relative_to(ROOT).parts)
            and not any(part.endswith(".egg-info") for part in f.parts)
        ]
    files = []
    for name in names:
        if name.split("/", 1)[0] == "reports":
            continue
        f = ROOT / name
        if f.is_file() and b"\0" not in f.read_bytes()[:8192]:
            files.append(f)
    return files


def test_no_file_refers_to_anything_outside_the_repository():
    files = _tracked_text_files()
    assert any(f.name == "paths.py" for f in files) and any(f.suffix == ".md" for f in files)
    hits = [
        f"{f.relative_to(ROOT)}:{i}: {line.strip()}"
        for f in files
        for i, line in enumerate(f.read_text(encoding="utf-8", errors="replace").splitlines(), 1)
        if OUTSIDE.search(line)
    ]
    assert not hits, "references outside the repository:\n" + "\n".join(hits)


def test_the_citation_patterns_catch_what_they_should():
    assert OUTSIDE.search("see " + "SP" "EC" + " 4") and OUTSIDE.search("../" "shared/x.md")
    assert not OUTSIDE.search("spec_reference.py, a study spec, SPECTRAL")
    groups = MODEL_CITATION.findall("docs/model.md §2, §3 and §4; model.md §7.")
    found = [re.findall(r"§(\d+)", g) for g in groups]
    assert found == [["2", "3", "4"], ["7"]]


def test_every_cited_model_section_exists():
    numbers = {re.match(r"§(\d+)", s).group(1) for s in MODEL_SECTIONS}
    cited: dict[str, list[str]] = {}
    for f in _tracked_text_files():
        for i, line in enumerate(f.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
            for group in MODEL_CITATION.findall(line):
                for n in re.findall(r"§(\d+)", group):
                    cited.setdefault(n, []).append(f"{f.relative_to(ROOT)}:{i}")
    assert len(cited) >= 7 and sum(map(len, cited.values())) > 50  # the pass cited them all
    wrong = {n: where for n, where in cited.items() if n not in numbers}
    assert not wrong, f"docs/model.md has no such section: {wrong}"


@pytest.mark.parametrize("page", ["README", *PAGES])
def test_links_resolve_to_files_and_anchors_inside_the_repository(page):
    path = ROOT / "README.md" if page == "README" else DOCS / f"{page}.md"
    text = path.read_text(encoding="utf-8")
    links = re.findall(r"\]\(([^)\s]+)\)", text)
    assert links or page == "architecture"
    for link in links:
        assert "://" not in link or link.startswith("https://"), link
        if "://" in link:
            continue
        target, _, anchor = link.partition("#")
        file = (path.parent / target).resolve() if target else path
        assert file.is_relative_to(ROOT), f"{page}: {link} leaves the repository"
        assert file.exists(), f"{page}: {link} does not exist"
        if anchor:
            assert anchor in _anchors(file.read_text(encoding="utf-8")), f"{page}: {link}"


# ------------------------------------------------------------------ examples
def test_the_complete_scenario_example_loads_and_scores_as_stated():
    text = _text("scenario-format")
    data = tomllib.loads(_toml_block(text, "## A complete example"))
    ev = Evaluator(parse_scenario(data, source="scenario-format.md"))
    stated = re.search(r"gives `J = ([\d.]+)`.*?`J1 = ([\d.]+)`", text, re.S)
    assert stated
    assert round(ev.evaluate(()).objective, 4) == float(stated.group(1))
    assert round(ev.J1, 4) == float(stated.group(2))
    # the headwind variant replaces [model] and loads too
    head = _toml_block(text, "For the headwind model")
    data["model"] = tomllib.loads(head)["model"]
    assert parse_scenario(data).model.kind == "headwind"


def test_the_study_example_parses():
    spec = parse_study(tomllib.loads(_toml_block(_text("study-format"), "## An example")))
    labels = spec.labels()
    assert "SA (paper)" in labels and "SA t0=0.05" in labels and "SA t0=0.2" in labels


# ------------------------------------------------------------------ completeness
def _valid_keys(data: dict, table: str) -> list[str]:
    """The keys the loader accepts in one table, read from its unknown-key message."""
    with pytest.raises(ScenarioError, match="valid keys: ") as info:
        parse_scenario(data)
    assert f"in [{table}]" in str(info.value) or table == "top"
    return [k.strip() for k in str(info.value).split("valid keys: ")[1].split(",")]


def _tiny() -> dict:
    return {
        "region": {"xmin": 0, "xmax": 4, "ymin": 0, "ymax": 4, "cell": 1},
        "pairs": [{"start": [0.5, 0.5], "target": [3.5, 3.5]}],
    }


@pytest.mark.parametrize(
    ("table", "patch"),
    [
        ("top", lambda d: d.update(zzz=1)),
        ("region", lambda d: d["region"].update(zzz=1)),
        (
            "obstacles[0]",
            lambda d: d.update(obstacles=[{"polygon": [[1, 1], [2, 1], [2, 2]], "zzz": 1}]),
        ),
        ("floorplan", lambda d: d.update(floorplan={"image": "x.png", "zzz": 1})),
        ("model", lambda d: d.update(model={"zzz": 1})),
        ("pairs[0]", lambda d: d["pairs"][0].update(zzz=1)),
        ("camera_defaults", lambda d: d.update(camera_defaults={"zzz": 1})),
        ("camera_types[0]", lambda d: d.update(camera_types=[{"name": "a", "zzz": 1}])),
        ("cameras[0]", lambda d: d.update(cameras=[{"x": 1, "y": 1, "heading": 0, "zzz": 1}])),
        ("placement", lambda d: d.update(placement={"zzz": 1})),
    ],
)
def test_every_scenario_key_is_documented(table, patch):
    data = _tiny()
    patch(data)
    spans = _code_spans(_text("scenario-format"))
    keys = _valid_keys(data, table)
    assert keys
    missing = [
        k for k in keys if k not in spans and f"[{k}]" not in spans and f"[[{k}]]" not in spans
    ]
    assert not missing, (
        f"scenario keys of [{table}] missing from docs/scenario-format.md: {missing}"
    )


def test_every_study_key_and_sweep_axis_is_documented():
    spans = _code_spans(_text("study-format"))
    missing = [k for k in (*TOP_KEYS, *SWEEP_AXES) if k not in spans]
    assert not missing, f"study keys missing from docs/study-format.md: {missing}"
    # and the document's list is not a superset invented by hand: an unknown key is refused
    with pytest.raises(StudyError, match="unknown key"):
        parse_study({"name": "x", "zzz": 1})


def _help(argv) -> str:
    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 0
    return out.getvalue()


def test_every_subcommand_and_flag_is_documented():
    text = _text("cli")
    subcommands = re.search(r"\{([a-z,]+)\}", _help(["--help"])).group(1).split(",")
    assert {"scenarios", "evaluate", "show", "optimise", "study", "report"} <= set(subcommands)
    for sub in subcommands:
        if sub == "optimize":  # the alias
            continue
        assert f"## `placement {sub}" in text, f"no section for placement {sub}"
        section = text.split(f"## `placement {sub}", 1)[1].split("\n## ", 1)[0]
        flags = set(re.findall(r"(?<![\w-])(--[a-z][a-z-]*|-[a-z])\b", _help([sub, "--help"])))
        flags -= {"-h", "--help"}
        missing = sorted(f for f in flags if f not in section)
        assert not missing, f"flags of placement {sub} missing from docs/cli.md: {missing}"


def test_the_json_keys_of_evaluate_and_optimise_are_documented():
    text = _text("cli")
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["evaluate", "office", "--json"]) == 0
    evaluate = json.loads(out.getvalue())
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["optimise", "tiny-corridor", "--solver", "pathbb", "--json"]) == 0
    optimise = json.loads(out.getvalue())
    spans = _code_spans(text)
    keys = {*evaluate, *evaluate["pairs"][0], *evaluate["cameras"][0], *optimise}
    assert {"J_none", "installed_gain", "bound", "gap"} <= keys
    missing = sorted(k for k in keys if k not in spans)
    assert not missing, f"JSON keys missing from docs/cli.md: {missing}"


def test_every_solver_and_option_is_documented():
    text = _text("solvers")
    for d in registry.describe():
        if not registry.get(d["name"]).__module__.startswith("placement.solvers."):
            continue  # a fake that another test module registered, not a shipped solver
        head = f"## `{d['name']}`"
        assert head in text, f"no section for solver {d['name']}"
        section = text.split(head, 1)[1].split("\n## ", 1)[0]
        missing = [o for o in d["options"] if f"`{o}`" not in section]
        assert not missing, f"options of {d['name']} missing from docs/solvers.md: {missing}"


def test_every_output_column_of_a_study_is_documented():
    spec = parse_study(
        {
            "name": "docs",
            "scenarios": ["tiny-corridor"],
            "seeds": 2,
            "budget": 10,
            "sweep": {"eta": [2.0]},
            "solvers": [{"name": "random"}, {"name": "sa", "t0": 0.1}],
        }
    )
    with tempfile.TemporaryDirectory() as out:
        run_study(spec, out, executor="serial", progress=False, figures=False)
        runs = pd.read_csv(Path(out) / "runs.csv").columns
        summary = pd.read_csv(Path(out) / "summary.csv").columns
        row = json.loads((Path(out) / "runs.jsonl").read_text().splitlines()[0])
    spans = _code_spans(_text("study-format"))
    generic = {"sweep.eta": "sweep.<axis>", "param.t0": "param.<name>"}
    names = {generic.get(c, c) for c in (*runs, *summary)} | set(row)
    missing = sorted(c for c in names if c not in spans)
    assert not missing, f"study output columns missing from docs/study-format.md: {missing}"
