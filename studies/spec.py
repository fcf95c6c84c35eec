"""Study files (docs/study-format.md): parse and validate, expand into flat, keyed runs."""

from __future__ import annotations

import copy
import functools
import hashlib
import itertools
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from placement.errors import KeyedInputError, PlacementInputError
from placement.hj import BACKENDS
from placement.io import limit, read_bytes_limited
from placement.scenario import load
from placement.scenarios import builtin_names
from placement.solvers import registry

__all__ = [
    "MODEL_AXES",
    "SWEEP_AXES",
    "RunSpec",
    "SolverEntry",
    "StudyError",
    "StudySpec",
    "canonical_json",
    "load_study",
    "parse_study",
    "run_key",
    "solver_options",
]

WIND_LAWS = ("inverse_square", "constant")

# [sweep] axes and the type each value must have; model fields go through Scenario.with_model
MODEL_AXES = {
    "eta": "number",
    "backend": "backend",
    "speed": "number",
    "gain": "number",
    "wind_cap": "number",
    "wind_law": "wind_law",
    # docs/model.md §3: the view requirement and image quality
    "min_views": "int",
    "min_angle": "number",
    "quality": "number",
    "target_height": "number",
}
SWEEP_AXES = {**MODEL_AXES, "count": "int"}
MAX_SEED = 2**63 - 1  # seeds and budgets are logged and tabulated as signed 64-bit integers

TOP_KEYS = ("name", "description", "scenarios", "seeds", "budget", "backend", "sweep", "solvers")
# keys of a [[solvers]] entry that are the study's, not options for the solver's constructor
SOLVER_RESERVED = ("name", "label", "budget")


class StudyError(KeyedInputError):
    """A study file (or an in-memory study) is invalid (names the file and the key)."""


# ---------------------------------------------------------------------- keys
def canonical_json(obj: Any) -> str:
    """JSON with sorted keys, no spaces and no NaN: the same text in every process."""
    return json.dumps(
        obj, sort_keys=True, separators=(",", ":"), ensure_ascii=True, allow_nan=False
    )


def run_key(
    *,
    scenario: str,
    sweep: dict,
    solver: str,
    params: dict,
    seed: int | None,
    budget: int,
    backend: str | None,
) -> str:
    """The stable identity of one run: sha256 (hex) of the canonical JSON of its parameters.

    ``scenario`` is the identifier as written in the study file (a built-in name or the path
    as given), so moving the output folder or the checkout does not change keys.
    """
    payload = {
        "scenario": scenario,
        "sweep": sweep,
        "solver": solver,
        "params": params,
        "seed": seed,
        "budget": budget,
        "backend": backend,
    }
    return hashlib.sha256(canonical_json(payload).encode("ascii")).hexdigest()


@dataclass(frozen=True)
class RunSpec:
    """One run: a scenario, a sweep point, a solver with its parameters, a seed.

    Attributes
    ----------
    scenario
        The identifier as written in the study (built-in name or path as given).
    scenario_source
        What to hand to ``placement.scenario.load``: the built-in name or the resolved path.
    sweep
        The sweep point, ``{axis: value}`` (only the study's axes).
    solver
        Registry name.
    label
        How tables name this solver configuration.
    params
        Constructor options for ``registry.create`` (lists already expanded).
    seed
        The seed (``None`` for deterministic solvers, which run once per point).
    budget
        Objective evaluations allowed.
    backend
        The study-wide backend override (``None``: the scenario's own, or the sweep's).
    study
        The study name (not part of the key).
    """

    scenario: str
    scenario_source: str
    sweep: dict
    solver: str
    label: str
    params: dict
    seed: int | None
    budget: int | None
    backend: str | None = None
    study: str = ""

    @property
    def key(self) -> str:
        """Stable hash of the run's parameters (see ``run_key``)."""
        return run_key(
            scenario=self.scenario,
            sweep=self.sweep,
            solver=self.solver,
            params=self.params,
            seed=self.seed,
            budget=self.budget,
            backend=self.backend,
        )

    def seed_sequence(self) -> np.random.SeedSequence:
        """A ``SeedSequence`` whose entropy is the key: results depend only on the key."""
        digest = self.key
        words = [int(digest[i : i + 8], 16) for i in range(0, len(digest), 8)]
        return np.random.SeedSequence(words)

    def rng(self) -> np.random.Generator:
        """The run's generator (the same in every process and executor)."""
        return np.random.default_rng(self.seed_sequence())

    def effective_backend(self) -> str | None:
        """The backend the run asks for: the sweep's, else the study's, else ``None``."""
        return self.sweep.get("backend", self.backend)

    def to_dict(self) -> dict:
        """Plain, JSON-ready form (what executors ship to workers)."""
        return {
            "key": self.key,
            "study": self.study,
            "scenario": self.scenario,
            "scenario_source": self.scenario_source,
            "sweep": dict(self.sweep),
            "solver": self.solver,
            "label": self.label,
            "params": dict(self.params),
            "seed": self.seed,
            "budget": self.budget,
            "backend": self.backend,
        }

    @classmethod
    def from_dict(cls, d: dict) -> RunSpec:
        """Inverse of ``to_dict`` (the key is recomputed, not trusted)."""
        return cls(
            scenario=d["scenario"],
            scenario_source=d["scenario_source"],
            sweep=dict(d["sweep"]),
            solver=d["solver"],
            label=d["label"],
            params=dict(d["params"]),
            seed=d["seed"],
            budget=None if d["budget"] is None else int(d["budget"]),
            backend=d.get("backend"),
            study=d.get("study", ""),
        )


# ---------------------------------------------------------------------- spec
@dataclass(frozen=True)
class SolverEntry:
    """One ``[[solvers]]`` entry: fixed options, per-solver axes, label and budget."""

    name: str
    label: str | None
    fixed: dict
    axes: dict
    budget: int | None = None
    budget_axis: tuple[int, ...] | None = None
    index: int = 0

    def points(self) -> list[tuple[dict, int | None]]:
        """``(params, budget)`` per point of this solver's own axes, in file order."""
        names = list(self.axes)
        budgets = self.budget_axis if self.budget_axis is not None else (self.budget,)
        out = []
        for combo in itertools.product(*(self.axes[n] for n in names)):
            params = dict(self.fixed)
            params.update(zip(names, combo, strict=True))
            for b in budgets:
                out.append((params, b))
        return out

    def display(self, params: dict, budget: int | None) -> str:
        """The table label of one point: ``label`` (``{t0}``-style fields filled) or name + axes."""
        base = self.label if self.label is not None else self.name
        varying = {n: params[n] for n in self.axes}
        if self.budget_axis is not None:
            varying["budget"] = budget
        if self.label is not None and "{" in self.label:
            try:
                return self.label.format(**params, budget=budget)
            except (KeyError, IndexError, ValueError):
                pass
        if not varying:
            return base
        return base + " (" + ", ".join(f"{k}={_fmt(v)}" for k, v in varying.items()) + ")"


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


@dataclass(frozen=True)
class StudySpec:
    """A validated study: what to run, and how tables name it.

    Use ``load_study`` or ``parse_study`` to build one; ``expand`` gives the runs.
    """

    name: str
    scenarios: tuple[str, ...]
    scenario_sources: tuple[str, ...]
    seeds: tuple[int, ...]
    budget: int
    backend: str | None
    sweep: dict
    solvers: tuple[SolverEntry, ...]
    description: str = ""
    source: str | None = None
    raw: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def sweep_axes(self) -> tuple[str, ...]:
        """The names of the sweep axes, in file order."""
        return tuple(self.sweep)

    def sweep_points(self) -> list[dict]:
        """The cartesian product of the sweep axes (``[{}]`` without a ``[sweep]``)."""
        names = list(self.sweep)
        return [
            dict(zip(names, combo, strict=True))
            for combo in itertools.product(*(self.sweep[n] for n in names))
        ]

    def expand(self) -> list[RunSpec]:
        """Every run of the study, in a deterministic order.

        Scenarios x sweep points x solvers x solver-parameter points x seeds; a solver whose
        registry class says ``is_stochastic = False`` runs once per point, with seed ``None``.
        """
        stochastic = {e.name: _is_stochastic(e.name) for e in self.solvers}
        exact = {e.name: _is_exact(e.name) for e in self.solvers}
        runs: list[RunSpec] = []
        seen: dict[str, str] = {}
        for scen, source in zip(self.scenarios, self.scenario_sources, strict=True):
            for point in self.sweep_points():
                for entry in self.solvers:
                    for params, b in entry.points():
                        # an exact solver's limit is its time_limit: the study's evaluation
                        # budget would stop its proof half-way; its own entry may set one
                        budget = (None if exact[entry.name] else self.budget) if b is None else b
                        seeds = self.seeds if stochastic[entry.name] else (None,)
                        for seed in seeds:
                            run = RunSpec(
                                scenario=scen,
                                scenario_source=source,
                                sweep=dict(point),
                                solver=entry.name,
                                label=entry.display(params, b),
                                params=dict(params),
                                seed=seed,
                                budget=None if budget is None else int(budget),
                                backend=self.backend,
                                study=self.name,
                            )
                            k = run.key
                            if k in seen:
                                raise StudyError(
                                    f"two entries give the same run ({entry.name}, {params}); "
                                    "remove the duplicate",
                                    file=self.source,
                                    key=f"solvers[{entry.index}]",
                                )
                            seen[k] = entry.name
                            runs.append(run)
        return runs

    def labels(self) -> list[str]:
        """Every solver configuration label, in file order (the column order of tables)."""
        out = []
        for e in self.solvers:
            for params, b in e.points():
                lab = e.display(params, b)
                if lab not in out:
                    out.append(lab)
        return out

    def to_dict(self) -> dict:
        """JSON-ready form, enough to rebuild the report without the study file."""
        return {
            "name": self.name,
            "description": self.description,
            "source": self.source,
            "scenarios": list(self.scenarios),
            "scenario_sources": list(self.scenario_sources),
            "seeds": list(self.seeds),
            "budget": self.budget,
            "backend": self.backend,
            "sweep": {k: list(v) for k, v in self.sweep.items()},
            "solvers": [
                {
                    "name": e.name,
                    "label": e.label,
                    "fixed": e.fixed,
                    "axes": {k: list(v) for k, v in e.axes.items()},
                    "budget": e.budget,
                    "budget_axis": list(e.budget_axis) if e.budget_axis is not None else None,
                    "index": e.index,
                }
                for e in self.solvers
            ],
        }

    @classmethod
    def from_dict(cls, d: dict) -> StudySpec:
        """Inverse of ``to_dict`` (no registry or file checks: for rebuilding reports)."""
        return cls(
            name=d["name"],
            description=d.get("description", ""),
            source=d.get("source"),
            scenarios=tuple(d["scenarios"]),
            scenario_sources=tuple(d["scenario_sources"]),
            seeds=tuple(d["seeds"]),
            budget=int(d["budget"]),
            backend=d.get("backend"),
            sweep={k: tuple(v) for k, v in d["sweep"].items()},
            solvers=tuple(
                SolverEntry(
                    name=e["name"],
                    label=e.get("label"),
                    fixed=dict(e["fixed"]),
                    axes={k: tuple(v) for k, v in e["axes"].items()},
                    budget=e.get("budget"),
                    budget_axis=tuple(e["budget_axis"]) if e.get("budget_axis") else None,
                    index=e.get("index", i),
                )
                for i, e in enumerate(d["solvers"])
            ),
        )


# ---------------------------------------------------------------------- registry (lazy)
def _registry():

    return registry


def _is_stochastic(name: str) -> bool:
    try:
        cls = _registry().get(name)
    except Exception:  # validated at load; an in-memory spec may name an unknown solver
        return True
    return bool(getattr(cls, "is_stochastic", True))


def _is_exact(name: str) -> bool:
    try:
        cls = _registry().get(name)
    except Exception:
        return False
    return bool(getattr(cls, "is_exact", False))


# ---------------------------------------------------------------------- parsing
def load_study(path, *, check_solvers: bool = True, check_scenarios: bool = True) -> StudySpec:
    """Read and validate a study TOML file.

    Parameters
    ----------
    path
        The study file. Scenario paths in it are resolved against the file's folder first,
        then the current directory.
    check_solvers
        Check solver names (and their options) against ``placement.solvers.registry``.
    check_scenarios
        Check that built-in names exist and scenario paths are files.

    Raises
    ------
    StudyError
        Naming the file and the key.
    """

    path = Path(path)
    src = str(path)
    raw = read_bytes_limited(
        path, max_bytes=limit("file_bytes"), what="study file", error=StudyError
    )
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as e:
        raise StudyError(f"the file is not UTF-8 text ({e.reason})", file=src) from None
    except tomllib.TOMLDecodeError as e:
        raise StudyError(f"not valid TOML: {e}", file=src) from None
    except RecursionError:
        raise StudyError(
            "not valid TOML: arrays or tables are nested too deeply", file=src
        ) from None
    return parse_study(
        data,
        source=src,
        base_dir=path.parent,
        check_solvers=check_solvers,
        check_scenarios=check_scenarios,
    )


def parse_study(
    data: dict,
    *,
    source: str | None = None,
    base_dir=None,
    check_solvers: bool = True,
    check_scenarios: bool = True,
) -> StudySpec:
    """Validate a study held as a dict (the parsed TOML); see ``load_study``."""
    raw = copy.deepcopy(data)

    def err(msg, key=None):
        return StudyError(msg, file=source, key=key)

    if not isinstance(data, dict):
        raise err("a study must be a table")
    for k in data:
        if k not in TOP_KEYS:
            raise err(f"unknown key; valid keys are {', '.join(TOP_KEYS)}", k)

    name = data.get("name")
    if name is None:
        if source is None:
            raise err("missing", "name")
        name = Path(source).stem
    if not isinstance(name, str) or not name.strip():
        raise err("must be a non-empty string", "name")
    _check_name(name, err)
    description = data.get("description", "")
    if not isinstance(description, str):
        raise err("must be a string", "description")

    # scenarios
    if "scenarios" not in data:
        raise err("missing: list the built-in names or files to study", "scenarios")
    scen = data["scenarios"]
    if isinstance(scen, str):
        scen = [scen]
    if not isinstance(scen, list) or not scen:
        raise err("must be a non-empty list of built-in names or paths", "scenarios")
    for i, s in enumerate(scen):
        if not isinstance(s, str) or not s:
            raise err("must be a non-empty string", f"scenarios[{i}]")
    if len(set(scen)) != len(scen):
        raise err("lists a scenario twice", "scenarios")
    sources = tuple(
        _resolve_scenario(s, f"scenarios[{i}]", base_dir, check_scenarios, err)
        for i, s in enumerate(scen)
    )

    # seeds
    seeds = data.get("seeds", 1)
    max_seeds = limit("seeds")
    if _is_int(seeds):
        if seeds < 1:
            raise err("a seed count must be at least 1", "seeds")
        if seeds > max_seeds:
            raise err(
                f"{seeds} seeds exceed the limit of {max_seeds:g} "
                "(raise it with the environment variable PLACEMENT_MAX_SEEDS)",
                "seeds",
            )
        seeds = tuple(range(int(seeds)))
    elif isinstance(seeds, list):
        if not seeds:
            raise err("an empty list runs nothing; give a count or seeds", "seeds")
        if len(seeds) > max_seeds:
            raise err(
                f"{len(seeds)} seeds exceed the limit of {max_seeds:g} "
                "(raise it with the environment variable PLACEMENT_MAX_SEEDS)",
                "seeds",
            )
        for i, s in enumerate(seeds):
            if not _is_int(s) or not 0 <= s <= MAX_SEED:
                raise err("seeds must be non-negative integers below 2**63", f"seeds[{i}]")
        if len(set(seeds)) != len(seeds):
            raise err("lists a seed twice", "seeds")
        seeds = tuple(int(s) for s in seeds)
    else:
        raise err("must be a count (integer) or a list of integers", "seeds")

    # budget and backend
    if "budget" not in data:
        raise err("missing: objective evaluations per run", "budget")
    budget = _budget(data["budget"], "budget", err)
    backend = data.get("backend")
    if backend is not None and backend not in BACKENDS:
        raise err(f"unknown backend {backend!r}; choose from {', '.join(BACKENDS)}", "backend")

    # sweep
    sweep_raw = data.get("sweep", {})
    if not isinstance(sweep_raw, dict):
        raise err("must be a table of axes", "sweep")
    sweep = {}
    for axis, values in sweep_raw.items():
        key = f"sweep.{axis}"
        if axis not in SWEEP_AXES:
            raise err(f"unknown axis; valid axes are {', '.join(SWEEP_AXES)}", key)
        vals = values if isinstance(values, list) else [values]
        if not vals:
            raise err("an empty axis runs nothing", key)
        _check_axis_length(len(vals), key, err)
        out = []
        for j, v in enumerate(vals):
            out.append(
                _sweep_value(axis, v, f"{key}[{j}]" if isinstance(values, list) else key, err)
            )
        if len(set(map(canonical_json, out))) != len(out):
            raise err("lists a value twice", key)
        sweep[axis] = tuple(out)

    # solvers
    if "solvers" not in data:
        raise err("missing: at least one [[solvers]] entry", "solvers")
    entries_raw = data["solvers"]
    if not isinstance(entries_raw, list) or not entries_raw:
        raise err("must be one or more [[solvers]] tables", "solvers")
    entries = []
    for i, e in enumerate(entries_raw):
        entries.append(_solver_entry(e, i, check_solvers, err))
    labels_seen = {}
    for e in entries:
        for params, b in e.points():
            lab = e.display(params, b)
            prev = labels_seen.get(lab)
            if prev is not None and prev != (e.name, canonical_json(params), b):
                raise err(
                    f"label {lab!r} names two different solver configurations; "
                    "give each entry its own label",
                    f"solvers[{e.index}].label",
                )
            labels_seen[lab] = (e.name, canonical_json(params), b)

    _check_run_count(len(scen), sweep, entries, len(seeds), err)
    if check_scenarios:
        _preflight(tuple(scen), sources, sweep, backend, err)

    spec = StudySpec(
        name=name,
        description=description,
        source=source,
        scenarios=tuple(scen),
        scenario_sources=sources,
        seeds=seeds,
        budget=budget,
        backend=backend,
        sweep=sweep,
        solvers=tuple(entries),
        raw=raw,
    )
    spec.expand()  # duplicate runs are an error of the file: find them now
    return spec


def _check_name(name: str, err) -> None:
    # the name becomes a folder under reports/: keep it to one harmless path component
    bad = set('/\\:*?"<>|') | {"\0"}
    if any(c in bad for c in name) or name in (".", ".."):
        raise err("must be usable as a folder name (no slashes or special characters)", "name")


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_number(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _budget(v, key, err) -> int:
    if not _is_int(v) or not 1 <= v <= MAX_SEED:  # as solvers.base.check_budget: 0 is no run
        raise err("must be a positive integer (objective evaluations, >= 1) below 2**63", key)
    cap = limit("budget")
    if v > cap:
        raise err(
            f"{v} evaluations exceed the limit of {cap:g} per run "
            "(raise it with the environment variable PLACEMENT_MAX_BUDGET)",
            key,
        )
    return int(v)


def _check_axis_length(n: int, key: str, err) -> None:
    cap = limit("sweep_values")
    if n > cap:
        raise err(
            f"{n} values exceed the limit of {cap:g} per axis "
            "(raise it with the environment variable PLACEMENT_MAX_SWEEP_VALUES)",
            key,
        )


def _check_run_count(n_scenarios: int, sweep: dict, entries, n_seeds: int, err) -> None:
    """Refuse a plan too large to hold, before it is expanded (a seed count of 10^9...)."""
    points = math.prod(len(v) for v in sweep.values())
    per_point = 0
    for e in entries:
        n = math.prod(len(v) for v in e.axes.values())
        n *= len(e.budget_axis) if e.budget_axis is not None else 1
        per_point += n * (n_seeds if _is_stochastic(e.name) else 1)
    total = n_scenarios * points * per_point
    cap = limit("runs")
    if total > cap:
        raise err(
            f"the study has {total} runs, beyond the limit of {cap:g} "
            "(raise it with the environment variable PLACEMENT_MAX_RUNS)",
            "seeds" if n_seeds > 1 else "sweep",
        )


@functools.lru_cache(maxsize=32)
def _load_scenario_cached(source: str):

    return load(source)


def _preflight(scenarios, sources, sweep: dict, backend, err) -> None:
    """Every scenario loads, and every sweep point is a valid model of every scenario.

    Catches, before the first run, what would make every run of a point fail: a scenario
    path that is no scenario, ``eta = -1``, ``wind_cap = 1.5``, ``backend = "oum"`` on an
    exposure scenario, a ``count`` beyond the limits.
    """
    model_axes = [a for a in sweep if a in MODEL_AXES]
    combos = [
        dict(zip(model_axes, c, strict=True))
        for c in itertools.product(*(sweep[a] for a in model_axes))
    ]
    for i, (ident, source) in enumerate(zip(scenarios, sources, strict=True)):
        try:
            scenario = _load_scenario_cached(source)
        except PlacementInputError as e:
            raise err(f"is not a usable scenario: {e}", f"scenarios[{i}]") from None
        for combo in combos:
            changes = dict(combo)
            if backend is not None and "backend" not in changes:
                changes["backend"] = backend
            if not changes:
                continue
            try:
                scenario.with_model(**changes)
            except KeyedInputError as e:
                field = (e.key or "").removeprefix("model.")
                if field in sweep:
                    key = f"sweep.{field}"
                else:
                    key = "backend" if field == "backend" else "sweep"
                point = ", ".join(f"{k} = {v!r}" for k, v in changes.items())
                raise err(
                    f"scenario {ident!r} with {point}: {e.reason}", key
                ) from None
        for v in sweep.get("count", ()):
            try:
                scenario.with_placement(count=int(v))
            except KeyedInputError as e:
                msg = f"scenario {ident!r} with count = {v}: {e.reason}"
                raise err(msg, "sweep.count") from None


def _sweep_value(axis: str, v, key, err):
    kind = SWEEP_AXES[axis]
    if kind == "number":
        try:
            ok = _is_number(v) and math.isfinite(float(v))
        except OverflowError:  # an integer beyond the float range
            ok = False
        if not ok:
            raise err("must be a finite number", key)
        return float(v)  # 2 and 2.0 are one point, with one key
    if kind == "int":
        if not _is_int(v) or v < 0:
            raise err("must be a non-negative integer", key)
        return int(v)
    if kind == "backend":
        if v not in BACKENDS:
            raise err(f"unknown backend {v!r}; choose from {', '.join(BACKENDS)}", key)
        return v
    if kind == "wind_law":
        if v not in WIND_LAWS:
            raise err(f"unknown wind law {v!r}; choose from {', '.join(WIND_LAWS)}", key)
        return v
    raise AssertionError(kind)  # pragma: no cover


def _label_too_wide(label: str) -> bool:
    """Whether a ``{field:spec}`` of the label asks for 1000 or more characters or digits."""
    import re
    import string

    try:
        specs = [spec or "" for _t, _f, spec, _c in string.Formatter().parse(label)]
    except ValueError:
        return False  # not a format string: used as written
    return any(len(d) > 3 for spec in specs for d in re.findall(r"\d+", spec))


def _check_option_value(v, key, err) -> None:
    if isinstance(v, dict):
        raise err("solver options must be scalars (or a list of scalars: an axis)", key)
    if isinstance(v, float) and not math.isfinite(v):
        raise err("must be finite", key)
    if _is_int(v) and not -MAX_SEED - 1 <= v <= MAX_SEED:
        raise err("integers must fit in 64 bits", key)


def _solver_entry(e, i, check_solvers, err) -> SolverEntry:
    base = f"solvers[{i}]"
    if not isinstance(e, dict):
        raise err("must be a table", base)
    name = e.get("name")
    if not isinstance(name, str) or not name:
        raise err("missing or not a string: the registry name of the solver", f"{base}.name")
    label = e.get("label")
    if label is not None and (not isinstance(label, str) or not label.strip()):
        raise err("must be a non-empty string", f"{base}.label")
    if label is not None and _label_too_wide(label):
        raise err("a field width or precision of 1000 or more is not a label", f"{base}.label")
    budget = None
    budget_axis = None
    if "budget" in e:
        b = e["budget"]
        if isinstance(b, list):
            if not b:
                raise err("an empty axis runs nothing", f"{base}.budget")
            _check_axis_length(len(b), f"{base}.budget", err)
            budget_axis = tuple(_budget(x, f"{base}.budget[{j}]", err) for j, x in enumerate(b))
            if len(set(budget_axis)) != len(budget_axis):
                raise err("lists a value twice", f"{base}.budget")
        else:
            budget = _budget(b, f"{base}.budget", err)
    fixed, axes = {}, {}
    for k, v in e.items():
        if k in SOLVER_RESERVED:
            continue
        key = f"{base}.{k}"
        if isinstance(v, list):
            if not v:
                raise err("an empty axis runs nothing", key)
            _check_axis_length(len(v), key, err)
            for j, x in enumerate(v):
                if isinstance(x, list):
                    raise err("nested lists are not solver options", f"{key}[{j}]")
                _check_option_value(x, f"{key}[{j}]", err)
            if len(set(map(canonical_json, v))) != len(v):
                raise err("lists a value twice", key)
            axes[k] = tuple(v)
        else:
            _check_option_value(v, key, err)
            fixed[k] = v
    entry = SolverEntry(
        name=name,
        label=label,
        fixed=fixed,
        axes=axes,
        budget=budget,
        budget_axis=budget_axis,
        index=i,
    )
    if check_solvers:
        _check_solver(entry, base, err)
    return entry


def _check_solver(entry: SolverEntry, base: str, err) -> None:
    try:
        registry = _registry()
    except ImportError as e:  # pragma: no cover - the package is broken, not the file
        raise err(f"cannot check solver names: {e}", f"{base}.name") from None
    try:
        cls = registry.get(entry.name)
    except Exception:
        names = ", ".join(sorted(registry.names()))
        raise err(f"unknown solver {entry.name!r}; choose from {names}", f"{base}.name") from None
    # build each point once: unknown options and bad values fail here, not in every run
    for params, _b in entry.points():
        if "space" in params:  # the check behind `placement optimise --space`, not a copy
            try:
                cls.check_space(params["space"], key="space")
            except PlacementInputError as e:
                raise err(f"{e}", f"{base}.space") from None
        try:
            registry.create(entry.name, **solver_options(params))
        except PlacementInputError as e:
            raise err(f"{e}", _option_key(base, e, params)) from None
        except (TypeError, ValueError) as e:
            raise err(
                f"bad options for {entry.name!r}: {e}", _option_key(base, e, params)
            ) from None


def solver_options(params: dict) -> dict:
    """The constructor options of a run (every param is one; a ``space`` option also picks
    the ``Problem``'s search space, as ``placement optimise --space`` does)."""
    return dict(params)


def _option_key(base: str, exc: Exception, params: dict) -> str:
    # point at the option the solver complained about when its message names one
    text = str(exc)
    for k in params:
        if f"'{k}'" in text or f"{k}=" in text or f" {k} " in f" {text} ":
            return f"{base}.{k}"
    return base


def _resolve_scenario(ident: str, key: str, base_dir, check: bool, err) -> str:
    """A built-in name stays a name; anything else is a path, tried beside the study file first."""
    if not _looks_like_path(ident):
        if check:
            names = _builtin_names()
            if names is not None and ident not in names:
                raise err(
                    f"unknown built-in scenario {ident!r}; choose from {', '.join(names)} "
                    "or give a path to a .toml file",
                    key,
                )
        return ident
    p = Path(ident).expanduser()
    candidates = [p] if p.is_absolute() else []
    if not p.is_absolute():
        if base_dir is not None:
            candidates.append(Path(base_dir) / p)
        candidates.append(Path.cwd() / p)
    for c in candidates:
        if c.is_file():
            return str(c.resolve())
    if check:
        dirs = [c for c in candidates if c.is_dir()]
        if dirs:
            raise err(f"{dirs[0]} is a directory, not a scenario file", key)
        tried = ", ".join(dict.fromkeys(str(c) for c in candidates))
        raise err(f"scenario file not found (tried {tried})", key)
    return str(candidates[0])


def _looks_like_path(ident: str) -> bool:
    return ident.endswith(".toml") or "/" in ident or "\\" in ident


def _builtin_names() -> list[str] | None:
    return list(builtin_names())
