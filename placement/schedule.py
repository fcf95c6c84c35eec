"""Camera schedules: the hand-over table of a layout, one row per camera, with totals.

A schedule lists every camera of a layout (the scenario's installed ones first, then the placed
ones) with where it goes, how it is aimed, its type and price, how many walkable cells it sees,
and which share of each pair's escape path it watches. The escape paths are the adversary's
optimal paths against the *whole* layout (docs/model.md §4/§5), so the shares say what each
camera contributes on the routes that remain; a path can be watched by several cameras, so
shares of one pair may add up to more than the layout's own share (the ``total`` row), which
counts each metre once.

Written as CSV (camera rows, then one ``total`` row; the totals-only columns ``count``,
``objective``, ``gain``, ``status``, ``bound`` are empty on camera rows) or JSON
(``{"cameras": [...], "totals": {...}}``). Shares are fractions in ``[0, 1]``.
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import numpy as np

from .io import atomic_write
from .paths import exposure_split, polyline_length

__all__ = ["camera_schedule", "schedule_csv", "write_schedule"]

TOTAL_ONLY = ("count", "objective", "gain", "status", "bound")


def _price(scenario, camera) -> float:
    if camera.type is not None:
        try:
            return float(scenario.camera_type(camera.type).price)
        except KeyError:
            pass
    return float(scenario.camera_defaults.price)


def camera_schedule(
    scenario,
    layout,
    *,
    evaluator=None,
    evaluation=None,
    status: str | None = None,
    bound: float | None = None,
) -> dict:
    """The schedule of ``layout`` (the *placed* cameras; installed ones are added).

    Parameters
    ----------
    scenario
        The :class:`placement.scenario.Scenario`.
    layout
        Placed cameras (``fixed=False``); the scenario's installed cameras are always included.
    evaluator, evaluation
        Reuse an :class:`placement.objective.Evaluator` (built with ``full_fields=True``) and
        its evaluation of ``layout``; both are made here when absent.
    status, bound
        The optimiser's status and proven bound (exact solvers), copied into the totals.

    Returns
    -------
    dict
        ``{"cameras": [row, ...], "totals": {...}, "pairs": P}``. A row has ``id`` (``F1..``
        installed, ``P1..`` placed), ``x, y, heading, aperture, range`` (``None`` for
        unlimited), ``type``, ``price``, ``placement`` (``"fixed"`` or ``"placed"``),
        ``cells_watched`` (walkable cells in its scope) and ``path_share_<i>`` per pair.
        The totals have ``cameras`` (all rows), ``count`` (placed cameras), ``price`` (placed),
        ``price_installed``, ``cells_watched`` (the union), ``path_share_<i>`` (any camera),
        ``objective`` (J), ``gain``, ``status`` and ``bound``.
    """
    from .objective import Evaluator

    layout = tuple(layout)
    if evaluator is None:
        evaluator = Evaluator(scenario, full_fields=True)
    if evaluation is None:
        evaluation = evaluator.evaluate(layout)
    free = scenario.free
    paths = evaluation.paths()
    lengths = [polyline_length(p) for p in paths]

    def shares(mask) -> list[float]:
        out = []
        for pts, length in zip(paths, lengths, strict=True):
            if not length > 0:
                out.append(0.0)
                continue
            seen, _ = exposure_split(pts, scenario.grid, mask & free, free=free)
            out.append(float(seen / length))
        return out

    rows = []
    cameras = [(c, "fixed") for c in scenario.cameras] + [(c, "placed") for c in layout]
    n_fixed = n_placed = 0
    for cam, kind in cameras:
        if kind == "fixed":
            n_fixed += 1
            cid = f"F{n_fixed}"
        else:
            n_placed += 1
            cid = f"P{n_placed}"
        mask = np.asarray(evaluator.scope(cam), dtype=bool)
        row = {
            "id": cid,
            "x": float(cam.x),
            "y": float(cam.y),
            "heading": float(cam.heading),
            "aperture": float(cam.aperture),
            "range": None if math.isinf(cam.range) else float(cam.range),
            "type": cam.type,
            "price": _price(scenario, cam),
            "placement": kind,
            "cells_watched": int(np.count_nonzero(mask & free)),
        }
        for i, s in enumerate(shares(mask)):
            row[f"path_share_{i}"] = s
        rows.append(row)

    union = np.asarray(evaluator.coverage_mask(layout), dtype=bool)
    totals = {
        "cameras": len(rows),
        "count": n_placed,
        "price": float(sum(r["price"] for r in rows if r["placement"] == "placed")),
        "price_installed": float(sum(r["price"] for r in rows if r["placement"] == "fixed")),
        "cells_watched": int(np.count_nonzero(union & free)),
    }
    for i, s in enumerate(shares(union)):
        totals[f"path_share_{i}"] = s
    bound_ok = bound is not None and not (isinstance(bound, float) and math.isnan(bound))
    totals.update(
        objective=float(evaluation.objective),
        gain=float(evaluation.gain),
        status=status,
        bound=float(bound) if bound_ok else None,
    )
    return {"cameras": rows, "totals": totals, "pairs": len(paths)}


def _columns(schedule: dict) -> list[str]:
    pairs = [f"path_share_{i}" for i in range(schedule["pairs"])]
    base = ["id", "x", "y", "heading", "aperture", "range", "type", "price", "placement"]
    return base + ["cells_watched", *pairs, *TOTAL_ONLY]


def schedule_csv(schedule: dict) -> str:
    """The schedule as CSV text: camera rows, then the ``total`` row."""
    cols = _columns(schedule)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n", extrasaction="ignore")
    w.writeheader()
    for r in schedule["cameras"]:
        w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in cols})
    t = dict(schedule["totals"])
    t["id"] = "total"
    t["placement"] = f"{t['count']} placed, {t['cameras'] - t['count']} fixed"
    w.writerow({k: ("" if t.get(k) is None else t.get(k)) for k in cols})
    return buf.getvalue()


def write_schedule(schedule: dict, path) -> Path:
    """Write ``schedule`` to ``path``: CSV for ``.csv``, JSON for ``.json``.

    Raises
    ------
    ValueError
        Any other suffix.
    """
    out = Path(path)
    suffix = out.suffix.lower()
    if suffix == ".csv":
        text = schedule_csv(schedule)
    elif suffix == ".json":
        clean = json.loads(json.dumps(schedule), parse_constant=lambda c: None)
        text = json.dumps(clean, indent=2) + "\n"
    else:
        raise ValueError(f"a schedule is written as .csv or .json, not {out.suffix or 'no suffix'}")
    # temporary file, then rename: a reader never sees half a schedule

    return atomic_write(out, text)
