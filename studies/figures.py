"""Study figures: each ``*_data`` function computes, each ``plot_*`` function renders into ``ax``."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pandas as pd

from placement.camera import Camera
from placement.objective import Evaluator

from .points import apply_sweep, base_scenario
from .spec import RunSpec, StudySpec, canonical_json

__all__ = [
    "best_rows",
    "convergence_data",
    "cost_protection_data",
    "eta_tradeoff_data",
    "heatmap_data",
    "plot_best_layout",
    "plot_convergence",
    "plot_cost_protection",
    "plot_eta_tradeoff",
    "plot_heatmap",
    "write_figures",
]

# a study with a long sweep would otherwise draw hundreds of pictures nobody opens
MAX_FIGURES_PER_KIND = 12


def _pyplot():
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "pdf", "svg", "ps", "cairo"):
        matplotlib.use("Agg")  # never pop windows; figures are files
    import matplotlib.pyplot as plt

    return plt


def _new_ax(ax, figsize=(6.4, 4.2)):
    if ax is not None:
        return ax
    plt = _pyplot()
    _fig, ax = plt.subplots(figsize=figsize, layout="constrained")
    return ax


def _ok(r):
    return r.get("status") != "error" and r.get("objective") is not None


def _point(r):
    return (r["scenario"], canonical_json(r.get("sweep") or {}))


def _slug(text: str) -> str:
    s = re.sub(r"[^A-Za-z0-9.=-]+", "_", text).strip("_")
    return s[:120] or "x"


def _point_slug(scenario: str, sweep: dict) -> str:
    return _slug("_".join([scenario] + [f"{k}={_short(v)}" for k, v in sweep.items()]))


def _short(v):
    return f"{v:g}" if isinstance(v, float) else str(v)


def _title(scenario: str, sweep: dict) -> str:
    return ", ".join([scenario] + [f"{k} = {_short(v)}" for k, v in sweep.items()])


# ---------------------------------------------------------------------- convergence
def _step_values(ev, best, grid) -> np.ndarray:
    """Best-so-far of one run on ``grid`` (nan before its first evaluation)."""
    ev = np.asarray(ev, dtype=float)
    best = np.array([np.nan if b is None else b for b in best], dtype=float)
    idx = np.searchsorted(ev, grid, side="right") - 1
    out = np.where(idx >= 0, best[np.clip(idx, 0, None)], np.nan)
    return out


def convergence_data(rows: list[dict], *, n_points: int = 200) -> pd.DataFrame:
    """Median and interquartile band of best-so-far ``J`` against evaluations, per label.

    Parameters
    ----------
    rows
        Log rows of one scenario x sweep point.
    n_points
        Evaluation checkpoints (evenly spaced up to the longest run).

    Returns
    -------
    pandas.DataFrame
        ``label, evaluation, median, q25, q75, n`` (``n`` = runs with a value there).
        A run that stopped early keeps its final best value to the end.
    """
    runs = [r for r in rows if _ok(r) and (r.get("history") or {}).get("evaluation")]
    if not runs:
        return pd.DataFrame(columns=["label", "evaluation", "median", "q25", "q75", "n"])
    emax = max(r["history"]["evaluation"][-1] for r in runs)
    grid = np.unique(np.linspace(1, max(emax, 1), n_points).round())
    out = []
    for lab in dict.fromkeys(r["label"] for r in runs):
        vals = np.array(
            [
                _step_values(r["history"]["evaluation"], r["history"]["best"], grid)
                for r in runs
                if r["label"] == lab
            ]
        )
        n = np.isfinite(vals).sum(axis=0)
        with np.errstate(all="ignore"):
            import warnings

            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                q = np.nanpercentile(vals, [25, 50, 75], axis=0)
        out.append(
            pd.DataFrame(
                {"label": lab, "evaluation": grid, "median": q[1], "q25": q[0], "q75": q[2], "n": n}
            )
        )
    return pd.concat(out, ignore_index=True)


def plot_convergence(
    data: pd.DataFrame, ax=None, *, best_known: float | None = None, title: str = ""
):
    """Render ``convergence_data``: one line per label, its IQR shaded; returns ``ax``."""
    ax = _new_ax(ax)
    for lab in dict.fromkeys(data["label"]):
        d = data[data["label"] == lab]
        (line,) = ax.plot(d["evaluation"], d["median"], label=lab, lw=1.6)
        ax.fill_between(
            d["evaluation"], d["q25"], d["q75"], color=line.get_color(), alpha=0.2, lw=0
        )
    if best_known is not None and math.isfinite(best_known):
        ax.axhline(best_known, color="black", lw=0.8, ls="--", label="best known")
    ax.set_xlabel("objective evaluations")
    ax.set_ylabel("best J so far (median, IQR)")
    if title:
        ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    return ax


# ---------------------------------------------------------------------- layouts
def best_rows(rows: list[dict]) -> dict[str, dict]:
    """The highest-``J`` run of each label (first in log order on ties)."""
    out: dict[str, dict] = {}
    for r in rows:
        if not _ok(r):
            continue
        cur = out.get(r["label"])
        if cur is None or r["objective"] > cur["objective"]:
            out[r["label"]] = r
    return out


def _cameras(layout: list[dict]):
    # Camera.from_dict keeps the optics keys (pixels, height, ...) of the layout JSON
    return tuple(Camera.from_dict({**c, "fixed": False}) for c in layout or [])


def _scenario_for(row: dict, spec: StudySpec):
    """The scenario of a row with its sweep point applied (the worker's own code path)."""
    sources = dict(zip(spec.scenarios, spec.scenario_sources, strict=True))
    run = RunSpec(
        scenario=row["scenario"],
        scenario_source=sources.get(row["scenario"], row["scenario"]),
        sweep=row.get("sweep") or {},
        solver=row["solver"],
        label=row.get("label", ""),
        params=row.get("params") or {},
        seed=row.get("seed"),
        budget=row.get("budget") or 0,
        backend=row.get("backend"),
    )
    return apply_sweep(base_scenario(run.scenario_source), run)


def plot_best_layout(row: dict, spec: StudySpec, ax=None):
    """Draw one run's layout with the adversary's value map and paths (``placement.plot``)."""
    from placement.plot import plot_evaluation  # lazy: placement.plot pulls matplotlib

    scenario = _scenario_for(row, spec)
    ev = Evaluator(scenario)
    evaluation = ev.evaluate(_cameras(row.get("layout")))
    ax = plot_evaluation(scenario, evaluation, ev, ax=ax)
    seed = "" if row.get("seed") is None else f", seed {row['seed']}"
    ax.set_title(
        f"{row['label']}{seed}: J = {evaluation.objective:.4f}, gain = {evaluation.gain:.3f}",
        fontsize="small",
    )
    return ax


def _layout_figure(rows_point: list[dict], spec: StudySpec, title: str):
    plt = _pyplot()
    best = best_rows(rows_point)
    if not best:
        return None
    n = len(best)
    ncol = min(3, n)
    nrow = math.ceil(n / ncol)
    fig, axes = plt.subplots(
        nrow, ncol, figsize=(6.2 * ncol, 5.0 * nrow), layout="constrained", squeeze=False
    )
    for ax, row in zip(axes.flat, best.values(), strict=False):
        plot_best_layout(row, spec, ax=ax)
    for ax in list(axes.flat)[n:]:
        ax.set_axis_off()
    fig.suptitle(f"best layout per solver: {title}")
    return fig


def _views_figure(rows_point: list[dict], spec: StudySpec, title: str):
    """The point's best layout coloured by views (and DORI class), for a view or quality model.

    ``None`` when the point has the default model (``min_views = 1``, no quality): its
    layouts figure already says everything.
    """
    best = best_rows(rows_point)
    if not best:
        return None
    row = max(best.values(), key=lambda r: r["objective"])
    m = row.get("model") or {}
    if int(m.get("min_views") or 1) < 2 and m.get("quality") is None:
        return None
    from placement.plot import plot_views  # lazy: placement.plot pulls matplotlib

    plt = _pyplot()
    scenario = _scenario_for(row, spec)
    cams = tuple(scenario.cameras) + _cameras(row.get("layout"))
    dori = any(c.pixels is not None for c in cams)
    fig, axes = plt.subplots(
        1, 2 if dori else 1, figsize=(7.0 * (2 if dori else 1), 5.0), layout="constrained",
        squeeze=False,
    )  # fmt: skip
    ev = Evaluator(scenario)
    plot_views(scenario, cams, ax=axes[0, 0], evaluator=ev)
    axes[0, 0].set_title(f"{row['label']}: views (J = {row['objective']:.4f})", fontsize="small")
    if dori:
        plot_views(scenario, cams, ax=axes[0, 1], by="dori")
        axes[0, 1].set_title("best DORI class", fontsize="small")
    fig.suptitle(f"views of the best layout: {title}")
    return fig


# ---------------------------------------------------------------------- eta trade-off
def _path_lengths(points, grid, v_mask) -> tuple[float, float]:
    from placement.plot import split_path_by_exposure  # lazy: pulls matplotlib

    total = exposed = 0.0
    for seg, is_exposed in split_path_by_exposure(points, grid, v_mask):
        seg = np.asarray(seg, dtype=float)
        if len(seg) < 2:
            continue
        length = float(np.hypot(*np.diff(seg, axis=0).T).sum())
        total += length
        if is_exposed:
            exposed += length
    return total, exposed


def eta_tradeoff_data(
    rows: list[dict], spec: StudySpec, *, scenario: str, fixed: dict
) -> pd.DataFrame:
    """Per eta: the best layout found by any solver, its J and gain, the first pair's path.

    Parameters
    ----------
    rows
        All rows of the study.
    scenario
        Which scenario.
    fixed
        Values of the other sweep axes (the eta trade-off is drawn at each combination).

    Returns
    -------
    pandas.DataFrame
        ``eta, label, objective, gain, path_length, exposed_length, fixed_path_length,
        fixed_exposed_length, row`` sorted by eta (``row`` holds the run's log row for
        drawing). The ``fixed_*`` columns hold the paper's trade-off: the best layout of the
        smallest eta kept, and the adversary's path length and length in view as eta grows.
    """
    recs = []
    reference = None  # the layout of the smallest eta's best run
    etas = sorted(
        {(r.get("sweep") or {}).get("eta") for r in rows if "eta" in (r.get("sweep") or {})}
    )
    for eta in etas:
        cand = [
            r
            for r in rows
            if _ok(r)
            and r["scenario"] == scenario
            and (r.get("sweep") or {}).get("eta") == eta
            and all((r.get("sweep") or {}).get(k) == v for k, v in fixed.items())
        ]
        if not cand:
            continue
        best = max(cand, key=lambda r: r["objective"])
        scen = _scenario_for(best, spec)
        ev = Evaluator(scen)
        evaluation = ev.evaluate(_cameras(best.get("layout")))
        v = np.asarray(ev.coverage_mask(evaluation.layout), dtype=bool)
        total, exposed = _path_lengths(evaluation.paths()[0], scen.grid, v)
        if reference is None:
            reference = evaluation.layout
        same = ev.evaluate(reference)
        f_total, f_exposed = _path_lengths(same.paths()[0], scen.grid, same.coverage)
        recs.append(
            {
                "eta": eta,
                "label": best["label"],
                "objective": evaluation.objective,
                "gain": evaluation.gain,
                "path_length": total,
                "exposed_length": exposed,
                "fixed_path_length": f_total,
                "fixed_exposed_length": f_exposed,
                "row": best,
            }
        )
    return pd.DataFrame(
        recs,
        columns=[
            "eta",
            "label",
            "objective",
            "gain",
            "path_length",
            "exposed_length",
            "fixed_path_length",
            "fixed_exposed_length",
            "row",
        ],
    )


def plot_eta_tradeoff(data: pd.DataFrame, spec: StudySpec, axes=None, *, title: str = ""):
    """Value map and path of each eta's best layout, then path and exposed length vs eta.

    ``axes`` is a sequence of ``len(data) + 1`` axes (created when ``None``); returns them.
    """
    n = len(data)
    if axes is None:
        plt = _pyplot()
        ncol = min(4, n + 1)
        nrow = math.ceil((n + 1) / ncol)
        fig, grid_axes = plt.subplots(
            nrow, ncol, figsize=(5.4 * ncol, 4.6 * nrow), layout="constrained", squeeze=False
        )
        axes = list(grid_axes.flat)
        for ax in axes[n + 1 :]:
            ax.set_axis_off()
        if title:
            fig.suptitle(title)
    for ax, rec in zip(axes, data.to_dict("records"), strict=False):
        plot_best_layout(rec["row"], spec, ax=ax)
        ax.set_title(
            f"eta = {_short(rec['eta'])} ({rec['label']}): J = {rec['objective']:.3f}",
            fontsize="small",
        )
    ax = axes[n]
    ax.plot(
        data["eta"], data["fixed_path_length"], "o-", color="C0", label="path length, same cameras"
    )
    ax.plot(
        data["eta"],
        data["fixed_exposed_length"],
        "s-",
        color="C1",
        label="length in view, same cameras",
    )
    ax.plot(
        data["eta"],
        data["path_length"],
        "o:",
        color="C0",
        alpha=0.6,
        label="path length, best layout per eta",
    )
    ax.plot(
        data["eta"],
        data["exposed_length"],
        "s:",
        color="C1",
        alpha=0.6,
        label="length in view, best layout per eta",
    )
    ax.set_xlabel("eta (cost per metre in view)")
    ax.set_ylabel("metres, pair 1")
    if (data["eta"] > 0).all() and len(data) > 2:
        from matplotlib.ticker import FixedLocator, NullLocator

        ax.set_xscale("log")
        ax.xaxis.set_major_locator(FixedLocator(list(data["eta"])))
        ax.xaxis.set_minor_locator(NullLocator())
        ax.set_xticklabels([_short(e) for e in data["eta"]])
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    ax.set_title("the adversary's trade-off", fontsize="small")
    return axes


# ---------------------------------------------------------------------- parameter heat map
def heatmap_data(
    rows: list[dict], *, solver: str, x: str, y: str, fixed: dict | None = None, value: str = "gain"
) -> pd.DataFrame:
    """Mean of ``value`` over seeds for each (``y``, ``x``) pair of one solver's parameters.

    Returns a pivot table (rows ``y`` values, columns ``x`` values) in first-seen order.
    """
    fixed = fixed or {}
    recs = []
    for r in rows:
        p = r.get("params") or {}
        if r["solver"] != solver or not _ok(r) or x not in p or y not in p:
            continue
        if any(p.get(k) != v for k, v in fixed.items()):
            continue
        recs.append({"x": p[x], "y": p[y], "v": r.get(value)})
    if not recs:
        return pd.DataFrame()
    df = pd.DataFrame(recs)
    xs, ys = list(dict.fromkeys(df["x"])), list(dict.fromkeys(df["y"]))
    piv = df.pivot_table(index="y", columns="x", values="v", aggfunc="mean")
    piv = piv.reindex(index=ys, columns=xs)
    piv.index.name, piv.columns.name = y, x
    return piv


def plot_heatmap(data: pd.DataFrame, ax=None, *, title: str = "", value: str = "mean gain"):
    """Render ``heatmap_data`` with each cell's number printed; returns ``ax``."""
    ax = _new_ax(ax, figsize=(1.2 * max(3, data.shape[1]) + 2.5, 0.8 * max(3, data.shape[0]) + 1.5))
    im = ax.imshow(data.to_numpy(dtype=float), aspect="auto", cmap="viridis", origin="upper")
    ax.figure.colorbar(im, ax=ax, label=value)
    ax.set_xticks(range(data.shape[1]), [_short(v) for v in data.columns])
    ax.set_yticks(range(data.shape[0]), [_short(v) for v in data.index])
    ax.set_xlabel(str(data.columns.name))
    ax.set_ylabel(str(data.index.name))
    vals = data.to_numpy(dtype=float)
    finite = vals[np.isfinite(vals)]
    mid = (finite.min() + finite.max()) / 2 if finite.size else 0
    for i in range(data.shape[0]):
        for j in range(data.shape[1]):
            v = vals[i, j]
            if np.isfinite(v):
                ax.text(
                    j,
                    i,
                    f"{v:.3f}",
                    ha="center",
                    va="center",
                    fontsize="small",
                    color="black" if v > mid else "white",
                )
    if title:
        ax.set_title(title, fontsize="medium")
    return ax


# ---------------------------------------------------------------------- cost vs protection
def cost_protection_data(rows: list[dict]) -> pd.DataFrame:
    """Gain against the number of cameras, per label.

    Rows of every run contribute ``(count, gain)`` (``count``: the cameras placed);
    solvers that vary the count and log a Pareto front (``tdsa``: ``[{count, objective}]``)
    add their best ``J`` per count, turned into gain.

    Returns
    -------
    pandas.DataFrame
        ``label, cameras, gain_median, gain_q25, gain_q75, n, kind`` (``kind`` is
        ``"runs"`` or ``"pareto"``).
    """
    recs = []
    for r in rows:
        if not _ok(r) or r.get("gain") is None:
            continue
        recs.append(
            {"label": r["label"], "cameras": r.get("count"), "gain": r["gain"], "kind": "runs"}
        )
        J0, J1 = r.get("J0"), r.get("J1")
        if r.get("pareto") and J0 is not None and J1 is not None and J1 - J0 > 1e-12:
            for p in r["pareto"]:
                if p.get("objective") is None:
                    continue
                recs.append(
                    {
                        "label": r["label"],
                        "cameras": int(p["count"]),
                        "gain": (p["objective"] - J0) / (J1 - J0),
                        "kind": "pareto",
                    }
                )
    if not recs:
        return pd.DataFrame(
            columns=["label", "cameras", "gain_median", "gain_q25", "gain_q75", "n", "kind"]
        )
    df = pd.DataFrame(recs)
    g = df.groupby(["label", "kind", "cameras"], sort=False)["gain"]
    out = pd.DataFrame(
        {
            "gain_median": g.median(),
            "gain_q25": g.quantile(0.25),
            "gain_q75": g.quantile(0.75),
            "n": g.size(),
        }
    ).reset_index()
    return out.sort_values(["label", "kind", "cameras"], kind="stable").reset_index(drop=True)


def plot_cost_protection(data: pd.DataFrame, ax=None, *, title: str = ""):
    """Render ``cost_protection_data``: median gain with IQR bars vs cameras; returns ``ax``."""
    ax = _new_ax(ax)
    for (lab, kind), d in data.groupby(["label", "kind"], sort=False):
        yerr = np.vstack([d["gain_median"] - d["gain_q25"], d["gain_q75"] - d["gain_median"]])
        style = "o-" if kind == "runs" else "s--"
        name = lab if kind == "runs" else f"{lab} (best per count seen)"
        ax.errorbar(
            d["cameras"], d["gain_median"], yerr=yerr, fmt=style, capsize=3, label=name, ms=4
        )
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("cameras placed")
    ax.set_ylabel("gain (median, IQR)")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    if title:
        ax.set_title(title, fontsize="medium")
    return ax


# ---------------------------------------------------------------------- the study's figures
def write_figures(
    rows: list[dict], spec: StudySpec, fig_dir, *, summary: pd.DataFrame | None = None
):
    """Draw every figure that fits the study; return ``(written paths, notes on skipped ones)``.

    * ``convergence_<point>.png`` for each scenario x sweep point with a history;
    * ``layouts_<point>.png``: the best layout of each solver configuration;
    * ``views_<point>.png``: for a point with ``min_views >= 2`` or a ``quality``, the best
      layout's cells coloured by number of views (and by DORI class when cameras have pixels);
    * ``eta_<scenario>...png`` when ``eta`` is a sweep axis with two or more values;
    * ``heatmap_<point>_<solver>.png`` for a solver entry with two or more parameter axes;
    * ``cost_<scenario>...png`` when ``count`` is swept or a solver varies the count.
    """
    fig_dir = Path(fig_dir)
    fig_dir.mkdir(parents=True, exist_ok=True)
    plt = _pyplot()
    written: list[Path] = []
    notes: list[str] = []
    counts: dict[str, int] = {}

    def save(fig, name: str, kind: str) -> None:
        counts[kind] = counts.get(kind, 0) + 1
        try:
            from placement.plot import save_figure  # lazy: pulls matplotlib
        except ImportError:
            save_figure = None
        path = fig_dir / f"{name}.png"
        if save_figure is not None:
            save_figure(fig, path, dpi=110)
        else:
            fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)

    def room(kind: str) -> bool:
        if counts.get(kind, 0) >= MAX_FIGURES_PER_KIND:
            if f"cap:{kind}" not in counts:
                counts[f"cap:{kind}"] = 1
                notes.append(f"{kind}: only the first {MAX_FIGURES_PER_KIND} figures are drawn")
            return False
        return True

    def guarded(kind: str, what: str, fn) -> None:
        try:
            fn()
        except ImportError as e:
            plt.close("all")
            notes.append(f"{kind} ({what}): needs {e.name or e} which is not available")
        except Exception as e:  # noqa: BLE001 - one bad figure must not lose the others
            plt.close("all")
            notes.append(f"{kind} ({what}): {type(e).__name__}: {e}")

    by_point: dict[tuple, list[dict]] = {}
    for r in rows:
        by_point.setdefault(_point(r), []).append(r)
    best_known = {}
    if summary is not None and len(summary):
        for _, s in summary.iterrows():
            sweep = {c[6:]: s[c] for c in summary.columns if c.startswith("sweep.")}
            best_known[(s["scenario"], canonical_json(_plain(sweep)))] = s["best_known"]

    for (scenario, sweep_json), prow in by_point.items():
        sweep = json.loads(sweep_json)
        slug = _point_slug(scenario, sweep)
        title = _title(scenario, sweep)

        def conv(prow=prow, slug=slug, title=title, key=(scenario, sweep_json)):
            data = convergence_data(prow)
            if not len(data):
                return
            ax = plot_convergence(data, best_known=best_known.get(key), title=title)
            save(ax.figure, f"convergence_{slug}", "convergence")

        def layouts(prow=prow, slug=slug, title=title):
            fig = _layout_figure(prow, spec, title)
            if fig is not None:
                save(fig, f"layouts_{slug}", "layouts")

        def views(prow=prow, slug=slug, title=title):
            fig = _views_figure(prow, spec, title)
            if fig is not None:
                save(fig, f"views_{slug}", "views")

        if room("convergence"):
            guarded("convergence", title, conv)
        if room("layouts"):
            guarded("layouts", title, layouts)
        if room("views"):
            guarded("views", title, views)

        for entry in spec.solvers:
            axes = list(entry.axes)
            if len(axes) < 2:
                continue

            def heat(prow=prow, entry=entry, axes=axes, slug=slug, title=title):
                data = heatmap_data(
                    prow, solver=entry.name, x=axes[0], y=axes[1], fixed=entry.fixed
                )
                if not data.size:
                    return
                ax = plot_heatmap(data, title=f"{entry.label or entry.name}: mean gain, {title}")
                save(ax.figure, f"heatmap_{slug}_{_slug(entry.label or entry.name)}", "heatmap")

            if room("heatmap"):
                guarded("heatmap", f"{entry.name}, {title}", heat)

    other_axes = {a: v for a, v in spec.sweep.items()}
    if len(other_axes.get("eta", ())) >= 2:
        rest = [a for a in spec.sweep_axes if a != "eta"]
        for scenario in spec.scenarios:
            for combo in _combos(spec, rest):
                what = _title(scenario, combo)

                def eta_fig(scenario=scenario, combo=combo, what=what):
                    data = eta_tradeoff_data(rows, spec, scenario=scenario, fixed=combo)
                    if len(data) < 2:
                        return
                    axes = plot_eta_tradeoff(data, spec, title=f"eta trade-off: {what}")
                    save(axes[0].figure, f"eta_{_point_slug(scenario, combo)}", "eta")

                if room("eta"):
                    guarded("eta trade-off", what, eta_fig)

    varies = any(r.get("pareto") for r in rows)
    if len(other_axes.get("count", ())) >= 2 or varies:
        rest = [a for a in spec.sweep_axes if a != "count"]
        for scenario in spec.scenarios:
            for combo in _combos(spec, rest):
                what = _title(scenario, combo)

                def cost_fig(scenario=scenario, combo=combo, what=what):
                    sub = [
                        r
                        for r in rows
                        if r["scenario"] == scenario
                        and all((r.get("sweep") or {}).get(k) == v for k, v in combo.items())
                    ]
                    data = cost_protection_data(sub)
                    if not len(data) or data["cameras"].nunique() < 2:
                        return
                    ax = plot_cost_protection(data, title=f"cost versus protection: {what}")
                    save(ax.figure, f"cost_{_point_slug(scenario, combo)}", "cost")

                if room("cost"):
                    guarded("cost versus protection", what, cost_fig)
    return written, notes


def _plain(d: dict) -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, np.generic):
            v = v.item()
        if isinstance(v, float) and v.is_integer() and k == "count":
            v = int(v)
        out[k] = v
    return out


def _combos(spec: StudySpec, axes: list[str]) -> list[dict]:
    import itertools

    return [
        dict(zip(axes, c, strict=True)) for c in itertools.product(*(spec.sweep[a] for a in axes))
    ]
