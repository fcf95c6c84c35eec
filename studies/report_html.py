"""HTML reports: ``index.html`` for a study folder and for one optimised layout.

Pages come from the jinja2 templates in ``studies/templates/`` (autoescaped). They are
self-contained: the stylesheet and the small sorting script are inlined, and every image is a
PNG in the same folder referenced by a relative link, so the folder works offline and can be
zipped and sent as it is. Tables carry raw numbers in ``data-value`` so sorting a column sorts
by value, not by the rounded text shown.

``write_study_report(dir)`` reads what ``placement.studies.report.write_report`` wrote (``study.json``,
``runs.jsonl``, ``summary.csv``, ``ranks.csv``, ``figures/``), draws each point's best layout
into ``best/`` and writes ``dir/index.html``. ``write_layout_report(dir, ...)`` writes the page
of one ``placement optimise`` result with its figure and camera schedule.
"""

from __future__ import annotations

import json
import math
import re
import shlex
from pathlib import Path
from urllib.parse import quote

from placement.camera import Camera
from placement.io import atomic_write
from placement.schedule import camera_schedule, write_schedule

from .points import apply_sweep, base_scenario
from .runner import LOG_FILE, load_study_file
from .store import read_rows
from .tables import point_label

__all__ = ["render", "schedule_table", "write_layout_report", "write_study_report"]

# Summary columns shown on the page (all of them are in summary.csv), with header tooltips.
SUMMARY_COLUMNS = {
    "scenario": "scenario",
    "point": "sweep point",
    "label": "solver configuration",
    "runs": "runs aggregated",
    "errors": "runs that failed",
    "status": "most common status",
    "J_median": "median objective J over seeds",
    "J_best": "best objective J",
    "gain_median": "median gain (docs/model.md §6)",
    "cameras_median": "median camera count",
    "bound": "proven upper bound on J (exact solvers)",
    "gap_pct": "gap to the bound or best known, percent",
    "regret_median_pct": "median regret against the best known, percent",
    "hit99_pct": "runs within 1 % of the best known, percent",
    "evals_to_99_median": "median evaluations to reach 99 % of the best known",
    "wall_median_s": "median wall time, seconds",
    "rank": "rank within the point (1 = best)",
}


def _version() -> str:
    try:
        from importlib.metadata import version

        return version("placement")
    except Exception:  # noqa: BLE001 - an uninstalled checkout still renders
        return "dev"


def _env():
    import jinja2

    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(Path(__file__).with_name("templates"))),
        autoescape=True,
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
    )


def render(template: str, **context) -> str:
    """Render one template of ``studies/templates`` with ``context``."""
    return _env().get_template(template).render(version=_version(), **context)


def _atomic(path: Path, text: str) -> Path:

    return atomic_write(path, text)


# ---------------------------------------------------------------------- cells and tables
def _is_number(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _show(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return ""
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        if v != 0 and (abs(v) >= 1e5 or abs(v) < 1e-3):
            return f"{v:.3e}"
        return f"{v:.4g}" if abs(v) >= 100 else f"{v:.4f}".rstrip("0").rstrip(".")
    return str(v)


def _cell(v) -> dict:
    """``shown`` text, raw ``value`` for sorting (numbers only), and the alignment."""
    if _is_number(v):
        f = float(v)
        value = None if math.isnan(f) else ("Infinity" if f == math.inf else repr(f))
        return {"shown": _show(v), "value": value, "text": False}
    return {"shown": _show(v), "value": None, "text": True}


def _table(table_id: str, columns: list[tuple[str, str, str]], records, totals=None) -> dict:
    """``columns``: ``(key, label, tooltip)``; ``records``: dicts; ``totals`` pinned last."""
    rows = []
    for rec in records:
        rows.append({"cells": [_cell(rec.get(k)) for k, _, _ in columns], "total": False})
    if totals is not None:
        rows.append({"cells": [_cell(totals.get(k)) for k, _, _ in columns], "total": True})
    text_cols = []
    for j, (_, label, tip) in enumerate(columns):
        vals = [r["cells"][j] for r in rows]
        text_cols.append(
            {"label": label, "title": tip, "text": all(v["text"] for v in vals if v["shown"])}
        )
    return {"id": table_id, "columns": text_cols, "rows": rows}


def schedule_table(schedule: dict, table_id: str = "schedule", pair_names=None) -> dict:
    """The camera schedule (``placement.schedule.camera_schedule``) as a page table."""
    n = schedule["pairs"]
    names = pair_names or [f"pair {i}" for i in range(n)]
    cols = [
        ("id", "id", "camera id: F installed, P placed"),
        ("x", "x (m)", ""),
        ("y", "y (m)", ""),
        ("heading", "heading (deg)", "counter-clockwise from +x"),
        ("aperture", "aperture (deg)", ""),
        ("range", "range (m)", "empty = unlimited"),
        ("type", "type", ""),
        ("price", "price", ""),
        ("placement", "fixed or placed", ""),
        ("cells_watched", "cells watched", "walkable cells in view"),
    ]
    cols += [
        (f"path_share_{i}", f"share of {names[i]}", "fraction of the escape path in view")
        for i in range(n)
    ]
    totals = dict(schedule["totals"])
    totals["id"] = "total"
    totals["placement"] = f"{totals['count']} placed, {totals['cameras'] - totals['count']} fixed"
    return _table(table_id, cols, schedule["cameras"], totals)


def _records(df) -> list[dict]:
    out = []
    for rec in df.to_dict(orient="records"):
        clean = {}
        for k, v in rec.items():
            if hasattr(v, "item"):  # numpy scalar
                v = v.item()
            clean[k] = v
        out.append(clean)
    return out


def _read_csv(path: Path):
    import pandas as pd

    try:
        return pd.read_csv(path, keep_default_na=True)
    except (FileNotFoundError, pd.errors.EmptyDataError):
        return pd.DataFrame()


# ---------------------------------------------------------------------- study pages
def _point_key(row: dict) -> tuple[str, str]:
    return row["scenario"], json.dumps(row.get("sweep") or {}, sort_keys=True)


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.=-]+", "_", text.replace(" = ", "=")).strip("_") or "point"


def _best_rows(rows: list[dict]) -> list[dict]:
    """Best successful run per (scenario, sweep) point, in log order of the points."""
    best: dict = {}
    order: list = []
    for r in rows:
        if r.get("status") == "error" or r.get("objective") is None:
            continue
        k = _point_key(r)
        if k not in best:
            order.append(k)
            best[k] = r
        elif float(r["objective"]) > float(best[k]["objective"]):
            best[k] = r
    return [best[k] for k in order]


class _Sweep:
    """What ``placement.studies.points.apply_sweep`` reads from a run: its sweep and backend."""

    def __init__(self, row: dict):
        self.sweep = dict(row.get("sweep") or {})
        self.backend = row.get("backend")


def _point_section(out: Path, row: dict, spec, index: int, figures: bool) -> dict:
    from placement.objective import Evaluator


    label = point_label(row["scenario"], row.get("sweep") or {})
    section = {
        "label": label,
        "solver": row.get("label") or row.get("solver"),
        "seed": row.get("seed"),
        "objective": _show(row.get("objective")),
        "gain": _show(row.get("gain")),
        "status": row.get("status"),
        "figure": None,
        "schedule": None,
        "note": "",
    }
    sources = dict(zip(spec.scenarios, spec.scenario_sources, strict=False)) if spec else {}
    source = sources.get(row["scenario"], row["scenario"])
    try:
        scenario = apply_sweep(base_scenario(source), _Sweep(row))
        # Camera.from_dict keeps the optics keys (pixels, height, ...) of the layout JSON
        layout = tuple(
            Camera.from_dict({**c, "fixed": False}) for c in row.get("layout") or []
        )
        ev = Evaluator(scenario, full_fields=True)
        evaluation = ev.evaluate(layout)
        schedule = camera_schedule(
            scenario, layout, evaluator=ev, evaluation=evaluation, status=row.get("status"),
            bound=row.get("bound"),
        )
        section["schedule"] = schedule_table(schedule, f"schedule-{index}")
        if figures:
            import matplotlib

            matplotlib.use("Agg")
            from placement.plot import plot_evaluation, save_figure

            name = f"best/{index:02d}_{_slug(label)}.png"
            save_figure(plot_evaluation(scenario, evaluation, ev), out / name, dpi=80, close=True)
            section["figure"] = {
                "src": quote(name),
                "alt": f"best layout, {label}",
                "caption": f"{label}: best layout ({section['solver']}, seed {row.get('seed')})",
            }
    except Exception as e:  # noqa: BLE001 - a scenario that moved on must not sink the page
        section["note"] = f"layout not redrawn: {type(e).__name__}: {e}"
    return section


def write_study_report(out_dir, *, figures: bool | None = None) -> Path:
    """Write ``out_dir/index.html`` for a study folder (see the module docstring).

    Parameters
    ----------
    out_dir
        A folder written by ``run_study`` / ``rebuild_report``.
    figures
        Draw each point's best layout into ``best/``; default: when ``figures/`` exists.

    Returns
    -------
    pathlib.Path
        The page.
    """

    out = Path(out_dir)
    spec, plan = load_study_file(out)
    doc = json.loads((out / "study.json").read_text(encoding="utf-8"))
    by_key = {r["key"]: r for r in read_rows(out / LOG_FILE)}
    rows = [by_key[k] for k in plan if k in by_key]
    if figures is None:
        figures = (out / "figures").is_dir()

    summary = _read_csv(out / "summary.csv")
    if not summary.empty and spec.sweep:
        summary = summary.copy()
        summary.insert(1, "point", [_sweep_text(r, spec) for r in _records(summary)])
    cols = [(k, k, tip) for k, tip in SUMMARY_COLUMNS.items() if k in summary.columns]
    summary_table = _table("summary", cols, _records(summary))
    ranks = _read_csv(out / "ranks.csv")
    ranks_table = _table("ranks", [(c, c, "") for c in ranks.columns], _records(ranks))

    best_dir = out / "best"
    if figures and best_dir.is_dir():
        for old in best_dir.glob("*.png"):
            old.unlink()
    points = [_point_section(out, r, spec, i, figures) for i, r in enumerate(_best_rows(rows))]

    figure_list = []
    for p in sorted((out / "figures").glob("*.png")) if (out / "figures").is_dir() else []:
        rel = p.relative_to(out).as_posix()
        figure_list.append({"src": quote(rel), "alt": p.stem, "caption": p.stem})
    files = [f for f in ("summary.csv", "summary.md", "summary.tex", "ranks.csv", "runs.csv",
                         "runs.jsonl") if (out / f).is_file()]
    html = render(
        "study.html",
        title=f"placement study {spec.name}",
        name=spec.name,
        description=spec.description or "",
        n_rows=len(rows),
        n_planned=len(plan),
        n_errors=sum(1 for r in rows if r.get("status") == "error"),
        scenarios=list(spec.scenarios),
        n_seeds=len(spec.seeds),
        files=files,
        summary=summary_table,
        ranks=ranks_table,
        points=points,
        figures=figure_list,
        spec_text=json.dumps(doc["spec"], indent=2),
    )
    return _atomic(out / "index.html", html)


def _sweep_text(rec: dict, spec) -> str:
    axes = list(spec.sweep) if spec is not None else []
    parts = [f"{a} = {_show(rec.get(f'sweep.{a}', rec.get(a)))}" for a in axes if a in rec
             or f"sweep.{a}" in rec]
    return ", ".join(parts)


# ---------------------------------------------------------------------- one layout
def write_layout_report(
    out_dir, scenario, evaluator, evaluation, schedule: dict, result: dict, *, argv=()
) -> Path:
    """Write ``out_dir/index.html`` (with ``layout.png``, ``schedule.{csv,json}``,
    ``result.json``) for one optimised layout.

    Parameters
    ----------
    out_dir
        The folder (created).
    scenario, evaluator, evaluation
        The scenario, an ``Evaluator(full_fields=True)`` and its evaluation of the layout.
    schedule
        ``placement.schedule.camera_schedule`` of the layout.
    result
        The dict ``placement optimise --json`` prints.
    argv
        The command line, shown on the page.
    """
    import matplotlib

    matplotlib.use("Agg")
    from placement.plot import plot_evaluation, save_figure

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    save_figure(plot_evaluation(scenario, evaluation, evaluator), out / "layout.png", close=True)
    write_schedule(schedule, out / "schedule.csv")
    write_schedule(schedule, out / "schedule.json")
    clean = json.loads(json.dumps(result, default=str), parse_constant=lambda c: None)
    _atomic(out / "result.json", json.dumps(clean, indent=2) + "\n")

    facts = [
        ("solver", result.get("solver")),
        ("status", result.get("status")),
        ("objective J", _show(result.get("objective"))),
        ("gain", _show(result.get("gain"))),
    ]
    if result.get("bound") is not None:
        facts += [("bound", _show(result.get("bound"))), ("gap", _show(result.get("gap")))]
    facts += [
        ("cameras placed", result.get("count")),
        ("cameras installed", len(scenario.cameras)),
        ("price of placed cameras", _show(schedule["totals"]["price"])),
        ("evaluations", result.get("evaluations")),
        ("wall time (s)", _show(result.get("wall_s"))),
        ("seed", result.get("seed")),
        ("model", f"{scenario.model.kind}, eta = {_show(scenario.model.eta)}, "
                  f"backend {evaluation.backend}"),
    ]
    pairs = []
    for i, (p, v, nv) in enumerate(
        zip(scenario.pairs, evaluation.values, evaluation.normalised, strict=True)
    ):
        pairs.append(
            {
                "pair": i,
                "start": f"({_show(float(p.start[0]))}, {_show(float(p.start[1]))})",
                "target": f"({_show(float(p.target[0]))}, {_show(float(p.target[1]))})",
                "value": float(v),
                "normalised": float(nv),
                "watched": schedule["totals"].get(f"path_share_{i}"),
            }
        )
    pair_cols = [
        ("pair", "pair", ""),
        ("start", "start (m)", ""),
        ("target", "target (m)", ""),
        ("value", "cost u", "the adversary's best cost"),
        ("normalised", "normalised", "the per-pair term whose mean is J (docs/model.md §6)"),
        ("watched", "share watched", "fraction of the escape path in view"),
    ]
    html = render(
        "layout.html",
        title=f"placement layout: {scenario.name}",
        scenario=scenario.name,
        description=scenario.description,
        facts=facts,
        plot={"src": "layout.png", "alt": f"layout on {scenario.name}", "caption":
              "plan, camera views, value map and escape paths (green unseen, purple seen)"},
        schedule=schedule_table(schedule),
        pairs=_table("pairs", pair_cols, pairs),
        command="placement " + shlex.join(str(a) for a in argv),
    )
    return _atomic(out / "index.html", html)
