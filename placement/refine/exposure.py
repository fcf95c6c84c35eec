"""Exposure-path refinement: exact raster costs, string pulling, IPOPT smoothing and polishing."""

from __future__ import annotations

import math
import time as _time

import numpy as np

from ..grid import Grid
from ..paths import exposed_length, polyline_length
from .common import (
    Raster,
    RefinedPath,
    cell_box,
    cell_interpolant,
    ipopt_options,
    sdf_interpolant,
)

__all__ = ["polyline_exposure_cost", "refine_exposure_path", "shortcut_path"]

# relative slack when comparing exact costs: a shortcut that is equal to round-off is taken
_COST_SLACK = 1e-12


def polyline_exposure_cost(points, grid: Grid, free, v, eta) -> tuple[float, float, float]:
    """Exact exposure cost of a polyline on the raster: ``(cost, length, exposed_length)``.

    The cost is that of docs/model.md §4, ``length + eta * exposed_length``.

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
    pts = np.asarray(points, dtype=float)
    length = polyline_length(pts)
    exposed = exposed_length(pts, grid, v, free=free) if len(pts) > 1 else 0.0
    return length + float(eta) * exposed, length, exposed


def _seg_costs(r: Raster, pts, eta) -> np.ndarray:
    out = np.empty(len(pts) - 1)
    for k in range(len(pts) - 1):
        ln, ex = r.segment_cost(pts[k], pts[k + 1], eta)
        out[k] = ln + eta * ex
    return out


def _shortcut(r: Raster, pts, eta, max_passes=4) -> np.ndarray:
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
    return _shortcut(Raster(grid, free, v), points, float(eta))


def _boundary_vertices(r: Raster, pts, eta):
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
        ln, w = r.piece_weights(p, q)
        if ln.size > 1:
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


def _polish(r: Raster, pts, eta, *, sweeps=2, max_vertices=120) -> np.ndarray:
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
    """Turn a grid path into a smooth path of lower exact exposure cost (docs/model.md §4).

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
    r = Raster(grid, free, v)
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
        except Exception as exc:  # a failed solve is a value, not a crash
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
    box = cell_box(grid, init, pad_cells=4)
    vs = gaussian_filter(np.where(free, v, 0.0), sigma=blur, mode="nearest") if blur > 0 else v
    vfun = cell_interpolant("vs", grid, vs, box, "bspline")
    sdf = sdf_interpolant(grid, free, box)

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
        "exposure", "ipopt", {"x": casadi.vec(P), "f": J, "g": g}, ipopt_options(max_iter, 1e-8)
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
