"""Contract audit: independent checks of docs/model.md §2-§4, §6, §7, scenario-format.md, cli.md.

Every expected number here comes from a small reference written from docs/model.md in this
file (grid arithmetic, even-odd rasterisation, exact-rational line of sight, a plain heapq
Dijkstra with guard cells derived from the geometry of the moves). Nothing below calls the
code under test to get an expected value; the toolkit is driven through its command line
(``placement.studies.cli.main`` in-process, plus a few real subprocesses for the exit-status contract)
and, for the scope masks and the docs/model.md §7 candidate set, through the documented functions
``placement.objective.Evaluator.coverage_mask`` and ``placement.solvers.space.generate_candidates``.
"""

from __future__ import annotations

import contextlib
import heapq
import io
import itertools
import json
import math
import subprocess
import sys
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]

# ============================================================================ TOML writing


def _tv(v) -> str:
    """A TOML value."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | np.integer):
        return str(int(v))
    if isinstance(v, float | np.floating):
        v = float(v)
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        if math.isnan(v):
            return "nan"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_tv(x) for x in v) + "]"
    raise TypeError(type(v))


def _emit_table(lines, name, table, array=False):
    lines.append(f"[[{name}]]" if array else f"[{name}]")
    subs = []
    for k, v in table.items():
        if isinstance(v, dict):
            subs.append((k, v, False))
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            subs.append((k, v, True))
        else:
            lines.append(f"{k} = {_tv(v)}")
    for k, v, arr in subs:
        if arr:
            for item in v:
                _emit_table(lines, f"{name}.{k}", item, array=True)
        else:
            _emit_table(lines, f"{name}.{k}", v)


def toml_text(doc: dict) -> str:
    lines = []
    tables = []
    for k, v in doc.items():
        if isinstance(v, dict) or (
            isinstance(v, list) and v and all(isinstance(x, dict) for x in v)
        ):
            tables.append((k, v))
        else:
            lines.append(f"{k} = {_tv(v)}")
    for k, v in tables:
        if isinstance(v, dict):
            _emit_table(lines, k, v)
        else:
            for item in v:
                _emit_table(lines, k, item, array=True)
    return "\n".join(lines) + "\n"


def write(tmp_path, doc: dict, name="audit.toml") -> Path:
    p = tmp_path / name
    p.write_text(toml_text(doc))
    return p


def rect(x0, y0, x1, y1):
    return [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]


def base_doc(xmax=6.0, ymax=4.0, cell=1.0, xmin=0.0, ymin=0.0, **extra):
    doc = {
        "name": "audit",
        "region": {"xmin": xmin, "xmax": xmax, "ymin": ymin, "ymax": ymax, "cell": cell},
        "model": {"kind": "exposure", "eta": 2.0, "backend": "dijkstra8"},
        "pairs": [
            {
                "start": [xmin + 0.5 * cell, ymin + 0.5 * cell],
                "target": [xmax - 0.5 * cell, ymax - 0.5 * cell],
            }
        ],
    }
    doc.update(extra)
    return doc


# ============================================================================ CLI drivers


def cli(*args):
    """Run the ``placement`` entry point in-process: ``(exit status, stdout, stderr)``."""
    from placement.studies.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main([str(a) for a in args])
        except SystemExit as e:  # argparse
            rc = e.code
    return rc, out.getvalue(), err.getvalue()


def cli_json(*args):
    rc, out, err = cli(*args)
    assert rc == 0, err
    return json.loads(out)


def cli_subprocess(*args):
    r = subprocess.run(
        [sys.executable, "-m", "placement.studies.cli", *[str(a) for a in args]],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    return r.returncode, r.stdout, r.stderr


# ======================================================================== reference (docs/model.md)


class RefGrid:
    """docs/model.md §2 grid arithmetic."""

    def __init__(self, xmin, xmax, ymin, ymax, h):
        self.xmin, self.xmax, self.ymin, self.ymax, self.h = xmin, xmax, ymin, ymax, h
        self.nx = round((xmax - xmin) / h)
        self.ny = round((ymax - ymin) / h)

    def centre(self, iy, ix):
        return (self.xmin + (ix + 0.5) * self.h, self.ymin + (iy + 0.5) * self.h)

    def cell_of(self, x, y):
        # docs/model.md §2: ix = min(floor((x - xmin)/h), nx - 1); "a point on a shared edge is in
        # the cell with the larger index". A point meant to be on an edge (y = y0 + k h written
        # in decimal) evaluates to k - 1e-16 cells in floating point; it is read here as on
        # the edge (1e-9 cells, the model's tolerance elsewhere). See the audit report.
        def idx(f, n):
            k = round(f)
            i = k if abs(f - k) <= 1e-9 else math.floor(f)
            return min(i, n - 1)

        return idx((y - self.ymin) / self.h, self.ny), idx((x - self.xmin) / self.h, self.nx)


def ref_in_polygon(x, y, poly):
    """Even-odd ray cast to +x (no centre used in these tests lies on a polygon edge)."""
    inside = False
    n = len(poly)
    for i in range(n):
        (xa, ya), (xb, yb) = poly[i], poly[(i + 1) % n]
        if (ya > y) != (yb > y):
            xi = xa + (y - ya) * (xb - xa) / (yb - ya)
            if x < xi:
                inside = not inside
    return inside


def ref_masks(g: RefGrid, obstacles):
    blocked = np.zeros((g.ny, g.nx), bool)
    opaque = np.zeros((g.ny, g.nx), bool)
    for iy in range(g.ny):
        for ix in range(g.nx):
            cx, cy = g.centre(iy, ix)
            for ob in obstacles:
                if ref_in_polygon(cx, cy, ob["polygon"]):
                    blocked[iy, ix] = True
                    if not ob.get("see_through", False):
                        opaque[iy, ix] = True
    return blocked, opaque


def _open_interval(p, d, lo, hi):
    """Open interval of t (exact Fractions) with lo < p + t d < hi; None if empty."""
    if d == 0:
        return (Fraction(-10), Fraction(10)) if lo < p < hi else None
    a, b = (lo - p) / d, (hi - p) / d
    return (min(a, b), max(a, b))


def ref_segment_occluded(g: RefGrid, opaque, p, q):
    """docs/model.md §3 (3) in exact rationals: does the open segment (p, q) meet the interior of
    an opaque cell by more than 1e-9 h? (Each opaque square is shrunk by 1e-9 h.)"""
    px, py = Fraction(p[0]), Fraction(p[1])
    dx, dy = Fraction(q[0]) - px, Fraction(q[1]) - py
    if dx == 0 and dy == 0:
        return False
    h = Fraction(g.h)
    eps = Fraction(1, 10**9) * h
    for iy, ix in zip(*np.nonzero(opaque), strict=True):
        x0 = Fraction(g.xmin) + int(ix) * h + eps
        x1 = Fraction(g.xmin) + (int(ix) + 1) * h - eps
        y0 = Fraction(g.ymin) + int(iy) * h + eps
        y1 = Fraction(g.ymin) + (int(iy) + 1) * h - eps
        ix_ = _open_interval(px, dx, x0, x1)
        iy_ = _open_interval(py, dy, y0, y1)
        if ix_ is None or iy_ is None:
            continue
        lo = max(ix_[0], iy_[0], Fraction(0))
        hi = min(ix_[1], iy_[1], Fraction(1))
        if lo < hi:
            return True
    return False


def ref_in_sector(dx, dy, heading, aperture):
    if aperture >= 360.0 or (dx == 0 and dy == 0):
        return True
    ang = math.degrees(math.atan2(dy, dx))
    off = (ang - heading) % 360.0
    off = min(off, 360.0 - off)
    return off <= aperture / 2.0 + 1e-7


def ref_scope(g: RefGrid, blocked, opaque, cam):
    """docs/model.md §3: free cells in range, in the closed sector, in line of sight; own cell."""
    x, y, heading, aperture, rng = cam
    out = np.zeros((g.ny, g.nx), bool)
    for iy in range(g.ny):
        for ix in range(g.nx):
            if blocked[iy, ix]:
                continue
            cx, cy = g.centre(iy, ix)
            dx, dy = cx - x, cy - y
            if math.hypot(dx, dy) > rng * (1 + 1e-9) + 1e-12:
                continue
            if not ref_in_sector(dx, dy, heading, aperture):
                continue
            if ref_segment_occluded(g, opaque, (x, y), (cx, cy)):
                continue
            out[iy, ix] = True
    own = g.cell_of(x, y)
    if not blocked[own]:
        out[own] = True
    return out


def _knight_guards_from_geometry(dx, dy):
    """Cells (dx, dy offsets) the centre-to-centre segment of a move passes through, found by
    dense sampling (not from the code under test)."""
    cells = set()
    n = 4001
    for k in range(1, n):
        t = k / n
        x, y = 0.5 + t * dx, 0.5 + t * dy
        cells.add((math.floor(x), math.floor(y)))
    cells.discard((0, 0))
    cells.discard((dx, dy))
    return tuple(sorted(cells))


def ref_moves(backend):
    moves = [(1, 0, 1.0, ()), (-1, 0, 1.0, ()), (0, 1, 1.0, ()), (0, -1, 1.0, ())]
    if backend in ("dijkstra8", "dijkstra16"):
        for sx, sy in itertools.product((1, -1), repeat=2):
            moves.append((sx, sy, math.sqrt(2.0), ((sx, 0), (0, sy))))
    if backend == "dijkstra16":
        for a, b in ((1, 2), (2, 1)):
            for sx, sy in itertools.product((1, -1), repeat=2):
                dx, dy = a * sx, b * sy
                moves.append((dx, dy, math.sqrt(5.0), _knight_guards_from_geometry(dx, dy)))
    return moves


def test_reference_knight_guards_match_spec_example():
    # docs/model.md §4: "for a dijkstra16 move (1, 2) from (0, 0) the two cells are (0, 1), (1, 1)"
    assert _knight_guards_from_geometry(1, 2) == ((0, 1), (1, 1))
    assert _knight_guards_from_geometry(2, 1) == ((1, 0), (1, 1))


def ref_values_from(g: RefGrid, blocked, v, eta, backend, source):
    """Dijkstra on free cells (docs/model.md §4): cost(a, b) = len * (1 + eta (v(a) + v(b)) / 2)."""
    free = ~blocked
    dist = np.full((g.ny, g.nx), math.inf)
    dist[source] = 0.0
    heap = [(0.0, source)]
    moves = ref_moves(backend)

    def ok(iy, ix):
        return 0 <= iy < g.ny and 0 <= ix < g.nx and free[iy, ix]

    while heap:
        d, (iy, ix) = heapq.heappop(heap)
        if d > dist[iy, ix]:
            continue
        for dx, dy, ln, guards in moves:
            jy, jx = iy + dy, ix + dx
            if not ok(jy, jx):
                continue
            if not all(ok(iy + gy, ix + gx) for gx, gy in guards):
                continue
            c = ln * g.h * (1.0 + eta * (v[iy, ix] + v[jy, jx]) / 2.0)
            if d + c < dist[jy, jx]:
                dist[jy, jx] = d + c
                heapq.heappush(heap, (d + c, (jy, jx)))
    return dist


class Ref:
    """A whole exposure scenario evaluated from docs/model.md."""

    def __init__(self, doc):
        r = doc["region"]
        self.g = RefGrid(r["xmin"], r["xmax"], r["ymin"], r["ymax"], r["cell"])
        self.blocked, self.opaque = ref_masks(self.g, doc.get("obstacles", []))
        m = doc.get("model", {})
        self.eta = float(m.get("eta", 1.0))
        self.backend = m.get("backend", "dijkstra8")
        self.pairs = [(tuple(p["start"]), tuple(p["target"])) for p in doc["pairs"]]
        d = doc.get("camera_defaults", {})
        self.def_ap = float(d.get("aperture", 90.0))
        self.def_rng = float(d.get("range", math.inf))
        self.types = {t["name"]: t for t in doc.get("camera_types", [])}
        self.fixed = [self.cam(c) for c in doc.get("cameras", [])]

    def cam(self, c):
        """(x, y, heading, aperture, range): own value, else its type's, else the defaults.
        Accepts a JSON camera row too (range null = infinite)."""
        t = self.types.get(c.get("type"), {})
        ap = c.get("aperture", t.get("aperture", self.def_ap))
        rng = c["range"] if "range" in c else t.get("range", self.def_rng)
        return (
            float(c["x"]),
            float(c["y"]),
            float(c["heading"]),
            float(ap),
            math.inf if rng is None else float(rng),
        )

    def coverage(self, cams):
        v = np.zeros((self.g.ny, self.g.nx), bool)
        for c in cams:
            v |= ref_scope(self.g, self.blocked, self.opaque, c)
        return v

    def J_of_v(self, v, backend=None):
        backend = backend or self.backend
        vals, norms = [], []
        for s, t in self.pairs:
            sc, tc = self.g.cell_of(*s), self.g.cell_of(*t)
            dist = ref_values_from(self.g, self.blocked, v.astype(float), self.eta, backend, tc)
            vals.append(dist[sc])
            cs, ct = self.g.centre(*sc), self.g.centre(*tc)
            norms.append(math.hypot(ct[0] - cs[0], ct[1] - cs[1]))
        vals = np.array(vals)
        normalised = vals / np.array(norms)
        return float(normalised.mean()), vals, normalised

    def J(self, placed=(), backend=None):
        return self.J_of_v(self.coverage(list(self.fixed) + list(placed)), backend)[0]

    def J0(self, backend=None):
        return self.J((), backend)

    def J1(self, backend=None):
        return self.J_of_v(~self.blocked, backend)[0]

    def gain(self, J, backend=None):
        j0, j1 = self.J0(backend), self.J1(backend)
        return (J - j0) / (j1 - j0)


def coverage_of_code(path):
    """The coverage mask v the toolkit scores for a scenario's installed cameras."""
    from placement.objective import Evaluator
    from placement.scenario_io import load_scenario

    ev = Evaluator(load_scenario(path))
    return np.asarray(ev.coverage_mask(()), dtype=bool)


# =========================================================================== docs/model.md §2: grid


@pytest.mark.parametrize(
    "xmin,xmax,cell",
    [(0.0, 10.0, 0.1), (0.0, 0.3, 0.1), (1.1, 2.3, 0.3), (0.0, 7.0, 0.7), (-3.3, 3.3, 0.3)],
)
def test_grid_exactness_accepts_decimal_spacings(tmp_path, xmin, xmax, cell):
    # (xmax - xmin)/cell is an integer up to round-off (e.g. 0.3/0.1 = 2.9999999999999996):
    # within 1e-9 relative, so the region must be accepted. A one-row corridor walked with
    # dijkstra4 from the first to the last cell costs (n - 1) h: normalised value 1.
    n = round((xmax - xmin) / cell)
    doc = base_doc(xmin=xmin, xmax=xmax, ymin=0.0, ymax=cell, cell=cell)
    doc["model"]["backend"] = "dijkstra4"
    doc["pairs"] = [
        {"start": [xmin + 0.5 * cell, 0.5 * cell], "target": [xmax - 0.5 * cell, 0.5 * cell]}
    ]
    got = cli_json("evaluate", write(tmp_path, doc), "--json")
    assert got["pairs"][0]["value"] == pytest.approx((n - 1) * cell, rel=1e-12)
    assert got["objective"] == pytest.approx(1.0, rel=1e-12)


def test_grid_exactness_is_relative_not_absolute(tmp_path):
    # 1000.0000001 cells of 1 m: off by 1e-7 cells absolutely, 1e-10 relatively -> accepted.
    doc = base_doc(xmax=1000.0000001, ymax=1.0, cell=1.0)
    doc["pairs"] = [{"start": [0.5, 0.5], "target": [3.5, 0.5]}]
    rc, out, err = cli("evaluate", write(tmp_path, doc), "--json")
    assert rc == 0, err


@pytest.mark.parametrize("xmax,cell", [(10.05, 0.1), (1.0 + 1e-7, 1.0), (6.0, 0.25 + 1e-6)])
def test_grid_not_whole_number_of_cells_rejected(tmp_path, xmax, cell):
    # only the x extent is off (the y extent is exactly 4 cells)
    doc = base_doc(xmax=xmax, ymax=4 * cell, cell=cell)
    doc["pairs"] = [{"start": [0.05, 0.05], "target": [0.95 * xmax, 0.05]}]
    p = write(tmp_path, doc)
    rc, out, err = cli("evaluate", p, "--json")
    assert rc == 2
    assert out == ""
    assert p.name in err and "region" in err


def test_point_on_shared_edge_goes_to_larger_index(tmp_path):
    # 1 x 6 corridor, dijkstra4. start x = 1.0 lies on the edge between cells 0 and 1 -> cell 1;
    # target x = 6.0 = xmax -> cell nx - 1 = 5. Value 4 h (not 5 h, not an error).
    doc = base_doc(xmax=6.0, ymax=1.0)
    doc["model"]["backend"] = "dijkstra4"
    doc["pairs"] = [{"start": [1.0, 0.5], "target": [6.0, 1.0]}]
    got = cli_json("evaluate", write(tmp_path, doc), "--json")
    assert got["pairs"][0]["value"] == pytest.approx(4.0, abs=1e-12)
    assert got["pairs"][0]["normalised"] == pytest.approx(1.0, abs=1e-12)


def test_point_on_shared_edge_y_and_region_corner(tmp_path):
    # 1 column x 5 rows; start y = 2.0 -> row 2; target (xmax, ymax) -> row 4, column 0.
    doc = base_doc(xmax=1.0, ymax=5.0)
    doc["model"]["backend"] = "dijkstra4"
    doc["pairs"] = [{"start": [0.0, 2.0], "target": [1.0, 5.0]}]
    got = cli_json("evaluate", write(tmp_path, doc), "--json")
    assert got["pairs"][0]["value"] == pytest.approx(2.0, abs=1e-12)


def test_point_on_decimal_shared_edge(tmp_path):
    # h = 0.1: y = 0.3 is the edge between rows 2 and 3 as written; (0.3 - 0)/0.1 evaluates to
    # 2.9999999999999996 in floats. docs/model.md §2 says a point on a shared edge belongs to the
    # larger index, so the start is in row 3 and the walk to row 9 is 6 cells.
    # (Ambiguity: a literal float floor() would give row 2; the stated intent is row 3.)
    doc = base_doc(xmax=0.1, ymax=1.0, cell=0.1)
    doc["model"]["backend"] = "dijkstra4"
    doc["pairs"] = [{"start": [0.05, 0.3], "target": [0.05, 0.95]}]
    got = cli_json("evaluate", write(tmp_path, doc), "--json")
    assert got["pairs"][0]["value"] == pytest.approx(0.6, rel=1e-12)


@pytest.mark.parametrize(
    "pair,key",
    [
        ({"start": [-0.01, 0.5], "target": [5.5, 3.5]}, "pairs[0].start"),
        ({"start": [0.5, 0.5], "target": [5.5, 4.0001]}, "pairs[0].target"),
    ],
)
def test_points_outside_region_rejected(tmp_path, pair, key):
    doc = base_doc()
    doc["pairs"] = [pair]
    p = write(tmp_path, doc)
    rc, out, err = cli("evaluate", p, "--json")
    assert rc == 2 and out == ""
    assert p.name in err and key in err


def test_pair_sharing_a_cell_is_an_error_naming_the_pair(tmp_path):
    doc = base_doc()
    doc["pairs"] = [
        {"start": [0.5, 0.5], "target": [5.5, 3.5]},
        {"start": [2.1, 2.1], "target": [2.9, 2.9]},
    ]
    p = write(tmp_path, doc)
    rc, out, err = cli("evaluate", p, "--json")
    assert rc == 2 and out == ""
    assert p.name in err and "pairs[1]" in err


def test_unreachable_target_is_an_error_naming_the_pair(tmp_path):
    # A full-height wall at column 3 separates the halves.
    doc = base_doc(obstacles=[{"polygon": rect(3, 0, 4, 4)}])
    doc["pairs"] = [
        {"start": [0.5, 0.5], "target": [1.5, 3.5]},
        {"start": [0.5, 0.5], "target": [5.5, 3.5]},
    ]
    p = write(tmp_path, doc)
    rc, out, err = cli("evaluate", p, "--json")
    assert rc == 2 and out == ""
    assert p.name in err and "pairs[1]" in err


def test_diagonal_only_connection_is_unreachable(tmp_path):
    # Free cells (0,0) and (1,1) touch only at a corner; the other two are blocked. No graph
    # backend may cut the corner (docs/model.md §4), so the pair is unreachable -> bad input.
    doc = base_doc(
        xmax=2.0, ymax=2.0, obstacles=[{"polygon": rect(1, 0, 2, 1)}, {"polygon": rect(0, 1, 1, 2)}]
    )
    doc["pairs"] = [{"start": [0.5, 0.5], "target": [1.5, 1.5]}]
    p = write(tmp_path, doc)
    for backend in ("dijkstra8", "dijkstra16"):
        rc, out, err = cli("evaluate", p, "--backend", backend, "--json")
        assert rc == 2 and out == "" and "pairs[0]" in err


# ========================================================================== docs/model.md §3: scope

# A 7 x 5 plan (h = 1) used by several scope tests: opaque cells (iy, ix) = (1, 2) and (2, 1)
# touch only at the corner (2, 2); a glass cell at (3, 5); an opaque bar at row 3, ix = 2..3.
SCOPE_OBSTACLES = [
    {"polygon": rect(2, 1, 3, 2)},
    {"polygon": rect(1, 2, 2, 3)},
    {"polygon": rect(5, 3, 6, 4), "see_through": True},
    {"polygon": rect(2, 3, 4, 4)},
]


def _scope_case(tmp_path, cameras, obstacles=SCOPE_OBSTACLES, name="scope.toml", **region):
    reg = {"xmax": 7.0, "ymax": 5.0, "cell": 1.0}
    reg.update(region)
    doc = base_doc(**reg, obstacles=obstacles)
    doc["cameras"] = cameras
    p = write(tmp_path, doc, name)
    ref = Ref(doc)
    return p, ref, doc


def _assert_scope_matches(tmp_path, cameras, **kw):
    p, ref, doc = _scope_case(tmp_path, cameras, **kw)
    got = coverage_of_code(p)
    want = ref.coverage(ref.fixed)
    assert np.array_equal(got, want), (
        f"code sees {sorted(zip(*np.nonzero(got & ~want), strict=True))} extra, "
        f"misses {sorted(zip(*np.nonzero(want & ~got), strict=True))}"
    )
    return got, ref


def test_los_grazing_diagonal_corner_is_not_occluded(tmp_path):
    # camera at the centre of (1, 1); cell (2, 2)'s centre is seen through the corner (2, 2)
    # shared by the opaque cells (1, 2) and (2, 1): the segment only touches them there.
    got, ref = _assert_scope_matches(
        tmp_path, [{"x": 1.5, "y": 1.5, "heading": 45.0, "aperture": 360.0, "range": 100.0}]
    )
    assert got[2, 2]
    # entering an interior occludes: centre (3, 1) = (1.5, 3.5) is behind opaque cell (2, 1)
    assert not got[3, 1]


def test_los_grazing_on_non_representable_grid(tmp_path):
    # The same plan scaled by h = 0.1 and shifted (corners such as 0.2 + 0.1 are not exact in
    # binary): the 1e-9 h tolerance must give exactly the same scope as on the h = 1 plan.
    h, x0, y0 = 0.1, 0.3, -0.7

    def T(pt):
        return [x0 + h * pt[0], y0 + h * pt[1]]

    obs = [
        {
            "polygon": [T(v) for v in o["polygon"]],
            **({"see_through": True} if o.get("see_through") else {}),
        }
        for o in SCOPE_OBSTACLES
    ]
    cams = [
        {"x": x0 + 1.5 * h, "y": y0 + 1.5 * h, "heading": 45.0, "aperture": 360.0, "range": 10.0}
    ]
    p, ref, doc = _scope_case(
        tmp_path, cams, obstacles=obs, xmin=x0, xmax=x0 + 0.7, ymin=y0, ymax=y0 + 0.5, cell=h
    )
    got = coverage_of_code(p)
    _, ref1 = _assert_scope_matches(
        tmp_path,
        [{"x": 1.5, "y": 1.5, "heading": 45.0, "aperture": 360.0, "range": 100.0}],
        name="unit.toml",
    )
    assert np.array_equal(got, ref1.coverage(ref1.fixed))
    assert got[2, 2] and not got[3, 1]


def test_camera_on_corner_between_diagonal_opaque_cells(tmp_path):
    # camera exactly on the shared corner (2, 2): allowed (on an obstacle's edge); it belongs
    # to cell (2, 2) (larger indices), which is free, so that cell is in scope.
    got, ref = _assert_scope_matches(
        tmp_path, [{"x": 2.0, "y": 2.0, "heading": 0.0, "aperture": 360.0, "range": 100.0}]
    )
    assert got[2, 2] and got[1, 1]


@pytest.mark.parametrize(
    "x,y",
    [
        (2.5, 1.0),
        (2.0, 1.5),
        (3.0, 1.0),
        (2.0, 3.0),
        (4.0, 4.0),
        (3.0, 4.0),
        (0.0, 0.0),
        (7.0, 5.0),
        (7.0, 0.0),
        (0.0, 5.0),
        (7.0, 2.5),
    ],
)
def test_camera_on_wall_edges_and_corners_allowed(tmp_path, x, y):
    # on edges/corners of the opaque cells (1, 2) and of the bar; some of these points belong
    # (docs/model.md §2) to a blocked cell, so it is not in scope (scope = free cells)
    _assert_scope_matches(
        tmp_path, [{"x": x, "y": y, "heading": 90.0, "aperture": 360.0, "range": 100.0}]
    )


def test_camera_own_cell_in_scope_even_outside_its_sector(tmp_path):
    # camera near the top-right corner of cell (0, 0) looking east with a narrow sector: the
    # direction to its own centre is ~225 deg, outside the sector, but the own cell counts.
    got, _ = _assert_scope_matches(
        tmp_path, [{"x": 0.9, "y": 0.9, "heading": 0.0, "aperture": 10.0, "range": 100.0}]
    )
    assert got[0, 0]


def test_camera_on_an_edge_between_two_blocked_cells_rejected(tmp_path):
    # (3, 3.5) is on the edge shared by the bar's cells (3, 2) and (3, 3): it touches no
    # free cell (docs/model.md §3), although it is not strictly inside either
    p, _, _ = _scope_case(tmp_path, [{"x": 3.0, "y": 3.5, "heading": 0.0}])
    rc, out, err = cli("evaluate", p, "--json")
    assert rc == 2 and out == ""
    assert "cameras[0]" in err and "touches no free cell" in err


def test_camera_strictly_inside_blocked_cell_rejected(tmp_path):
    p, _, _ = _scope_case(tmp_path, [{"x": 2.5, "y": 1.5, "heading": 0.0}])
    rc, out, err = cli("evaluate", p, "--json")
    assert rc == 2 and out == ""
    assert p.name in err and "cameras[0]" in err


@pytest.mark.parametrize("dx,ok", [(0.0, True), (-1e-6, True), (1e-6, False), (0.5, False)])
def test_camera_just_inside_or_on_a_blocked_cell_edge(tmp_path, dx, ok):
    # opaque cell (1, 2) = [2, 3] x [1, 2]; a camera at x = 2 + dx, y = 1.5
    p, _, _ = _scope_case(tmp_path, [{"x": 2.0 + dx, "y": 1.5, "heading": 180.0}])
    rc, out, err = cli("evaluate", p, "--json")
    if ok:
        assert rc == 0, err
    else:
        assert rc == 2 and out == "" and "cameras[0]" in err


def test_camera_inside_glass_cell_rejected(tmp_path):
    # glass is blocked: standing strictly inside it is as wrong as inside a wall
    p, _, _ = _scope_case(tmp_path, [{"x": 5.5, "y": 3.5, "heading": 0.0}])
    rc, out, err = cli("evaluate", p, "--json")
    assert rc == 2 and "cameras[0]" in err


def test_glass_is_seen_through_but_never_in_scope(tmp_path):
    # camera at (5.5, 1.5) looking north: sees (4, 5) through the glass cell (3, 5);
    # the glass cell itself is blocked, hence not in scope.
    got, _ = _assert_scope_matches(
        tmp_path, [{"x": 5.5, "y": 1.5, "heading": 90.0, "aperture": 30.0, "range": 100.0}]
    )
    assert got[4, 5] and not got[3, 5]


def test_glass_blocks_walking(tmp_path):
    # 3 x 1 corridor with a glass middle cell: unreachable (blocked), whatever sight says.
    doc = base_doc(
        xmax=3.0, ymax=1.0, obstacles=[{"polygon": rect(1, 0, 2, 1), "see_through": True}]
    )
    doc["pairs"] = [{"start": [0.5, 0.5], "target": [2.5, 0.5]}]
    p = write(tmp_path, doc)
    rc, out, err = cli("evaluate", p, "--json")
    assert rc == 2 and "pairs[0]" in err


@pytest.mark.parametrize(
    "heading,aperture",
    [
        (350.0, 40.0),
        (-10.0, 40.0),
        (710.0, 40.0),
        (315.0, 90.0),
        (0.0, 90.0),
        (180.0, 1.0),
        (90.0, 360.0),
        (123.0, 359.0),
    ],
)
def test_sector_wrap_around_and_full_circle(tmp_path, heading, aperture):
    # open 9 x 9 plan, camera at the centre cell's centre: only the sector decides.
    doc = base_doc(xmax=9.0, ymax=9.0)
    doc["cameras"] = [
        {"x": 4.5, "y": 4.5, "heading": heading, "aperture": aperture, "range": 100.0}
    ]
    p = write(tmp_path, doc)
    ref = Ref(doc)
    got = coverage_of_code(p)
    want = ref.coverage(ref.fixed)
    assert np.array_equal(got, want)


def test_sector_boundaries_are_closed_and_wrap(tmp_path):
    # heading 315, aperture 90 = [270, 360]: due east (0 deg) and due south (270 deg) are on the
    # boundary and included; north-east (45 deg) and south-west (225 deg) are excluded.
    doc = base_doc(xmax=9.0, ymax=9.0)
    doc["cameras"] = [{"x": 4.5, "y": 4.5, "heading": 315.0, "aperture": 90.0, "range": 100.0}]
    got = coverage_of_code(write(tmp_path, doc))
    assert got[4, 8] and got[0, 4]  # east, south (boundary)
    assert got[0, 8] and got[2, 6]  # south-east (interior)
    assert not got[8, 8] and not got[0, 0]  # north-east, south-west
    assert not got[5, 8]  # just north of east
    # heading 350 aperture 40 = [330, 10]: east in, 45 deg out, direction 5.7 deg (dx 10, dy 1)
    # cannot be placed on 9x9; check (dx 4, dy 0.5)? use (4, 0) and (4, 1) = 14 deg -> out
    doc["cameras"] = [{"x": 4.5, "y": 4.5, "heading": 350.0, "aperture": 40.0, "range": 100.0}]
    got = coverage_of_code(write(tmp_path, doc, "b.toml"))
    assert got[4, 8] and not got[5, 8] and got[3, 8] and got[2, 8]  # 0, 14 (out), -14, -26.6
    assert not got[1, 8]  # -36.9 deg: out


def test_range_boundary_inclusive_and_inf_in_toml(tmp_path):
    # 3-4-5: the centre at distance exactly 5 is in range 5, the one at sqrt(26) is not.
    doc = base_doc(xmax=9.0, ymax=9.0)
    doc["cameras"] = [{"x": 0.5, "y": 0.5, "heading": 45.0, "aperture": 90.0, "range": 5.0}]
    got = coverage_of_code(write(tmp_path, doc))
    assert got[4, 3] and got[3, 4] and got[0, 5] and not got[0, 6] and not got[1, 5]
    # range = inf (TOML keyword) through [camera_defaults] and on the camera itself
    doc = base_doc(xmax=9.0, ymax=9.0, camera_defaults={"aperture": 360.0, "range": math.inf})
    doc["cameras"] = [{"x": 0.5, "y": 0.5, "heading": 0.0}]
    p = write(tmp_path, doc, "inf.toml")
    assert "range = inf" in p.read_text()
    got = coverage_of_code(p)
    assert got.all()
    js = cli_json("evaluate", p, "--json")
    rng = js["cameras"][0]["range"]
    # JSON has no infinity: null (or a string "inf") are the sensible spellings
    assert rng is None or rng == "inf" or (isinstance(rng, float) and math.isinf(rng))


def test_camera_type_resolution_order(tmp_path):
    # aperture and range: the camera's, else its type's, else [camera_defaults] (docs/model.md §3)
    doc = base_doc(xmax=9.0, ymax=9.0, camera_defaults={"aperture": 90.0, "range": 2.0})
    doc["camera_types"] = [{"name": "dome", "aperture": 360.0, "range": 3.0}]
    doc["cameras"] = [
        {"x": 4.5, "y": 4.5, "heading": 0.0, "type": "dome"},
        {"x": 0.5, "y": 8.5, "heading": 0.0, "type": "dome", "range": 1.0},
        {"x": 8.5, "y": 0.5, "heading": 90.0},
    ]
    js = cli_json("evaluate", write(tmp_path, doc), "--json")
    cams = [(c["aperture"], c["range"], c["type"]) for c in js["cameras"]]
    assert cams == [(360.0, 3.0, "dome"), (360.0, 1.0, "dome"), (90.0, 2.0, None)]


# ==================================================================== docs/model.md §4 + §6: values


def _plan_with_cameras():
    obstacles = [
        {"polygon": rect(2, 1, 3, 4)},
        {"polygon": rect(5, 0, 6, 2)},
        {"polygon": rect(5, 3, 7, 4), "see_through": True},
        {"polygon": [[7.2, 1.2], [8.8, 1.2], [8.0, 2.9]]},  # a triangle (centre (8,2)... )
    ]
    doc = base_doc(xmax=10.0, ymax=6.0, obstacles=obstacles)
    doc["model"]["eta"] = 1.5
    doc["pairs"] = [
        {"start": [0.1, 0.2], "target": [9.9, 5.7]},  # off-centre ends
        {"start": [0.5, 5.5], "target": [9.0, 0.0]},  # target on the region's bottom edge
        {"start": [4.0, 3.0], "target": [9.5, 2.5]},  # start on a cell corner
    ]
    doc["cameras"] = [
        {"x": 3.0, "y": 2.5, "heading": 0.0, "aperture": 120.0, "range": 4.0},  # wall-mounted
        {"x": 6.5, "y": 5.5, "heading": 270.0, "aperture": 60.0, "range": math.inf},
    ]
    return doc


@pytest.mark.parametrize("backend", ["dijkstra4", "dijkstra8", "dijkstra16"])
def test_evaluate_values_match_reference(tmp_path, backend):
    doc = _plan_with_cameras()
    doc["model"]["backend"] = backend
    ref = Ref(doc)
    js = cli_json("evaluate", write(tmp_path, doc), "--json")
    assert js["backend"] == backend
    J, vals, normalised = ref.J_of_v(ref.coverage(ref.fixed))
    assert [r["value"] for r in js["pairs"]] == pytest.approx(list(vals), rel=1e-12)
    assert [r["normalised"] for r in js["pairs"]] == pytest.approx(list(normalised), rel=1e-12)
    assert js["objective"] == pytest.approx(J, rel=1e-12)
    # the pairs echo the points as given, not their cell centres
    assert [r["start"] for r in js["pairs"]] == [p["start"] for p in doc["pairs"]]
    assert [r["target"] for r in js["pairs"]] == [p["target"] for p in doc["pairs"]]


def test_backend_override_on_the_command_line(tmp_path):
    doc = _plan_with_cameras()
    ref = Ref(doc)
    js = cli_json("evaluate", write(tmp_path, doc), "--backend", "dijkstra16", "--json")
    assert js["backend"] == "dijkstra16"
    assert js["objective"] == pytest.approx(ref.J(backend="dijkstra16"), rel=1e-12)


def test_normalisation_uses_cell_centres_not_raw_points(tmp_path):
    # 1 x 4 corridor; start (0.01, 0.99) in cell 0, target (4.0, 0.0) in cell 3. Value 3 h.
    # |c(t) - c(s)| = 3 -> normalised 1.0 exactly (raw points would give 3/3.99...).
    doc = base_doc(xmax=4.0, ymax=1.0)
    doc["model"]["backend"] = "dijkstra4"
    doc["pairs"] = [{"start": [0.01, 0.99], "target": [4.0, 0.0]}]
    js = cli_json("evaluate", write(tmp_path, doc), "--json")
    assert js["pairs"][0]["value"] == pytest.approx(3.0, abs=1e-12)
    assert js["pairs"][0]["normalised"] == pytest.approx(1.0, abs=1e-12)


def test_dijkstra16_guard_cells(tmp_path):
    # 3 x 3, start cell (ix, iy) = (0, 0), target (1, 2): a (1, 2) knight move.
    def value(blocked_cells, backend="dijkstra16"):
        obs = [{"polygon": rect(ix, iy, ix + 1, iy + 1)} for ix, iy in blocked_cells]
        doc = base_doc(xmax=3.0, ymax=3.0, obstacles=obs)
        doc["model"]["backend"] = backend
        doc["pairs"] = [{"start": [0.5, 0.5], "target": [1.5, 2.5]}]
        ref = Ref(doc)
        js = cli_json(
            "evaluate", write(tmp_path, doc, f"k{len(blocked_cells)}{backend}.toml"), "--json"
        )
        want = ref.J_of_v(np.zeros((3, 3), bool))[1][0]
        assert js["pairs"][0]["value"] == pytest.approx(want, rel=1e-12)
        return js["pairs"][0]["value"]

    assert value([]) == pytest.approx(math.sqrt(5.0), rel=1e-12)
    # (1, 0) and (0, 2) are not guards of the (1, 2) move: still one knight move
    assert value([(1, 0)]) == pytest.approx(math.sqrt(5.0), rel=1e-12)
    assert value([(0, 2)]) == pytest.approx(math.sqrt(5.0), rel=1e-12)
    # (0, 1) or (1, 1) blocked: the move is forbidden, the path is longer
    assert value([(0, 1)]) > math.sqrt(5.0) + 1e-9
    assert value([(1, 1)]) > math.sqrt(5.0) + 1e-9
    assert value([(1, 1)]) == pytest.approx(3.0, rel=1e-12)  # up, up, right


def test_edge_cost_averages_endpoint_visibility(tmp_path):
    # 1 x 3 corridor, eta 2, a camera seeing only cell 2 (range 0.5 from its own centre,
    # looking east: its own cell). Cost = h(1 + 0) + h(1 + 2 (0 + 1)/2) = 1 + 2 = 3.
    doc = base_doc(xmax=3.0, ymax=1.0)
    doc["model"]["backend"] = "dijkstra4"
    doc["model"]["eta"] = 2.0
    doc["pairs"] = [{"start": [0.5, 0.5], "target": [2.5, 0.5]}]
    doc["cameras"] = [{"x": 2.9, "y": 0.5, "heading": 0.0, "aperture": 10.0, "range": 0.5}]
    js = cli_json("evaluate", write(tmp_path, doc), "--json")
    assert js["pairs"][0]["value"] == pytest.approx(3.0, abs=1e-12)
    assert js["objective"] == pytest.approx(1.5, abs=1e-12)


# =================================================================== docs/model.md §6: J0, J1, gain


def _gain_case(tmp_path, with_fixed=True):
    # 8 x 5 plan with a wall; one fixed camera; one explicit candidate
    doc = base_doc(xmax=8.0, ymax=5.0, obstacles=[{"polygon": rect(3, 1, 4, 5)}])
    doc["model"]["eta"] = 3.0
    doc["model"]["backend"] = "dijkstra8"
    doc["pairs"] = [
        {"start": [0.5, 4.5], "target": [7.5, 4.5]},
        {"start": [0.2, 2.7], "target": [7.5, 0.5]},
    ]
    doc["camera_defaults"] = {"aperture": 90.0, "range": 6.0}
    if with_fixed:
        doc["cameras"] = [{"x": 1.0, "y": 0.0, "heading": 45.0}]
    doc["placement"] = {
        "count": 1,
        "candidates": [{"x": 4.0, "y": 0.0, "heading": 90.0, "aperture": 180.0}],
    }
    return doc


@pytest.mark.parametrize("with_fixed", [True, False])
def test_optimise_gain_uses_J0_with_fixed_and_J1_all_seen(tmp_path, with_fixed):
    doc = _gain_case(tmp_path, with_fixed)
    ref = Ref(doc)
    cand = ref.cam(doc["placement"]["candidates"][0])
    J = ref.J([cand])
    j0, j1 = ref.J0(), ref.J1()
    # J1 = J with every free cell seen: every edge costs (1 + eta) length, so J1 is (1 + eta)
    # times the camera-free geodesic value -- whatever the fixed cameras see; it equals
    # (1 + eta) * J0 only when the fixed cameras do not change any best path.
    geo = ref.J_of_v(np.zeros_like(ref.blocked))[0]
    assert j1 == pytest.approx((1 + ref.eta) * geo, rel=1e-12)
    if with_fixed:
        assert j0 > geo + 1e-9  # the fixed camera matters in this case
    js = cli_json("optimise", write(tmp_path, doc), "--solver", "milp", "--json")
    placed = [c for c in js["cameras"] if not c.get("fixed")]
    assert len(placed) == 1
    assert (placed[0]["x"], placed[0]["y"], placed[0]["heading"]) == (4.0, 0.0, 90.0)
    assert js["objective"] == pytest.approx(J, rel=1e-12)
    assert js["gain"] == pytest.approx((J - j0) / (j1 - j0), rel=1e-9)
    assert 0.0 <= js["gain"] <= 1.0


def test_optimise_zero_cameras_scores_J0_with_fixed(tmp_path):
    doc = _gain_case(tmp_path, True)
    ref = Ref(doc)
    js = cli_json(
        "optimise",
        write(tmp_path, doc),
        "--solver",
        "random",
        "--cameras",
        "0",
        "--budget",
        "5",
        "--json",
    )
    assert js["objective"] == pytest.approx(ref.J0(), rel=1e-12)
    assert js["gain"] == pytest.approx(0.0, abs=1e-12)
    assert [c.get("fixed") for c in js["cameras"]] == [True]


def test_evaluate_scores_the_installed_cameras(tmp_path):
    # evaluate: J with the installed cameras. They are the scenario's fixed cameras, and J0
    # keeps fixed cameras (docs/model.md §6), so under the literal reading the gain reported by
    # evaluate is 0 (see the audit report: ambiguity).
    doc = _gain_case(tmp_path, True)
    ref = Ref(doc)
    js = cli_json("evaluate", write(tmp_path, doc), "--json")
    assert js["objective"] == pytest.approx(ref.J(), rel=1e-12)
    assert js["gain"] == pytest.approx(0.0, abs=1e-12)


# =========================================================================== docs/cli.md: JSON keys


def test_evaluate_json_keys(tmp_path):
    doc = _plan_with_cameras()
    js = cli_json("evaluate", write(tmp_path, doc), "--json")
    assert {"objective", "gain", "backend", "pairs", "cameras"} <= set(js)
    for row in js["pairs"]:
        assert {"start", "target", "value", "normalised"} <= set(row)
    assert len(js["cameras"]) == 2
    for c in js["cameras"]:
        assert {"x", "y", "heading", "aperture", "range", "type"} <= set(c)
    assert js["cameras"][0]["x"] == 3.0 and js["cameras"][0]["range"] == 4.0
    assert js["objective"] == pytest.approx(np.mean([r["normalised"] for r in js["pairs"]]))


def _optimise_doc():
    doc = base_doc(xmax=6.0, ymax=4.0, obstacles=[{"polygon": rect(2, 1, 4, 3)}])
    doc["pairs"] = [{"start": [0.5, 0.5], "target": [5.5, 3.5]}]
    doc["camera_defaults"] = {"aperture": 90.0, "range": 4.0}
    doc["cameras"] = [{"x": 0.0, "y": 4.0, "heading": 315.0}]
    doc["placement"] = {"count": 1, "stride": 2, "headings": 4, "mount": "walls"}
    return doc


@pytest.mark.parametrize("solver", ["milp", "pathbb", "sa", "random", "greedy", "hillclimb"])
def test_optimise_json_keys_and_fixed_cameras(tmp_path, solver):
    doc = _optimise_doc()
    js = cli_json(
        "optimise",
        write(tmp_path, doc),
        "--solver",
        solver,
        "--budget",
        "30",
        "--seed",
        "1",
        "--json",
    )
    assert {"solver", "objective", "gain", "cameras", "evaluations", "wall_s"} <= set(js)
    assert js["solver"] == solver
    if solver in ("milp", "pathbb"):
        assert {"status", "bound"} <= set(js)
    for c in js["cameras"]:
        assert {"x", "y", "heading", "aperture", "range", "type"} <= set(c)
    fixed = [c for c in js["cameras"] if c.get("fixed") is True]
    assert len(fixed) == 1 and (fixed[0]["x"], fixed[0]["y"], fixed[0]["heading"]) == (
        0.0,
        4.0,
        315.0,
    )
    assert len(js["cameras"]) == 2
    # the reported objective is the docs/model.md §6 J of the reported layout (fixed + placed)
    ref = Ref(doc)
    placed = [ref.cam(c) for c in js["cameras"] if not c.get("fixed")]
    assert js["objective"] == pytest.approx(ref.J(placed), rel=1e-9)
    assert js["gain"] == pytest.approx(ref.gain(js["objective"]), rel=1e-9, abs=1e-12)


def _strict_json(text):
    def reject(c):
        raise ValueError(f"non-standard JSON constant {c}")

    return json.loads(text, parse_constant=reject)


@pytest.mark.parametrize("solver", ["sa", "random", "hillclimb", "greedy", "tdsa", "milp"])
def test_optimise_output_is_standard_json_and_budget_respected(tmp_path, solver):
    p = write(tmp_path, _optimise_doc())
    rc, out, err = cli("optimise", p, "--solver", solver, "--budget", "25", "--json")
    assert rc == 0, err
    js = _strict_json(out)
    assert isinstance(js["evaluations"], int) and 0 < js["evaluations"] <= 25
    assert isinstance(js["wall_s"], float | int) and js["wall_s"] >= 0


def test_evaluate_output_is_standard_json(tmp_path):
    doc = _plan_with_cameras()  # has an infinite range
    rc, out, err = cli("evaluate", write(tmp_path, doc), "--json")
    assert rc == 0, err
    _strict_json(out)


@pytest.mark.parametrize(
    "solver,n", [("sa", 2), ("random", 3), ("greedy", 2), ("milp", 2), ("hillclimb", 0), ("sa", 0)]
)
def test_optimise_cameras_option_is_respected(tmp_path, solver, n):
    doc = _optimise_doc()
    js = cli_json(
        "optimise",
        write(tmp_path, doc),
        "--solver",
        solver,
        "--cameras",
        n,
        "--budget",
        "20",
        "--json",
    )
    placed = [c for c in js["cameras"] if not c.get("fixed")]
    assert len(placed) == n


@pytest.mark.parametrize("solver", ["sa", "random", "hillclimb"])
def test_optimise_same_seed_same_result(tmp_path, solver):
    p = write(tmp_path, _optimise_doc())
    args = ("optimise", p, "--solver", solver, "--budget", "40", "--seed", "7", "--json")
    a, b = cli_json(*args), cli_json(*args)
    assert a["cameras"] == b["cameras"]
    assert a["objective"] == b["objective"]
    assert a["evaluations"] == b["evaluations"]


def test_optimise_same_seed_same_result_across_processes(tmp_path):
    p = write(tmp_path, _optimise_doc())
    args = ("optimise", p, "--solver", "sa", "--budget", "30", "--seed", "3", "--json")
    r1, r2 = cli_subprocess(*args), cli_subprocess(*args)
    assert r1[0] == 0 and r2[0] == 0, r1[2] + r2[2]
    a, b = json.loads(r1[1]), json.loads(r2[1])
    assert a["cameras"] == b["cameras"] and a["objective"] == b["objective"]


# ===================================================================== docs/model.md §7: candidates


def ref_candidate_cells(blocked, stride, mount):
    ny, nx = blocked.shape
    cells = []
    for iy in range(ny):
        for ix in range(nx):
            if blocked[iy, ix] or ix % stride or iy % stride:
                continue
            if mount == "walls":
                near = False
                for dy, dx in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                    jy, jx = iy + dy, ix + dx
                    if not (0 <= jy < ny and 0 <= jx < nx) or blocked[jy, jx]:
                        near = True
                if not near:
                    continue
            cells.append((iy, ix))
    return cells


def _candidate_doc(mount, stride=2, headings=3):
    # 7 x 7, one blocked cell (iy, ix) = (3, 4). stride 2 -> iy, ix in {0, 2, 4, 6}: 16 cells,
    # none blocked. walls: the 12 on the lattice's outer ring touch the region edge; of the
    # inner four (2,2), (2,4), (4,2), (4,4) only (2,4) and (4,4) touch the blocked cell -> 14.
    doc = base_doc(xmax=7.0, ymax=7.0, obstacles=[{"polygon": rect(4, 3, 5, 4)}])
    doc["camera_defaults"] = {"aperture": 75.0, "range": 3.5}
    doc["camera_types"] = [{"name": "dome", "aperture": 360.0, "range": 2.0}]
    doc["placement"] = {"count": 1, "stride": stride, "headings": headings, "mount": mount}
    return doc


@pytest.mark.parametrize("glass", [False, True])
@pytest.mark.parametrize("mount,ncells", [("walls", 14), ("free", 16)])
def test_generated_candidates_by_hand(tmp_path, mount, ncells, glass):
    from placement.scenario_io import load_scenario
    from placement.solvers.space import generate_candidates

    doc = _candidate_doc(mount)
    if glass:  # a glass cell is blocked too: walls-mount adjacency is the same
        doc["obstacles"][0]["see_through"] = True
    ref = Ref(doc)
    cells = ref_candidate_cells(ref.blocked, 2, mount)
    assert len(cells) == ncells  # the hand count in _candidate_doc's comment
    want = sorted(
        (ref.g.centre(iy, ix)[0], ref.g.centre(iy, ix)[1], k * 360.0 / 3, 75.0, 3.5)
        for iy, ix in cells
        for k in range(3)
    )
    got = sorted(
        (c.x, c.y, c.heading, c.aperture, c.range)
        for c in generate_candidates(load_scenario(write(tmp_path, doc)))
    )
    assert got == want
    assert len(got) == 3 * ncells


@pytest.mark.parametrize("stride,headings", [(1, 1), (1, 8), (3, 5)])
def test_generated_candidates_other_strides(tmp_path, stride, headings):
    from placement.scenario_io import load_scenario
    from placement.solvers.space import generate_candidates

    for mount in ("walls", "free"):
        doc = _candidate_doc(mount, stride, headings)
        ref = Ref(doc)
        want = sorted(
            (*ref.g.centre(iy, ix), k * 360.0 / headings)
            for iy, ix in ref_candidate_cells(ref.blocked, stride, mount)
            for k in range(headings)
        )
        got = sorted(
            (c.x, c.y, c.heading)
            for c in generate_candidates(load_scenario(write(tmp_path, doc, f"{mount}.toml")))
        )
        assert got == want


def test_explicit_candidates_take_defaults_unless_given(tmp_path):
    from placement.scenario_io import load_scenario
    from placement.solvers.space import generate_candidates

    doc = _candidate_doc("free")
    doc["placement"]["candidates"] = [
        {"x": 0.0, "y": 0.0, "heading": 45.0},
        {"x": 3.0, "y": 3.0, "heading": 10.0, "aperture": 20.0},
        {"x": 7.0, "y": 7.0, "heading": 225.0, "range": 1.0},
    ]
    got = [
        (c.x, c.y, c.heading, c.aperture, c.range)
        for c in generate_candidates(load_scenario(write(tmp_path, doc)))
    ]
    assert got == [
        (0.0, 0.0, 45.0, 75.0, 3.5),
        (3.0, 3.0, 10.0, 20.0, 3.5),
        (7.0, 7.0, 225.0, 75.0, 1.0),
    ]


def test_milp_is_optimal_over_the_spec_candidate_set(tmp_path):
    # Brute force over every 2-subset of the hand-derived docs/model.md §7 candidate set with the
    # reference evaluator; the exact solver must reach that optimum and only use candidates.
    doc = base_doc(xmax=5.0, ymax=4.0, obstacles=[{"polygon": rect(2, 1, 3, 3)}])
    doc["model"]["eta"] = 2.0
    doc["pairs"] = [
        {"start": [0.5, 0.5], "target": [4.5, 3.5]},
        {"start": [0.5, 3.5], "target": [4.5, 1.5]},
    ]
    doc["camera_defaults"] = {"aperture": 90.0, "range": 3.0}
    doc["placement"] = {"count": 2, "stride": 2, "headings": 4, "mount": "walls"}
    ref = Ref(doc)
    cells = ref_candidate_cells(ref.blocked, 2, "walls")
    cands = [(*ref.g.centre(iy, ix), k * 90.0, 90.0, 3.0) for iy, ix in cells for k in range(4)]
    scopes = [ref_scope(ref.g, ref.blocked, ref.opaque, c) for c in cands]
    best = -math.inf
    for a, b in itertools.combinations(range(len(cands)), 2):
        best = max(best, ref.J_of_v(scopes[a] | scopes[b])[0])
    js = cli_json("optimise", write(tmp_path, doc), "--solver", "milp", "--json")
    assert js["status"] == "optimal"
    assert js["objective"] == pytest.approx(best, rel=1e-9)
    chosen = [(c["x"], c["y"], c["heading"] % 360.0) for c in js["cameras"]]
    assert len(chosen) == 2
    assert all(c in {(x, y, hd) for x, y, hd, _, _ in cands} for c in chosen)
    assert js["bound"] >= js["objective"] - 1e-9


# =============================================================== docs/scenario-format.md: bad input


def _bad(tmp_path, doc_or_text, key, name="bad.toml", subprocess_=False):
    p = tmp_path / name
    p.write_text(doc_or_text if isinstance(doc_or_text, str) else toml_text(doc_or_text))
    rc, out, err = (cli_subprocess if subprocess_ else cli)("evaluate", p, "--json")
    assert rc == 2, (rc, out, err)
    assert out == ""
    assert p.name in err, err
    assert key in err, err
    assert "Traceback" not in err


def _full_doc():
    doc = base_doc(obstacles=[{"polygon": rect(2, 1, 3, 2)}])
    doc["camera_defaults"] = {"aperture": 90.0, "range": 5.0}
    doc["camera_types"] = [{"name": "dome", "aperture": 360.0, "range": 3.0}]
    doc["cameras"] = [{"x": 1.0, "y": 1.0, "heading": 0.0}]
    doc["placement"] = {
        "count": 1,
        "stride": 1,
        "headings": 4,
        "mount": "free",
        "candidates": [{"x": 0.5, "y": 0.5, "heading": 0.0}],
    }
    return doc


def test_full_doc_is_valid(tmp_path):
    rc, out, err = cli("evaluate", write(tmp_path, _full_doc()), "--json")
    assert rc == 0, err


@pytest.mark.parametrize(
    "where,key",
    [
        ((), "bogus"),
        (("region",), "region.bogus"),
        (("model",), "model.bogus"),
        (("camera_defaults",), "camera_defaults.bogus"),
        (("placement",), "placement.bogus"),
        (("obstacles", 0), "obstacles[0].bogus"),
        (("pairs", 0), "pairs[0].bogus"),
        (("cameras", 0), "cameras[0].bogus"),
        (("camera_types", 0), "camera_types[0].bogus"),
        (("placement", "candidates", 0), "placement.candidates[0].bogus"),
    ],
)
def test_unknown_keys_rejected_at_every_level(tmp_path, where, key):
    doc = _full_doc()
    t = doc
    for w in where:
        t = t[w]
    t["bogus"] = 1
    _bad(tmp_path, doc, key)


def test_unknown_key_in_floorplan_rejected(tmp_path):
    from PIL import Image

    Image.new("L", (6, 4), 255).save(tmp_path / "plan.png")
    doc = _full_doc()
    doc["floorplan"] = {"image": "plan.png", "threshold": 0.5}
    rc, out, err = cli("evaluate", write(tmp_path, doc, "ok.toml"), "--json")
    assert rc == 0, err
    doc["floorplan"]["bogus"] = True
    _bad(tmp_path, doc, "floorplan.bogus")


def test_unknown_key_with_subtable_rejected(tmp_path):
    # a stray sub-table is an unknown key too
    text = toml_text(_full_doc()) + "\n[model.extra]\nfoo = 1\n"
    _bad(tmp_path, text, "model.extra")


@pytest.mark.parametrize(
    "mutate,key",
    [
        (lambda d: d["region"].__setitem__("cell", "1"), "region.cell"),
        (lambda d: d["region"].__setitem__("xmax", math.inf), "region.xmax"),
        (lambda d: d["model"].__setitem__("eta", math.nan), "model.eta"),
        (lambda d: d["model"].__setitem__("eta", True), "model.eta"),
        (lambda d: d["model"].__setitem__("backend", "dijkstra32"), "model.backend"),
        (lambda d: d["placement"].__setitem__("count", 2.0), "placement.count"),
        (lambda d: d["placement"].__setitem__("mount", "ceiling"), "placement.mount"),
        (lambda d: d["cameras"][0].__setitem__("x", math.inf), "cameras[0].x"),
        (lambda d: d["cameras"][0].__setitem__("heading", math.nan), "cameras[0].heading"),
        (lambda d: d["cameras"][0].__setitem__("x", 6.5), "cameras[0]"),
        (lambda d: d["cameras"][0].__setitem__("type", "bullet"), "cameras[0].type"),
        (lambda d: d["cameras"][0].pop("heading"), "cameras[0].heading"),
        (lambda d: d["camera_defaults"].__setitem__("aperture", 0.0), "camera_defaults.aperture"),
        (lambda d: d["camera_defaults"].__setitem__("range", -1.0), "camera_defaults.range"),
        (
            lambda d: d["obstacles"][0].__setitem__("polygon", [[1, 1], [3, 3], [3, 1], [1, 3]]),
            "obstacles[0].polygon",
        ),
        (lambda d: d["obstacles"][0].__setitem__("see_through", "yes"), "obstacles[0].see_through"),
        (lambda d: d["pairs"][0].__setitem__("start", [0.5]), "pairs[0].start"),
        (lambda d: d["pairs"][0].__setitem__("target", [2.5, 1.5]), "pairs[0].target"),  # blocked
        (
            lambda d: d["placement"]["candidates"][0].__setitem__("x", -1.0),
            "placement.candidates[0]",
        ),
        (
            lambda d: (
                d["placement"]["candidates"][0].__setitem__("y", 1.5)
                or d["placement"]["candidates"][0].__setitem__("x", 2.5)
            ),
            "placement.candidates[0]",
        ),
    ],
)
def test_bad_values_rejected_naming_file_and_key(tmp_path, mutate, key):
    doc = _full_doc()
    mutate(doc)
    _bad(tmp_path, doc, key)


def test_bad_input_through_a_real_process(tmp_path):
    doc = _full_doc()
    doc["pairs"][0]["colour"] = "red"
    _bad(tmp_path, doc, "pairs[0].colour", subprocess_=True)
    _bad(tmp_path, "[region\nxmin = 0\n", "", name="broken.toml", subprocess_=True)
    rc, out, err = cli_subprocess("optimise", tmp_path / "missing.toml", "--solver", "sa", "--json")
    assert rc == 2 and out == "" and "missing.toml" in err and "Traceback" not in err


def test_optimise_bad_requests_exit_2(tmp_path):
    p = write(tmp_path, _optimise_doc())
    for args in (
        ("--solver", "no-such-solver"),
        ("--solver", "sa", "--cameras", "-1"),
        ("--solver", "sa", "--budget", "-5"),
    ):
        rc, out, err = cli("optimise", p, *args, "--json")
        assert rc == 2 and out == "" and "Traceback" not in err, (args, rc, err)


def test_scenarios_command_lists_builtins():
    rc, out, err = cli("scenarios")
    assert rc == 0
    for name in ("paper-20", "paper-one-camera", "office"):
        assert name in out


# ========================================================================== randomised differential


def _random_plan(rng, nx, ny, h, x0, y0, p_opaque=0.22, p_glass=0.06):
    obstacles = []
    for iy in range(ny):
        for ix in range(nx):
            u = rng.random()
            if u < p_opaque + p_glass:
                poly = [[x0 + h * a, y0 + h * b] for a, b in rect(ix, iy, ix + 1, iy + 1)]
                ob = {"polygon": poly}
                if u >= p_opaque:
                    ob["see_through"] = True
                obstacles.append(ob)
    return obstacles


def _random_cameras(rng, nx, ny, h, x0, y0, blocked, k):
    cams = []
    while len(cams) < k:
        if rng.random() < 0.6:  # a lattice point: corner, edge midpoint or centre
            a, b = rng.integers(0, 2 * nx + 1), rng.integers(0, 2 * ny + 1)
            ux, uy = a / 2.0, b / 2.0
        else:
            ux, uy = rng.random() * nx, rng.random() * ny
        # docs/model.md §3: the point must lie in the closure of a free cell (grid units are
        # exact here); a point strictly inside a blocked cell touches that cell only
        xs = {min(max(math.floor(ux + d), 0), nx - 1) for d in (-1e-9, 1e-9)}
        ys = {min(max(math.floor(uy + d), 0), ny - 1) for d in (-1e-9, 1e-9)}
        if all(blocked[jy, jx] for jy in ys for jx in xs):
            continue
        aperture = float(rng.choice([30.0, 90.0, 135.0, 200.0, 360.0]))
        heading = float(rng.choice([0.0, 45.0, 90.0, 180.0, 315.0, 350.0])) + (
            0.0 if rng.random() < 0.5 else float(rng.uniform(-180, 540))
        )
        rng_m = float(rng.choice([1.5, 2.0, 3.0, 5.0, math.inf])) * h
        cams.append(
            {
                "x": x0 + ux * h,
                "y": y0 + uy * h,
                "heading": heading,
                "aperture": aperture,
                "range": rng_m,
            }
        )
    return cams


def _free_pair(rng, blocked, h, x0, y0):
    ny, nx = blocked.shape
    from scipy import ndimage

    lab, _ = ndimage.label(~blocked)
    for _ in range(1000):
        a = (int(rng.integers(ny)), int(rng.integers(nx)))
        b = (int(rng.integers(ny)), int(rng.integers(nx)))
        if a != b and lab[a] and lab[a] == lab[b]:
            return {
                "start": [x0 + (a[1] + 0.5) * h, y0 + (a[0] + 0.5) * h],
                "target": [x0 + (b[1] + 0.5) * h, y0 + (b[0] + 0.5) * h],
            }
    return None


@pytest.mark.parametrize("seed", range(12))
@pytest.mark.parametrize("h,x0,y0", [(1.0, 0.0, 0.0), (0.1, 0.3, -0.7), (0.25, -2.0, 1.0)])
def test_random_scopes_match_reference(tmp_path, seed, h, x0, y0):
    rng = np.random.default_rng(1000 + seed)
    nx, ny = 8, 6
    obstacles = _random_plan(rng, nx, ny, h, x0, y0)
    doc = base_doc(
        xmin=x0, xmax=x0 + nx * h, ymin=y0, ymax=y0 + ny * h, cell=h, obstacles=obstacles
    )
    ref0 = Ref(doc)
    pair = _free_pair(rng, ref0.blocked, h, x0, y0)
    if pair is None:
        pytest.skip("no connected pair in this random plan")
    doc["pairs"] = [pair]
    cams = _random_cameras(rng, nx, ny, h, x0, y0, ref0.blocked, 4)
    for k, cam in enumerate(cams):
        d = dict(doc, cameras=[cam])
        p = write(tmp_path, d, f"c{k}.toml")
        ref = Ref(d)
        got = coverage_of_code(p)
        want = ref.coverage(ref.fixed)
        assert np.array_equal(got, want), (cam, sorted(zip(*np.nonzero(got != want), strict=True)))


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("backend", ["dijkstra4", "dijkstra8", "dijkstra16"])
def test_random_values_match_reference(tmp_path, seed, backend):
    rng = np.random.default_rng(2000 + seed)
    nx, ny, h = 9, 7, 0.5
    obstacles = _random_plan(rng, nx, ny, h, 0.0, 0.0, p_opaque=0.2, p_glass=0.05)
    doc = base_doc(xmax=nx * h, ymax=ny * h, cell=h, obstacles=obstacles)
    doc["model"] = {
        "kind": "exposure",
        "eta": float(rng.choice([0.5, 2.0, 7.0])),
        "backend": backend,
    }
    ref0 = Ref(doc)
    pairs = [pp for pp in (_free_pair(rng, ref0.blocked, h, 0.0, 0.0) for _ in range(3)) if pp]
    if not pairs:
        pytest.skip("no connected pair")
    # more pairs sharing the first pair's target (one solve per target, early stop at starts)
    from scipy import ndimage

    lab, _ = ndimage.label(~ref0.blocked)
    tc = ref0.g.cell_of(*pairs[0]["target"])
    for _ in range(3):
        extra = _free_pair(rng, ref0.blocked, h, 0.0, 0.0)
        if (
            extra
            and ref0.g.cell_of(*extra["start"]) != tc
            and lab[ref0.g.cell_of(*extra["start"])] == lab[tc]
        ):
            pairs.append({"start": extra["start"], "target": pairs[0]["target"]})
    doc["pairs"] = pairs
    doc["cameras"] = _random_cameras(rng, nx, ny, h, 0.0, 0.0, ref0.blocked, 3)
    ref = Ref(doc)
    js = cli_json("evaluate", write(tmp_path, doc), "--json")
    J, vals, normalised = ref.J_of_v(ref.coverage(ref.fixed))
    assert [r["value"] for r in js["pairs"]] == pytest.approx(list(vals), rel=1e-12)
    assert js["objective"] == pytest.approx(J, rel=1e-12)


# ============================================================================ misc contract


def test_shared_target_pairs_each_get_their_own_value(tmp_path):
    doc = _plan_with_cameras()
    t = [9.5, 5.5]
    doc["pairs"] = [
        {"start": [0.5, 0.5], "target": t},
        {"start": [8.5, 5.5], "target": t},
        {"start": [4.5, 0.5], "target": t},
        {"start": [9.9, 4.1], "target": t},
    ]
    ref = Ref(doc)
    js = cli_json("evaluate", write(tmp_path, doc), "--json")
    J, vals, _ = ref.J_of_v(ref.coverage(ref.fixed))
    assert [r["value"] for r in js["pairs"]] == pytest.approx(list(vals), rel=1e-12)


def test_floorplan_image_orientation_and_relative_path(tmp_path):
    # A 6 x 4 image over a 6 x 4 grid, one pixel per cell. Image row 0 is the top (y = ymax).
    # Dark pixel at image (row 0, col 0) -> cell (iy, ix) = (3, 0); dark pixel at (row 3,
    # col 5) -> cell (0, 5). Raster cells are blocked and opaque.
    from PIL import Image

    img = Image.new("L", (6, 4), 255)
    img.putpixel((0, 0), 0)
    img.putpixel((5, 3), 0)
    sub = tmp_path / "sub"
    sub.mkdir()
    img.save(sub / "plan.png")
    doc = base_doc(floorplan={"image": "plan.png"})
    doc["pairs"] = [{"start": [0.5, 0.5], "target": [5.5, 3.5]}]
    doc["cameras"] = [{"x": 0.5, "y": 2.5, "heading": 90.0, "aperture": 10.0, "range": 10.0}]
    p = write(sub, doc)
    from placement.scenario_io import load_scenario

    scn = load_scenario(p)
    want = np.zeros((4, 6), bool)
    want[3, 0] = want[0, 5] = True
    assert np.array_equal(np.asarray(scn.blocked), want)
    assert np.array_equal(np.asarray(scn.opaque), want)
    # the camera below the dark cell (3, 0) sees only its own cell upwards
    got = coverage_of_code(p)
    assert got[2, 0] and not got[3, 0]
    # and a start in a raster-blocked cell is rejected
    doc["pairs"] = [{"start": [5.5, 0.5], "target": [0.5, 0.5]}]
    _bad(sub, toml_text(doc), "pairs[0].start", name="b.toml")


def test_console_script_entry_point(tmp_path):
    import shutil

    # the script installed beside this interpreter first: with an unactivated venv, PATH may
    # name another environment's `placement` (or a version manager's shim)
    beside = Path(sys.executable).with_name("placement")
    exe = str(beside) if beside.is_file() else shutil.which("placement")
    if exe is None:
        pytest.skip("console script not installed")
    r = subprocess.run([exe, "scenarios"], capture_output=True, text=True)
    assert r.returncode == 0 and "office" in r.stdout
    doc = base_doc()
    doc["bogus"] = 1
    p = write(tmp_path, doc)
    r = subprocess.run([exe, "evaluate", str(p), "--json"], capture_output=True, text=True)
    assert r.returncode == 2 and r.stdout == "" and "audit.toml" in r.stderr


def test_rasterisation_centre_in_polygon_union(tmp_path):
    # concave (L, clockwise), triangle, and two overlapping rectangles (the overlap is still
    # blocked: a cell is blocked when its centre is inside *an* obstacle polygon). No centre
    # lies on an edge. Glass only where every covering obstacle is glass.
    from placement.scenario_io import load_scenario

    obstacles = [
        {"polygon": [[1.2, 1.2], [1.2, 6.8], [2.8, 6.8], [2.8, 2.8], [6.8, 2.8], [6.8, 1.2]]},
        {"polygon": [[7.1, 4.1], [11.9, 4.1], [9.3, 7.9]]},
        {"polygon": rect(3.2, 4.2, 5.8, 6.8), "see_through": True},
        {"polygon": rect(4.2, 5.2, 6.8, 7.8)},
        {"polygon": rect(9.1, 0.1, 11.9, 2.9), "see_through": True},
    ]
    doc = base_doc(xmax=12.0, ymax=8.0, obstacles=obstacles)
    doc["pairs"] = [{"start": [0.5, 0.5], "target": [0.5, 7.5]}]
    scn = load_scenario(write(tmp_path, doc))
    ref = Ref(doc)
    assert np.array_equal(np.asarray(scn.blocked), ref.blocked)
    assert np.array_equal(np.asarray(scn.opaque), ref.opaque)
    assert ref.blocked[5, 4] and ref.opaque[5, 4]  # glass/opaque overlap: opaque
    assert ref.blocked[4, 3] and not ref.opaque[4, 3]  # glass only
