"""Camera schedules: totals equal ``optimise --json``, rows against independent computations."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from placement.objective import Evaluator
from placement.paths import polyline_length
from placement.scenario import load
from placement.studies.cli import main


def _optimise(capsys, tmp_path, *argv):
    csv_path, json_path = tmp_path / "s.csv", tmp_path / "s.json"
    code = main(["optimise", *argv, "--json", "--schedule-out", str(csv_path)])
    out = capsys.readouterr()
    assert code == 0, out.err
    code = main(["optimise", *argv, "--json", "--schedule-out", str(json_path)])
    again = capsys.readouterr()
    assert code == 0, again.err
    second = json.loads(again.out)
    assert second == {**json.loads(out.out), "wall_s": second["wall_s"]}  # same seed, same run
    with open(csv_path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    return json.loads(out.out), rows, json.loads(json_path.read_text())


@pytest.mark.parametrize(
    ("scenario", "solver", "extra"),
    [
        ("tiny-corridor", "pathbb", ["--time-limit", "20"]),
        ("office", "greedy", ["--cameras", "2"]),
        ("gallery", "sa", ["--budget", "30"]),
    ],
)
def test_schedule_totals_equal_the_json_output(capsys, tmp_path, scenario, solver, extra):
    got, rows, js = _optimise(capsys, tmp_path, scenario, "--solver", solver, "--seed", "2", *extra)
    total = rows[-1]
    assert total["id"] == "total"
    cams = rows[:-1]
    assert len(cams) == len(got["cameras"]) == js["totals"]["cameras"]
    assert int(total["count"]) == got["count"] == js["totals"]["count"]
    assert float(total["objective"]) == pytest.approx(got["objective"], rel=1e-12)
    assert js["totals"]["objective"] == pytest.approx(got["objective"], rel=1e-12)
    assert float(total["gain"]) == pytest.approx(got["gain"], rel=1e-12)
    assert total["status"] == got["status"] == js["totals"]["status"]
    if got.get("bound") is not None:
        assert float(total["bound"]) == pytest.approx(got["bound"], rel=1e-12)
        assert js["totals"]["bound"] == pytest.approx(got["bound"], rel=1e-12)
    else:
        assert total["bound"] == "" and js["totals"]["bound"] is None
    # rows: the printed cameras, in the same order (installed first)
    for r, c in zip(cams, got["cameras"], strict=True):
        assert float(r["x"]) == pytest.approx(c["x"]) and float(r["y"]) == pytest.approx(c["y"])
        assert float(r["heading"]) == pytest.approx(c["heading"])
        assert r["placement"] == ("fixed" if c.get("fixed") else "placed")
    # prices: each type's price, else the default; the total is the placed ones' sum
    sc = load(scenario)
    placed = [r for r in cams if r["placement"] == "placed"]
    for r in cams:
        want = sc.camera_type(r["type"]).price if r["type"] else sc.camera_defaults.price
        assert float(r["price"]) == want
    assert float(total["price"]) == pytest.approx(sum(float(r["price"]) for r in placed))


def _sampled_share(pts, grid, mask, n=20000) -> float:
    """Share of a polyline's length over ``mask`` cells, by n equally spaced samples."""
    length = polyline_length(pts)
    seg = np.diff(pts, axis=0)
    cum = np.concatenate([[0], np.cumsum(np.hypot(seg[:, 0], seg[:, 1]))])
    s = (np.arange(n) + 0.5) / n * length
    j = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1)
    f = (s - cum[j]) / np.maximum(cum[j + 1] - cum[j], 1e-300)
    p = pts[j] + f[:, None] * seg[j]
    return float(np.mean([mask[grid.cell_of(x, y)] for x, y in p]))


def test_cells_and_path_shares_against_a_direct_count():
    from placement.camera import Camera
    from placement.schedule import camera_schedule

    sc = load("tiny-corridor")
    # two cameras that each watch part of the escape path (one sees 28 %, one 39 % alone)
    layout = (Camera(10.5, 0.0, 120.96, 90.0, 6.0), Camera(0.0, 2.6, 26.8, 90.0, 6.0))
    ev = Evaluator(sc, full_fields=True)
    schedule = camera_schedule(sc, layout, evaluator=ev)
    paths = ev.evaluate(layout).paths()
    rows = [r for r in schedule["cameras"] if r["placement"] == "placed"]
    assert len(rows) == 2
    for row, cam in zip(rows, layout, strict=True):
        mask = ev.scope(cam) & sc.free
        assert row["cells_watched"] == int(mask.sum())
        for i, pts in enumerate(paths):
            want = _sampled_share(pts, sc.grid, mask)
            assert row[f"path_share_{i}"] == pytest.approx(want, abs=2e-3)
    shares = [r["path_share_0"] for r in rows]
    assert all(0.0 < v < 1.0 for v in shares)
    union = ev.coverage_mask(layout) & sc.free
    total = schedule["totals"]
    assert total["cells_watched"] == int(union.sum())
    want = _sampled_share(paths[0], sc.grid, union)
    assert total["path_share_0"] == pytest.approx(want, abs=2e-3)
    assert total["path_share_0"] <= sum(shares) + 1e-12
    assert not math.isnan(total["objective"])


def test_bad_schedule_suffix_exits_2(capsys, tmp_path):
    code = main(["optimise", "tiny-corridor", "--solver", "random", "--budget", "2",
                 "--schedule-out", str(tmp_path / "s.txt")])
    out = capsys.readouterr()
    assert code == 2 and out.out == "" and ".csv or .json" in out.err
