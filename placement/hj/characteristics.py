"""Optimal paths of the drift model: integrate the characteristics of an arrival-time field."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..errors import UnreachableError
from .nearfront import oum_radius

__all__ = ["characteristic_path", "time_gradient"]


def time_gradient(values, h):
    """Finite-difference gradient of an arrival-time field that may hold ``inf``.

    Central differences where both neighbours are finite; where only one is (a wall or an
    unreachable cell on the other side), the one-sided difference if that neighbour is the
    lower one (upwind: the characteristic arrives from it), else zero: the downwind one-sided
    difference would make ``-grad T`` point straight into the wall, and the optimal motion
    along a wall has no component across it (the state constraint). Zero where neither
    neighbour is finite (or the cell itself is ``inf``), so walls and unreachable cells never
    leak ``inf`` or ``nan`` into the interpolated direction.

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
        # one finite neighbour: keep the difference only when that neighbour is lower
        only_f = fwd & ~bwd & (dfw < 0.0)
        only_b = bwd & ~fwd & (dbw > 0.0)
        g[only_f] = dfw[only_f]
        g[only_b] = dbw[only_b]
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


@njit(cache=True, inline="always")
def _cell(x, y, xmin, ymin, h, nx, ny):
    ix = int(math.floor((x - xmin) / h))
    iy = int(math.floor((y - ymin) / h))
    ix = min(max(ix, 0), nx - 1)
    iy = min(max(iy, 0), ny - 1)
    return iy, ix


@njit(cache=True)
def _seg_clear(ok, x0, y0, x1, y1, xmin, ymin, h, nx, ny):
    # Whether the segment (x0, y0)-(x1, y1) stays in free cells: a grid walk over every cell
    # the segment passes through. Passing through (within 1e-9 cells of) a grid corner counts
    # as touching the two side cells as well, which must then be free too: no squeezing
    # between diagonally touching blocked cells (the rule of the OUM's own update segments).
    u0 = (x0 - xmin) / h
    v0 = (y0 - ymin) / h
    u1 = (x1 - xmin) / h
    v1 = (y1 - ymin) / h
    j, i = _cell(x0, y0, xmin, ymin, h, nx, ny)
    je, ie = _cell(x1, y1, xmin, ymin, h, nx, ny)
    if not ok[j, i] or not ok[je, ie]:
        return False
    du = u1 - u0
    dv = v1 - v0
    si = 1 if du > 0.0 else -1
    sj = 1 if dv > 0.0 else -1
    if du != 0.0:
        tx = ((i + 1 if du > 0.0 else i) - u0) / du
        dtx = 1.0 / abs(du)
    else:
        tx = np.inf
        dtx = np.inf
    if dv != 0.0:
        ty = ((j + 1 if dv > 0.0 else j) - v0) / dv
        dty = 1.0 / abs(dv)
    else:
        ty = np.inf
        dty = np.inf
    scale = max(abs(du), abs(dv))
    for _ in range(abs(ie - i) + abs(je - j) + 4):
        tn = min(tx, ty)
        if tn > 1.0:
            return True
        if abs(tx - ty) * scale <= 1e-9:
            a = i + si
            b = j + sj
            if a < 0 or a >= nx or b < 0 or b >= ny:
                return False
            if not ok[j, a] or not ok[b, i]:
                return False
            i = a
            j = b
            tx += dtx
            ty += dty
        elif tx < ty:
            i += si
            tx += dtx
        else:
            j += sj
            ty += dty
        if i < 0 or i >= nx or j < 0 or j >= ny or not ok[j, i]:
            return False
    return True


@njit(cache=True)
def _seg_time(x0, y0, x1, y1, wx, wy, ok, xmin, ymin, h, nx, ny, speed):
    # Time to travel the straight segment at full own speed, the drift interpolated like the
    # RK4 steps' (pieces of at most h/4, drift at each piece's midpoint): the ground speed
    # along a fixed unit direction e is <e,W> + sqrt(<e,W>^2 + V^2 - |W|^2). For a constant
    # drift this is Zermelo's closed form exactly.
    dx = x1 - x0
    dy = y1 - y0
    length = math.hypot(dx, dy)
    if length <= 0.0:
        return 0.0
    ex = dx / length
    ey = dy / length
    m = max(1, int(math.ceil(length / (0.25 * h))))
    dl = length / m
    t = 0.0
    for k in range(m):
        f = (k + 0.5) / m
        ux = _interp(wx, ok, x0 + f * dx, y0 + f * dy, xmin, ymin, h, nx, ny)
        uy = _interp(wy, ok, x0 + f * dx, y0 + f * dy, xmin, ymin, h, nx, ny)
        if math.isnan(ux) or math.isnan(uy):
            ux = 0.0
            uy = 0.0
        dw = ex * ux + ey * uy
        al = speed * speed - ux * ux - uy * uy
        t += dl / (dw + math.sqrt(dw * dw + al))
    return t


@njit(cache=True)
def _discrete_step(x, y, tcur, values, ok, wx, wy, xmin, ymin, h, nx, ny, speed, odx, ody, near):
    # Semi-Lagrangian step: the cell centre n minimising T(n) + tau(n - x), tau the Zermelo time
    # with the drift frozen at x, among those with T(n) < T(x) reachable in a straight free line.
    # The 3x3 block around x first; if none qualifies (a local minimum of the cell values: the
    # OUM takes its updates from anywhere in its near front), the disc (odx, ody); if still
    # none, every cell. Returns (found, iy, ix).
    cj, ci = _cell(x, y, xmin, ymin, h, nx, ny)
    ux = _interp(wx, ok, x, y, xmin, ymin, h, nx, ny)
    uy = _interp(wy, ok, x, y, xmin, ymin, h, nx, ny)
    if math.isnan(ux) or math.isnan(uy):
        ux = 0.0
        uy = 0.0
    al = speed * speed - ux * ux - uy * uy
    best = np.inf
    bj = -1
    bi = -1
    for phase in range(3):
        if phase == 0:
            count = (2 * near + 1) * (2 * near + 1)
        elif phase == 1:
            count = odx.size
        else:
            count = nx * ny
        for k in range(count):
            if phase == 0:
                j = cj + k // (2 * near + 1) - near
                i = ci + k % (2 * near + 1) - near
            elif phase == 1:
                if abs(odx[k]) <= near and abs(ody[k]) <= near:
                    continue
                j = cj + ody[k]
                i = ci + odx[k]
            else:
                j = k // nx
                i = k - j * nx
                if abs(j - cj) <= near and abs(i - ci) <= near:
                    continue
            if i < 0 or i >= nx or j < 0 or j >= ny or not ok[j, i]:
                continue
            tv = values[j, i]
            if not (tv < tcur):
                continue
            cx = xmin + (i + 0.5) * h
            cy = ymin + (j + 0.5) * h
            dx = cx - x
            dy = cy - y
            if dx == 0.0 and dy == 0.0:
                continue
            dw = dx * ux + dy * uy
            v = tv + (math.sqrt(dw * dw + al * (dx * dx + dy * dy)) - dw) / al
            if phase > 0:
                # a long step crosses drift the local one does not see (the frozen-drift time
                # can be several times too short): rank it by its time along the segment, the
                # time that will be reported for it
                if tv >= best:
                    continue
                if not _seg_clear(ok, x, y, cx, cy, xmin, ymin, h, nx, ny):
                    continue
                v = tv + _seg_time(x, y, cx, cy, wx, wy, ok, xmin, ymin, h, nx, ny, speed)
                if v >= best:
                    continue
            else:
                if v >= best:
                    continue
                if not _seg_clear(ok, x, y, cx, cy, xmin, ymin, h, nx, ny):
                    continue
            best = v
            bj = j
            bi = i
        if bj >= 0:
            return True, bj, bi
    return False, -1, -1


@njit(cache=True)
def _integrate(
    x0,
    y0,
    tx,
    ty,
    values,
    gx,
    gy,
    wx,
    wy,
    ok,
    xmin,
    xmax,
    ymin,
    ymax,
    h,
    speed,
    stop,
    max_steps,
    odx,
    ody,
    window,
    rate,
    near,
):
    nx = gx.shape[1]
    ny = gx.shape[0]
    cap = max_steps + nx * ny + 8
    pts = np.empty((cap, 2))
    cum = np.empty(cap)  # integrated time at each point
    tval = np.empty(cap)  # interpolated T at each point
    # counters: [accepted continuous steps, discrete steps, discrete steps from the disc or
    # beyond, stall rollbacks, snaps to a cell centre, loop iterations]
    info = np.zeros(6, dtype=np.int64)
    # points stay a hair inside the rectangle so every point has a cell of its own
    lo_x = xmin + 1e-9 * h
    hi_x = xmax - 1e-9 * h
    lo_y = ymin + 1e-9 * h
    hi_y = ymax - 1e-9 * h
    x = x0
    y = y0
    t = 0.0
    tcur = _interp(values, ok, x, y, xmin, ymin, h, nx, ny)
    pts[0, 0] = x
    pts[0, 1] = y
    cum[0] = 0.0
    tval[0] = tcur
    n = 1
    run = 0  # continuous steps since the start or the last discrete step
    discrete_only = False
    hold = np.inf  # after a snap: discrete steps only until T drops below this
    while True:
        info[5] += 1
        if info[5] > max_steps:
            discrete_only = True
        # ---- last leg: straight to the target once it is near and in a free straight line
        if x == tx and y == ty:
            break
        if math.hypot(tx - x, ty - y) <= stop and _seg_clear(
            ok, x, y, tx, ty, xmin, ymin, h, nx, ny
        ):
            t += _seg_time(x, y, tx, ty, wx, wy, ok, xmin, ymin, h, nx, ny, speed)
            pts[n, 0] = tx
            pts[n, 1] = ty
            n += 1
            break
        if n >= cap - 2:  # pragma: no cover - the descent is strict and the grid finite
            t = np.inf
            break
        # ---- continuous RK4 step on dx/dt = -V grad T/|grad T| + W
        moved = False
        if not discrete_only and tcur >= hold:
            pass  # still climbing down from a snap
        elif not discrete_only:
            hold = np.inf
            k1x, k1y = _velocity(x, y, gx, gy, wx, wy, ok, xmin, ymin, h, nx, ny, speed)
            s = math.hypot(k1x, k1y)
            if s > 1e-2 * speed:
                # step length about h/2 whatever the ground speed (which drops to V - |W| in
                # a headwind); a step that leaves the free cells or does not lower T is
                # retried shorter, then handed to the discrete step
                dt = 0.5 * h / s
                for _try in range(3):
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
                    if not (math.isnan(vx) or math.isnan(vy)):
                        nxt = min(max(x + dt * vx, lo_x), hi_x)
                        nyt = min(max(y + dt * vy, lo_y), hi_y)
                        tn = _interp(values, ok, nxt, nyt, xmin, ymin, h, nx, ny)
                        if tn < tcur and _seg_clear(ok, x, y, nxt, nyt, xmin, ymin, h, nx, ny):
                            moved = True
                            break
                    dt *= 0.5
            if moved:
                x = nxt
                y = nyt
                t += dt
                tcur = tn
                pts[n, 0] = x
                pts[n, 1] = y
                cum[n] = t
                tval[n] = tcur
                n += 1
                run += 1
                info[0] += 1
                # progress: along a characteristic dT/dt = -1; over the last `window` steps
                # T must fall at `rate` of that at least, else they are undone and replaced
                # by a discrete step from where they began
                if run >= window:
                    a = n - 1 - window
                    if tval[a] - tcur < rate * (t - cum[a]):
                        n = a + 1
                        x = pts[a, 0]
                        y = pts[a, 1]
                        t = cum[a]
                        tcur = tval[a]
                        run = 0
                        info[3] += 1
                        moved = False
                if moved:
                    continue
        # ---- discrete semi-Lagrangian step
        found, j, i = _discrete_step(
            x, y, tcur, values, ok, wx, wy, xmin, ymin, h, nx, ny, speed, odx, ody, near
        )
        if found:
            cx = xmin + (i + 0.5) * h
            cy = ymin + (j + 0.5) * h
            cj, ci = _cell(x, y, xmin, ymin, h, nx, ny)
            if abs(j - cj) > 1 or abs(i - ci) > 1:
                info[2] += 1
            info[1] += 1
            tcur = values[j, i]
        else:
            # nothing below the interpolated T is in a free straight line from here: go to
            # the centre of this cell (inside it, so free) and descend on the cell values,
            # which always find a lower cell in the OUM's near front, until below where we were
            cj, ci = _cell(x, y, xmin, ymin, h, nx, ny)
            cx = xmin + (ci + 0.5) * h
            cy = ymin + (cj + 0.5) * h
            if not discrete_only:
                hold = tcur
            tcur = values[cj, ci]
            info[4] += 1
        t += _seg_time(x, y, cx, cy, wx, wy, ok, xmin, ymin, h, nx, ny, speed)
        x = cx
        y = cy
        pts[n, 0] = x
        pts[n, 1] = y
        cum[n] = t
        tval[n] = tcur
        n += 1
        run = 0
    return pts[:n].copy(), t, info


def _disc_offsets(drift, ok, speed):
    # the OUM's near-front disc (radius Gamma h_max + one edge, in cells): from a cell centre
    # some cell of lower value is always in a free straight line within it
    mag = np.hypot(drift[..., 0], drift[..., 1])
    wmax = float(mag[ok].max()) if ok.any() else 0.0
    wmax = min(wmax, 0.999 * speed)
    rad = oum_radius(wmax, speed) + math.sqrt(2.0) + 1.0
    rc = int(math.floor(rad))
    oy, ox = np.mgrid[-rc : rc + 1, -rc : rc + 1]
    keep = (ox * ox + oy * oy <= rad * rad) & ((np.abs(ox) > 1) | (np.abs(oy) > 1))
    # nearest first: ties in T(n) + tau are then resolved towards the shorter step
    order = np.argsort(ox[keep] ** 2 + oy[keep] ** 2, kind="stable")
    return (
        np.ascontiguousarray(ox[keep][order], dtype=np.int64),
        np.ascontiguousarray(oy[keep][order], dtype=np.int64),
    )


def _trace(
    field, drift, speed, start_point, *, stop_cells=1.5, max_steps=None, window=4, rate=0.5, near=1
):
    grid = field.grid
    values = np.ascontiguousarray(field.values, dtype=float)
    x0, y0 = float(start_point[0]), float(start_point[1])
    iy, ix = grid.cell_of(x0, y0)
    if not np.isfinite(values[iy, ix]):
        raise UnreachableError(f"the target cannot be reached from ({x0:g}, {y0:g})")
    tx, ty = grid.centre(*field.source)
    drift = np.asarray(drift, dtype=float)
    ok = np.isfinite(values)
    # ValueField keeps a private cache: trace many starts from one field, differentiate once
    cache = getattr(field, "_cache", None)
    key = "oum_tracer"
    if cache is not None and key in cache:
        gx, gy, odx, ody = cache[key]
    else:
        gx, gy = time_gradient(values, grid.h)
        odx, ody = _disc_offsets(drift, ok, float(speed))
        if cache is not None:
            cache[key] = (gx, gy, odx, ody)
    if max_steps is None:
        max_steps = 40 * (grid.nx + grid.ny) + 100
    return _integrate(
        x0,
        y0,
        tx,
        ty,
        values,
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
        odx,
        ody,
        int(window),
        float(rate),
        int(near),
    )


def characteristic_path(field, drift, speed, start_point, *, stop_cells=1.5, max_steps=None):
    """Follow the optimal trajectory of the drift model from a start to the field's target.

    Integrates ``dx/dt = -V grad T/|grad T| + W(x)`` (the optimal control of
    ``dx/dt = V a + W``; plain descent on ``T`` would ignore the drift) with RK4 steps of about
    ``h/2``, bilinear interpolation of ``grad T``, ``T`` and ``W``, while it makes progress:
    each step must lower the interpolated ``T``, stay in free cells (the whole segment, no
    squeezing between diagonally touching blocked cells) and, over every 4 consecutive steps,
    lower ``T`` by at least half the time they take (along a characteristic ``dT/dt = -1``).
    Where it stalls (blocked by a wall, ``T`` not falling, ``|dx/dt|`` tiny, oscillating) the
    stalled steps are undone and a discrete semi-Lagrangian step is taken instead: to the cell
    centre ``n`` minimising ``T(n) + tau(n - x)`` (``tau`` the Zermelo time with the drift at
    ``x``), among those with ``T(n) < T(x)`` in a free straight line, the 3x3 block first, the
    OUM's near-front disc if none there qualifies. The walk descends ``T`` strictly, so it
    reaches the target whenever ``T(start)`` is finite; once within ``stop_cells * h`` of the
    target cell centre (and in a free straight line), straight to it.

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
        Stopping radius in cells (1.5: closer in, the gradient of ``T`` is dominated by the
        source singularity).
    max_steps : int, optional
        Limit on the continuous integration's iterations, after which only discrete steps
        are taken; by default ``40 (nx + ny) + 100``.

    Returns
    -------
    points : ndarray, shape (k, 2)
        World points from ``start_point`` to the target cell centre; consecutive points are
        joined by straight free segments.
    arrival_time : float
        Travel time integrated along the returned path, to be reported beside ``T(start)``:
        the RK4 time steps, plus for each straight discrete step and the last leg the time
        to travel it at full own speed in the interpolated drift (Zermelo's closed form when
        the drift is constant).

    Raises
    ------
    UnreachableError
        When the start lies in a cell whose value is ``inf``.
    """
    pts, t, _ = _trace(field, drift, speed, start_point, stop_cells=stop_cells, max_steps=max_steps)
    return pts, t
