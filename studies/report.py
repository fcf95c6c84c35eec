"""The report phase of a study: write ``runs.csv``, the summary tables and ``figures/``.

A pure function of the logged rows and the study (docs/architecture.md): the tables come from
:mod:`placement.studies.tables`, the figures from :mod:`placement.studies.figures`, so the report can be rebuilt
at any time from ``runs.jsonl`` (``placement.studies.runner.rebuild_report``). The HTML page over a
study folder is :func:`placement.studies.report_html.write_study_report`, which reads what this wrote.
"""

from __future__ import annotations

from pathlib import Path

from placement.io import atomic_write

from .figures import write_figures
from .spec import StudySpec
from .tables import atomic_csv, ranks_table, runs_frame, summarise, to_latex, to_markdown

__all__ = ["write_report"]


def write_report(
    rows: list[dict], spec: StudySpec | None, out_dir, *, figures: bool = True
) -> list[Path]:
    """Write ``runs.csv``, ``summary.{csv,md,tex}``, ``ranks.csv`` and ``figures/``.

    Figures that cannot be drawn are skipped with a note in ``summary.md``; the tables are
    always written.

    Parameters
    ----------
    rows
        Logged rows of the study's plan (``runs.jsonl``).
    spec
        The study, or ``None`` (points are then ordered as they appear in the rows).
    out_dir
        The study's output folder; created if missing.
    figures
        Also draw ``figures/`` (skipped without rows).

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = [atomic_csv(runs_frame(rows, spec), out / "runs.csv")]
    summary = summarise(rows, spec)
    written.append(atomic_csv(summary, out / "summary.csv"))
    written.append(atomic_csv(ranks_table(summary), out / "ranks.csv"))
    extra = _errors_section(rows)
    if figures and rows:
        try:
            paths, notes = write_figures(rows, spec, out / "figures", summary=summary)
        except Exception as e:  # noqa: BLE001 - tables matter more than pictures
            paths, notes = [], [f"figures failed: {type(e).__name__}: {e}"]
        written += paths
        lines = ["## Figures", ""]
        lines += [f"* `{p.relative_to(out)}`" for p in paths]
        lines += [f"* skipped: {n}" for n in notes]
        extra += "\n" + "\n".join(lines) + "\n"
    written.append(_atomic(out / "summary.md", to_markdown(summary, spec, extra=extra)))
    written.append(_atomic(out / "summary.tex", to_latex(summary, spec)))
    return written


def _errors_section(rows: list[dict]) -> str:
    errs = [r for r in rows if r.get("status") == "error"]
    if not errs:
        return ""
    counts: dict[str, int] = {}
    for r in errs:
        msg = (r.get("error") or r.get("message") or "unknown error").splitlines()[0][:200]
        counts[msg] = counts.get(msg, 0) + 1
    lines = ["## Errors", "", f"{len(errs)} run(s) failed; they are rows with status `error`:", ""]
    for msg, k in sorted(counts.items(), key=lambda kv: -kv[1])[:10]:
        lines.append(f"* {k} x `{msg}`")
    return "\n".join(lines) + "\n"


def _atomic(path: Path, text: str) -> Path:
    # temporary file, then rename: a reader never sees half a summary
    return atomic_write(path, text)
