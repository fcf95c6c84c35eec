"""Tables and figures of a study, recomputed by hand from runs.jsonl and from synthetic rows."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from placement.studies import figures, tables
from placement.studies.runner import run_study
from placement.studies.spec import load_study, parse_study
from placement.studies.store import read_rows

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    out = tmp_path_factory.mktemp("smoke")
    spec = load_study(ROOT / "studies" / "smoke.toml")
    run_study(spec, out, workers=2, executor="local", progress=False)
    return spec, out


# ---------------------------------------------------------------------- the smoke study by hand
def test_smoke_summary_recomputed_by_hand(smoke):
    spec, out = smoke
    rows = read_rows(out / "runs.jsonl")
    assert len(rows) == len(spec.expand()) == 2 * 2 * (2 + 2 + 1)
    summary = pd.read_csv(out / "summary.csv")
    assert len(summary) == 2 * 2 * 3
    for (scenario, eta), _ in summary.groupby(["scenario", "sweep.eta"], sort=False):
        at = [r for r in rows if r["scenario"] == scenario and r["sweep"]["eta"] == eta]
        ok = [r for r in at if r["status"] != "error"]
        J_star = max(r["objective"] for r in ok)
        J0 = ok[0]["J0"]
        assert all(abs(r["J0"] - J0) < 1e-12 for r in ok)  # one point, one J0
        target = J0 + 0.99 * (J_star - J0) - 1e-9 * max(1.0, abs(J_star))
        means = {}
        for label in ("SA", "random search", "greedy"):
            g = [r for r in ok if r["label"] == label]
            J = [r["objective"] for r in g]
            G = [r["gain"] for r in g]
            s = summary[
                (summary["scenario"] == scenario)
                & (summary["sweep.eta"] == eta)
                & (summary["label"] == label)
            ].iloc[0]
            assert s["runs"] == (1 if label == "greedy" else 2)
            assert s["J_mean"] == pytest.approx(sum(J) / len(J), rel=1e-12)
            assert s["J_median"] == pytest.approx(float(np.median(J)), rel=1e-12)
            assert s["J_best"] == pytest.approx(max(J), rel=1e-12)
            assert s["gain_mean"] == pytest.approx(sum(G) / len(G), rel=1e-12)
            if len(J) > 1:
                m = sum(J) / len(J)
                sd = math.sqrt(sum((x - m) ** 2 for x in J) / (len(J) - 1))
                assert s["J_std"] == pytest.approx(sd, rel=1e-9, abs=1e-15)
            else:
                assert math.isnan(s["J_std"])
            assert s["best_known"] == pytest.approx(J_star, rel=1e-12)
            assert s["best_known_source"] == "best found"  # no exact solver in the smoke study
            hits = [x >= target for x in J]
            assert s["hit99_pct"] == pytest.approx(100 * sum(hits) / len(hits))
            # evaluations to the target from each run's best-so-far history
            reach = []
            for r in g:
                first = next(
                    (
                        e
                        for e, b in zip(
                            r["history"]["evaluation"], r["history"]["best"], strict=True
                        )
                        if b >= target
                    ),
                    None,
                )
                reach.append(first)
            succ = [e for e in reach if e is not None]
            fail = [r["evaluations"] for r, e in zip(g, reach, strict=True) if e is None]
            if succ:
                assert s["ert99"] == pytest.approx((sum(succ) + sum(fail)) / len(succ))
                assert s["evals_to_99_median"] == pytest.approx(float(np.median(succ)))
            else:
                assert math.isinf(s["ert99"]) and math.isnan(s["evals_to_99_median"])
            regret = [(J_star - x) / (J_star - J0) for x in J]
            assert s["regret_median_pct"] == pytest.approx(100 * float(np.median(regret)), abs=1e-9)
            assert s["evaluations_median"] == float(np.median([r["evaluations"] for r in g]))
            means[label] = sum(J) / len(J)
        # rank 1 is the best mean J at this point
        block = summary[(summary["scenario"] == scenario) & (summary["sweep.eta"] == eta)]
        best_label = max(means, key=means.get)
        assert block.set_index("label").loc[best_label, "rank"] == 1


def test_smoke_report_files_read_well(smoke):
    spec, out = smoke
    md = (out / "summary.md").read_text()
    assert md.startswith("# Study `smoke`")
    for label in spec.labels():
        assert f"| {label} |" in md
    assert "## tiny-corridor" in md and "### eta = 4" in md and "## Ranks" in md
    tex = (out / "summary.tex").read_text()
    assert tex.count("\\begin{tabular}") == 2 and "\\toprule" in tex and "$\\eta$" in tex
    runs = pd.read_csv(out / "runs.csv")
    assert {"key", "sweep.eta", "label", "objective", "gain", "evaluations", "layout"} <= set(
        runs.columns
    )
    assert len(runs) == len(spec.expand())
    ranks = pd.read_csv(out / "ranks.csv")
    assert list(ranks.columns) == ["scenario", "sweep.eta", *spec.labels()]
    figs = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert any(n.startswith("convergence_tiny-corridor") for n in figs)
    assert any(n.startswith("layouts_paper-one-camera") for n in figs)
    assert any(n.startswith("eta_") for n in figs)
    assert "## Figures" in md


# ---------------------------------------------------------------------- synthetic rows
def row(
    label,
    J,
    *,
    hist=None,
    evaluations=100,
    status="feasible",
    J0=1.0,
    J1=3.0,
    seed=0,
    sweep=None,
    solver=None,
    params=None,
    n=2,
    score=None,
    pareto=None,
):
    hist = hist or ([1, evaluations], [J0, J])
    return {
        "key": f"{label}-{seed}-{J}",
        "scenario": "s",
        "sweep": sweep or {},
        "solver": solver or label,
        "label": label,
        "params": params or {},
        "seed": seed,
        "budget": evaluations,
        "status": status,
        "objective": J,
        "gain": (J - J0) / (J1 - J0),
        "score": J if score is None else score,
        "evaluations": evaluations,
        "wall_s": 0.1,
        "J0": J0,
        "J1": J1,
        "count": n,
        "bound": None,
        "layout": [],
        "history": {"evaluation": hist[0], "best": hist[1]},
        "pareto": pareto,
    }


def test_expected_evaluations_to_target_and_hits():
    rows = [
        row("sa", 2.0, hist=([1, 10, 100], [1.0, 2.0, 2.0]), seed=0),
        row("sa", 2.0, hist=([1, 30, 100], [1.0, 2.0, 2.0]), seed=1),
        row("sa", 1.5, hist=([1, 50, 100], [1.0, 1.5, 1.5]), seed=2),
        row("rand", 1.2, seed=0),
    ]
    s = tables.summarise(rows).set_index("label")
    assert s.loc["sa", "best_known"] == 2.0
    assert s.loc["sa", "ert99"] == pytest.approx((10 + 30 + 100) / 2)
    assert s.loc["sa", "evals_to_99_median"] == 20
    assert s.loc["sa", "hit99_pct"] == pytest.approx(200 / 3)
    assert s.loc["sa", "hit100_pct"] == pytest.approx(200 / 3)
    assert s.loc["sa", "regret_median_pct"] == 0
    assert s.loc["rand", "regret_median_pct"] == pytest.approx(80.0)
    assert math.isinf(s.loc["rand", "ert99"])
    assert s.loc["rand", "gap_pct"] == pytest.approx(100 * 0.8 / 2.0)
    assert list(s["rank"]) == [1, 2]


def test_an_optimal_exact_run_defines_the_best_known_value():
    rows = [row("milp", 2.5, status="optimal", seed=None), row("sa", 2.0), row("sa", 2.5, seed=1)]
    s = tables.summarise(rows).set_index("label")
    assert s.loc["sa", "best_known"] == 2.5 and s.loc["sa", "best_known_source"] == "optimal"
    assert s.loc["sa", "hit100_pct"] == 50
    # a continuous search beating the candidate-set optimum becomes the reference
    above = tables.summarise(rows + [row("sa", 2.6, seed=2)]).set_index("label")
    assert above.loc["sa", "best_known"] == 2.6
    assert above.loc["sa", "best_known_source"].startswith("best found (above")
    # the single exact run cannot enter a rank-sum test: sa (two runs) is the reference
    assert math.isnan(s.loc["sa", "p_holm"]) and math.isnan(s.loc["milp", "p_holm"])


def test_the_certificate_names_the_candidate_set_that_is_proven():
    exact = row("MILP dense", 2.5, status="optimal", seed=None, solver="milp")
    rows = [exact, row("milp lattice", 2.2, status="optimal", seed=None), row("sa", 2.4)]
    s = tables.summarise(rows).set_index("label")
    # the best proven value, not the first or the weaker lattice one
    assert s.loc["sa", "certified"] == 2.5 and s.loc["sa", "certified_by"] == "MILP dense"
    md = tables.to_markdown(s.reset_index())
    assert "proven optimal on the candidate set of \u201cMILP dense\u201d" in md
    # a continuous search above the certificate: J* is the search's, and the text says by how much
    above = tables.summarise(rows + [row("sa", 2.6, seed=1)])
    md = tables.to_markdown(above)
    assert "best found, 4.00 % above 2.5" in md and "\u201cMILP dense\u201d" in md
    # nothing proven: no certificate, the plain source
    plain = tables.summarise([row("sa", 2.4), row("sa", 2.6, seed=1)]).set_index("label")
    assert math.isnan(plain.loc["sa", "certified"]) and plain.loc["sa", "certified_by"] is None
    assert "(best found)" in tables.to_markdown(plain.reset_index())


def test_runs_with_more_cameras_than_the_point_do_not_set_the_best_known_value():
    rows = [
        dict(row("tdsa", 3.0, n=3), model={"count": 2}),
        dict(row("sa", 2.0, n=2), model={"count": 2}),
        dict(row("sa", 1.8, n=2, seed=1), model={"count": 2}),
    ]
    s = tables.summarise(rows).set_index("label")
    assert s.loc["sa", "best_known"] == 2.0
    assert s.loc["tdsa", "cameras_median"] == 3 and s.loc["tdsa", "rank"] == 1
    assert s.loc["tdsa", "regret_median_pct"] < 0  # beyond J*: it solved another problem


def test_points_are_never_pooled_and_tests_are_holm_corrected():
    rows = []
    for eta, shift in ((1.0, 0.0), (4.0, 1.0)):
        for k in range(6):
            rows.append(row("a", 2.0 + shift + 0.01 * k, seed=k, sweep={"eta": eta}))
            rows.append(row("b", 1.5 + shift + 0.01 * k, seed=k, sweep={"eta": eta}))
            rows.append(row("c", 1.9 + shift + 0.01 * k, seed=k, sweep={"eta": eta}))
    s = tables.summarise(rows)
    assert len(s) == 6
    for eta in (1.0, 4.0):
        b = s[s["sweep.eta"] == eta].set_index("label")
        assert b.loc["a", "best_known"] == pytest.approx(2.05 + (eta == 4.0))
        assert list(b["rank"]) == [1, 3, 2]
        assert math.isnan(b.loc["a", "p_holm"])
        assert b.loc["b", "a12"] == 0 and b.loc["c", "a12"] == 0
        # two comparisons with identical raw p: Holm multiplies the smallest by 2
        from scipy.stats import mannwhitneyu

        raw = mannwhitneyu(
            [1.5 + 0.01 * k for k in range(6)], [2.0 + 0.01 * k for k in range(6)]
        ).pvalue
        assert b.loc["b", "p_holm"] == pytest.approx(min(1.0, 2 * raw))
    r = tables.ranks_table(s)
    assert r.shape == (2, 2 + 3)


def test_history_of_a_penalised_score_is_not_read_as_J():
    r = row("tdsa", 2.0, hist=([1, 5, 100], [0.5, 1.9, 1.95]), score=1.95)
    assert (
        tables.evaluations_to_reach(r, 1.9) == 100
    )  # the final layout reached it; when is unknown
    r2 = row("sa", 2.0, hist=([1, 5, 100], [0.5, 1.9, 2.0]))
    assert tables.evaluations_to_reach(r2, 1.9) == 5
    assert math.isnan(tables.evaluations_to_reach(r2, 2.1))


def test_markdown_and_latex_formatting():
    rows = [row("SA_lundy %", 2.123456789, seed=0), row("SA_lundy %", 2.2, seed=1)]
    s = tables.summarise(rows)
    md = tables.to_markdown(s)
    assert "| SA_lundy % | 2 | 2.1617 |" in md  # 4 decimals for J
    tex = tables.to_latex(s)
    assert "SA\\_lundy \\%" in tex and "2.1617" in tex
    assert "$\\infty$" not in tex  # both runs reached the best known value


def test_error_rows_count_but_do_not_enter_statistics():
    rows = [row("sa", 2.0), dict(row("sa", 0.0, seed=1), status="error", objective=None, gain=None)]
    s = tables.summarise(rows).iloc[0]
    assert s["runs"] == 2 and s["errors"] == 1 and s["J_mean"] == 2.0


# ---------------------------------------------------------------------- figures
def test_convergence_data_median_and_band():
    rows = [
        row("sa", 3.0, hist=([1, 50, 100], [1.0, 2.0, 3.0]), seed=0),
        row("sa", 2.0, hist=([1, 80, 100], [1.0, 1.5, 2.0]), seed=1),
        row("sa", 1.0, hist=([1, 100], [1.0, 1.0]), seed=2),
    ]
    d = figures.convergence_data(rows, n_points=100)
    at = d[d["evaluation"] == 60].iloc[0]
    assert at["median"] == 1.0 and at["q75"] == 1.5 and at["n"] == 3
    end = d[d["evaluation"] == 100].iloc[0]
    assert end["median"] == 2.0 and end["q25"] == 1.5 and end["q75"] == 2.5
    ax = figures.plot_convergence(d, best_known=3.0, title="t")
    assert ax.get_title() == "t" and len(ax.get_lines()) == 2
    import matplotlib.pyplot as plt

    plt.close(ax.figure)


def test_heatmap_and_cost_protection_data():
    rows = []
    for t0 in (0.1, 0.3):
        for sch in ("linear", "geometric"):
            for k in range(2):
                J = 1.0 + t0 + (0.5 if sch == "geometric" else 0) + 0.1 * k
                rows.append(row("sa", J, seed=k, params={"t0": t0, "schedule": sch}, solver="sa"))
    h = figures.heatmap_data(rows, solver="sa", x="t0", y="schedule")
    assert list(h.columns) == [0.1, 0.3] and list(h.index) == ["linear", "geometric"]
    assert h.loc["geometric", 0.3] == pytest.approx(((1.8 - 1) / 2 + (1.9 - 1) / 2) / 2)
    ax = figures.plot_heatmap(h, title="heat")
    assert ax.get_title() == "heat"

    cost = [
        row("sa", 1.5, n=1, seed=0),
        row("sa", 2.0, n=2, seed=1),
        row(
            "tdsa",
            2.0,
            n=2,
            pareto=[{"count": k, "objective": J} for k, J in ((0, 1.0), (1, 1.6), (2, 2.0))],
        ),
    ]
    c = figures.cost_protection_data(cost)
    p = c[(c["label"] == "tdsa") & (c["kind"] == "pareto")]
    assert list(p["cameras"]) == [0, 1, 2] and p["gain_median"].tolist() == pytest.approx(
        [0, 0.3, 0.5]
    )
    ax = figures.plot_cost_protection(c)
    assert ax.get_xlabel() == "cameras placed"
    import matplotlib.pyplot as plt

    plt.close("all")


def test_best_layout_drawn_with_placement_plot(smoke):
    spec, out = smoke
    rows = [r for r in read_rows(out / "runs.jsonl") if r["scenario"] == "tiny-corridor"]
    best = figures.best_rows(rows)
    assert set(best) == set(spec.labels())
    ax = figures.plot_best_layout(best["SA"], spec)
    assert "SA" in ax.get_title()
    import matplotlib.pyplot as plt

    plt.close("all")


def test_spec_without_sweep_has_one_point():
    spec = parse_study(
        {
            "name": "x",
            "scenarios": ["tiny-corridor"],
            "seeds": 1,
            "budget": 1,
            "solvers": [{"name": "random"}],
        }
    )
    assert spec.sweep_points() == [{}]
    assert tables.point_label("s", {"eta": 2.0, "count": 3}) == "s, eta = 2, count = 3"


def test_eta_tradeoff_keeps_one_layout_and_the_adversary_trades_exposure_for_length():
    """With the cameras held, raising eta never lengthens the exposed part of the best path
    nor shortens the path (parametric shortest paths); the figure's data must show that."""
    from placement.studies.figures import eta_tradeoff_data
    from placement.studies.spec import parse_study

    spec = parse_study(
        {
            "name": "eta",
            "scenarios": ["paper-one-camera"],
            "seeds": 1,
            "budget": 10,
            "sweep": {"eta": [0.5, 2.0, 8.0]},
            "solvers": [{"name": "random"}],
        }
    )
    cam = {"x": 0.5, "y": 0.5, "heading": 45.0, "aperture": 90.0, "range": 11.0, "type": None}
    rows = [
        {
            "scenario": "paper-one-camera",
            "sweep": {"eta": eta},
            "solver": "random",
            "label": "random",
            "params": {},
            "seed": 0,
            "budget": 10,
            "status": "feasible",
            "objective": 1.0,
            "layout": [cam],
        }
        for eta in (0.5, 2.0, 8.0)
    ]
    d = eta_tradeoff_data(rows, spec, scenario="paper-one-camera", fixed={})
    assert list(d["eta"]) == [0.5, 2.0, 8.0]
    length, exposed = d["fixed_path_length"].to_numpy(), d["fixed_exposed_length"].to_numpy()
    assert np.all(np.diff(length) >= -1e-9) and np.all(np.diff(exposed) <= 1e-9)
    assert exposed[-1] < exposed[0]  # at eta = 8 the adversary detours out of view
