"""Property-based fuzzing of the scenario loader, the study loader and the command line.

Every generated input, however malformed, must be accepted or refused as bad input: the
loaders return or raise ``PlacementInputError``; the command line exits 0 or 2, never 1.
Each example runs under a memory ceiling (``tracemalloc`` peak, which numpy reports too)
and a time ceiling (``signal.alarm``): both are generous bounds on runaway work, not
measurements. ``max_examples`` keeps the whole file to well under a minute.
"""

from __future__ import annotations

import contextlib
import io
import os
import signal
import string
import tempfile
import tracemalloc
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from placement.errors import PlacementInputError
from placement.scenario_io import load_scenario
from placement.studies.spec import load_study
from tests.bad_scenarios import document

MEMORY_CEILING = 768 * 2**20  # bytes traced at peak by one example
TIME_CEILING = 60  # seconds one example may take

# PLACEMENT_FUZZ_EXAMPLES=1000 runs a longer campaign by hand; the suite keeps to 60
EXAMPLES = int(os.environ.get("PLACEMENT_FUZZ_EXAMPLES", "60"))
FUZZ = settings(
    max_examples=EXAMPLES,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    database=None,
)


class _Timeout(Exception):
    pass


@contextlib.contextmanager
def ceilings():
    """Fail the example if it traces more than MEMORY_CEILING bytes or runs TIME_CEILING s."""

    def alarm(_sig, _frame):
        raise _Timeout(f"an example ran past {TIME_CEILING} s")

    old = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(TIME_CEILING)
    tracemalloc.start()
    try:
        yield
        _cur, peak = tracemalloc.get_traced_memory()
        assert peak < MEMORY_CEILING, f"traced peak {peak / 2**20:.0f} MiB"
    finally:
        tracemalloc.stop()
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


# ---------------------------------------------------------------------- TOML fragments
_FLOATS = st.sampled_from(
    ["0.0", "-0.0", "1.0", "0.5", "-1.0", "1e308", "-1e308", "1e-308", "5e-324", "1e-300",
     "inf", "-inf", "nan", "0.9999", "1.5", "360.0", "1e9", "3.0"]
)
_INTS = st.one_of(
    st.sampled_from(["0", "1", "-1", "2", "8", "100000000", str(2**63), str(2**64), "1" * 400]),
    st.integers(-5, 50).map(str),
)
_STRINGS = st.sampled_from(
    ['"exposure"', '"headwind"', '"oum"', '"dijkstra8"', '"fmm"', '"walls"', '"free"', '""',
     '"dome"', '"/dev/zero"', '"."', '"no.png"', '"\\u00e9"']
)
_SCALARS = st.one_of(_FLOATS, _INTS, _STRINGS, st.sampled_from(["true", "false"]))


def _array(children):
    return st.lists(children, max_size=5).map(lambda xs: "[" + ", ".join(xs) + "]")


_VALUES = st.recursive(
    _SCALARS,
    lambda children: st.one_of(
        _array(children),
        st.lists(st.tuples(st.sampled_from("abxy"), children), max_size=3).map(
            lambda kv: "{" + ", ".join(f"{k} = {v}" for k, v in kv) + "}"
        ),
    ),
    max_leaves=12,
)
_DEEP = st.integers(2, 3000).map(lambda n: "[" * n + "]" * n)
_KEYS = st.sampled_from(
    ["xmin", "xmax", "ymin", "ymax", "cell", "polygon", "see_through", "kind", "eta", "backend",
     "speed", "gain", "wind_cap", "wind_law", "start", "target", "aperture", "range", "price",
     "name", "x", "y", "heading", "type", "count", "stride", "headings", "mount", "image",
     "threshold", "seeds", "budget", "scenarios", "description", "zzz"]
)


@st.composite
def mutated(draw, text: str) -> str:
    """``text`` with a few line-level mutations: values replaced, lines dropped or added."""
    lines = text.splitlines()
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["value", "value", "value", "drop", "add", "garble", "deep"]))
        i = draw(st.integers(0, max(0, len(lines) - 1)))
        if op == "value" and lines and "=" in lines[i]:
            key = lines[i].split("=", 1)[0]
            lines[i] = f"{key}= {draw(_VALUES)}"
        elif op == "drop" and lines:
            del lines[i]
        elif op == "add":
            lines.insert(i, f"{draw(_KEYS)} = {draw(_VALUES)}")
        elif op == "garble" and lines:
            junk = draw(st.text(string.printable + "\x00\u00e9[]{}=\"'", max_size=8))
            j = draw(st.integers(0, len(lines[i])))
            lines[i] = lines[i][:j] + junk + lines[i][j:]
        elif op == "deep" and lines and "=" in lines[i]:
            lines[i] = lines[i].split("=", 1)[0] + "= " + draw(_DEEP)
    return "\n".join(lines) + "\n"


HEADWIND = document(model='[model]\nkind = "headwind"\nbackend = "oum"\n', cameras=None)
SCENARIO_SEEDS = [
    document(),
    HEADWIND,
    document(extra="[[placement.candidates]]\nx = 2.0\ny = 2.0\nheading = 0.0\n"),
    document(obstacles='[floorplan]\nimage = "plan.png"\n'),
]


def _load_ok(path) -> None:
    """Load a scenario; if it loads and is small, evaluate it too."""
    try:
        scenario = load_scenario(path)
    except PlacementInputError:
        return
    if scenario.grid.size <= 2_500:
        from placement.objective import Evaluator

        try:
            Evaluator(scenario).evaluate(())
        except PlacementInputError:
            pass


@FUZZ
@given(st.sampled_from(SCENARIO_SEEDS).flatmap(mutated))
def test_scenario_loader_accepts_or_refuses_as_bad_input(text):
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "s.toml"
        path.write_text(text, encoding="utf-8", errors="surrogatepass")
        with ceilings():
            _load_ok(path)


@FUZZ
@given(st.binary(max_size=400))
def test_scenario_loader_survives_random_bytes(data):
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "s.toml"
        path.write_bytes(data)
        with ceilings():
            _load_ok(path)


STUDY = """name = "fuzz"
scenarios = ["tiny-corridor"]
seeds = 2
budget = 5
backend = "dijkstra8"

[sweep]
eta = [1.0, 2.0]
count = [1]

[[solvers]]
name = "random"
label = "random"

[[solvers]]
name = "sa"
t0 = [0.1, 0.2]
"""


@FUZZ
@given(mutated(STUDY))
def test_study_loader_accepts_or_refuses_as_bad_input(text):
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "st.toml"
        path.write_text(text, encoding="utf-8", errors="surrogatepass")
        (Path(d) / "junk.toml").write_text("a = 1\n")
        with ceilings():
            try:
                spec = load_study(path)
            except PlacementInputError:
                return
            assert len(spec.expand()) >= 1


# ---------------------------------------------------------------------- the command line
_PATHS = ["tiny-corridor", "paper-one-camera", "/dev/zero", "{d}", "{d}/none.toml",
          "{d}/bad.toml", "{d}/good.toml", "{d}/file", "{d}/file/under.png", "/"]
_NUMBERS = ["-1", "0", "1", "3", "nan", "-inf", "1e9", str(2**64), "x", ""]


@st.composite
def command_lines(draw) -> list[str]:
    cmd = draw(st.sampled_from(["evaluate", "optimise", "show", "study", "report", "scenarios"]))
    argv = [cmd]
    if cmd in ("evaluate", "optimise", "show"):
        argv.append(draw(st.sampled_from(_PATHS)))
    elif cmd == "study":
        argv.append(draw(st.sampled_from(["{d}/study.toml", "{d}/bad.toml", "/dev/zero", "{d}"])))
    elif cmd == "report":
        argv.append(draw(st.sampled_from(["{d}", "{d}/file", "{d}/none", "/dev/zero"])))
    flags = {
        "evaluate": ["--json", "--backend"],
        "optimise": ["--solver", "--seed", "--budget", "--cameras", "--out", "--history",
                     "--time-limit", "--t0", "--json", "--backend", "--option"],
        "show": ["--out", "--backend"],
        "study": ["--out", "--workers", "--executor", "--retry-errors", "--fresh"],
        "report": ["--no-figures"],
        "scenarios": ["--json"],
    }[cmd]
    for flag in draw(st.lists(st.sampled_from(flags), max_size=4, unique=True)):
        argv.append(flag)
        if flag in ("--json", "--retry-errors", "--fresh", "--no-figures"):
            continue
        if flag == "--solver":
            argv.append(draw(st.sampled_from(["random", "greedy", "nosuch"])))
        elif flag == "--backend":
            argv.append(draw(st.sampled_from(["dijkstra8", "oum", "fmm", "bogus"])))
        elif flag == "--executor":
            argv.append(draw(st.sampled_from(["serial", "local", "bogus"])))
        elif flag in ("--out", "--history"):
            argv.append(draw(st.sampled_from(["{d}", "{d}/file", "{d}/file/x.png", "{d}/o.png",
                                              "{d}/h.csv", "/dev/null", "{d}/o"])))
        elif flag == "--option":
            argv.append(draw(st.sampled_from(["t0=1", "x", "bogus=3", "t0=nan"])))
        else:
            argv.append(draw(st.sampled_from(_NUMBERS)))
    if cmd == "optimise" and "--solver" not in argv:
        argv += ["--solver", "random"]
    if cmd == "optimise" and "--budget" not in argv:
        argv += ["--budget", "3"]
    if cmd == "study" and "--out" not in argv:
        argv += ["--out", "{d}/study-out"]
    return argv


def _run_main(argv: list[str]) -> tuple[int, str, str]:
    from placement.studies.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as e:  # argparse's own usage errors
            code = e.code if isinstance(e.code, int) else 2
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def cli_dir():
    with tempfile.TemporaryDirectory() as d:
        p = Path(d)
        (p / "file").write_text("x")
        (p / "bad.toml").write_bytes(b"\xff\xfe" * 10)
        (p / "good.toml").write_text(document())
        (p / "study.toml").write_text(
            'name = "c"\nscenarios = ["tiny-corridor"]\nseeds = 1\nbudget = 3\n'
            '[[solvers]]\nname = "random"\n'
        )
        yield d


@settings(FUZZ, max_examples=max(1, EXAMPLES * 2 // 3))
@given(command_lines())
def test_command_line_exits_0_or_2(cli_dir, argv):
    argv = [a.replace("{d}", cli_dir) for a in argv]
    with ceilings():
        code, out, err = _run_main(argv)
    assert code in (0, 2), (argv, err[-2000:])
    if code == 2:
        assert "internal error" not in err, (argv, err)
