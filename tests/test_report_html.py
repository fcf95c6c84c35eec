"""HTML reports: valid HTML5, self-contained, and checked in headless Chromium.

The browser tests render each page with the Debian ``chromium`` package (``.ci/run`` installs
it): ``--dump-dom`` gives the DOM after the page's script ran (it marks every image as loaded
or not and sorts a table named in the URL hash), ``--screenshot`` a PNG that must not be blank.
Without chromium they skip with the reason, unless ``PLACEMENT_REQUIRE_BROWSER=1`` (``.ci/run``
sets it once chromium is on its PATH, so a browser the tests cannot find is a failure there).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import html5lib
import numpy as np
import pytest

from placement.studies.cli import main

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--hide-scrollbars",
]


def _need_browser():
    if CHROMIUM is None:
        if os.environ.get("PLACEMENT_REQUIRE_BROWSER") == "1":
            pytest.fail("chromium is required here (PLACEMENT_REQUIRE_BROWSER=1) but not found")
        pytest.skip("chromium not installed (apt-get install chromium); browser checks skipped")


def _chromium(*args, timeout=120) -> subprocess.CompletedProcess:
    with tempfile.TemporaryDirectory() as profile:
        return subprocess.run(
            [CHROMIUM, *FLAGS, f"--user-data-dir={profile}", *args],
            capture_output=True,
            text=True,
            timeout=timeout,
            check=False,
        )


def _dom(page: Path, fragment: str = "") -> str:
    url = page.resolve().as_uri() + fragment
    res = _chromium("--virtual-time-budget=5000", "--dump-dom", url)
    assert res.returncode == 0, res.stderr[-2000:]
    assert "<html" in res.stdout, res.stderr[-2000:]
    return res.stdout


def _screenshot(page: Path, out: Path) -> np.ndarray:
    from PIL import Image

    res = _chromium("--window-size=1280,1400", f"--screenshot={out}", page.resolve().as_uri())
    assert res.returncode == 0 and out.is_file(), res.stderr[-2000:]
    with Image.open(out) as img:
        img.load()
        return np.asarray(img.convert("RGB"))


def _strict_parse(text: str):
    # strict: any HTML5 parse error (unclosed or misnested tags, bad doctype) raises
    return html5lib.HTMLParser(strict=True, namespaceHTMLElements=False).parse(text)


def _column(doc, table_id: str, col: int) -> list[str]:
    table = doc.find(f".//table[@id='{table_id}']")
    assert table is not None, table_id
    out = []
    for tr in table.find("tbody").findall("tr"):
        if "total" in (tr.get("class") or ""):
            continue
        td = tr.findall("td")[col]
        out.append(td.get("data-value") if td.get("data-value") is not None else td.text or "")
    return out


def _check_self_contained(page: Path, doc) -> list[Path]:
    """No remote URL anywhere; every img/link target is a file beside the page."""
    text = page.read_text(encoding="utf-8")
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", text), "remote reference"
    assert "<script src" not in text and 'rel="stylesheet"' not in text
    files = []
    from urllib.parse import unquote

    for el in doc.iter():
        for attr in ("src", "href"):
            v = el.get(attr)
            if v and not v.startswith("#"):
                target = page.parent / unquote(v)
                assert target.is_file(), v
                files.append(target)
    return files


# ---------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def layout_page(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("layout")
    code = main(["optimise", "dxf-office", "--solver", "greedy", "--report", str(out / "r"),
                 "--quiet"])
    assert code == 0
    return out / "r" / "index.html"


@pytest.fixture(scope="module")
def study_page(tmp_path_factory) -> Path:
    # a committed study folder, copied; `placement report` rebuilds its tables and the page
    out = tmp_path_factory.mktemp("study") / "tune-eta"
    shutil.copytree(ROOT / "reports" / "tune-eta", out)
    for old in ("index.html",):
        (out / old).unlink(missing_ok=True)
    shutil.rmtree(out / "best", ignore_errors=True)
    code = main(["report", str(out), "--no-figures"])
    assert code == 0
    page = out / "index.html"
    assert "best/" not in page.read_text(encoding="utf-8")  # tables only, as asked
    from placement.studies.report_html import write_study_report

    assert write_study_report(out, figures=True) == page  # now with the best layouts drawn
    return page


# ---------------------------------------------------------------------- HTML checks
def test_pages_are_valid_html5_and_self_contained(layout_page, study_page):
    for page in (layout_page, study_page):
        doc = _strict_parse(page.read_text(encoding="utf-8"))
        ids = [el.get("id") for el in doc.iter() if el.get("id")]
        assert len(ids) == len(set(ids)), "duplicate id: the sort-by-hash lookup would miss"
        files = _check_self_contained(page, doc)
        assert any(f.suffix == ".png" for f in files), page
        assert doc.findall(".//table"), page


def test_study_page_has_tables_figures_schedules_and_spec(study_page):
    import pandas as pd

    doc = _strict_parse(study_page.read_text(encoding="utf-8"))
    summary = pd.read_csv(study_page.parent / "summary.csv")
    # one page row per summary row, the J_best column in the same order as the CSV
    j_col = [th.text for th in doc.find(".//table[@id='summary']/thead/tr").findall("th")].index(
        "J_best"
    )
    got = [float(v) for v in _column(doc, "summary", j_col)]
    np.testing.assert_allclose(got, summary["J_best"].to_numpy(), rtol=1e-15)
    # each sweep point (scenario x eta) has a best layout with its figure and schedule
    points = summary[["scenario", "sweep.eta"]].drop_duplicates()
    schedules = [t for t in doc.findall(".//table") if (t.get("id") or "").startswith("schedule-")]
    assert len(schedules) == len(points)
    imgs = [i.get("src") for i in doc.findall(".//img")]
    assert sum(s.startswith("best/") for s in imgs) == len(points)
    assert sum(s.startswith("figures/") for s in imgs) == len(
        list((study_page.parent / "figures").glob("*.png"))
    )
    assert '"name": "tune-eta"' in doc.find(".//pre").text


def test_layout_page_schedule_matches_the_schedule_file(layout_page):
    import json

    doc = _strict_parse(layout_page.read_text(encoding="utf-8"))
    sched = json.loads((layout_page.parent / "schedule.json").read_text())
    ids = _column(doc, "schedule", 0)
    assert ids == [r["id"] for r in sched["cameras"]]
    cells = [int(float(v)) for v in _column(doc, "schedule", 9)]
    assert cells == [r["cells_watched"] for r in sched["cameras"]]
    result = json.loads((layout_page.parent / "result.json").read_text())
    assert sched["totals"]["objective"] == pytest.approx(result["objective"], rel=1e-12)


# ---------------------------------------------------------------------- in the browser
@pytest.mark.slow
@pytest.mark.parametrize("which", ["layout", "study"])
def test_pages_render_in_chromium(which, layout_page, study_page, tmp_path):
    _need_browser()
    page = layout_page if which == "layout" else study_page
    source = _strict_parse(page.read_text(encoding="utf-8"))
    n_img = len(source.findall(".//img"))
    dom = _strict_parse(_dom(page))
    body = dom.find(".//body")
    # the page script ran after load and found every image decoded (naturalWidth > 0)
    assert body.get("data-images") == "ok", body.get("data-images")
    assert int(body.get("data-image-count")) == n_img > 0
    assert all(i.get("data-loaded") == "1" for i in dom.findall(".//img"))
    assert len(dom.findall(".//table")) == len(source.findall(".//table")) >= 1
    # a non-blank screenshot: a decodable PNG of several colours, not one flat fill
    pixels = _screenshot(page, tmp_path / "shot.png")
    assert pixels.shape[0] > 100 and pixels.shape[1] > 100
    assert len(np.unique(pixels.reshape(-1, 3), axis=0)) > 50
    assert pixels.std() > 5.0


@pytest.mark.slow
def test_sorting_a_column_in_chromium_reorders_rows(study_page):
    _need_browser()
    source = _strict_parse(study_page.read_text(encoding="utf-8"))
    heads = [th.text for th in source.find(".//table[@id='summary']/thead/tr").findall("th")]
    col = heads.index("J_best")
    before = [float(v) for v in _column(source, "summary", col)]
    assert before != sorted(before), "pick a column the page does not already list sorted"
    for suffix, want in (("", sorted(before)), (":desc", sorted(before, reverse=True))):
        dom = _strict_parse(_dom(study_page, f"#sort=summary:{col}{suffix}"))
        after = [float(v) for v in _column(dom, "summary", col)]
        assert after == want
        th = dom.find(".//table[@id='summary']/thead/tr").findall("th")[col]
        assert th.get("aria-sort") == ("descending" if suffix else "ascending")
    # text columns sort alphabetically, and whole rows move together
    label_col = heads.index("label")
    dom = _strict_parse(_dom(study_page, f"#sort=summary:{label_col}"))
    labels = _column(dom, "summary", label_col)
    assert labels == sorted(labels, key=str.lower)
    assert labels != _column(source, "summary", label_col)
    pairs_before = sorted(zip(_column(source, "summary", label_col), before, strict=True))
    pairs_after = sorted(
        zip(labels, [float(v) for v in _column(dom, "summary", col)], strict=True)
    )
    assert pairs_after == pairs_before


def test_placement_study_writes_the_page_too(tmp_path, capsys):
    spec = tmp_path / "mini.toml"
    spec.write_text(
        'name = "mini"\nscenarios = ["tiny-corridor"]\nseeds = 1\nbudget = 20\n'
        '[[solvers]]\nname = "random"\nlabel = "random search"\n'
    )
    out = tmp_path / "out"
    code = main(["study", str(spec), "--out", str(out), "--executor", "serial", "--quiet",
                 "--no-figures"])
    assert code == 0, capsys.readouterr().err
    doc = _strict_parse((out / "index.html").read_text(encoding="utf-8"))
    heads = [th.text for th in doc.find(".//table[@id='summary']/thead/tr").findall("th")]
    assert _column(doc, "summary", heads.index("label")) == ["random search"]
    # the single run's layout and schedule; no picture asked for
    row = json.loads((out / "runs.jsonl").read_text().splitlines()[0])
    ids = _column(doc, "schedule-0", 0)
    assert ids == [f"P{i + 1}" for i in range(len(row["layout"]))]
    assert not doc.findall(".//img")


STUDY_DIRS = sorted(p.parent for p in (ROOT / "reports").glob("*/study.json"))


@pytest.mark.parametrize("folder", STUDY_DIRS, ids=[p.name for p in STUDY_DIRS])
def test_every_committed_study_has_a_valid_self_contained_page(folder):
    page = folder / "index.html"
    assert page.is_file(), f"run `placement report {folder.relative_to(ROOT)}`"
    doc = _strict_parse(page.read_text(encoding="utf-8"))
    files = _check_self_contained(page, doc)
    # every figure of the folder is on the page
    shown = {f.resolve() for f in files if f.suffix == ".png"}
    assert {p.resolve() for p in (folder / "figures").glob("*.png")} <= shown
