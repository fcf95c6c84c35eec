"""The command line's numbers against an independent implementation of docs/model.md (round-off)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from placement.studies.cli import main
from tests import spec_reference as ref


def _random_case(rng, backend):
    """A random plan with rectangles (some glass), cameras incl. wall mounts, 1-3 pairs."""
    cell = float(rng.choice([1.0, 0.5]))
    W, H = int(rng.integers(6, 11)), int(rng.integers(5, 9))
    g = {"xmin": 0.0, "ymin": 0.0, "cell": cell, "nx": round(W / cell), "ny": round(H / cell)}
    obstacles = []
    for _ in range(int(rng.integers(1, 4))):
        x0, y0 = int(rng.integers(1, W - 2)), int(rng.integers(1, H - 2))
        x1, y1 = x0 + int(rng.integers(1, 3)), y0 + int(rng.integers(1, 3))
        obstacles.append(
            {
                "polygon": [[x0, y0], [x1, y0], [x1, y1], [x0, y1]],
                "see_through": bool(rng.random() < 0.3),
            }
        )
    blocked, _ = ref.masks(g, obstacles)
    cams = []
    for _ in range(int(rng.integers(1, 4))):
        while True:
            if rng.random() < 0.4:  # on a grid vertex: maybe a wall corner or edge
                x, y = float(rng.integers(0, W + 1)), float(rng.integers(0, H + 1))
            else:
                x, y = float(rng.uniform(0, W)), float(rng.uniform(0, H))
            # reject points strictly inside a blocked cell
            ix = min(math.floor(x / cell), g["nx"] - 1)
            iy = min(math.floor(y / cell), g["ny"] - 1)
            fx, fy = x / cell - math.floor(x / cell), y / cell - math.floor(y / cell)
            on_edge = min(fx, 1 - fx, fy, 1 - fy) < 1e-12 or x >= W or y >= H
            if not blocked[iy, ix] or on_edge:
                break
        heading = float(rng.choice([0.0, 45.0, 90.0, float(rng.uniform(0, 360))]))
        aperture = float(rng.choice([60.0, 90.0, 360.0, float(rng.uniform(20, 200))]))
        rng_m = float(rng.choice([math.inf, float(rng.uniform(2, 8))]))
        cams.append((x, y, heading, aperture, rng_m))
    free_cells = np.argwhere(~blocked)
    pairs = []
    for _ in range(int(rng.integers(1, 4))):
        while True:
            a, b = free_cells[rng.integers(len(free_cells), size=2)]
            if tuple(a) != tuple(b):
                break
        s = (float((a[1] + 0.5) * cell), float((a[0] + 0.5) * cell))
        t = (float((b[1] + 0.5) * cell), float((b[0] + 0.5) * cell))
        pairs.append((s, t))
    eta = float(rng.choice([0.5, 1.0, 2.5]))
    return g, W, H, obstacles, cams, pairs, eta


def _toml(W, H, cell, obstacles, cams, pairs, eta, backend):
    lines = [
        'name = "random"',
        "[region]",
        f"xmin = 0.0\nxmax = {float(W)}\nymin = 0.0\nymax = {float(H)}\ncell = {cell}",
    ]
    for ob in obstacles:
        lines.append("[[obstacles]]")
        lines.append(f"polygon = {json.dumps(ob['polygon'])}")
        lines.append(f"see_through = {'true' if ob['see_through'] else 'false'}")
    lines.append(f'[model]\nkind = "exposure"\neta = {eta}\nbackend = "{backend}"')
    for s, t in pairs:
        lines.append(f"[[pairs]]\nstart = [{s[0]!r}, {s[1]!r}]\ntarget = [{t[0]!r}, {t[1]!r}]")
    for x, y, hd, ap, rg in cams:
        rtxt = "inf" if math.isinf(rg) else repr(rg)
        lines.append(
            f"[[cameras]]\nx = {x!r}\ny = {y!r}\nheading = {hd!r}\naperture = {ap!r}\nrange = {rtxt}"
        )
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("backend", ["dijkstra4", "dijkstra8", "dijkstra16"])
@pytest.mark.parametrize("seed", range(6))
def test_evaluate_json_matches_reference(tmp_path, capsys, backend, seed):
    rng = np.random.default_rng(1000 + seed)
    while True:
        g, W, H, obstacles, cams, pairs, eta = _random_case(rng, backend)
        J, vals, norms = ref.evaluate(g, obstacles, cams, pairs, eta, backend)
        if all(math.isfinite(v) for v in vals):
            break
    path = tmp_path / "random.toml"
    path.write_text(_toml(W, H, g["cell"], obstacles, cams, pairs, eta, backend))
    code = main(["evaluate", str(path), "--json"])
    out = capsys.readouterr()
    assert code == 0, out.err
    got = json.loads(out.out)
    assert got["backend"] == backend
    assert len(got["pairs"]) == len(pairs)
    for row, v, n in zip(got["pairs"], vals, norms, strict=True):
        assert row["value"] == pytest.approx(v, rel=1e-12, abs=1e-12)
        assert row["normalised"] == pytest.approx(n, rel=1e-12, abs=1e-12)
    assert got["objective"] == pytest.approx(J, rel=1e-12)
    assert len(got["cameras"]) == len(cams)
    assert all(c["fixed"] for c in got["cameras"])
