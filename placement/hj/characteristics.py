"""Optimal paths of the drift model: integrate the characteristics of an arrival-time field."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..errors import UnreachableError

__all__ = ["characteristic_path", "time_gradient"]


def time_gradient(values, h):
    """Finite-difference gradient of an arrival-time field that may hold ``inf``.

    Central differences where both neighbours are finite, one-sided where only one is, zero
    where neither is (or the cell itself is ``inf``), so walls and unreachable cells never leak
    ``inf`` or ``nan`` into the interpolated direction.

    Parameters
    ----------
    values : ndarray, shape (ny, nx)
        Arrival times, ``inf`` where blocked or unreachable.
    h : float
        Cell side.

    Returns
    -------
    tuple of ndarray
        ``(gx, gy)``, each ``(ny, nx)``.
    """
    t = np.asarray(values, dtype=float)
    ok = np.isfinite(t)
    tz = np.where(ok, t, 0.0)
    out = []
    for axis in (1, 0):
        g = np.zeros_like(t)
        fwd = np.zeros_like(ok)
        bwd = np.zeros_like(ok)
        dfw = np.zeros_like(t)
        dbw = np.zeros_like(t)
        sl_hi = [slice(None)] * 2
        sl_lo = [slice(None)] * 2
        sl_hi[axis] = slice(1, None)
        sl_lo[axis] = slice(None, -1)
        hi, lo = tuple(sl_hi), tuple(sl_lo)
        pair = ok[hi] & ok[lo]
        diff = np.where(pair, tz[hi] - tz[lo], 0.0) / h
        fwd[lo] = pair  # neighbour at +1 is finite
        dfw[lo] = diff
        bwd[hi] = pair  # neighbour at -1 is finite
        dbw[hi] = diff
        both = fwd & bwd
        g[both] = 0.5 * (dfw[both] + dbw[both])
        g[fwd & ~bwd] = dfw[fwd & ~bwd]
        g[bwd & ~fwd] = dbw[bwd & ~fwd]
        g[~ok] = 0.0
        out.append(g)
    return out[0], out[1]


@njit(cache=True, inline="always")
def _interp(arr, ok, x, y, xmin, ymin, h, nx, ny):
    # bilinear on cell centres, renormalised over corners with a finite value so a wall next to
    # the point does not drag the direction towards zero
    fx = (x - xmin) / h - 0.5
    fy = (y - ymin) / h - 0.5
    ix = int(math.floor(fx))
    iy = int(math.floor(fy))
    if ix < 0:
        ix = 0
    elif ix > nx - 2:
        ix = max(nx - 2, 0)
    if iy < 0:
        iy = 0
    elif iy > ny - 2:
        iy = max(ny - 2, 0)
    tx = min(max(fx - ix, 0.0), 1.0)
    ty = min(max(fy - iy, 0.0), 1.0)
    acc = 0.0
    wsum = 0.0
    for dy in range(2):
        jy = min(iy + dy, ny - 1)
        wy = ty if dy == 1 else 1.0 - ty
        for dx in range(2):
            jx = min(ix + dx, nx - 1)
            wx = tx if dx == 1 else 1.0 - tx
            w = wx * wy
            if ok[jy, jx] and w > 0.0:
                acc += w * arr[jy, jx]
                wsum += w
    if wsum <= 0.0:
        return np.nan
    return acc / wsum


@njit(cache=True, inline="always")
def _velocity(x, y, gx, gy, wx, wy, ok, xmin, ymin, h, nx, ny, speed):
    ax = _interp(gx, ok, x, y, xmin, ymin, h, nx, ny)
    ay = _interp(gy, ok, x, y, xmin, ymin, h, nx, ny)
    ux = _interp(wx, ok, x, y, xmin, ymin, h, nx, ny)
    uy = _interp(wy, ok, x, y, xmin, ymin, h, nx, ny)
    g = math.hypot(ax, ay)
    if not (g > 0.0) or math.isnan(ux) or math.isnan(uy):
        return np.nan, np.nan
    # optimal heading a = -grad T/|grad T|; the drift is added on top (not plain descent on T)
    return -speed * ax / g + ux, -speed * ay / g + uy


@njit(cache=True)
def _integrate(
    x0, y0, tx, ty, gx, gy, wx, wy, ok, xmin, xmax, ymin, ymax, h, speed, stop, max_steps
):
    nx = gx.shape[1]
    ny = gx.shape[0]
    pts = np.empty((max_steps + 2, 2))
    pts[0, 0] = x0
    pts[0, 1] = y0
    n = 1
    x = x0
    y = y0
    t = 0.0
    reached = False
    for _ in range(max_steps):
        if math.hypot(tx - x, ty - y) <= stop:
            reached = True
            break
        k1x, k1y = _velocity(x, y, gx, gy, wx, wy, ok, xmin, ymin, h, nx, ny, speed)
        s = math.hypot(k1x, k1y)
        if not (s > 0.0) or math.isnan(s):
            break
        # step length about h/2 whatever the ground speed (which drops to V - |W| in a headwind);
        # a step that would land in a blocked cell (cutting a wall corner) is retried shorter,
        # then slides along the wall (keeps the velocity component parallel to it)
        dt = 0.5 * h / s
        moved = False
        for _try in range(4):
            k2x, k2y = _velocity(
                x + 0.5 * dt * k1x,
                y + 0.5 * dt * k1y,
                gx,
                gy,
                wx,
                wy,
                ok,
                xmin,
                ymin,
                h,
                nx,
                ny,
                speed,
            )
            k3x, k3y = _velocity(
                x + 0.5 * dt * k2x,
                y + 0.5 * dt * k2y,
                gx,
                gy,
                wx,
                wy,
                ok,
                xmin,
                ymin,
                h,
                nx,
                ny,
                speed,
            )
            k4x, k4y = _velocity(
                x + dt * k3x, y + dt * k3y, gx, gy, wx, wy, ok, xmin, ymin, h, nx, ny, speed
            )
            vx = (k1x + 2.0 * k2x + 2.0 * k3x + k4x) / 6.0
            vy = (k1y + 2.0 * k2y + 2.0 * k3y + k4y) / 6.0
            if math.isnan(vx) or math.isnan(vy):
                dt *= 0.5
                continue
            nxt = min(max(x + dt * vx, xmin), xmax)
            nyt = min(max(y + dt * vy, ymin), ymax)
            cx = min(int(math.floor((nxt - xmin) / h)), nx - 1)
            cy = min(int(math.floor((nyt - ymin) / h)), ny - 1)
            if ok[cy, cx]:
                moved = True
                break
            if _try < 3:
                dt *= 0.5
                continue
            # slide: drop the component that enters the blocked cell, the larger one first
            for axis in range(2):
                use_x = (abs(vx) >= abs(vy)) == (axis == 0)
                nxt = min(max(x + dt * vx, xmin), xmax) if use_x else x
                nyt = y if use_x else min(max(y + dt * vy, ymin), ymax)
                cx = min(int(math.floor((nxt - xmin) / h)), nx - 1)
                cy = min(int(math.floor((nyt - ymin) / h)), ny - 1)
                if ok[cy, cx]:
                    moved = True
                    break
        if not moved:
            break
        x = nxt
        y = nyt
        t += dt
        pts[n, 0] = x
        pts[n, 1] = y
        n += 1
    if not reached and math.hypot(tx - x, ty - y) <= stop:
        reached = True
    if reached:
        # last leg straight to the target with the local drift frozen (Zermelo's closed form);
        # inside ~1.5 h the gradient of T is dominated by the source singularity
        ux = _interp(wx, ok, x, y, xmin, ymin, h, nx, ny)
        uy = _interp(wy, ok, x, y, xmin, ymin, h, nx, ny)
        if math.isnan(ux) or math.isnan(uy):
            ux = 0.0
            uy = 0.0
        dx = tx - x
        dy = ty - y
        dw = dx * ux + dy * uy
        al = speed * speed - ux * ux - uy * uy
        t += (math.sqrt(dw * dw + al * (dx * dx + dy * dy)) - dw) / al
        pts[n, 0] = tx
        pts[n, 1] = ty
        n += 1
    else:
        t = np.inf
    return pts[:n].copy(), t


def characteristic_path(field, drift, speed, start_point, *, stop_cells=1.5, max_steps=None):
    """Follow the optimal trajectory of the drift model from a start to the field's target.

    Integrates ``dx/dt = -V grad T/|grad T| + W(x)`` (the optimal control of
    ``dx/dt = V a + W``; plain descent on ``T`` would ignore the drift) with RK4 steps of about
    ``h/2``, bilinear interpolation of ``grad T`` and ``W``, until within ``stop_cells * h`` of
    the target cell centre, then straight to it.

    Parameters
    ----------
    field : ValueField
        Arrival times solved from the target (``values``, ``source``, ``grid``).
    drift : ndarray, shape (ny, nx, 2)
        The drift the field was solved with.
    speed : float
        Own speed ``V``.
    start_point : tuple of float
        Where the path starts, ``(x, y)`` in metres.
    stop_cells : float, optional
        Stopping radius in cells (1.5: closer in, the path circles the source).
    max_steps : int, optional
        Integration step limit; by default ``40 (nx + ny) + 100``.

    Returns
    -------
    points : ndarray, shape (k, 2)
        World points from ``start_point`` to the target cell centre.
    arrival_time : float
        Integrated travel time along the path (sum of the time steps plus the last leg), to be
        reported beside ``T(start)``; ``inf`` if the integration did not reach the target.

    Raises
    ------
    UnreachableError
        When the start lies in a cell whose value is ``inf``.
    """
    grid = field.grid
    values = np.asarray(field.values, dtype=float)
    x0, y0 = float(start_point[0]), float(start_point[1])
    iy, ix = grid.cell_of(x0, y0)
    if not np.isfinite(values[iy, ix]):
        raise UnreachableError(f"the target cannot be reached from ({x0:g}, {y0:g})")
    tx, ty = grid.centre(*field.source)
    drift = np.asarray(drift, dtype=float)
    # ValueField keeps a private cache: trace many starts from one field, differentiate once
    cache = getattr(field, "_cache", None)
    if cache is not None and "oum_gradient" in cache:
        gx, gy = cache["oum_gradient"]
    else:
        gx, gy = time_gradient(values, grid.h)
        if cache is not None:
            cache["oum_gradient"] = (gx, gy)
    ok = np.isfinite(values)
    if max_steps is None:
        max_steps = 40 * (grid.nx + grid.ny) + 100
    return _integrate(
        x0,
        y0,
        tx,
        ty,
        gx,
        gy,
        np.ascontiguousarray(drift[..., 0]),
        np.ascontiguousarray(drift[..., 1]),
        ok,
        grid.xmin,
        grid.xmax,
        grid.ymin,
        grid.ymax,
        grid.h,
        float(speed),
        stop_cells * grid.h,
        int(max_steps),
    )
