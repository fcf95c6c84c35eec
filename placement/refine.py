"""Continuous-time cross-checks and path refinement with CasADi/IPOPT, measured exactly on the raster."""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field

import numpy as np

from .grid import Grid

__all__ = [
    "RefinedPath",
    "path_admissible",
    "polyline_exposure_cost",
    "polyline_raster_time",
    "refine_evaluation",
    "refine_exposure_path",
    "segment_admissible",
    "shortcut_path",
    "zermelo_constant_time",
    "zermelo_min_time",
]

# grid coordinate within this many cells of a grid line lies *on* it (as placement.paths)
_ON_LINE = 1e-9
# relative slack when comparing exact costs: a shortcut that is equal to round-off is taken
_COST_SLACK = 1e-12
# the bspline fits of casadi are O(n log n) but slow in absolute terms (7 s at 400 x 400):
# interpolants are built on a box around the path, at most this many samples
_MAX_SAMPLES = 10_000


@dataclass(frozen=True, eq=False)
class RefinedPath:
    """A refined path and how it compares with the path it started from.

    Every field is always present; those that do not apply to a model are ``nan``.

    Attributes
    ----------
    points
        ``(k, 2)`` float64 world points, start first.
    cost
        The refined path's cost: exposure cost ``length + eta * exposed_length`` measured
        exactly on the raster, or the arrival time (headwind).
    initial_cost
        The starting path measured the same way. ``cost <= initial_cost`` always.
    length
        Euclidean length of ``points``.
    exposed_length
        Exact length inside cells with ``v = 1`` (exposure; ``nan`` for headwind).
    time
        Arrival time under the continuous drift model (headwind; ``nan`` for exposure).
    status
        ``"refined"`` (cheaper than the initial path) or ``"initial"`` (the initial path is
        returned unchanged: the refinement failed or did not improve it; see ``message``).
    method
        Which candidate won: ``"initial"``, ``"shortcut"``, ``"ipopt"``, ``"ipopt+shortcut"``,
        ``"polish"`` (exposure) or ``"ipopt"`` (headwind).
    solver_status
        IPOPT's return status, or ``"skipped"`` / ``"error: ..."``.
    message
        A human-readable account of the decision.
    info
        Further measurements (wall times, IPOPT iterations, raster time, ...).
    """

    points: np.ndarray
    cost: float
    initial_cost: float
    length: float
    exposed_length: float
    time: float
    status: str
    method: str
    solver_status: str
    message: str
    info: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """JSON-ready summary (``points`` as a list of ``[x, y]``)."""
        return {
            "cost": float(self.cost),
            "initial_cost": float(self.initial_cost),
            "length": float(self.length),
            "exposed_length": float(self.exposed_length),
            "time": float(self.time),
            "status": self.status,
            "method": self.method,
            "solver_status": self.solver_status,
            "message": self.message,
            "points": [[float(x), float(y)] for x, y in self.points],
        }


# =========================================================================== exact geometry
class _Raster:
    """Exact segment tests and costs on one grid (masks prepared once per refinement)."""

    def __init__(self, grid: Grid, free, v=None):
        self.grid = grid
        self.free = np.ascontiguousarray(np.asarray(free, dtype=bool))
        if self.free.shape != grid.shape:
            raise ValueError(f"free has shape {self.free.shape}, the grid is {grid.shape}")
        self.blocked = ~self.free
        self._memo: dict = {}
        self.lo = np.array([grid.xmin, grid.ymin])
        self.hi = np.array([grid.xmax, grid.ymax])
        # pinch[j, i]: grid vertex (i, j) where two diagonally opposite cells are blocked (the
        # outside counts as blocked). A straight segment through such a vertex squeezes through
        # a wall of zero width: the graph backends forbid it (no corner cutting), so do we.
        b = np.ones((grid.ny + 2, grid.nx + 2), dtype=bool)
        b[1:-1, 1:-1] = self.blocked
        ll, lr, ul, ur = b[:-1, :-1], b[:-1, 1:], b[1:, :-1], b[1:, 1:]
        self.pinch = (ll & ur) | (lr & ul)
        if v is not None:
            v = np.asarray(v, dtype=np.float64)
            if v.shape != grid.shape:
                raise ValueError(f"v has shape {v.shape}, the grid is {grid.shape}")
            # a piece along an edge takes the smaller v of its two sides (placement.paths), but
            # only a free side can be walked on: a blocked neighbour must not hide a wall-hugger
            self.v_eff = np.where(self.free, v, 1.0)
        else:
            self.v_eff = None

    def pieces(self, p, q):
        """Cells and lengths of the pieces of segment ``[p, q]``, and the vertices it meets."""
        # the shortcut and polish loops ask about the same segment for its admissibility
        # and then for its cost: remember recent answers
        key = (float(p[0]), float(p[1]), float(q[0]), float(q[1]))
        hit = self._memo.get(key)
        if hit is None:
            if len(self._memo) > 20_000:
                self._memo.clear()
            hit = self._memo[key] = self._pieces(p, q)
        return hit

    def _pieces(self, p, q):
        h = self.grid.h
        a = (np.asarray(p, float) - self.lo) / h
        b = (np.asarray(q, float) - self.lo) / h
        d = b - a
        seg = h * math.hypot(d[0], d[1])
        ts = [np.array([0.0, 1.0])]
        for ax in (0, 1):
            if d[ax] != 0.0:
                lo_i, hi_i = sorted((a[ax], b[ax]))
                lines = np.arange(math.ceil(lo_i), math.floor(hi_i) + 1, dtype=float)
                if lines.size:
                    t = (lines - a[ax]) / d[ax]
                    ts.append(t[(t > 0.0) & (t < 1.0)])
        t = np.unique(np.concatenate(ts))
        # vertices touched: crossing parameters where both coordinates are on grid lines
        xs = a[0] + t * d[0]
        ys = a[1] + t * d[1]
        rx, ry = np.round(xs), np.round(ys)
        at_v = (np.abs(xs - rx) <= _ON_LINE) & (np.abs(ys - ry) <= _ON_LINE)
        verts = np.column_stack([ry[at_v], rx[at_v]]).astype(np.int64)
        tm = 0.5 * (t[:-1] + t[1:])
        ln = np.diff(t) * seg
        keep = ln > 0.0
        tm, ln = tm[keep], ln[keep]
        nx, ny = self.grid.nx, self.grid.ny
        out = []
        for c0, dc, n in ((a[0], d[0], nx), (a[1], d[1], ny)):
            m = c0 + tm * dc
            r = np.round(m)
            on = np.abs(m - r) <= _ON_LINE
            fl = np.floor(m)
            ia = np.clip(np.where(on, r - 1, fl), 0, n - 1).astype(np.int64)
            ib = np.clip(np.where(on, r, fl), 0, n - 1).astype(np.int64)
            out.append((ia, ib))
        (ixa, ixb), (iya, iyb) = out
        return iya, ixa, iyb, ixb, ln, verts

    def segment_ok(self, p, q) -> bool:
        """Exact: the closed segment stays in the region and in the closure of free cells."""
        from .visibility import line_of_sight

        tol = 1e-9 * self.grid.h
        for pt in (p, q):
            if np.any(np.asarray(pt) < self.lo - tol) or np.any(np.asarray(pt) > self.hi + tol):
                return False
        # no positive-length piece inside a blocked cell's interior
        if not line_of_sight(p, q, self.grid, self.blocked):
            return False
        iya, ixa, iyb, ixb, _, verts = self.pieces(p, q)
        # pieces along an edge need one free side (not the crack between two blocked cells)
        if not np.all(self.free[iya, ixa] | self.free[iyb, ixb]):
            return False
        if verts.size:
            vy = np.clip(verts[:, 0], 0, self.grid.ny)
            vx = np.clip(verts[:, 1], 0, self.grid.nx)
            if np.any(self.pinch[vy, vx]):
                return False
        return True

    def segment_cost(self, p, q, eta) -> tuple[float, float]:
        """``(length, exposed length)`` of one segment, exactly."""
        iya, ixa, iyb, ixb, ln, _ = self.pieces(p, q)
        w = np.minimum(self.v_eff[iya, ixa], self.v_eff[iyb, ixb])
        return float(np.sum(ln)), float(np.sum(ln * w))


def segment_admissible(p, q, grid: Grid, free) -> bool:
    """Whether the straight segment ``[p, q]`` may be walked (exact, no sampling).

    The segment must stay inside the region, enter the interior of no blocked cell (the
    segment-vs-cell-interior test of :func:`placement.visibility.line_of_sight`, with the
    blocked mask as the opaque one), not run along the crack between two blocked cells, and
    not pass through a grid vertex where two diagonally opposite cells are blocked (the
    zero-width gap the graph backends forbid as corner cutting).

    Parameters
    ----------
    p, q
        ``(x, y)`` end points in metres.
    grid
        The grid.
    free
        ``(ny, nx)`` bool mask of walkable cells.

    Returns
    -------
    bool
    """
    return _Raster(grid, free).segment_ok(p, q)


def path_admissible(points, grid: Grid, free) -> bool:
    """Whether every segment of a polyline is admissible (see :func:`segment_admissible`)."""
    r = _Raster(grid, free)
    pts = np.asarray(points, dtype=float)
    return all(r.segment_ok(pts[k], pts[k + 1]) for k in range(len(pts) - 1))


def polyline_exposure_cost(points, grid: Grid, free, v, eta) -> tuple[float, float, float]:
    """Exact SPEC 4 cost of a polyline on the raster: ``(cost, length, exposed_length)``.

    Uses :func:`placement.paths.path_cost` with ``v`` read as 1 on blocked cells, so that a
    piece running along a wall takes the ``v`` of its free side (``paths`` takes the smaller
    ``v`` of the two sides of an edge, and a blocked side has ``v = 0``: read literally, a path
    hugging a wall would be unseen however well the room is watched).

    Parameters
    ----------
    points
        ``(k, 2)`` world points.
    grid
        The grid.
    free
        ``(ny, nx)`` walkable mask.
    v
        ``(ny, nx)`` visibility indicator.
    eta
        Exposure weight.

    Returns
    -------
    cost, length, exposed_length : float
    """
    from .paths import exposed_length, polyline_length

    pts = np.asarray(points, dtype=float)
    length = polyline_length(pts)
    exposed = exposed_length(pts, grid, v, free=free) if len(pts) > 1 else 0.0
    return length + float(eta) * exposed, length, exposed


def _seg_costs(r: _Raster, pts, eta) -> np.ndarray:
    out = np.empty(len(pts) - 1)
    for k in range(len(pts) - 1):
        ln, ex = r.segment_cost(pts[k], pts[k + 1], eta)
        out[k] = ln + eta * ex
    return out


def _shortcut(r: _Raster, pts, eta, max_passes=4) -> np.ndarray:
    """String pulling with exact costs: replace sub-paths by admissible, no-dearer chords."""
    pts = np.asarray(pts, dtype=float)
    for _ in range(max_passes):
        k = len(pts)
        if k <= 2:
            return pts
        cum = np.concatenate([[0.0], np.cumsum(_seg_costs(r, pts, eta))])
        scale = max(1.0, cum[-1])

        def ok(i, j, pts=pts, cum=cum, scale=scale):
            if not r.segment_ok(pts[i], pts[j]):
                return False
            ln, ex = r.segment_cost(pts[i], pts[j], eta)
            return ln + eta * ex <= cum[j] - cum[i] + _COST_SLACK * scale

        keep = [0]
        i = 0
        while i < k - 1:
            # exponential search for a far chord, then a linear scan back from the first
            # failure: O(log k + gap) tests instead of O(k) per vertex (a heuristic: success
            # is not monotone in j, so a farther chord may still be missed)
            best = i + 1
            step = 2
            fail = None
            while i + step <= k - 1:
                if ok(i, i + step):
                    best = i + step
                    step *= 2
                else:
                    fail = i + step
                    break
            if fail is None and best < k - 1:
                fail = k
            if fail is not None:
                for j in range(min(fail, k) - 1, best, -1):
                    if ok(i, j):
                        best = j
                        break
            keep.append(best)
            i = best
        new = pts[keep]
        if len(new) == len(pts):
            return new
        pts = new
    return pts


def shortcut_path(points, grid: Grid, free, v, eta) -> np.ndarray:
    """String-pull a polyline with exact costs (never dearer, never through a blocked cell).

    Parameters
    ----------
    points
        ``(k, 2)`` world points (an admissible path).
    grid, free, v, eta
        As for :func:`refine_exposure_path`.

    Returns
    -------
    ndarray (m, 2)
        A sub-sequence of ``points`` with the same end points.
    """
    return _shortcut(_Raster(grid, free, v), points, float(eta))


def _boundary_vertices(r: _Raster, pts, eta):
    """Insert a vertex wherever a segment crosses a grid line between cells of different ``v``.

    An optimal path in a cell-wise constant weight bends only on such lines (refraction) or at
    obstacle corners, so these are the vertices worth moving. Returns ``(points, lines)``:
    ``lines[m]`` is ``(axis, c)`` for a vertex on the grid line ``x = c`` (axis 0) or
    ``y = c`` (axis 1), in grid units, else ``None``.
    """
    h = r.grid.h
    out, lines = [pts[0]], [None]
    for k in range(len(pts) - 1):
        p, q = pts[k], pts[k + 1]
        iya, ixa, iyb, ixb, ln, _ = r.pieces(p, q)
        if ln.size > 1:
            w = np.minimum(r.v_eff[iya, ixa], r.v_eff[iyb, ixb])
            tb = np.cumsum(ln) / np.sum(ln)
            for i in np.nonzero(w[1:] != w[:-1])[0]:
                x = p + tb[i] * (q - p)
                gx, gy = (x - r.lo) / h
                on_x = abs(gx - round(gx)) <= 1e-7
                on_y = abs(gy - round(gy)) <= 1e-7
                if on_x and on_y:
                    x = r.lo + h * np.array([round(gx), round(gy)])
                    out.append(x)
                    lines.append(None)
                elif on_x or on_y:
                    axis = 0 if on_x else 1
                    c = round(gx) if on_x else round(gy)
                    x = x.copy()
                    x[axis] = r.lo[axis] + h * c
                    out.append(x)
                    lines.append((axis, c))
        out.append(q)
        lines.append(None)
    return np.array(out), lines


def _polish(r: _Raster, pts, eta, *, sweeps=2, max_vertices=120) -> np.ndarray:
    """Move vertices to minimise the exact cost of their two segments, one at a time.

    Vertices on a line where ``v`` changes slide along that line (bounded Brent: the exact
    refraction point); the others try the nearest grid vertex (where a path hugging an
    obstacle bends) and then a short Nelder-Mead. Inadmissible positions are dearer than any
    admissible one. Only moves that lower the exact cost are kept.
    """
    from scipy.optimize import minimize, minimize_scalar

    pts, lines = _boundary_vertices(r, np.asarray(pts, dtype=float), eta)
    if len(pts) < 3 or len(pts) > max_vertices:
        return pts
    h = r.grid.h

    def local(x, a, b):
        if not (r.segment_ok(a, x) and r.segment_ok(x, b)):
            return math.inf
        l1, e1 = r.segment_cost(a, x, eta)
        l2, e2 = r.segment_cost(x, b, eta)
        return l1 + l2 + eta * (e1 + e2)

    for _ in range(sweeps):
        gained = 0.0
        for m in range(1, len(pts) - 1):
            a, b = pts[m - 1], pts[m + 1]
            f0 = local(pts[m], a, b)
            if not math.isfinite(f0):
                continue
            big = 10.0 * (1.0 + abs(f0))
            if lines[m] is not None:
                axis, _c = lines[m]
                other = 1 - axis
                x = pts[m].copy()

                def along(s, x=x, a=a, b=b, other=other, big=big):
                    y = x.copy()
                    y[other] = s
                    f = local(y, a, b)
                    return f if math.isfinite(f) else big

                s0 = x[other]
                res = minimize_scalar(
                    along,
                    bounds=(s0 - h, s0 + h),
                    method="bounded",
                    options={"xatol": 1e-10 * h},
                )
                cand = x.copy()
                cand[other] = res.x
                f1 = local(cand, a, b)
            else:
                g = r.lo + h * np.round((pts[m] - r.lo) / h)
                cand, f1 = pts[m], f0
                fg = local(g, a, b)
                if fg < f1:
                    cand, f1 = g, fg
                simplex = cand + np.array([[0.0, 0.0], [0.1 * h, 0.0], [0.0, 0.1 * h]])
                res = minimize(
                    local,
                    cand,
                    args=(a, b),
                    method="Nelder-Mead",
                    options={
                        "initial_simplex": simplex,
                        "xatol": 1e-9 * h,
                        "fatol": 1e-13 * max(1.0, f0),
                        "maxfev": 80,
                    },
                )
                if math.isfinite(res.fun) and res.fun < f1:
                    cand, f1 = res.x, res.fun
            if f1 < f0:
                gained += f0 - f1
                pts[m] = cand
        if gained <= 1e-12 * max(1.0, float(np.sum(_seg_costs(r, pts, eta)))):
            break
    return pts


# =========================================================================== interpolants
def _box(grid: Grid, pts, pad_cells) -> tuple[int, int, int, int]:
    """Cell index box ``(iy0, iy1, ix0, ix1)`` (half open) around points, padded, clipped."""
    ix = np.floor((pts[:, 0] - grid.xmin) / grid.h).astype(int)
    iy = np.floor((pts[:, 1] - grid.ymin) / grid.h).astype(int)
    return (
        max(0, iy.min() - pad_cells),
        min(grid.ny, iy.max() + 1 + pad_cells),
        max(0, ix.min() - pad_cells),
        min(grid.nx, ix.max() + 1 + pad_cells),
    )


def _cell_interpolant(name, grid, arr, box, method, ring=2):
    """CasADi interpolant of a cell-centred array on a box, padded by edge values.

    The ring of padding (edge mode) keeps every point of the box inside the knot range:
    casadi's splines extrapolate polynomially, which would misbehave at the region edge.
    """
    import casadi

    iy0, iy1, ix0, ix1 = box
    sub = arr[iy0:iy1, ix0:ix1]
    pad = [(ring, ring), (ring, ring)] + [(0, 0)] * (sub.ndim - 2)
    sub = np.pad(sub, pad, mode="edge")
    xs = grid.xmin + (np.arange(ix0 - ring, ix1 + ring) + 0.5) * grid.h
    ys = grid.ymin + (np.arange(iy0 - ring, iy1 + ring) + 0.5) * grid.h
    # casadi wants the first grid axis fastest: (ny, nx[, m]) in C order is exactly that,
    # with a vector output's components fastest of all
    return casadi.interpolant(name, method, [xs, ys], np.ascontiguousarray(sub).ravel())


def _sdf_interpolant(grid: Grid, free, box):
    """Smooth signed distance to the blocked cells (and the region edge), metres, + outside walls.

    Computed on a sub-cell raster (up to 4 samples per cell side) with exact Euclidean distance
    transforms, corrected by half a sample so that it measures to the cell boundaries, then
    fitted by a cubic spline. Errors are of the order of half a sample; the raster check of the
    result is what guarantees feasibility, this only guides IPOPT.
    """
    import casadi
    from scipy.ndimage import distance_transform_edt

    iy0, iy1, ix0, ix1 = box
    ring = 2
    ny, nx = iy1 - iy0 + 2 * ring, ix1 - ix0 + 2 * ring
    s = int(max(1, min(4, math.floor(math.sqrt(_MAX_SAMPLES / (nx * ny))))))
    f = np.zeros((ny, nx), dtype=bool)
    # cells outside the region stay blocked: the region edge is a wall
    gy0, gx0 = iy0 - ring, ix0 - ring
    sy0, sy1 = max(0, gy0), min(grid.ny, iy1 + ring)
    sx0, sx1 = max(0, gx0), min(grid.nx, ix1 + ring)
    f[sy0 - gy0 : sy1 - gy0, sx0 - gx0 : sx1 - gx0] = free[sy0:sy1, sx0:sx1]
    # cells beyond the box but inside the region are free or not as the plan says; cut at
    # the box they would look like walls, which only makes IPOPT more careful near the box edge
    fine = np.repeat(np.repeat(f, s, axis=0), s, axis=1)
    hs = grid.h / s
    if fine.all():
        sdf = np.full(fine.shape, 10.0 * grid.h * max(nx, ny))
    else:
        d_out = distance_transform_edt(fine, sampling=hs)
        d_in = distance_transform_edt(~fine, sampling=hs)
        sdf = np.where(fine, d_out - 0.5 * hs, -(d_in - 0.5 * hs))
    xs = grid.xmin + gx0 * grid.h + (np.arange(nx * s) + 0.5) * hs
    ys = grid.ymin + gy0 * grid.h + (np.arange(ny * s) + 0.5) * hs
    return casadi.interpolant("sdf", "bspline", [xs, ys], np.ascontiguousarray(sdf).ravel())


def _resample(pts, n) -> np.ndarray:
    """``n + 1`` points equally spaced in arc length along a polyline (end points kept)."""
    pts = np.asarray(pts, dtype=float)
    seg = np.hypot(*np.diff(pts, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] == 0.0:
        return np.repeat(pts[:1], n + 1, axis=0)
    keep = np.concatenate([[True], seg > 0.0])
    s, p = s[keep], pts[keep]
    u = np.linspace(0.0, s[-1], n + 1)
    return np.column_stack([np.interp(u, s, p[:, 0]), np.interp(u, s, p[:, 1])])


def _ipopt_options(max_iter, tol):
    return {
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "print_time": False,
        "ipopt.max_iter": int(max_iter),
        "ipopt.tol": float(tol),
    }


# =========================================================================== exposure
def refine_exposure_path(
    grid: Grid,
    free,
    v,
    eta: float,
    path,
    *,
    n_intervals: int | None = None,
    blur: float = 0.75,
    margin: float = 0.25,
    use_ipopt: bool = True,
    polish: bool = True,
    max_iter: int = 300,
) -> RefinedPath:
    """Turn a grid path into a smooth path of lower exact exposure cost (SPEC 4).

    Candidates are built and all measured *exactly on the raster* (length plus ``eta`` times
    the length inside cells with ``v = 1``, see :func:`polyline_exposure_cost`) and checked to
    cross no blocked cell (:func:`segment_admissible`); the cheapest admissible one wins, and
    the input path is itself a candidate, so the result never costs more:

    1. ``shortcut``: string pulling of the grid path with exact costs;
    2. ``ipopt``: minimise ``sum |p_{k+1} - p_k| (1 + eta vs)`` over ``n_intervals`` segments
       with IPOPT, ``vs`` a cubic spline of ``v`` blurred by a Gaussian of ``blur`` cells,
       obstacles kept out by ``sdf(p) >= margin h`` on a smooth signed distance field, each
       segment at most twice the initial spacing (so none can jump a thin wall); initialised
       from the shortcut path; then string-pulled (``ipopt+shortcut``);
    3. ``polish``: the best so far gets a vertex wherever it crosses a line where ``v``
       changes; those slide along their line to the exact refraction point (bounded Brent),
       the others try the nearest grid vertex (obstacle corners) and a short Nelder-Mead, all
       on the exact cost; then string pulling again.

    Parameters
    ----------
    grid
        The grid.
    free
        ``(ny, nx)`` bool walkable mask.
    v
        ``(ny, nx)`` visibility indicator (bool or 0/1 float).
    eta
        Exposure weight, ``>= 0``.
    path
        ``(k, 2)`` world points, start first (e.g. ``ValueField.path``).
    n_intervals
        Segments of the IPOPT path; default about two per cell of path length, in [16, 240].
    blur
        Gaussian standard deviation (cells) of the smoothed visibility.
    margin
        Clearance from blocked cells demanded of IPOPT's vertices, in cells.
    use_ipopt, polish
        Switch the stages off (for tests and timing).
    max_iter
        IPOPT iteration limit.

    Returns
    -------
    RefinedPath
        ``cost``, ``initial_cost`` (the input path measured the same way), ``exposed_length``,
        ``length``; ``time`` is ``nan``.
    """
    t_start = _time.perf_counter()
    eta = float(eta)
    if not (eta >= 0 and math.isfinite(eta)):
        raise ValueError(f"eta must be finite and >= 0, got {eta!r}")
    free = np.asarray(free, dtype=bool)
    v = np.asarray(v, dtype=np.float64)
    pts0 = np.asarray(path, dtype=np.float64)
    if pts0.ndim != 2 or pts0.shape[1] != 2 or len(pts0) < 1:
        raise ValueError(f"path must have shape (k, 2), got {pts0.shape}")
    r = _Raster(grid, free, v)
    c0, l0, e0 = polyline_exposure_cost(pts0, grid, free, v, eta)
    info: dict = {}
    if len(pts0) < 2 or l0 == 0.0:
        return RefinedPath(
            pts0.copy(),
            c0,
            c0,
            l0,
            e0,
            math.nan,
            "initial",
            "initial",
            "skipped",
            "the path has no length",
            info,
        )
    init_ok = all(r.segment_ok(pts0[k], pts0[k + 1]) for k in range(len(pts0) - 1))
    info["initial_admissible"] = init_ok
    candidates: list[tuple[str, np.ndarray]] = [("initial", pts0)]
    solver_status = "skipped"

    t = _time.perf_counter()
    base = _shortcut(r, pts0, eta) if init_ok else pts0
    candidates.append(("shortcut", base))
    info["shortcut_s"] = _time.perf_counter() - t

    if use_ipopt:
        t = _time.perf_counter()
        try:
            pb, solver_status, it = _ipopt_exposure(
                grid, free, v, eta, base, n_intervals, blur, margin, max_iter
            )
            info["ipopt_iterations"] = it
            if pb is not None:
                if all(r.segment_ok(pb[k], pb[k + 1]) for k in range(len(pb) - 1)):
                    candidates.append(("ipopt", pb))
                    candidates.append(("ipopt+shortcut", _shortcut(r, pb, eta)))
                else:
                    info["ipopt_rejected"] = "the IPOPT path crosses a blocked cell"
        except Exception as exc:  # a failed solve is a value, not a crash (DESIGN 2)
            solver_status = f"error: {type(exc).__name__}: {exc}"
        info["ipopt_s"] = _time.perf_counter() - t

    def exact(p):
        return polyline_exposure_cost(p, grid, free, v, eta)[0]

    if polish:
        t = _time.perf_counter()
        name, best = min(candidates[1:], key=lambda c: exact(c[1]))
        pol, c_pol = best, exact(best)
        # polish and string pulling alternate: a vertex's best place depends on its
        # neighbours, and pulling removes neighbours
        for _ in range(3):
            nxt = _shortcut(r, _polish(r, pol, eta), eta)
            c_nxt = exact(nxt)
            if not c_nxt < c_pol - 1e-13 * max(1.0, c_pol):
                if c_nxt < c_pol:
                    pol, c_pol = nxt, c_nxt
                break
            pol, c_pol = nxt, c_nxt
        candidates.append(("polish", pol))
        info["polish_s"] = _time.perf_counter() - t

    costs = [(exact(p), i) for i, (_, p) in enumerate(candidates)]
    info["candidates"] = {candidates[i][0]: c for c, i in costs}
    # the initial path wins ties: only a strict improvement counts as a refinement
    cbest, ibest = min(costs, key=lambda ci: (ci[0], ci[1]))
    if cbest >= c0:
        cbest, ibest = c0, 0
    name, pts = candidates[ibest]
    cost, length, exposed = polyline_exposure_cost(pts, grid, free, v, eta)
    info["wall_s"] = _time.perf_counter() - t_start
    if ibest == 0:
        status, msg = "initial", "no candidate was cheaper than the grid path"
    else:
        status = "refined"
        msg = f"{name}: exact cost {cost:.6g} vs {c0:.6g} for the grid path"
    return RefinedPath(
        np.array(pts), cost, c0, length, exposed, math.nan, status, name, solver_status, msg, info
    )


def _ipopt_exposure(grid, free, v, eta, base, n_intervals, blur, margin, max_iter):
    """Smooth exposure problem; returns ``(points or None, return_status, iterations)``."""
    import casadi
    from scipy.ndimage import gaussian_filter

    h = grid.h
    length = float(np.sum(np.hypot(*np.diff(base, axis=0).T)))
    n = n_intervals or int(np.clip(round(2.0 * length / h), 16, 240))
    init = _resample(base, n)
    box = _box(grid, init, pad_cells=4)
    vs = gaussian_filter(np.where(free, v, 0.0), sigma=blur, mode="nearest") if blur > 0 else v
    vfun = _cell_interpolant("vs", grid, vs, box, "bspline")
    sdf = _sdf_interpolant(grid, free, box)

    P = casadi.MX.sym("P", 2, n - 1)
    full = casadi.horzcat(casadi.DM(init[0]), P, casadi.DM(init[-1]))
    d = full[:, 1:] - full[:, :-1]
    mid = 0.5 * (full[:, 1:] + full[:, :-1])
    seg = casadi.sqrt(casadi.sum1(d * d) + (1e-6 * h) ** 2)
    vmap_n = vfun.map(n)
    vmap_p = vfun.map(n + 1)
    v_nodes = vmap_p(full)
    # Simpson's rule along each segment: the blurred v varies on the scale of a cell
    vbar = (v_nodes[:, :-1] + 4.0 * vmap_n(mid) + v_nodes[:, 1:]) / 6.0
    J = casadi.sum2(seg * (1.0 + eta * vbar))
    g = casadi.vertcat(
        sdf.map(n - 1)(P).T,
        sdf.map(n)(mid).T,
        casadi.sum1(d * d).T,
    )
    step = length / n
    lbg = np.concatenate([np.full(2 * n - 1, margin * h), np.zeros(n)])
    ubg = np.concatenate([np.full(2 * n - 1, np.inf), np.full(n, (2.0 * step) ** 2)])
    iy0, iy1, ix0, ix1 = box
    xlo, xhi = grid.xmin + ix0 * h, grid.xmin + ix1 * h
    ylo, yhi = grid.ymin + iy0 * h, grid.ymin + iy1 * h
    lbx = np.tile([xlo, ylo], n - 1)
    ubx = np.tile([xhi, yhi], n - 1)
    solver = casadi.nlpsol(
        "exposure", "ipopt", {"x": casadi.vec(P), "f": J, "g": g}, _ipopt_options(max_iter, 1e-8)
    )
    x0 = np.clip(init[1:-1].ravel(), lbx, ubx)
    sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    stats = solver.stats()
    status = str(stats.get("return_status", "unknown"))
    it = int(stats.get("iter_count", -1))
    if not stats.get("success", False) and status not in ("Solved_To_Acceptable_Level",):
        return None, status, it
    x = np.asarray(sol["x"]).reshape(-1)
    pts = np.vstack([init[0], x.reshape(n - 1, 2), init[-1]])
    return pts, status, it


# =========================================================================== headwind
def zermelo_constant_time(d, wind, speed) -> np.ndarray:
    """Zermelo's closed-form minimum time for displacement ``d`` in a constant drift.

    ``t = (-<d,W> + sqrt(<d,W>^2 + (V^2-|W|^2)|d|^2)) / (V^2-|W|^2)``, ``|W| < V``;
    the one formula the OUM also uses (:func:`placement.hj.oum.travel_time_constant`).
    """
    from .hj.oum import travel_time_constant

    return travel_time_constant(d, wind, speed)


def polyline_raster_time(points, grid: Grid, free, drift, speed) -> float:
    """Exact travel time along a polyline with the drift constant on each cell.

    Each piece of the polyline inside one cell is travelled at the closed-form Zermelo speed
    of that cell's drift (:func:`zermelo_constant_time`); a piece along a shared edge takes
    the quicker of its free sides.

    Parameters
    ----------
    points
        ``(k, 2)`` world points.
    grid
        The grid.
    free
        ``(ny, nx)`` walkable mask.
    drift
        ``(ny, nx, 2)`` drift at the cell centres.
    speed
        Own speed ``V``.

    Returns
    -------
    float
    """
    r = _Raster(grid, free)
    drift = np.asarray(drift, dtype=float)
    pts = np.asarray(points, dtype=float)
    total = 0.0
    for k in range(len(pts) - 1):
        iya, ixa, iyb, ixb, ln, _ = r.pieces(pts[k], pts[k + 1])
        if ln.size == 0:
            continue
        seg = pts[k + 1] - pts[k]
        dvec = seg / math.hypot(*seg) * ln[:, None]
        ta = zermelo_constant_time(dvec, drift[iya, ixa], speed)
        tb = zermelo_constant_time(dvec, drift[iyb, ixb], speed)
        ta = np.where(r.free[iya, ixa], ta, np.inf)
        tb = np.where(r.free[iyb, ixb], tb, np.inf)
        total += float(np.sum(np.minimum(ta, tb)))
    return total


# Gauss-Legendre nodes on [0, 1] for the time quadrature along a straight piece
_GL_X, _GL_W = np.polynomial.legendre.leggauss(4)
_GL_X = 0.5 * (_GL_X + 1.0)
_GL_W = 0.5 * _GL_W


def _wind_numeric(wfun):
    """Vectorised numeric evaluation of a casadi wind interpolant: (n, 2) points -> (n, 2)."""

    def ev(p):
        p = np.asarray(p, dtype=float)
        if len(p) == 0:
            return np.zeros((0, 2))
        # a casadi Function called with n times its input's columns evaluates n times
        return np.asarray(wfun(p.T)).reshape(2, -1).T

    return ev


def _polyline_time(pts, wind, speed, max_piece) -> tuple[float, np.ndarray]:
    """Time along a polyline under a continuous drift (4-point Gauss per piece of <= max_piece).

    Along a straight piece with unit direction u the ground speed is the Zermelo one,
    ``s = <u,W> + sqrt(<u,W>^2 + V^2 - |W|^2)``; the time is the integral of ``1/s``.
    Returns the total and the time of each segment.
    """
    pts = np.asarray(pts, dtype=float)
    seg = np.diff(pts, axis=0)
    L = np.hypot(seg[:, 0], seg[:, 1])
    m = np.maximum(1, np.ceil(L / max_piece).astype(int))
    # quadrature nodes of every sub-piece of every segment, evaluated in one call
    idx = np.repeat(np.arange(len(seg)), m * len(_GL_X))
    sub = np.concatenate([np.repeat(np.arange(k), len(_GL_X)) for k in m]) if len(m) else []
    node = np.tile(_GL_X, int(np.sum(m)))
    mm = m[idx]
    tt = (np.asarray(sub) + node) / mm
    q = pts[idx] + tt[:, None] * seg[idx]
    W = wind(q)
    with np.errstate(invalid="ignore", divide="ignore"):
        u = seg[idx] / np.where(L[idx] > 0, L[idx], 1.0)[:, None]
    uw = np.sum(u * W, axis=1)
    disc = uw * uw + speed * speed - np.sum(W * W, axis=1)
    s = uw + np.sqrt(np.maximum(disc, 0.0))
    with np.errstate(divide="ignore"):
        inv = np.where(s > 0, 1.0 / s, np.inf)
    contrib = np.tile(_GL_W, int(np.sum(m))) * inv * (L[idx] / mm)
    per = np.bincount(idx, weights=contrib, minlength=len(seg)) if len(seg) else np.zeros(0)
    per[L == 0] = 0.0
    return float(np.sum(per)), per


def _resample_time(pts, per_seg_time, n) -> np.ndarray:
    """``n + 1`` points along a polyline equally spaced in (piecewise-linear) time."""
    keep = per_seg_time > 0
    pts = np.vstack([pts[:1], pts[1:][keep]])
    tc = np.concatenate([[0.0], np.cumsum(per_seg_time[keep])])
    u = np.linspace(0.0, tc[-1], n + 1)
    return np.column_stack([np.interp(u, tc, pts[:, 0]), np.interp(u, tc, pts[:, 1])])


def zermelo_min_time(
    grid: Grid,
    free,
    drift,
    speed: float,
    start,
    target,
    init_path,
    *,
    n_intervals: int | None = None,
    interpolation: str = "bspline",
    smoothing: float = 1.0,
    margin: float = 0.25,
    substeps: int = 2,
    max_iter: int = 500,
    tol: float = 1e-10,
) -> RefinedPath:
    """Zermelo's minimum-time problem by direct multiple shooting with IPOPT (SPEC 5).

    State ``x`` in R^2, heading ``a = (cos th, sin th)``, ``dx/dt = V a + W(x)``, free final
    time ``T``; ``W`` is a CasADi interpolant of the cell-centred drift (``"linear"``: bilinear,
    the same reading of the array as the characteristic tracer, never faster than the data;
    ``"bspline"``: cubic, smooth but it may overshoot at jumps, so pair it with ``smoothing``).
    Obstacles (and the region edge) are kept out by ``sdf(x_k) >= margin h`` at every shooting
    node on a smooth signed distance field. ``n_intervals`` intervals of ``T/n`` each, RK4 with
    ``substeps`` steps per interval; initialised from ``init_path`` resampled uniformly in time.

    The result is never slower than the initial path: both are timed by the same quadrature of
    the same continuous model (``time``), and if IPOPT fails, or its path is slower, or it
    crosses a blocked cell (exact test), the initial path is returned with ``status="initial"``.

    Parameters
    ----------
    grid
        The grid.
    free
        ``(ny, nx)`` walkable mask.
    drift
        ``(ny, nx, 2)`` drift ``W`` at cell centres, ``|W| < V``.
    speed
        Own speed ``V``.
    start, target
        ``(x, y)`` end points (the path is pinned to them).
    init_path
        ``(k, 2)`` initial guess from ``start`` to ``target`` (e.g. the characteristic path).
    n_intervals
        Shooting intervals; default about 1.5 per cell of path length, in [20, 160].
    interpolation
        ``"linear"`` or ``"bspline"``.
    smoothing
        Gaussian standard deviation (cells) applied to the drift before interpolation.
    margin
        Clearance (cells) from blocked cells at the shooting nodes.
    substeps
        RK4 steps per interval.
    max_iter, tol
        IPOPT limits.

    Returns
    -------
    RefinedPath
        ``cost == time`` (seconds); ``info`` holds ``ocp_time`` (IPOPT's ``T``),
        ``raster_time`` / ``initial_raster_time`` (:func:`polyline_raster_time`), iterations.
    """
    import casadi

    t_start = _time.perf_counter()
    if interpolation not in ("linear", "bspline"):
        raise ValueError(f"interpolation must be 'linear' or 'bspline', got {interpolation!r}")
    speed = float(speed)
    free = np.asarray(free, dtype=bool)
    drift = np.asarray(drift, dtype=float)
    if drift.shape != (*grid.shape, 2):
        raise ValueError(f"drift must have shape {(*grid.shape, 2)}, got {drift.shape}")
    h = grid.h
    start = np.asarray(start, dtype=float)
    target = np.asarray(target, dtype=float)
    init = np.asarray(init_path, dtype=float)
    if init.ndim != 2 or init.shape[1] != 2 or len(init) < 2:
        raise ValueError("init_path must have shape (k, 2) with k >= 2")
    init = np.vstack([start, init[1:-1], target])
    r = _Raster(grid, free)
    info: dict = {}

    length0 = float(np.sum(np.hypot(*np.diff(init, axis=0).T)))
    n = n_intervals or int(np.clip(round(1.5 * length0 / h), 20, 160))
    box = _box(grid, init, pad_cells=4)
    w_arr = drift
    if smoothing > 0:
        from scipy.ndimage import gaussian_filter

        w_arr = np.stack(
            [gaussian_filter(drift[..., k], smoothing, mode="nearest") for k in (0, 1)], axis=-1
        )
    wfun = _cell_interpolant("W", grid, w_arr, box, interpolation)
    wnum = _wind_numeric(wfun)
    t0, per0 = _polyline_time(init, wnum, speed, 0.25 * h)
    info["initial_raster_time"] = polyline_raster_time(init, grid, free, drift, speed)

    def keep_initial(solver_status, why):
        info["wall_s"] = _time.perf_counter() - t_start
        return RefinedPath(
            init, t0, t0, length0, math.nan, t0, "initial", "initial", solver_status, why, info
        )

    if not np.isfinite(t0):
        return keep_initial("skipped", "the initial path cannot be travelled (|W| >= V)")

    # initial guess: nodes equally spaced in time along the initial path, headings that
    # realise each chord's direction against the local drift
    X0 = _resample_time(init, per0, n)
    chord = np.diff(X0, axis=0)
    cl = np.hypot(chord[:, 0], chord[:, 1])
    u = chord / np.where(cl > 0, cl, 1.0)[:, None]
    Wm = wnum(0.5 * (X0[1:] + X0[:-1]))
    uw = np.sum(u * Wm, axis=1)
    s = uw + np.sqrt(np.maximum(uw * uw + speed * speed - np.sum(Wm * Wm, axis=1), 0.0))
    A = (s[:, None] * u - Wm) / speed
    th0 = np.unwrap(np.arctan2(A[:, 1], A[:, 0]))

    try:
        sdf = _sdf_interpolant(grid, free, box)
        x = casadi.MX.sym("x", 2)
        th = casadi.MX.sym("th")
        dt = casadi.MX.sym("dt")
        f = casadi.Function(
            "f", [x, th], [speed * casadi.vertcat(casadi.cos(th), casadi.sin(th)) + wfun(x)]
        )
        xk = x
        hh = dt / substeps
        for _ in range(substeps):
            k1 = f(xk, th)
            k2 = f(xk + 0.5 * hh * k1, th)
            k3 = f(xk + 0.5 * hh * k2, th)
            k4 = f(xk + hh * k3, th)
            xk = xk + hh / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        step = casadi.Function("step", [x, th, dt], [xk]).map(n)

        X = casadi.MX.sym("X", 2, n - 1)
        TH = casadi.MX.sym("TH", 1, n)
        T = casadi.MX.sym("T")
        Xf = casadi.horzcat(casadi.DM(start), X, casadi.DM(target))
        nxt = step(Xf[:, :-1], TH, casadi.repmat(T / n, 1, n))
        defects = casadi.vec(nxt - Xf[:, 1:])
        g = casadi.vertcat(defects, sdf.map(n - 1)(X).T)
        lbg = np.concatenate([np.zeros(2 * n), np.full(n - 1, margin * h)])
        ubg = np.concatenate([np.zeros(2 * n), np.full(n - 1, np.inf)])
        iy0, iy1, ix0, ix1 = box
        xlo, xhi = grid.xmin + ix0 * h, grid.xmin + ix1 * h
        ylo, yhi = grid.ymin + iy0 * h, grid.ymin + iy1 * h
        z = casadi.vertcat(casadi.vec(X), TH.T, T)
        lbz = np.concatenate([np.tile([xlo, ylo], n - 1), np.full(n, -np.inf), [0.0]])
        ubz = np.concatenate([np.tile([xhi, yhi], n - 1), np.full(n, np.inf), [np.inf]])
        z0 = np.concatenate(
            [np.clip(X0[1:-1].ravel(), lbz[: 2 * (n - 1)], ubz[: 2 * (n - 1)]), th0, [t0]]
        )
        solver = casadi.nlpsol(
            "zermelo", "ipopt", {"x": z, "f": T, "g": g}, _ipopt_options(max_iter, tol)
        )
        sol = solver(x0=z0, lbx=lbz, ubx=ubz, lbg=lbg, ubg=ubg)
        stats = solver.stats()
    except Exception as exc:  # a failed solve is a value (DESIGN 2)
        return keep_initial(
            f"error: {type(exc).__name__}: {exc}", "IPOPT raised; kept the initial path"
        )
    solver_status = str(stats.get("return_status", "unknown"))
    info["ipopt_iterations"] = int(stats.get("iter_count", -1))
    info["n_intervals"] = n
    if not stats.get("success", False) and solver_status != "Solved_To_Acceptable_Level":
        return keep_initial(solver_status, f"IPOPT: {solver_status}; kept the initial path")
    zs = np.asarray(sol["x"]).reshape(-1)
    T_ocp = float(zs[-1])
    pts = np.vstack([start, zs[: 2 * (n - 1)].reshape(n - 1, 2), target])
    info["ocp_time"] = T_ocp
    if not all(r.segment_ok(pts[k], pts[k + 1]) for k in range(len(pts) - 1)):
        return keep_initial(
            solver_status, "the IPOPT path crosses a blocked cell; kept the initial path"
        )
    t1, _ = _polyline_time(pts, wnum, speed, 0.25 * h)
    info["raster_time"] = polyline_raster_time(pts, grid, free, drift, speed)
    if not t1 < t0:
        info["refined_time"] = t1
        return keep_initial(solver_status, f"the IPOPT path is not quicker ({t1:.6g} >= {t0:.6g})")
    info["wall_s"] = _time.perf_counter() - t_start
    length = float(np.sum(np.hypot(*np.diff(pts, axis=0).T)))
    return RefinedPath(
        pts,
        t1,
        t0,
        length,
        math.nan,
        t1,
        "refined",
        "ipopt",
        solver_status,
        f"IPOPT: T = {T_ocp:.6g}, chord polyline {t1:.6g} vs initial {t0:.6g}",
        info,
    )


# =========================================================================== evaluation
def refine_evaluation(evaluator, evaluation) -> list[dict]:
    """Refine every pair's optimal path of an evaluation (``placement evaluate --refine``).

    Exposure: :func:`refine_exposure_path` of the backend's path; headwind:
    :func:`zermelo_min_time` from the characteristic path.

    Parameters
    ----------
    evaluator
        The :class:`~placement.objective.Evaluator` that produced ``evaluation``.
    evaluation
        Its :class:`~placement.objective.Evaluation`.

    Returns
    -------
    list of dict
        One per pair: ``cost`` (refined), ``initial_cost`` (the backend's path measured the
        same way), ``length``, ``exposed_length`` (exposure) or ``time`` (headwind),
        ``status``, ``method``, ``solver_status``, ``message``, ``value`` (the backend's
        ``u`` or ``T``), ``points`` (list of ``[x, y]``).
    """
    model = evaluator.model
    grid = evaluator.grid
    free = evaluator.free
    out = []
    paths = evaluation.paths()
    for i, (fld, start_cell) in enumerate(
        zip(evaluation.fields, evaluation.start_cells, strict=True)
    ):
        path = np.asarray(paths[i], dtype=float)
        value = float(evaluation.values[i])
        if model.kind == "exposure":
            rp = refine_exposure_path(grid, free, evaluation.coverage, model.eta, path)
            d = {"exposed_length": float(rp.exposed_length)}
        else:
            drift = evaluation.drifts[i]
            start = grid.centre(*start_cell)
            target = grid.centre(*fld.source)
            rp = zermelo_min_time(grid, free, drift, model.speed, start, target, path)
            d = {
                "time": float(rp.time),
                "raster_time": float(rp.info.get("raster_time", rp.info["initial_raster_time"]))
                if rp.status == "refined"
                else float(rp.info["initial_raster_time"]),
                "initial_raster_time": float(rp.info["initial_raster_time"]),
            }
        out.append(
            {
                "pair": i,
                "cost": float(rp.cost),
                "initial_cost": float(rp.initial_cost),
                "length": float(rp.length),
                **d,
                "status": rp.status,
                "method": rp.method,
                "solver_status": rp.solver_status,
                "message": rp.message,
                "value": value,
                "points": [[float(x), float(y)] for x, y in rp.points],
            }
        )
    return out
