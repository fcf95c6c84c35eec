"""Run a study: expand it, skip finished runs, execute the rest, log each row, write the report."""

from __future__ import annotations

import functools
import importlib
import json
import math
import sys
import time
import traceback
from collections.abc import Iterable
from pathlib import Path

import pandas as pd

from placement.io import atomic_write, check_output_dir, limit, read_bytes_limited
from placement.solvers import registry
from placement.solvers.base import Problem
from placement.solvers.result import run_record

from . import tables
from .executors import make_executor
from .points import apply_sweep, base_scenario
from .spec import RunSpec, StudyError, StudySpec, load_study, solver_options
from .store import ROW_SCHEMA, LogWriteError, RunLog, StoreError, json_ready, read_rows, upgrade_log

__all__ = [
    "StudyInterrupted",
    "compress_history",
    "execute_run",
    "load_study_file",
    "plan_status",
    "point_key",
    "rebuild_report",
    "run_study",
    "upgrade_logs",
]

STUDY_FILE = "study.json"
LOG_FILE = "runs.jsonl"
PREVIOUS_LOG_FILE = "runs.previous.jsonl"  # what `--fresh` keeps (placement.studies.store.RunLog)
# keep at most this many best-so-far points per run; past it they are thinned geometrically
MAX_HISTORY_POINTS = 400
# seconds `placement report` waits for a study or another report holding the folder's lock
REPORT_LOCK_WAIT = 60.0


class StudyInterrupted(KeyboardInterrupt):
    """Ctrl-C during a study: finished runs are in the log; rerunning resumes.

    Attributes
    ----------
    done, total
        Runs of the plan finished (all time) and planned.
    """

    def __init__(self, done: int, total: int, out_dir):
        self.done, self.total, self.out_dir = done, total, out_dir
        super().__init__(
            f"interrupted: {done} of {total} runs are logged in {out_dir}; rerun to resume"
        )


# ---------------------------------------------------------------------- one run (in a worker)
# Problems (evaluator with its scope and field caches, the candidate set) kept per process for
# the runs of one sweep point: a study runs several solvers and seeds on each point, and
# rebuilding J0, J1 and the candidates' scopes for every run was most of a short run's time.
# Reuse changes no result: the caches hold deterministic values only and the evaluation
# counter is reset per run (tests/test_study_runner.py compares against fresh problems).
# Two points at most: a site-sized plan's scope cache is hundreds of megabytes.
_PROBLEMS_MAX = 2
_problems: dict = {}


def point_key(run: dict) -> tuple:
    """The sweep point a run (``RunSpec.to_dict()``) belongs to: the runs that share a problem.

    The local executor hands a worker more runs of a point it has already built
    (``LocalExecutor.map_unordered``'s ``group``), so each point's problem is built by as
    few workers as keep them all busy.
    """
    return (
        run["scenario_source"],
        tuple(sorted((k, repr(v)) for k, v in run["sweep"].items())),
        run["backend"],
    )


def _problem_for(spec: RunSpec, scenario, space: str):
    """The ``Problem`` of the run's point and space, shared by the process's runs of it.

    One evaluator per point, shared by its spaces (``continuous`` and ``candidates``).
    """

    key = point_key(
        {"scenario_source": spec.scenario_source, "sweep": spec.sweep, "backend": spec.backend}
    )
    spaces = _problems.pop(key, None)
    if spaces is None:
        spaces = {}
        while len(_problems) >= _PROBLEMS_MAX:
            _problems.pop(next(iter(_problems)))  # the least recently used point
    _problems[key] = spaces  # (re)inserted last: most recently used
    problem = spaces.get(space)
    if problem is None:
        other = next(iter(spaces.values()), None)
        if other is None:
            problem = Problem.from_scenario(scenario, count=scenario.placement.count, space=space)
        else:
            problem = Problem(
                other.evaluator,
                count=scenario.placement.count,
                space=space,
                candidates=other._candidates,  # the candidate set too, if already built
            )
        spaces[space] = problem
    problem.evaluator.n_evaluations = 0
    return problem


def clear_problem_cache() -> None:
    """Forget the per-process problems (tests; or to free memory between studies)."""
    _problems.clear()


def compress_history(history) -> dict:
    """Best-so-far as a step function: the evaluations at which it improved, and its values.

    Lossless up to ``MAX_HISTORY_POINTS`` improvements (always true in practice); beyond
    that, the first improvement after each of that many geometric checkpoints is kept.
    The last evaluation is always present, so the run's length is known.
    """
    if history is None or len(history) == 0:
        return {"evaluation": [], "best": []}
    ev = history["evaluation"].to_numpy()
    best = history["best"].to_numpy(dtype=float)
    import numpy as np

    keep = np.ones(len(best), dtype=bool)
    keep[1:] = best[1:] != best[:-1]
    keep[-1] = True
    idx = np.flatnonzero(keep)
    if len(idx) > MAX_HISTORY_POINTS:
        marks = np.unique(np.geomspace(1, ev[-1], MAX_HISTORY_POINTS).astype(np.int64))
        pos = np.searchsorted(ev[idx], marks, side="left")
        pos = np.unique(np.clip(pos, 0, len(idx) - 1))
        idx = np.union1d(idx[pos], [idx[0], idx[-1]])
    return {
        "evaluation": [int(e) for e in ev[idx]],
        "best": [float(b) if math.isfinite(b) else None for b in best[idx]],
    }


def _import_all(imports: Iterable[str]) -> None:
    for mod in imports:
        importlib.import_module(mod)


def _fresh(scenario, space: str):

    return Problem.from_scenario(scenario, count=scenario.placement.count, space=space)


def execute_run(run: dict, imports: tuple[str, ...] = (), *, reuse: bool = True) -> dict:
    """Execute one run and return its log row; never raises for a failing run.

    Parameters
    ----------
    run
        ``RunSpec.to_dict()`` (plain data, so any executor can ship it).
    imports
        Modules to import first (e.g. ones that register extra solvers).
    reuse
        Share the problem (evaluator, caches, candidates) with this process's other runs of
        the same sweep point; ``False`` builds a fresh one (same row, slower).

    Returns
    -------
    dict
        The row: the run's parameters, then the result (``status="error"`` with the
        message when anything raised): the run record of
        ``placement.solvers.result.run_record`` (what ``placement optimise --json``
        prints) with the study's fields around it, every field of ``ROW_SCHEMA``.
        Everything except ``wall_s`` and ``run_time_s`` depends only on the run's key.
    """
    t_start = time.perf_counter()
    spec = RunSpec.from_dict(run)
    row = _row_head(spec)
    try:
        _import_all(imports)

        scenario = apply_sweep(base_scenario(spec.scenario_source), spec)
        row["model"] = {
            "kind": scenario.model.kind,
            "eta": scenario.model.eta,
            "backend": scenario.model.backend,
            "count": scenario.placement.count,
            # the view requirement and image quality of the point (docs/model.md §3)
            "min_views": scenario.model.min_views,
            "min_angle": scenario.model.min_angle,
            "quality": scenario.model.quality,
        }
        row["grid"] = {"nx": scenario.grid.nx, "ny": scenario.grid.ny, "cell": scenario.grid.cell}
        cls = registry.get(spec.solver)
        solver = registry.create(spec.solver, **solver_options(spec.params))
        # as `placement optimise` without --space: a solver's own `space` option still rules
        space = "candidates" if cls.needs_candidates else "continuous"
        problem = _problem_for(spec, scenario, space) if reuse else _fresh(scenario, space)
        row["J0"] = problem.evaluator.J0
        row["J1"] = problem.evaluator.J1
        result = solver.solve(problem, budget=spec.budget, rng=spec.rng())
        row.update(run_record(result, scenario=spec.scenario, seed=spec.seed, budget=spec.budget))
        row["history"] = compress_history(result.history)
    except Exception as exc:  # a failing run is a row, not a crash of the study (docs/study-format.md)
        # a run that failed half-way may leave a shared evaluator mid-update: start afresh
        clear_problem_cache()
        row.update(
            status="error",
            error=f"{type(exc).__name__}: {exc}",
            traceback="".join(traceback.format_exception(exc, limit=-6)),
        )
    row["run_time_s"] = time.perf_counter() - t_start
    return json_ready(row)


def _row_head(spec: RunSpec) -> dict:
    """Every field of a row (``ROW_SCHEMA`` order), filled with the run's parameters.

    The results are empty (status ``error`` until the run record replaces them), so a run
    that raises before its solver returns is still a whole row.
    """
    row = dict.fromkeys(ROW_SCHEMA)
    row.update(
        key=spec.key,
        study=spec.study,
        sweep=dict(spec.sweep),
        label=spec.label,
        params=dict(spec.params),
        backend=spec.backend,
        solver=spec.solver,
        scenario=spec.scenario,
        status="error",
        message="",
        layout=[],
        seed=spec.seed,
        budget=spec.budget,
        history={"evaluation": [], "best": []},
    )
    return row


# ---------------------------------------------------------------------- the study (parent)
def _write_study_file(out: Path, spec: StudySpec, plan: list[RunSpec]) -> None:
    doc = {"spec": spec.to_dict(), "labels": spec.labels(), "plan": [r.key for r in plan]}
    atomic_write(out / STUDY_FILE, json.dumps(json_ready(doc), indent=1) + "\n")


def _progress(total: int, initial: int, enabled: bool | None, name: str):
    if enabled is False or not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc=name, unit="run", file=sys.stderr, smoothing=0.1)


def run_study(
    spec,
    out_dir=None,
    *,
    workers: int | None = None,
    executor: str = "local",
    scheduler: str | None = None,
    progress: bool | None = None,
    retry_errors: bool = False,
    report: bool = True,
    figures: bool = True,
    imports: Iterable[str] = (),
    max_runs: int | None = None,
    fresh: bool = False,
) -> pd.DataFrame:
    """Run (or resume) a study and write its log, tables and figures.

    With ``fresh`` every run is done again: the existing log is kept as
    ``runs.previous.jsonl`` and a new one started (otherwise finished runs are skipped).

    Parameters
    ----------
    spec
        A ``StudySpec`` or the path of a study file.
    out_dir
        Output folder; default ``reports/<study name>``. Rerunning into the same folder
        skips every run already in ``runs.jsonl``.
    workers
        Worker processes (``None``: ``os.cpu_count()``).
    executor
        ``"local"`` (processes), ``"dask"`` (a ``LocalCluster`` on loopback unless
        ``scheduler`` is given) or ``"serial"`` (in this process).
    scheduler
        Address of a Dask scheduler; implies ``executor="dask"``.
    progress
        Show a progress bar with ETA when stderr is a terminal (``False``: never).
    retry_errors
        Run again the runs logged with status ``"error"`` (the new row replaces the old).
    report
        Write ``runs.csv`` and the summaries at the end.
    figures
        With ``report``, also draw ``figures/`` (the slow part of a report).
    imports
        Modules each worker imports before its runs (e.g. to register extra solvers).
    max_runs
        Execute at most this many of the pending runs (then report on what is logged).

    Returns
    -------
    pandas.DataFrame
        The flat run table of the plan's logged runs (``placement.studies.tables.runs_frame``).

    Raises
    ------
    StudyError
        Bad study file, or the output folder is in use by another study.
    StudyInterrupted
        On Ctrl-C, after the finished runs are safely logged (a ``KeyboardInterrupt``).

    Examples
    --------
    Two seeds of random search and one run of (deterministic) greedy on ``tiny-corridor``,
    20 evaluations each, in this process; a rerun into the same folder skips all three:

    >>> import tempfile
    >>> from placement.studies.runner import run_study
    >>> from placement.studies.spec import parse_study
    >>> spec = parse_study({"name": "demo", "scenarios": ["tiny-corridor"], "seeds": 2,
    ...                     "budget": 20, "solvers": [{"name": "random"}, {"name": "greedy"}]})
    >>> with tempfile.TemporaryDirectory() as out:
    ...     df = run_study(spec, out, executor="serial", progress=False, figures=False)
    ...     again = run_study(spec, out, executor="serial", progress=False, figures=False)
    >>> print(df[["solver", "seed", "status", "evaluations"]].to_string(index=False))
    solver  seed   status  evaluations
    random     0 feasible           20
    random     1 feasible           20
    greedy  <NA> feasible           20
    >>> [round(j, 4) for j in df["objective"]], again["objective"].equals(df["objective"])
    ([2.1786, 2.1786, 1.8205], True)
    """
    from .report import write_report


    if not isinstance(spec, StudySpec):
        spec = load_study(spec)
    out = Path(out_dir) if out_dir is not None else Path("reports") / spec.name
    check_output_dir(out, option="study output folder")
    out.mkdir(parents=True, exist_ok=True)
    plan = spec.expand()
    imports = tuple(imports)

    log = RunLog(out / LOG_FILE)
    try:
        log.open(fresh=fresh)  # takes the folder's lock before anything in it is touched
    except StoreError as e:
        raise StudyError(str(e)) from None
    bar = None
    try:
        _write_study_file(out, spec, plan)

        def finished(r: RunSpec) -> bool:
            row = log.rows.get(r.key)
            return row is not None and not (retry_errors and row.get("status") == "error")

        pending = [r for r in plan if not finished(r)]
        if max_runs is not None:
            pending = pending[: max(0, int(max_runs))]
        bar = _progress(
            len(plan), len(plan) - len([r for r in plan if not finished(r)]), progress, spec.name
        )
        if pending:
            ex = make_executor(executor, workers=workers, scheduler=scheduler)
            fn = functools.partial(execute_run, imports=imports) if imports else execute_run
            try:
                runs = (r.to_dict() for r in pending)
                # a worker keeps the problems of its last _PROBLEMS_MAX points
                for _item, row in ex.map_unordered(
                    fn, runs, group=point_key, held=_PROBLEMS_MAX
                ):
                    try:
                        log.append(row)
                    except LogWriteError as e:
                        # the disk filled up (or similar): keep the computed row on stdout
                        sys.stdout.write(json.dumps(json_ready(e.row)) + "\n")
                        sys.stdout.flush()
                        raise StudyError(
                            f"{e}; the run's row is printed on stdout, the runs logged "
                            "before it are safe, rerun to resume"
                        ) from None
                    if bar is not None:
                        bar.update(1)
                        if row.get("status") == "error":
                            bar.set_postfix_str("errors logged", refresh=False)
            except KeyboardInterrupt:
                ex.abort()
                done = sum(1 for r in plan if r.key in log.rows)
                raise StudyInterrupted(done, len(plan), out) from None
            except BaseException:
                ex.abort()
                raise
            else:
                ex.close()
        rows = [log.rows[r.key] for r in plan if r.key in log.rows]
        if bar is not None:
            bar.close()
            bar = None
        if report:  # under the lock: no second study writes this folder meanwhile
            write_report(rows, spec, out, figures=figures)
    finally:
        if bar is not None:
            bar.close()
        log.close()
    return tables.runs_frame(rows, spec)


def load_study_file(out: Path) -> tuple[StudySpec, list[str]]:
    """The spec and the planned run keys a study wrote to ``out/study.json``.

    Raises ``StudyError`` naming the file when it is missing, too large or not JSON.
    """

    path = out / STUDY_FILE
    if out.exists() and not out.is_dir():
        raise StudyError("is a file, not a study output folder", file=str(out))
    if not path.exists():
        raise StudyError(f"no {STUDY_FILE} here: not a study output folder", file=str(out))
    data = read_bytes_limited(
        path, max_bytes=16 * limit("file_bytes"), what=STUDY_FILE, error=StudyError
    )
    try:
        doc = json.loads(data.decode("utf-8"))
        spec = StudySpec.from_dict(doc["spec"])
        plan = [str(k) for k in doc.get("plan", [])]
    except (UnicodeDecodeError, RecursionError, ValueError, KeyError, TypeError) as e:
        raise StudyError(f"broken {STUDY_FILE}: {type(e).__name__}: {e}", file=str(path)) from None
    return spec, plan


def plan_status(out_dir) -> dict:
    """How far a study in ``out_dir`` got: ``{"planned", "logged", "errors", "pending"}``."""
    out = Path(out_dir)
    _spec, plan = load_study_file(out)
    rows = {r["key"]: r for r in read_rows(out / LOG_FILE)}
    logged = [rows[k] for k in plan if k in rows]
    return {
        "planned": len(plan),
        "logged": len(logged),
        "errors": sum(1 for r in logged if r.get("status") == "error"),
        "pending": len(plan) - len(logged),
    }


def upgrade_logs(out_dir) -> dict[str, int]:
    """Rewrite a study folder's logs in the current row format (only when asked).

    ``runs.jsonl`` and, when present, ``runs.previous.jsonl`` are rewritten by
    ``placement.studies.store.upgrade_log``: old field names become the current ones, every
    other line stays as it was. Waits for the folder's lock like ``rebuild_report``.

    Returns
    -------
    dict
        File name -> lines rewritten (0: already current, or no such file).
    """
    out = Path(out_dir)
    done = {}
    for name in (LOG_FILE, PREVIOUS_LOG_FILE):
        try:
            done[name] = upgrade_log(out / name, wait=REPORT_LOCK_WAIT)
        except StoreError as e:
            raise StudyError(f"{e} (waited {REPORT_LOCK_WAIT:g} s)") from None
    return done


def rebuild_report(out_dir, *, figures: bool = True) -> list[Path]:
    """Rewrite ``runs.csv``, the summaries and ``figures/`` from ``runs.jsonl`` alone.

    Parameters
    ----------
    out_dir
        A folder written by ``run_study`` (it holds ``study.json`` and ``runs.jsonl``).
    figures
        Also redraw the figures.

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    from .report import write_report

    out = Path(out_dir)
    spec, plan = load_study_file(out)
    # the folder's lock: a running study finishes its report first, two reports take turns,
    # and bad rows are set aside (their runs are redone by the next study)
    log = RunLog(out / LOG_FILE)
    try:
        log.open(wait=REPORT_LOCK_WAIT)
    except StoreError as e:
        raise StudyError(f"{e} (waited {REPORT_LOCK_WAIT:g} s)") from None
    try:
        rows = [log.rows[k] for k in plan if k in log.rows]
        return write_report(rows, spec, out, figures=figures)
    finally:
        log.close()
