"""The ``placement`` command (docs/cli.md): the top floor, which sees all three packages.

Exit status 0 on success, 2 on bad input (a message on stderr, no traceback), 1 on an
internal failure. Heavy back ends (cvxpy, casadi, dask) are imported only by the
subcommands that need them.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
import tomllib
import traceback
from pathlib import Path

from placement.errors import PlacementInputError, ScenarioError
from placement.hj import BACKENDS
from placement.io import (
    OutputPathError,
    check_limit,
    check_output_dir,
    check_output_file,
    dumps_strict,
)
from placement.scenario import load
from placement.scenarios import describe
from placement.schedule import camera_schedule, write_schedule
from placement.solvers import registry
from placement.solvers.base import Problem, check_budget
from placement.solvers.result import run_record
from placement.studies.executors import prestart
from placement.studies.report_html import write_layout_report, write_study_report
from placement.studies.runner import rebuild_report, run_study, upgrade_logs
from placement.studies.spec import load_study
from placement.studies.tables import atomic_csv

__all__ = ["blas_threads", "main"]

BACKEND_CHOICES = BACKENDS  # docs/model.md §4, §5


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors as bad input (exit 2) without a traceback."""

    def error(self, message):  # pragma: no cover - argparse's own path
        self.print_usage(sys.stderr)
        self.exit(2, f"placement: error: {message}\n")


def _print_json(obj) -> None:

    sys.stdout.write(dumps_strict(obj, indent=2) + "\n")


def _load(name_or_path: str):

    return load(name_or_path)


def _camera_rows(cameras) -> list[dict]:
    return [c.to_dict() for c in cameras]


# ---------------------------------------------------------------------- subcommands
def cmd_scenarios(args) -> int:

    rows = describe()
    if args.json:
        _print_json(rows)
        return 0
    w = max(len(r["name"]) for r in rows)
    print(f"{'name':<{w}}  {'cells':>9}  {'cell':>5}  {'pairs':>5}  description")
    for r in rows:
        cells = f"{r['nx']}x{r['ny']}"
        print(
            f"{r['name']:<{w}}  {cells:>9}  {r['cell']:>5g}  {r['n_pairs']:>5}  {r['description']}"
        )
    return 0


def _evaluate(args, *, full_fields=False):
    from placement.objective import Evaluator

    scenario = _load(args.scenario)
    ev = Evaluator(scenario, backend=args.backend, full_fields=full_fields)
    result = ev.evaluate(())
    return scenario, ev, result


def cmd_evaluate(args) -> int:
    scenario, ev, result = _evaluate(args)
    refined = None
    if args.refine:
        from placement.refine import refine_evaluation

        refined = refine_evaluation(ev, result)
    out = result.to_dict()
    out["scenario"] = scenario.name
    out["model"] = scenario.model.kind
    out["J0"] = ev.J0
    out["J1"] = ev.J1
    out["cameras"] = _camera_rows(scenario.cameras)
    if scenario.cameras:
        # docs/model.md §6 keeps fixed cameras in J0, so the gain of the installed cameras
        # is always 0 there; what they achieve is measured against no camera at all
        from dataclasses import replace

        from placement.objective import Evaluator

        j_none = Evaluator(replace(scenario, cameras=()), backend=args.backend).J0
        span = out["J1"] - j_none
        out["J_none"] = j_none
        out["installed_gain"] = (out["objective"] - j_none) / span if span > 1e-12 else 0.0
    if refined is not None:
        for row, r in zip(out["pairs"], refined, strict=True):
            row["refined"] = r
    if args.json:
        _print_json(out)
        return 0
    print(f"scenario {scenario.name}: {scenario.model.kind} model, backend {result.backend}")
    print(f"  cameras: {len(scenario.cameras)} installed")
    for c in scenario.cameras:
        rng = "inf" if math.isinf(c.range) else f"{c.range:g}"
        print(f"    ({c.x:g}, {c.y:g}) heading {c.heading:g} aperture {c.aperture:g} range {rng}")
    print(f"  {'pair':>4}  {'start':>16}  {'target':>16}  {'value':>12}  {'normalised':>10}")
    for i, row in enumerate(out["pairs"]):
        s = "({:g}, {:g})".format(*row["start"])
        t = "({:g}, {:g})".format(*row["target"])
        print(f"  {i:>4}  {s:>16}  {t:>16}  {row['value']:>12.6f}  {row['normalised']:>10.6f}")
        if "refined" in row:
            r = row["refined"]
            print(f"        refined path cost {r['cost']:.6f} (grid path {r['initial_cost']:.6f})")
    print(f"  objective J = {out['objective']:.6f}   gain = {out['gain']:.4f}")
    print(f"  (J0 = {out['J0']:.6f} with no placed camera, J1 = {out['J1']:.6f} everything seen)")
    if "installed_gain" in out:
        print(
            f"  the installed cameras achieve {out['installed_gain']:.1%} of the possible "
            f"interdiction (J = {out['J_none']:.6f} with no camera at all)"
        )
    return 0


def _check_figure_path(path) -> None:
    """Reject an output file matplotlib cannot write, before any work is done (exit 2)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fmt = Path(path).suffix[1:].lower()
    supported = FigureCanvasAgg(Figure()).get_supported_filetypes()
    if fmt not in supported:
        raise _bad(
            f"--out {path}: cannot write figures as {fmt or 'files without a suffix'!r}; "
            f"use one of {', '.join('.' + k for k in sorted(supported))}"
        )


def cmd_show(args) -> int:
    import matplotlib


    matplotlib.use("Agg")
    check_output_file(args.out, option="--out")
    _check_figure_path(args.out)
    from placement.plot import plot_evaluation, plot_refined, save_figure

    scenario, ev, result = _evaluate(args, full_fields=True)
    ax = plot_evaluation(scenario, result, ev)
    if args.refine:
        from placement.refine import refine_evaluation

        plot_refined([r["points"] for r in refine_evaluation(ev, result)], ax)
    save_figure(ax, args.out)
    print(f"wrote {args.out}")
    return 0


def _parse_value(text: str):
    """A solver option value: TOML scalar syntax (numbers, true/false, "strings"), else a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def _solver_options(args) -> dict:
    opts = {}
    for item in args.option or []:
        if "=" not in item:
            raise _bad(f"--option expects KEY=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        opts[k.strip().replace("-", "_")] = _parse_value(v.strip())
    named = {
        "t0": args.t0,
        "schedule": args.schedule,
        "move": args.move,
        "price": args.price,
        "min_cameras": args.min_cameras,
        "max_cameras": args.max_cameras,
        "time_limit": args.time_limit,
        "mip_solver": args.mip_solver,
        "method": args.method,
        "restarts": args.restarts,
    }
    for k, v in named.items():
        if v is not None:
            opts[k] = v
    return opts


def _bad(msg):

    return PlacementInputError(msg)


MAX_SEED = 2**63 - 1
"""Largest seed: seeds are logged and tabulated as signed 64-bit integers."""


def _check_seed(seed, option: str = "--seed") -> None:
    if seed is not None and not 0 <= seed <= MAX_SEED:
        raise _bad(f"{option} must be an integer in [0, 2**63 - 1], got {seed}")


def _check_outputs(args) -> None:
    """Check every output path of ``optimise`` before any work is done (exit 2)."""

    if args.out:
        check_output_file(args.out, option="--out")
        _check_figure_path(args.out)
    if args.history:
        check_output_file(args.history, option="--history")
    schedule_out = getattr(args, "schedule_out", None)
    if schedule_out:
        if Path(schedule_out).suffix.lower() not in (".csv", ".json"):
            raise _bad(f"--schedule-out must end in .csv or .json, got {schedule_out!r}")
        check_output_file(schedule_out, option="--schedule-out")
    report = getattr(args, "report", None)
    if report:
        if Path(report).exists() and not Path(report).is_dir():
            raise _bad(f"--report names a folder, but {report!r} is a file")
        check_output_dir(report, option="--report")
    if args.out and args.history and Path(args.out).resolve() == Path(args.history).resolve():
        raise _bad(f"--out and --history name the same file {args.out}")


def _keep_result(out: dict, exc) -> None:
    """An output could not be written after the work was done: keep the result on stdout."""
    _print_json(out)
    raise _bad(f"{exc} (the computed result is printed on stdout as JSON)") from exc


def _candidate_rules(scenario, args):
    """The scenario with ``--stride``/``--headings``/``--mount`` written into ``[placement]``.

    Validated by the scenario loader's own rules (``Scenario.with_placement``), so a flag is
    the same as the key in the file; a bad value is exit 2 naming the flag.
    """

    changes = {
        k: getattr(args, k) for k in ("stride", "headings", "mount") if getattr(args, k) is not None
    }
    if not changes:
        return scenario
    try:
        return scenario.with_placement(**changes)
    except ScenarioError as e:
        flag = (e.key or "").removeprefix("placement.")
        if flag not in changes:
            raise
        raise _bad(f"--{flag} {changes[flag]!r}: {e.reason}") from None


def cmd_optimise(args) -> int:
    import numpy as np


    _check_seed(args.seed)
    if args.time_limit is not None and not args.time_limit > 0:
        raise _bad(f"--time-limit must be a positive number of seconds, got {args.time_limit}")
    _check_outputs(args)
    scenario = _candidate_rules(_load(args.scenario), args)
    try:
        check_budget(args.budget)  # the solvers' own rule: >= 1 evaluation
    except PlacementInputError as e:
        raise _bad(f"--budget: {e}") from None
    if args.budget is not None:

        check_limit(args.budget, "budget", what="--budget")
    if args.cameras is not None and args.cameras < 0:
        raise _bad(f"--cameras must be >= 0, got {args.cameras}")
    try:
        cls = registry.get(args.solver)
    except KeyError:
        raise _bad(
            f"unknown solver {args.solver!r}; choose from {', '.join(registry.names())}"
        ) from None
    solver = registry.create(args.solver, **_solver_options(args))
    if args.space is not None:
        cls.check_space(args.space, key="--space")  # a solver that cannot use it says so
    space = args.space or ("candidates" if cls.needs_candidates else "continuous")
    problem = Problem.from_scenario(scenario, count=args.cameras, backend=args.backend, space=space)
    # exact solvers are limited by --time-limit, not by evaluations, unless asked
    budget = args.budget if args.budget is not None else (None if cls.is_exact else 1000)
    rng = np.random.default_rng(args.seed)
    callback = None
    bar = None
    if not args.json and sys.stderr.isatty() and not args.quiet:
        from tqdm import tqdm

        bar = tqdm(total=budget, desc=args.solver, unit="eval", file=sys.stderr, leave=False)
        cap = budget if budget is not None else math.inf

        def callback(info):  # progress only: never stops the run
            n = info.get("evaluation")
            if n is not None:
                bar.n = int(min(n, cap))
                bar.set_postfix(best=f"{info.get('best', math.nan):.4f}", refresh=False)
                bar.refresh()

    try:
        result = solver.solve(problem, budget=budget, rng=rng, callback=callback)
    finally:
        if bar is not None:
            bar.close()
    layout_all = tuple(scenario.cameras) + tuple(result.layout)
    # the run record a study row is built around (docs/cli.md, docs/study-format.md), and
    # beside it every camera of the layout, installed ones first
    out = run_record(result, scenario=scenario.name, seed=args.seed, budget=budget)
    out["cameras"] = _camera_rows(layout_all)
    pareto = out["pareto"]
    try:
        if args.history:

            atomic_csv(result.history, args.history)
        if args.out or args.schedule_out or args.report:
            from placement.objective import Evaluator

            ev = Evaluator(scenario, backend=args.backend, full_fields=True)
            evaluation = ev.evaluate(result.layout)
        if args.out:
            import matplotlib

            matplotlib.use("Agg")
            from placement.plot import plot_evaluation, save_figure

            save_figure(plot_evaluation(scenario, evaluation, ev), args.out)
        if args.schedule_out or args.report:

            schedule = camera_schedule(
                scenario,
                result.layout,
                evaluator=ev,
                evaluation=evaluation,
                status=out["status"],
                bound=out.get("bound"),
            )
            if args.schedule_out:
                write_schedule(schedule, args.schedule_out)
            if args.report:

                write_layout_report(
                    args.report, scenario, ev, evaluation, schedule, out, argv=sys.argv[1:]
                )
    except OutputPathError as exc:  # e.g. the disk filled up during the run
        _keep_result(out, exc)
    if args.json:
        _print_json(out)
        return 0
    print(f"{result.solver} on {scenario.name}: status {out['status']}")
    if result.message:
        print(f"  {result.message}")
    print(f"  objective J = {result.objective:.6f}   gain = {result.gain:.4f}", end="")
    if "bound" in out and out["bound"] is not None and math.isfinite(out["bound"]):
        gap = "-" if out["gap"] is None else f"{out['gap']:.2%}"
        print(f"   bound = {out['bound']:.6f}   gap = {gap}", end="")
    print()
    print(f"  {out['evaluations']} evaluations in {out['wall_s']:.2f} s")
    for c in layout_all:
        rng_txt = "inf" if math.isinf(c.range) else f"{c.range:g}"
        tag = " (fixed)" if c.fixed else ""
        typ = f" [{c.type}]" if c.type else ""
        print(
            f"  camera ({c.x:.3f}, {c.y:.3f}) heading {c.heading:.1f} "
            f"aperture {c.aperture:g} range {rng_txt}{typ}{tag}"
        )
    if pareto:
        print(
            "  best J per count: "
            + ", ".join(
                f"{p['count']}: " + ("-" if p["objective"] is None else f"{p['objective']:.4f}")
                for p in pareto
            )
        )
    return 0


def cmd_study(args) -> int:


    if args.workers is not None and args.workers < 1:
        raise _bad(f"--workers must be >= 1, got {args.workers}")
    if args.workers is not None:

        check_limit(args.workers, "workers", what="--workers")
    if args.out:
        check_output_dir(args.out, option="--out")
    local = args.executor == "local" and not args.scheduler
    if local:
        prestart()  # the workers' fork server warms while the study is read
    spec = load_study(args.spec)
    out = Path(args.out) if args.out else Path("reports") / spec.name
    check_output_dir(out, option="--out")
    if local:
        # the report's rank tests need scipy.stats, 0.7 s to import: now, while the fork
        # server started above still warms on the other core, not after the runs
        import scipy.stats  # noqa: F401
    run_study(
        spec,
        out,
        workers=args.workers,
        executor=args.executor,
        scheduler=args.scheduler,
        progress=not args.quiet,
        retry_errors=args.retry_errors,
        figures=not args.no_figures,
        fresh=args.fresh,
    )

    write_study_report(out, figures=not args.no_figures)
    print(f"wrote {out}")
    return 0


def cmd_report(args) -> int:


    folder = Path(args.dir)
    if not folder.is_dir():
        what = "does not exist" if not folder.exists() else "is not a folder"
        raise _bad(f"{args.dir}: {what}; give a study output folder (it holds study.json)")
    check_output_dir(folder, option="report")
    if args.upgrade_log:
        # only on request: reading an old log never rewrites it (docs/study-format.md)
        for name, n in upgrade_logs(folder).items():
            if n:
                print(f"upgraded {n} rows of {folder / name}")
    rebuild_report(Path(args.dir), figures=not args.no_figures)
    write_study_report(Path(args.dir), figures=not args.no_figures)
    print(f"rebuilt {args.dir}")
    return 0


# ---------------------------------------------------------------------- parser
def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="placement", description="Adversarial camera placement toolkit.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    backend = f"path backend, one of {', '.join(BACKEND_CHOICES)} (default: the scenario's)"
    scen = "a scenario TOML file or a built-in name (see `placement scenarios`)"

    s = sub.add_parser("scenarios", help="list the built-in scenarios")
    s.add_argument("--json", action="store_true", help="print a JSON list (default: off)")
    s.set_defaults(func=cmd_scenarios)

    s = sub.add_parser("evaluate", help="score a scenario's installed cameras")
    s.add_argument("scenario", help=scen)
    s.add_argument("--backend", choices=BACKEND_CHOICES, metavar="B", help=backend)
    s.add_argument("--json", action="store_true", help="print one JSON object (default: off)")
    s.add_argument(
        "--refine", action="store_true", help="refine paths with CasADi (default: off)"
    )
    s.set_defaults(func=cmd_evaluate)

    s = sub.add_parser("show", help="draw a scenario, its cameras, value map and paths")
    s.add_argument("scenario", help=scen)
    s.add_argument("--backend", choices=BACKEND_CHOICES, metavar="B", help=backend)
    s.add_argument(
        "--out",
        required=True,
        metavar="FILE",
        help="image to write, format from its suffix (required)",
    )
    s.add_argument(
        "--refine", action="store_true", help="overlay CasADi-refined paths (default: off)"
    )
    s.set_defaults(func=cmd_show)

    s = sub.add_parser("optimise", aliases=["optimize"], help="place cameras with a solver")
    s.add_argument("scenario", help=scen)
    s.add_argument(
        "--solver", required=True, metavar="NAME", help="registered solver name (required)"
    )
    s.add_argument(
        "--cameras", type=int, metavar="N", help="cameras to place (default: placement.count)"
    )
    s.add_argument(
        "--seed", type=int, default=0, metavar="K", help="random seed (default: %(default)s)"
    )
    s.add_argument(
        "--budget",
        type=int,
        metavar="E",
        help="objective evaluations, >= 1 (default: 1000; exact solvers: none)",
    )
    s.add_argument("--backend", choices=BACKEND_CHOICES, metavar="B", help=backend)
    s.add_argument(
        "--space",
        choices=("continuous", "candidates"),
        help="search space (default: candidates if the solver needs them, else continuous)",
    )
    s.add_argument(
        "--stride",
        type=_parse_value,
        metavar="K",
        help="candidates every K-th cell, >= 1 (default: placement.stride)",
    )
    s.add_argument(
        "--headings",
        type=_parse_value,
        metavar="H",
        help="candidate headings per position, >= 1, or exact (default: placement.headings)",
    )
    s.add_argument(
        "--mount",
        type=_parse_value,
        metavar="M",
        help="where cameras stand: free or walls (default: placement.mount)",
    )
    s.add_argument("--json", action="store_true", help="print one JSON object (default: off)")
    s.add_argument("--quiet", action="store_true", help="no progress bar (default: off)")
    s.add_argument("--out", metavar="FILE", help="image of the best layout (default: none)")
    s.add_argument("--history", metavar="FILE", help="CSV of the run's history (default: none)")
    s.add_argument(
        "--schedule-out",
        metavar="FILE",
        help="camera schedule of the best layout, .csv or .json (default: none)",
    )
    s.add_argument(
        "--report",
        metavar="DIR",
        help="HTML report of the best layout, DIR/index.html (default: none)",
    )
    mine = "(default: the solver's, see docs/solvers.md)"
    s.add_argument(
        "--t0", type=float, metavar="T", help=f"sa, tdsa: initial temperature, units of J {mine}"
    )
    s.add_argument("--schedule", metavar="S", help=f"sa, tdsa: cooling schedule {mine}")
    s.add_argument("--move", metavar="M", help=f"sa, tdsa: proposal kernel {mine}")
    s.add_argument("--restarts", type=int, metavar="R", help=f"sa: annealing chains {mine}")
    s.add_argument(
        "--price", type=float, metavar="P", help=f"tdsa: price of one camera, units of J {mine}"
    )
    s.add_argument("--min-cameras", type=int, metavar="N", help=f"tdsa: fewest cameras {mine}")
    s.add_argument("--max-cameras", type=int, metavar="N", help=f"tdsa: most cameras {mine}")
    s.add_argument(
        "--time-limit",
        type=float,
        metavar="S",
        help=f"milp, pathbb, coverage: wall-clock limit, seconds {mine}",
    )
    s.add_argument("--mip-solver", metavar="S", help=f"milp, coverage: MIP solver {mine}")
    s.add_argument("--method", metavar="M", help=f"milp: auto, monolithic or benders {mine}")
    s.add_argument(
        "-o",
        "--option",
        action="append",
        metavar="KEY=VALUE",
        help="any other solver option, repeatable (default: none)",
    )
    s.set_defaults(func=cmd_optimise)

    s = sub.add_parser("study", help="run a study file and write its tables and figures")
    s.add_argument("spec", help="a study TOML file")
    s.add_argument("--out", metavar="DIR", help="output folder (default: reports/<study name>)")
    s.add_argument(
        "--workers", type=int, metavar="N", help="worker processes (default: the CPU count)"
    )
    s.add_argument(
        "--executor",
        choices=("local", "dask", "serial"),
        default="local",
        help="where runs execute (default: %(default)s)",
    )
    s.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="address of a Dask scheduler, implies dask (default: none)",
    )
    s.add_argument(
        "--retry-errors", action="store_true", help="rerun runs logged as errors (default: off)"
    )
    s.add_argument(
        "--fresh",
        action="store_true",
        help="redo every run, keeping the old log as runs.previous.jsonl (default: off, resume)",
    )
    s.add_argument("--no-figures", action="store_true", help="tables only (default: off)")
    s.add_argument("--quiet", action="store_true", help="no progress bar (default: off)")
    s.set_defaults(func=cmd_study)

    s = sub.add_parser("report", help="rebuild tables and figures from a study's runs.jsonl")
    s.add_argument("dir", help="a study's output folder")
    s.add_argument("--no-figures", action="store_true", help="tables only (default: off)")
    s.add_argument(
        "--upgrade-log",
        action="store_true",
        help="first rewrite runs.jsonl (and runs.previous.jsonl) with the current field "
        "names (default: off; old logs are read as they are)",
    )
    s.set_defaults(func=cmd_report)
    return p


# the environment variables by which a user sets the BLAS / OpenMP thread count themselves
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def blas_threads(environ=os.environ):
    """A context that runs BLAS / OpenMP on one thread, unless ``environ`` sets a thread count
    (then it changes nothing).

    The command's work is small matrix products (the annealing polish), which a second
    thread does not speed up: on two cores a paper-20 ``sa`` run took the same wall time
    with NumPy's OpenBLAS at its default of a thread per core and at one thread, and 1.7
    times the CPU time (office the same). Study workers always run one thread
    (``placement.studies.executors``); inside this context the command does the arithmetic
    those workers do. Applies to the libraries loaded when it is entered (NumPy's among
    them); the previous limits come back on exit.
    """
    if any(environ.get(name) for name in THREAD_VARIABLES):
        return contextlib.nullcontext()
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1)


def main(argv=None) -> int:
    """Entry point of the ``placement`` console script."""

    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        with blas_threads():
            return int(args.func(args) or 0)
    except PlacementInputError as e:
        sys.stderr.write(f"placement: error: {e}\n")
        return 2
    except KeyboardInterrupt as e:
        detail = str(e)
        sys.stderr.write(f"placement: interrupted{': ' + detail if detail else ''}\n")
        return 130
    except BrokenPipeError:  # pragma: no cover - e.g. `placement ... | head`
        return 0
    except Exception as e:  # internal failure: say so, keep the traceback for bug reports
        sys.stderr.write(f"placement: internal error: {type(e).__name__}: {e}\n")
        if os.environ.get("PLACEMENT_DEBUG"):
            traceback.print_exc()
        else:
            sys.stderr.write("(set PLACEMENT_DEBUG=1 for the traceback)\n")
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
