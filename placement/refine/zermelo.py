"""Headwind (Zermelo) minimum-time paths: closed forms, exact raster times, IPOPT shooting."""

from __future__ import annotations

import math
import time as _time

import numpy as np

from ..grid import Grid
from ..hj.oum import travel_time_constant
from .common import (
    Raster,
    RefinedPath,
    cell_box,
    cell_interpolant,
    ipopt_options,
    sdf_interpolant,
)

__all__ = ["polyline_raster_time", "zermelo_constant_time", "zermelo_min_time"]


# =========================================================================== headwind
def zermelo_constant_time(d, wind, speed) -> np.ndarray:
    """Zermelo's closed-form minimum time for displacement ``d`` in a constant drift.

    ``t = (-<d,W> + sqrt(<d,W>^2 + (V^2-|W|^2)|d|^2)) / (V^2-|W|^2)``, ``|W| < V``;
    the one formula the OUM also uses (:func:`placement.hj.oum.travel_time_constant`).
    """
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
    r = Raster(grid, free)
    drift = np.asarray(drift, dtype=float)
    pts = np.asarray(points, dtype=float)
    total = 0.0
    for k in range(len(pts) - 1):
        pc = r.pieces(pts[k], pts[k + 1])
        (iya, ixa), (iyb, ixb), ln = pc.cell_a.T, pc.cell_b.T, pc.length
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
    """Zermelo's minimum-time problem by direct multiple shooting with IPOPT (docs/model.md §5).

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
    r = Raster(grid, free)
    info: dict = {}

    length0 = float(np.sum(np.hypot(*np.diff(init, axis=0).T)))
    n = n_intervals or int(np.clip(round(1.5 * length0 / h), 20, 160))
    box = cell_box(grid, init, pad_cells=4)
    w_arr = drift
    if smoothing > 0:
        from scipy.ndimage import gaussian_filter

        w_arr = np.stack(
            [gaussian_filter(drift[..., k], smoothing, mode="nearest") for k in (0, 1)], axis=-1
        )
    wfun = cell_interpolant("W", grid, w_arr, box, interpolation)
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
        sdf = sdf_interpolant(grid, free, box)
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
            "zermelo", "ipopt", {"x": z, "f": T, "g": g}, ipopt_options(max_iter, tol)
        )
        sol = solver(x0=z0, lbx=lbz, ubx=ubz, lbg=lbg, ubg=ubg)
        stats = solver.stats()
    except Exception as exc:  # a failed solve is a value, not a crash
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
