"""Derived views of a run log: the tables of ``runs.csv``, ``summary.{csv,md,tex}``, ``ranks.csv``.

:func:`placement.studies.report.write_report` writes them (with the figures); this module only computes.

Everything here is a pure function of the logged rows and the study (docs/architecture.md): a report
can be rebuilt at any time. Aggregates never cross scenarios or sweep points.

Definitions (per scenario x sweep point; ``J*`` = best known value, ``J0`` = no cameras):

* ``J*`` is the objective of an exact solver's run with status ``optimal`` where there is
  one (its evaluator value, not the MIP's own number), else the best ``J`` any run found;
  ``best_known_source`` says which. An exact optimum is over the candidate set (docs/model.md §7):
  when a continuous search beats it, the best found value is used and the source says so.
* regret of a run ``= (J* - J) / (J* - J0)``: 0 at the best known value, 1 with no camera
  (the gain scale); ``gap_pct = 100 (J* - median J) / |J*|`` is the value-relative gap.
* a run *reaches f of the best known* when ``J >= J0 + f (J* - J0)`` (regret <= 1 - f),
  with a 1e-9 relative tolerance; ``hit99_pct`` is the share of runs that do for f = 0.99.
* evaluations to reach the target come from the run's best-so-far history;
  ``ert99 = (sum over successful runs of their evaluations to the target + sum over the
  others of their evaluations) / successes`` (inf without a success).
* ``rank`` orders the configurations of one point by mean ``J`` (1 = best, ties share);
  ``p_holm`` is a two-sided Mann-Whitney test of each configuration's ``J`` against the
  best-ranked configuration with at least two runs (Holm-corrected within the point; a
  deterministic solver's single run cannot be tested), ``a12`` the Vargha-Delaney effect
  size ``P(J_this > J_ref) + P(=)/2`` against the same reference.
* runs that placed more cameras than the point's count (``tdsa`` with a larger
  ``max_cameras``) are reported but never set ``J*``; ``cameras_median`` shows the count.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

from placement.io import atomic_write

from .spec import StudySpec, canonical_json

__all__ = [
    "atomic_csv",
    "TARGETS",
    "evaluations_to_reach",
    "point_label",
    "ranks_table",
    "runs_frame",
    "summarise",
    "to_latex",
    "to_markdown",
]

TARGETS = (0.95, 0.99, 1.0)
TOL = 1e-9

# columns of summary.md, with how to print each (header, column, format)
_MD_COLUMNS = (
    ("solver", "label", "text"),
    ("runs", "runs", "int"),
    ("err", "errors", "int"),
    ("J mean", "J_mean", "J"),
    ("J sd", "J_std", "J"),
    ("J median", "J_median", "J"),
    ("J best", "J_best", "J"),
    ("gain mean", "gain_mean", "gain"),
    ("gain best", "gain_best", "gain"),
    ("gap %", "gap_pct", "pct"),
    ("regret med % (IQR)", ("regret_median_pct", "regret_iqr_pct"), "pct_iqr"),
    ("hit 99 (% runs)", "hit99_pct", "pct0"),
    ("hit 100 (% runs)", "hit100_pct", "pct0"),
    ("evals to 99 (med)", "evals_to_99_median", "int"),
    ("ERT 99", "ert99", "int"),
    ("cams", "cameras_median", "rank"),
    ("status", "status", "text"),
    ("bound", "bound", "J"),
    ("evals", "evaluations_median", "int"),
    ("wall s", "wall_median_s", "sec"),
    ("rank", "rank", "rank"),
    ("p (Holm)", "p_holm", "p"),
    ("A12", "a12", "gain"),
)
_TEX_COLUMNS = (
    ("solver", "label", "text"),
    ("runs", "runs", "int"),
    ("$\\bar J$", "J_mean", "J"),
    ("sd", "J_std", "J"),
    ("best $J$", "J_best", "J"),
    ("gain", "gain_mean", "gain"),
    ("gap \\%", "gap_pct", "pct"),
    ("hit 99 \\%", "hit99_pct", "pct0"),
    ("ERT 99", "ert99", "int"),
    ("evals", "evaluations_median", "int"),
    ("wall s", "wall_median_s", "sec"),
    ("rank", "rank", "rank"),
)


# ---------------------------------------------------------------------- flat runs
def _ok(row: dict) -> bool:
    return row.get("status") != "error" and row.get("objective") is not None


def runs_frame(rows: list[dict], spec: StudySpec | None = None) -> pd.DataFrame:
    """One flat row per run: parameters as ``sweep.<axis>`` / ``param.<name>`` columns.

    Nested fields are flattened (``model.eta``, ``grid.nx``); the layout is a JSON string;
    the history is left out (it lives in ``runs.jsonl``).
    """
    axes = list(spec.sweep_axes) if spec is not None else []
    params: list[str] = []
    for r in rows:
        for a in r.get("sweep") or {}:
            if a not in axes:
                axes.append(a)
        for p in r.get("params") or {}:
            if p not in params:
                params.append(p)
    out = []
    for r in rows:
        d = {"key": r["key"], "study": r.get("study"), "scenario": r["scenario"]}
        for a in axes:
            d[f"sweep.{a}"] = (r.get("sweep") or {}).get(a)
        d["solver"] = r["solver"]
        d["label"] = r.get("label", r["solver"])
        for p in params:
            d[f"param.{p}"] = (r.get("params") or {}).get(p)
        for k in (
            "seed",
            "budget",
            "backend",
            "status",
            "objective",
            "gain",
            "score",
            "bound",
            "gap",
            "evaluations",
            "wall_s",
            "run_time_s",
            "count",
            "J0",
            "J1",
        ):
            d[k] = r.get(k)
        for group, fields in (
            ("model", ("kind", "eta", "backend", "count", "min_views", "min_angle", "quality")),
            ("grid", ("nx", "ny", "cell")),
        ):
            sub = r.get(group) or {}
            for f in fields:
                d[f"{group}.{f}"] = sub.get(f)
        d["message"] = r.get("message") or ""
        d["error"] = r.get("error") or ""
        d["layout"] = json.dumps(r.get("layout") or [], separators=(",", ":"))
        out.append(d)
    df = pd.DataFrame(out)
    if len(df):
        df["seed"] = df["seed"].astype("Int64")
        for c in ("evaluations", "count", "budget"):
            df[c] = pd.to_numeric(df[c], errors="coerce").astype("Int64")
        for c in (
            "objective",
            "gain",
            "score",
            "bound",
            "gap",
            "wall_s",
            "run_time_s",
            "J0",
            "J1",
        ):
            df[c] = pd.to_numeric(df[c], errors="coerce").astype("float64")
    return df


# ---------------------------------------------------------------------- per-run quantities
def evaluations_to_reach(row: dict, target: float) -> float:
    """First evaluation at which the run's best-so-far reached ``target``; nan if never.

    For solvers whose history is a penalised score (``tdsa``: ``J - price * count``) the
    history says nothing about ``J``, so nan unless the final ``J`` says the first one did.
    """
    J = row.get("objective")
    if J is None or J < target:
        return math.nan
    hist = row.get("history") or {}
    ev, best = hist.get("evaluation") or [], hist.get("best") or []
    score = row.get("score")
    history_is_J = score is None or abs(score - J) <= TOL * max(1.0, abs(J))
    if history_is_J:
        for e, b in zip(ev, best, strict=False):
            if b is not None and b >= target:
                return float(e)
    # reached only by the final layout (e.g. an exact solver that evaluates it at the end)
    n = row.get("evaluations")
    return float(n) if n is not None else math.nan


def model_settings(row: dict) -> str:
    """``"min_views = 2, min_angle = 30, quality = 125"``: a run's view and quality model.

    Read from the row's ``model`` record (docs/model.md §3); rows written before these
    settings existed read as the defaults (``min_views = 1``, no angle, no quality).
    """
    m = row.get("model") or {}
    k = int(m.get("min_views") or 1)
    parts = [f"min_views = {k}"]
    if k >= 2 and m.get("min_angle"):  # the angle means nothing to a single view
        parts.append(f"min_angle = {_short(m['min_angle'])}")
    if m.get("quality") is not None:
        parts.append(f"quality = {_short(m['quality'])}")
    return ", ".join(parts)


def point_label(scenario: str, sweep: dict) -> str:
    """``"office, eta = 2, count = 3"``: how tables and figures name a point."""
    parts = [scenario] + [f"{k} = {_short(v)}" for k, v in sweep.items()]
    return ", ".join(parts)


def _short(v) -> str:
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def _params_text(params: dict) -> str:
    return ", ".join(f"{k}={_short(v)}" for k, v in params.items())


def _a12(x: np.ndarray, y: np.ndarray) -> float:
    """Vargha-Delaney A12: P(X > Y) + P(X = Y) / 2."""
    gt = (x[:, None] > y[None, :]).sum()
    eq = (x[:, None] == y[None, :]).sum()
    return float((gt + 0.5 * eq) / (len(x) * len(y)))


def _holm(p: dict) -> dict:
    items = sorted(p.items(), key=lambda kv: kv[1])
    m = len(items)
    out, running = {}, 0.0
    for i, (k, v) in enumerate(items):
        running = max(running, min(1.0, (m - i) * v))
        out[k] = running
    return out


# ---------------------------------------------------------------------- summary
def _ordered_points(rows: list[dict], spec: StudySpec | None):
    """``(scenario, sweep)`` in study order (then any extra ones in log order)."""
    order = []
    if spec is not None:
        for s in spec.scenarios:
            for p in spec.sweep_points():
                order.append((s, canonical_json(p)))
    for r in rows:
        k = (r["scenario"], canonical_json(r.get("sweep") or {}))
        if k not in order:
            order.append(k)
    return order


def summarise(rows: list[dict], spec: StudySpec | None = None) -> pd.DataFrame:
    """One row per scenario x sweep point x solver configuration, aggregated over seeds.

    See the module docstring for every definition.
    """
    labels = spec.labels() if spec is not None else []
    for r in rows:
        if r.get("label") not in labels:
            labels.append(r.get("label"))
    by_point: dict[tuple, list[dict]] = {}
    for r in rows:
        by_point.setdefault((r["scenario"], canonical_json(r.get("sweep") or {})), []).append(r)
    axes = list(spec.sweep_axes) if spec is not None else []
    for r in rows:
        for a in r.get("sweep") or {}:
            if a not in axes:
                axes.append(a)

    records = []
    for point in _ordered_points(rows, spec):
        prow = by_point.get(point)
        if not prow:
            continue
        scenario, sweep_json = point
        sweep = json.loads(sweep_json)
        ok = [r for r in prow if _ok(r)]
        # a count-varying solver (tdsa) may place more cameras than the point asks for: it
        # solved another problem, so it is reported but does not set the best known value
        fair = [r for r in ok if _within_count(r)]
        best_found = max((r["objective"] for r in fair), default=math.nan)
        optimal = [r["objective"] for r in fair if r.get("status") == "optimal"]
        # the certificate: the best value an exact solver proved optimal over its own
        # candidate set, and the configuration (label) whose set it is
        proven = [r for r in fair if r.get("status") == "optimal"]
        certified = max(proven, key=lambda r: r["objective"], default=None)
        if optimal and max(optimal) >= best_found - TOL * max(1.0, abs(best_found)):
            J_star, source = max(optimal), "optimal"
        elif optimal:
            # an exact solver's optimum is over its candidate set; a continuous search can
            # beat it, and then the best found is the better reference
            J_star, source = best_found, "best found (above the exact candidate-set optimum)"
        else:
            J_star, source = best_found, "best found"
        J0s = [r["J0"] for r in ok if r.get("J0") is not None]
        J0 = J0s[0] if J0s else math.nan
        span = J_star - J0 if math.isfinite(J0) else math.nan
        tol = TOL * max(1.0, abs(J_star)) if math.isfinite(J_star) else 0.0

        def target(f, J0=J0, span=span, J_star=J_star):
            if not math.isfinite(J0):
                return f * J_star  # no J0 logged: fall back to a share of the value itself
            return J0 + f * span

        groups: dict[str, list[dict]] = {}
        for r in prow:
            groups.setdefault(r.get("label"), []).append(r)
        point_recs = []
        for lab in labels:
            g = groups.get(lab)
            if not g:
                continue
            gok = [r for r in g if _ok(r)]
            J = np.array([r["objective"] for r in gok], dtype=float)
            G = np.array(
                [r["gain"] if r.get("gain") is not None else math.nan for r in gok], dtype=float
            )
            E = np.array(
                [r["evaluations"] if r.get("evaluations") is not None else math.nan for r in gok],
                dtype=float,
            )
            C = np.array(
                [r["count"] if r.get("count") is not None else math.nan for r in gok],
                dtype=float,
            )
            W = np.array(
                [r["wall_s"] if r.get("wall_s") is not None else math.nan for r in gok],
                dtype=float,
            )
            rec = {"scenario": scenario}
            for a in axes:
                rec[f"sweep.{a}"] = sweep.get(a)
            first = g[0]
            rec.update(
                label=lab,
                solver=first["solver"],
                params=_params_text(first.get("params") or {}),
                runs=len(g),
                errors=len(g) - len(gok),
                status=_mode([r.get("status") for r in g]),
            )
            n = len(J)
            rec.update(
                J_mean=_mean(J),
                J_median=_median(J),
                J_std=float(np.std(J, ddof=1)) if n > 1 else math.nan,
                J_best=float(J.max()) if n else math.nan,
                gain_mean=_mean(G),
                gain_median=_median(G),
                gain_std=float(np.nanstd(G, ddof=1)) if n > 1 else math.nan,
                gain_best=float(np.nanmax(G)) if n and np.isfinite(G).any() else math.nan,
                cameras_median=_median(C),
                evaluations_median=_median(E),
                wall_median_s=_median(W),
            )
            bounds = [r["bound"] for r in gok if r.get("bound") is not None]
            rec["bound"] = min(bounds) if bounds else math.nan
            rec["J0"] = J0
            rec["model"] = model_settings(gok[0] if gok else first)
            rec["best_known"] = J_star
            rec["best_known_source"] = source
            rec["certified"] = certified["objective"] if certified else math.nan
            rec["certified_by"] = certified.get("label") if certified else None
            if n and math.isfinite(J_star):
                if span > tol:
                    regret = (J_star - J) / span
                else:
                    regret = np.where(J >= J_star - tol, 0.0, 1.0)
                rec["gap_pct"] = 100.0 * (J_star - float(np.median(J))) / max(abs(J_star), TOL)
                rec["regret_median_pct"] = 100.0 * float(np.median(regret))
                rec["regret_iqr_pct"] = 100.0 * float(np.subtract(*np.percentile(regret, [75, 25])))
                for f in TARGETS:
                    t = J_star if f == 1.0 else target(f)
                    hit = J >= t - tol
                    rec[f"hit{round(f * 100)}_pct"] = 100.0 * float(hit.mean())
                t99 = target(0.99) - tol
                reach = [evaluations_to_reach(r, t99) for r in gok]
                succ = [e for e in reach if math.isfinite(e)]
                fails = [
                    r.get("evaluations") or 0
                    for r, e in zip(gok, reach, strict=True)
                    if not math.isfinite(e)
                ]
                rec["evals_to_99_median"] = float(np.median(succ)) if succ else math.nan
                rec["ert99"] = (sum(succ) + sum(fails)) / len(succ) if succ else math.inf
            else:
                for c in (
                    "gap_pct",
                    "regret_median_pct",
                    "regret_iqr_pct",
                    "evals_to_99_median",
                    "ert99",
                ):
                    rec[c] = math.nan
                for f in TARGETS:
                    rec[f"hit{round(f * 100)}_pct"] = math.nan
            rec["_J"] = J
            point_recs.append(rec)
        _rank_and_test(point_recs)
        records.extend(point_recs)
    for rec in records:
        rec.pop("_J", None)
    cols_front = ["scenario", *[f"sweep.{a}" for a in axes], "label", "solver", "params"]
    df = pd.DataFrame(records)
    if not len(df):
        return pd.DataFrame(columns=cols_front)
    rest = [c for c in df.columns if c not in cols_front]
    return df[cols_front + rest]


def _rank_and_test(recs: list[dict]) -> None:
    """Fill ``rank``, ``p_holm`` and ``a12`` within one point."""
    from scipy.stats import mannwhitneyu

    means = [(r["J_mean"] if math.isfinite(r["J_mean"]) else -math.inf) for r in recs]
    ranks = pd.Series(means).rank(ascending=False, method="min")
    for r, rk, m in zip(recs, ranks, means, strict=True):
        r["rank"] = float(rk) if math.isfinite(m) else math.nan
        r["p_holm"] = math.nan
        r["a12"] = math.nan
    # the reference is the best-ranked configuration with a sample to test against: a
    # deterministic solver's single run cannot enter a rank-sum test
    valid = [r for r in recs if math.isfinite(r["rank"]) and len(r["_J"]) >= 2]
    if len(valid) < 2:
        return
    best = min(valid, key=lambda r: (r["rank"], -r["J_median"]))
    pvals = {}
    for i, r in enumerate(recs):
        if r is best or len(r["_J"]) < 2:
            continue
        r["a12"] = _a12(r["_J"], best["_J"])
        x, y = r["_J"], best["_J"]
        if np.ptp(np.concatenate([x, y])) == 0:
            pvals[i] = 1.0
        else:
            pvals[i] = float(mannwhitneyu(x, y, alternative="two-sided").pvalue)
    for i, p in _holm(pvals).items():
        recs[i]["p_holm"] = p


def _within_count(r: dict) -> bool:
    asked = (r.get("model") or {}).get("count")  # requested; the row's `count` was placed
    n = r.get("count")
    return asked is None or n is None or n <= asked


def _mean(a) -> float:
    a = a[np.isfinite(a)]
    return float(a.mean()) if len(a) else math.nan


def _median(a) -> float:
    a = a[np.isfinite(a)]
    return float(np.median(a)) if len(a) else math.nan


def _mode(values):
    vals = [v for v in values if v is not None]
    if not vals:
        return None
    return max(dict.fromkeys(vals), key=vals.count)


def ranks_table(summary: pd.DataFrame) -> pd.DataFrame:
    """Rank of each configuration (columns) at each scenario x sweep point (rows)."""
    if not len(summary):
        return pd.DataFrame()
    index = ["scenario", *[c for c in summary.columns if c.startswith("sweep.")]]
    labels = list(dict.fromkeys(summary["label"]))
    s = summary.copy()
    s["_point"] = s[index].astype(str).agg(" | ".join, axis=1)
    order = list(dict.fromkeys(s["_point"]))
    pivot = s.pivot_table(index="_point", columns="label", values="rank", aggfunc="first")
    pivot = pivot.reindex(index=order, columns=[lab for lab in labels if lab in pivot.columns])
    firsts = s.drop_duplicates("_point").set_index("_point")[index]
    out = firsts.join(pivot).reset_index(drop=True)
    out.columns.name = None
    return out


# ---------------------------------------------------------------------- formatting
def _fmt(v, kind: str, tex: bool = False) -> str:
    if kind == "text":
        return "" if v is None else str(v)
    if kind == "pct_iqr":
        med, iqr = v
        if med is None or not math.isfinite(med):
            return "—" if not tex else "--"
        return f"{med:.1f} ({iqr:.1f})"
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "—" if not tex else "--"
    if isinstance(v, float) and math.isinf(v):
        return "∞" if not tex else "$\\infty$"
    if kind == "int":
        return f"{round(v):d}"
    if kind == "J":
        return f"{v:.4f}"
    if kind == "gain":
        return f"{v:.3f}"
    if kind == "pct":
        return f"{v:.2f}"
    if kind == "pct0":
        return f"{v:.0f}"
    if kind == "rank":
        return f"{v:g}"
    if kind == "p":
        return "<0.001" if v < 1e-3 else f"{v:.3f}"
    if kind == "sec":
        if v >= 100:
            return f"{v:.0f}"
        return f"{v:.3g}"
    return str(v)


def _cell(rec, col, kind, tex=False):
    if isinstance(col, tuple):
        return _fmt(tuple(rec.get(c) for c in col), kind, tex)
    return _fmt(rec.get(col), kind, tex)


def _md_escape(s: str) -> str:
    return s.replace("|", "\\|")


def _source_text(rec) -> str:
    """Where J* comes from, in words: which configuration's candidate set is proven."""
    source, by = rec["best_known_source"], rec.get("certified_by")
    if not isinstance(by, str) or not by:
        return str(source)
    if source == "optimal":
        return f"proven optimal on the candidate set of \u201c{by}\u201d"
    cert = rec.get("certified")
    above = 100.0 * (rec["best_known"] - cert) / max(abs(cert), TOL)
    return (
        f"best found, {above:.2f} % above {_fmt(cert, 'J')}, the proven optimum on the "
        f"candidate set of \u201c{by}\u201d"
    )


def _md_table(header: list[str], body: list[list[str]], right: list[bool]) -> str:
    lines = ["| " + " | ".join(header) + " |"]
    lines.append("| " + " | ".join("---:" if r else ":---" for r in right) + " |")
    for row in body:
        lines.append("| " + " | ".join(_md_escape(c) for c in row) + " |")
    return "\n".join(lines)


def _points_of(summary: pd.DataFrame):
    axes = [c for c in summary.columns if c.startswith("sweep.")]
    keys = ["scenario", *axes]
    seen = []
    for _, rec in summary.iterrows():
        k = tuple(_hashable(rec[c]) for c in keys)
        if k not in seen:
            seen.append(k)
    for k in seen:
        mask = np.ones(len(summary), dtype=bool)
        for c, v in zip(keys, k, strict=True):
            mask &= summary[c].map(_hashable).to_numpy() == v
        yield k[0], dict(zip([a[6:] for a in axes], k[1:], strict=True)), summary[mask]


def _hashable(v):
    if isinstance(v, float) and math.isnan(v):
        return None
    return v


def to_markdown(summary: pd.DataFrame, spec: StudySpec | None = None, *, extra: str = "") -> str:
    """``summary.md``: one table per scenario x sweep point, then the rank table."""
    title = spec.name if spec is not None else "study"
    out = [f"# Study `{title}`", ""]
    if spec is not None and spec.description:
        out += [spec.description.strip(), ""]
    if spec is not None:
        out += [
            f"Seeds: {len(spec.seeds)} per stochastic configuration; budget {spec.budget} objective "
            f"evaluations per run (unless a solver entry says otherwise; exact solvers are "
            f"limited by their time limit instead)"
            + (f"; backend `{spec.backend}` for every scenario" if spec.backend else "")
            + ".",
            "",
        ]
    out += [
        "J\\* is the best known value of the point (`optimal`: proven by an exact solver). "
        "Regret = (J\\* − J)/(J\\* − J0) with J0 the value without placed cameras; "
        "*hit 99 %* = share of runs with regret ≤ 1 % (J ≥ J0 + 0.99 (J\\* − J0)); "
        "*ERT 99* = expected evaluations to get there (successes' evaluations to target plus "
        "failures' full runs, over successes); *gap %* = 100 (J\\* − median J)/J\\*; rank by mean J; "
        "p = two-sided Mann-Whitney against the best-ranked configuration with two or more runs, "
        "Holm-corrected per point; A12 = P(J > J of that reference). Runs with more cameras "
        "than the point's count (cams) never set J\\*.",
        "",
    ]
    current = None
    for scenario, sweep, block in _points_of(summary):
        if scenario != current:
            out += [f"## {scenario}", ""]
            current = scenario
        first = block.iloc[0]
        head = ", ".join(f"{k} = {_short(v)}" for k, v in sweep.items()) or "default parameters"
        jstar = _fmt(first["best_known"], "J")
        out += [
            f"### {head}",
            "",
            f"J\\* = {jstar} ({_source_text(first)}); J0 = {_fmt(first['J0'], 'J')}.",
            "",
        ]
        settings = first.get("model")
        if isinstance(settings, str) and settings and settings != "min_views = 1":
            out += [f"Model: {settings}.", ""]
        cols = list(_MD_COLUMNS)
        if not (block["errors"] > 0).any():
            cols = [c for c in cols if c[1] != "errors"]
        body = [[_cell(rec, c, k) for _h, c, k in cols] for rec in block.to_dict("records")]
        out += [_md_table([h for h, _c, _k in cols], body, [k != "text" for _h, _c, k in cols]), ""]
    ranks = ranks_table(summary)
    if (
        len(ranks)
        and len([c for c in ranks.columns if c not in ("scenario",) and not c.startswith("sweep.")])
        > 1
    ):
        out += ["## Ranks by mean J (1 = best; per point, never pooled)", ""]
        header = [c[6:] if c.startswith("sweep.") else c for c in ranks.columns]
        body = [
            [_fmt(v, "rank") if not isinstance(v, str) else v for v in row]
            for row in ranks.itertuples(index=False)
        ]
        body = [[_short(v) if not isinstance(v, str) else v for v in r] for r in body]
        out += [_md_table(header, body, [i > 0 for i in range(len(header))]), ""]
    if extra:
        out += [extra.rstrip(), ""]
    return "\n".join(out)


_TEX_SPECIAL = {
    "\\": "\\textbackslash{}",
    "&": "\\&",
    "%": "\\%",
    "$": "\\$",
    "#": "\\#",
    "_": "\\_",
    "{": "\\{",
    "}": "\\}",
    "~": "\\textasciitilde{}",
    "^": "\\textasciicircum{}",
}


def _tex_escape(s: str) -> str:
    return "".join(_TEX_SPECIAL.get(ch, ch) for ch in str(s))


def to_latex(summary: pd.DataFrame, spec: StudySpec | None = None) -> str:
    """``summary.tex``: a booktabs ``tabular`` per scenario (sweep axes as leading columns)."""
    title = spec.name if spec is not None else "study"
    out = [
        f"% Study {title}: generated from runs.jsonl by studies.tables; needs \\usepackage{{booktabs}}",
    ]
    axes = [c for c in summary.columns if c.startswith("sweep.")]
    for scenario in dict.fromkeys(summary["scenario"]) if len(summary) else []:
        block = summary[summary["scenario"] == scenario]
        cols = [(a[6:], a, "axis") for a in axes] + list(_TEX_COLUMNS)
        align = "".join("l" if k in ("text", "axis") else "r" for _h, _c, k in cols)
        out += [
            "",
            f"% scenario {scenario}",
            "\\begin{table}[ht]",
            "\\centering\\small",
            f"\\caption{{Study {_tex_escape(title)}: scenario {_tex_escape(scenario)} "
            f"(mean over seeds; gap and hits relative to the best known value).}}",
            f"\\begin{{tabular}}{{{align}}}",
            "\\toprule",
            " & ".join(
                h if k != "axis" else f"${_tex_escape(h)}$" if h == "eta" else _tex_escape(h)
                for h, _c, k in cols
            ).replace("$eta$", "$\\eta$")
            + " \\\\",
            "\\midrule",
        ]
        prev_point = None
        for rec in block.to_dict("records"):
            point = tuple(_hashable(rec[a]) for a in axes)
            if prev_point is not None and point != prev_point:
                out.append("\\addlinespace")
            cells = []
            for _h, c, k in cols:
                if k == "axis":
                    cells.append(_tex_escape(_short(rec[c])) if point != prev_point else "")
                elif k == "text":
                    cells.append(_tex_escape(_cell(rec, c, k, tex=True)))
                else:
                    cells.append(_cell(rec, c, k, tex=True))
            prev_point = point
            out.append(" & ".join(cells) + " \\\\")
        out += ["\\bottomrule", "\\end{tabular}", "\\end{table}"]
    return "\n".join(out) + "\n"


# ---------------------------------------------------------------------- writing
def atomic_csv(df: pd.DataFrame, path) -> Path:
    """Write ``df`` as CSV so a reader never sees half a file (temporary, then rename)."""

    return atomic_write(Path(path), lambda fh: df.to_csv(fh, index=False))
