"""Old run logs (``wall_time_s``, ``n_cameras``, ``pareto`` as a dict) read, resume and upgrade."""

from __future__ import annotations

import contextlib
import io
import json
import warnings

import pandas as pd
import pytest

from placement.studies.cli import main
from placement.studies.runner import rebuild_report, run_study
from placement.studies.spec import parse_study
from placement.studies.store import (
    RENAMED_FIELDS,
    ROW_SCHEMA,
    RunLog,
    read_rows,
    row_problem,
    upgrade_log,
    upgrade_row,
)

# a line of a committed log as the runner wrote it before the record was shared (trimmed
# history; the field order is the old writer's)
OLD_LINE = (
    '{"key":"ace5bd45","study":"tune-eta","scenario":"paper-20","sweep":{"eta":0.25},'
    '"solver":"tdsa","label":"TDSA","params":{"price":0.05},"seed":0,"budget":1000,'
    '"backend":null,"status":"feasible","message":"","error":null,'
    '"objective":1.364340300506361,"gain":0.5622236189720812,"score":1.264340300506361,'
    '"bound":null,"gap":null,"evaluations":1000,"wall_time_s":1.9017453739998018,'
    '"run_time_s":4.6225372230001085,"n_cameras":2,"J0":1.1962064242819923,'
    '"J1":1.4952580303524905,"model":{"kind":"exposure","eta":0.25,"backend":"dijkstra8",'
    '"count":3},"grid":{"nx":20,"ny":20,"cell":1.0},"layout":[{"x":0.5,"y":0.1,'
    '"heading":50.0,"aperture":90.0,"range":10.0,"type":null},{"x":20.0,"y":19.5,'
    '"heading":225.0,"aperture":90.0,"range":10.0,"type":null}],'
    '"history":{"evaluation":[1,1000],"best":[1.19,1.36]},'
    '"pareto":{"0":1.1962064242819923,"2":1.364340300506361,"1":1.3},"traceback":null}'
)


def test_upgrade_row_renames_in_place_and_converts_the_front():
    old = json.loads(OLD_LINE)
    before = json.loads(OLD_LINE)
    new = upgrade_row(old)
    assert old == before  # the argument is not touched
    assert row_problem(new) is None
    assert not set(RENAMED_FIELDS) & set(new)
    assert new["wall_s"] == old["wall_time_s"] and new["count"] == old["n_cameras"] == 2
    assert new["model"]["count"] == 3  # asked for 3, placed 2: both kept, apart
    assert new["pareto"] == [
        {"count": 0, "objective": 1.1962064242819923},
        {"count": 1, "objective": 1.3},
        {"count": 2, "objective": 1.364340300506361},
    ]
    # each renamed field stands where the old one stood; nothing else moved
    assert list(new) == [RENAMED_FIELDS.get(k, k) for k in old]
    assert {k: v for k, v in new.items() if k not in ("wall_s", "count", "pareto")} == {
        k: v for k, v in old.items() if k not in ("wall_time_s", "n_cameras", "pareto")
    }
    assert list(new) == list(ROW_SCHEMA)  # the order a row is written in today
    # a current row comes back as it is (the same object), so upgrading twice is once
    assert upgrade_row(new) is new
    assert upgrade_row("not a row") == "not a row"


def test_upgrade_row_keeps_the_new_name_when_both_are_there():
    row = {**json.loads(OLD_LINE), "count": 5}
    assert upgrade_row(row)["count"] == 5


def test_an_old_row_is_checked_as_upgraded():
    row = json.loads(OLD_LINE)
    row["wall_time_s"] = "slow"  # the old name's type is checked under the new name
    assert "'wall_s' has the wrong type" in row_problem(upgrade_row(row))


def _spec():
    return parse_study(
        {
            "name": "upgrade",
            "scenarios": ["tiny-corridor"],
            "seeds": 2,
            "budget": 15,
            "sweep": {"count": 2},
            "solvers": [{"name": "random"}, {"name": "tdsa", "max_cameras": 3}],
        }
    )


def _downgrade(row: dict) -> dict:
    """The row as the old writer spelled it (the inverse of ``upgrade_row``)."""
    back = {v: k for k, v in RENAMED_FIELDS.items()}
    out = {back.get(k, k): v for k, v in row.items()}
    if row.get("pareto"):
        out["pareto"] = {str(p["count"]): p["objective"] for p in row["pareto"]}
    return out


@pytest.fixture
def old_folder(tmp_path):
    """A finished study whose log is rewritten in the old format, with its current rows."""
    spec = _spec()
    run_study(spec, tmp_path, executor="serial", progress=False, figures=False)
    log = tmp_path / "runs.jsonl"
    rows = read_rows(log)
    assert any(r["pareto"] for r in rows)  # tdsa's front goes through the conversion
    lines = [json.dumps(_downgrade(r), separators=(",", ":")) for r in rows]
    log.write_text("".join(line + "\n" for line in lines))
    return tmp_path, spec, rows


def test_reading_an_old_log_gives_the_current_rows_and_leaves_the_file(old_folder):
    folder, _spec_, rows = old_folder
    data = (folder / "runs.jsonl").read_bytes()
    assert b'"wall_time_s"' in data and b'"n_cameras"' in data
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no line is set aside
        assert read_rows(folder / "runs.jsonl") == rows
    with RunLog(folder / "runs.jsonl") as log:
        assert list(log.rows.values()) == rows and log.n_rejected == 0
    assert (folder / "runs.jsonl").read_bytes() == data


def test_resuming_on_an_old_log_redoes_no_run_and_reports_the_new_names(old_folder):
    folder, spec, rows = old_folder
    data = (folder / "runs.jsonl").read_bytes()
    df = run_study(spec, folder, executor="serial", progress=False, figures=False)
    assert (folder / "runs.jsonl").read_bytes() == data  # nothing appended, nothing rewritten
    assert list(df["key"]) == [r["key"] for r in rows]
    csv = pd.read_csv(folder / "runs.csv")
    assert "wall_s" in csv and "count" in csv
    assert not {"wall_time_s", "n_cameras"} & set(csv.columns)
    assert list(csv["count"]) == [r["count"] for r in rows]
    assert csv["wall_s"].tolist() == pytest.approx([r["wall_s"] for r in rows])
    rebuild_report(folder, figures=False)  # `placement report` reads it the same way
    assert (folder / "runs.jsonl").read_bytes() == data


def test_upgrade_log_rewrites_only_old_lines(old_folder):
    folder, _spec_, rows = old_folder
    log = folder / "runs.jsonl"
    old_lines = log.read_bytes().splitlines(keepends=True)
    current = json.dumps(rows[0], separators=(",", ":")).encode() + b"\n"
    bad = b'{"key": "x", "objective": "high"}\n'
    torn = b'{"key": "half'
    log.write_bytes(b"".join([*old_lines, current, bad, torn]))
    assert upgrade_log(log) == len(rows)
    lines = log.read_bytes().splitlines(keepends=True)
    assert lines[len(rows) :] == [current, bad, torn]  # untouched, byte for byte
    # an upgraded line is what the writer writes today for that row
    for line, row in zip(lines, rows, strict=False):
        assert json.loads(line) == row
        assert line == json.dumps(row, separators=(",", ":")).encode() + b"\n"
    assert upgrade_log(log) == 0  # already current
    assert upgrade_log(folder / "missing.jsonl") == 0


def test_placement_report_upgrades_the_logs_only_when_asked(old_folder):
    folder, _spec_, rows = old_folder
    log, previous = folder / "runs.jsonl", folder / "runs.previous.jsonl"
    previous.write_bytes(log.read_bytes())
    data = log.read_bytes()
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["report", str(folder), "--no-figures"]) == 0
    assert log.read_bytes() == data and previous.read_bytes() == data
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["report", str(folder), "--no-figures", "--upgrade-log"]) == 0
    text = out.getvalue()
    assert f"upgraded {len(rows)} rows of {log}" in text
    assert f"upgraded {len(rows)} rows of {previous}" in text
    for f in (log, previous):
        assert b'"wall_time_s"' not in f.read_bytes()
        assert [json.loads(x) for x in f.read_text().splitlines()] == rows
