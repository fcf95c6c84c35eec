"""Ordered upwind method (Sethian-Vladimirsky) for minimum arrival time under a drift field."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from placement.io import check_memory

from .characteristics import characteristic_path
from .field import ValueField
from .nearfront import oum_radius

__all__ = ["oum_radius", "solve_drift", "solve_oum", "travel_time_constant"]

# Offsets of the 8 mesh neighbours; the four diagonals come last (index >= 4) so the kernel can
# apply the no-corner-cutting guard to exactly those.
_NBX = np.array([1, -1, 0, 0, 1, 1, -1, -1], dtype=np.int64)
_NBY = np.array([0, 0, 1, -1, 1, -1, 1, -1], dtype=np.int64)

_FAR, _CONSIDERED, _ACCEPTED = 0, 1, 2


# --------------------------------------------------------------------------- closed forms
def travel_time_constant(d, wind, speed):
    """Minimum time to travel displacement ``d`` with own speed ``speed`` in constant drift ``wind``.

    Zermelo's closed form for ``dx/dt = V a + W``, ``|a| = 1``, ``|W| < V``::

        t = (-<d,W> + sqrt(<d,W>^2 + (V^2 - |W|^2) |d|^2)) / (V^2 - |W|^2)

    Parameters
    ----------
    d : array_like, shape (..., 2)
        Displacements (end minus start), metres.
    wind : array_like, shape (2,) or broadcastable to ``d``
        Constant drift ``W`` (m/s) applied to the forward motion.
    speed : float
        Own speed ``V`` (m/s), ``V > |W|``.

    Returns
    -------
    numpy.ndarray
        Travel times, shape ``d.shape[:-1]``.
    """
    d = np.asarray(d, dtype=float)
    w = np.broadcast_to(np.asarray(wind, dtype=float), d.shape)
    dw = np.sum(d * w, axis=-1)
    alpha = speed * speed - np.sum(w * w, axis=-1)
    if np.any(alpha <= 0):
        raise ValueError("the drift must be slower than the own speed (|W| < V)")
    dd = np.sum(d * d, axis=-1)
    return (-dw + np.sqrt(dw * dw + alpha * dd)) / alpha


# --------------------------------------------------------------------------- compiled kernel
@njit(cache=True, inline="always")
def edge_tau(ax, ay, wx, wy, alpha):
    # Zermelo time for displacement (ax, ay) under the frozen drift (wx, wy); alpha = V^2-|W|^2.
    dw = ax * wx + ay * wy
    return (math.sqrt(dw * dw + alpha * (ax * ax + ay * ay)) - dw) / alpha


@njit(cache=True, inline="always")
def two_point_update(ax, ay, ty, bx, by, tz, wx, wy, alpha):
    # Semi-Lagrangian update from the segment [y, z]: minimise over lam in [0, 1]
    #   tau(a + lam (b - a)) + (1 - lam) ty + lam tz,     a = y - x, b = z - x,
    # with tau the Zermelo time (a Randers norm). tau(a + lam e) = (sqrt(q(lam)) - <a + lam e, W>)
    # / alpha with q quadratic, so the objective is sqrt(q) + k lam + const: convex, and its
    # stationary point has a closed form (no golden section needed). A minimiser inside (0, 1)
    # is the characteristic direction lying inside the simplex (x, y, z); the clipped cases are
    # the one-point updates.
    ex = bx - ax
    ey = by - ay
    aw = ax * wx + ay * wy
    ew = ex * wx + ey * wy
    qa = ew * ew + alpha * (ex * ex + ey * ey)
    qb = aw * ew + alpha * (ax * ex + ay * ey)
    qc = aw * aw + alpha * (ax * ax + ay * ay)
    k = -ew + alpha * (tz - ty)
    if k * k >= qa:
        # |d sqrt(q)/d lam| < sqrt(qa) <= |k|: monotone, the minimum is at an end
        lam = 0.0 if k > 0.0 else 1.0
    else:
        disc = qa * qc - qb * qb
        if disc < 0.0:
            disc = 0.0
        mu = math.sqrt(k * k * disc / (qa - k * k))
        if k > 0.0:
            mu = -mu
        lam = (mu - qb) / qa
        if lam < 0.0:
            lam = 0.0
        elif lam > 1.0:
            lam = 1.0
    px = ax + lam * ex
    py = ay + lam * ey
    return (1.0 - lam) * ty + lam * tz + edge_tau(px, py, wx, wy, alpha)


@njit(cache=True)
def segment_clear(free, nxp, p0, p1):
    # Supercover walk from cell centre p0 to cell centre p1 (padded flat indices): every cell
    # the closed segment touches must be free. Passing exactly through a grid corner counts as
    # touching all four cells there, so the adversary never squeezes between diagonally
    # touching blocked cells (the same no-corner-cutting rule as the graph backends).
    y0 = p0 // nxp
    x0 = p0 - y0 * nxp
    y1 = p1 // nxp
    x1 = p1 - y1 * nxp
    dx = x1 - x0
    dy = y1 - y0
    sx = 1 if dx > 0 else -1
    sy = 1 if dy > 0 else -1
    ndx = abs(dx)
    ndy = abs(dy)
    cx = x0
    cy = y0
    ix = 0
    iy = 0
    while ix < ndx or iy < ndy:
        c = (1 + 2 * ix) * ndy - (1 + 2 * iy) * ndx
        if c == 0:
            if free[cy * nxp + cx + sx] == 0 or free[(cy + sy) * nxp + cx] == 0:
                return False
            cx += sx
            cy += sy
            ix += 1
            iy += 1
        elif c < 0:
            cx += sx
            ix += 1
        else:
            cy += sy
            iy += 1
        if free[cy * nxp + cx] == 0:
            return False
    return True


@njit(cache=True, inline="always")
def heap_up(heap, pos, key, i):
    node = heap[i]
    kv = key[node]
    while i > 0:
        parent = (i - 1) >> 1
        pn = heap[parent]
        if key[pn] <= kv:
            break
        heap[i] = pn
        pos[pn] = i
        i = parent
    heap[i] = node
    pos[node] = i


@njit(cache=True, inline="always")
def heap_down(heap, pos, key, i, n):
    node = heap[i]
    kv = key[node]
    while True:
        c = 2 * i + 1
        if c >= n:
            break
        if c + 1 < n and key[heap[c + 1]] < key[heap[c]]:
            c += 1
        cn = heap[c]
        if key[cn] >= kv:
            break
        heap[i] = cn
        pos[cn] = i
        i = c
    heap[i] = node
    pos[node] = i


@njit(cache=True)
def _oum_kernel(free, wx, wy, nl, src, nxp, h, speed, odx, ody, r2):
    """Run the OUM on padded flat arrays; returns the padded value array."""
    n = free.size
    noff = odx.size
    doff = ody * nxp + odx
    dnb = _NBY * nxp + _NBX
    tval = np.full(n, np.inf)
    state = np.zeros(n, dtype=np.int8)
    af = np.zeros(n, dtype=np.uint8)  # AcceptedFront: accepted with a non-accepted free neighbour
    nopen = np.zeros(n, dtype=np.int8)
    stamp = np.full(n, -1, dtype=np.int64)
    heap = np.empty(n, dtype=np.int64)
    pos = np.full(n, -1, dtype=np.int64)
    hn = 0
    alpha = np.empty(n)
    for p in range(n):
        if free[p]:
            alpha[p] = speed * speed - wx[p] * wx[p] - wy[p] * wy[p]
            c = 0
            for j in range(8):
                if free[p + dnb[j]]:
                    c += 1
            nopen[p] = c
        else:
            alpha[p] = 1.0

    xb = src
    tval[xb] = 0.0
    it = 0
    while True:
        # ---- accept xb
        state[xb] = _ACCEPTED
        if nopen[xb] > 0:
            af[xb] = 1
        for j in range(8):
            q = xb + dnb[j]
            if free[q]:
                nopen[q] -= 1
                if nopen[q] == 0:
                    af[q] = 0
        # ---- far neighbours become Considered: value from the whole near front NF(x)
        for j in range(8):
            x = xb + dnb[j]
            if free[x] == 0 or state[x] != _FAR:
                continue
            state[x] = _CONSIDERED
            stamp[x] = it
            ux = wx[x]
            uy = wy[x]
            al = alpha[x]
            chk = nl[x] != 0
            best = np.inf
            for k in range(noff):
                y = x + doff[k]
                if af[y] == 0:
                    continue
                if chk and not segment_clear(free, nxp, x, y):
                    continue
                ax = odx[k] * h
                ay = ody[k] * h
                ty = tval[y]
                v = ty + edge_tau(ax, ay, ux, uy, al)
                if v < best:
                    best = v
                for jj in range(8):
                    z = y + dnb[jj]
                    if af[z] == 0:
                        continue
                    zx = odx[k] + _NBX[jj]
                    zy = ody[k] + _NBY[jj]
                    # each segment once: skip it here when its other end is also in the disc
                    # and has the smaller index (it is met from there)
                    if zx * zx + zy * zy <= r2 and z < y:
                        continue
                    if jj >= 4 and (free[y + _NBX[jj]] == 0 or free[y + _NBY[jj] * nxp] == 0):
                        continue
                    if chk and not segment_clear(free, nxp, x, z):
                        continue
                    v = two_point_update(ax, ay, ty, zx * h, zy * h, tval[z], ux, uy, al)
                    if v < best:
                        best = v
            tval[x] = best
            heap[hn] = x
            pos[x] = hn
            hn += 1
            heap_up(heap, pos, tval, hn - 1)
        # ---- Considered nodes with xb in their near front: updates through xb only
        if af[xb]:
            tb = tval[xb]
            for k in range(noff):
                x = xb + doff[k]
                if state[x] != _CONSIDERED or stamp[x] == it:
                    continue
                chk = nl[x] != 0
                if chk and not segment_clear(free, nxp, x, xb):
                    continue
                ux = wx[x]
                uy = wy[x]
                al = alpha[x]
                ax = -odx[k] * h
                ay = -ody[k] * h
                v = tb + edge_tau(ax, ay, ux, uy, al)
                for jj in range(8):
                    z = xb + dnb[jj]
                    if af[z] == 0:
                        continue
                    if jj >= 4 and (free[xb + _NBX[jj]] == 0 or free[xb + _NBY[jj] * nxp] == 0):
                        continue
                    if chk and not segment_clear(free, nxp, x, z):
                        continue
                    bx = ax + _NBX[jj] * h
                    by = ay + _NBY[jj] * h
                    v2 = two_point_update(ax, ay, tb, bx, by, tval[z], ux, uy, al)
                    if v2 < v:
                        v = v2
                if v < tval[x]:
                    tval[x] = v
                    heap_up(heap, pos, tval, pos[x])
        # ---- next node
        if hn == 0:
            break
        xb = heap[0]
        hn -= 1
        if hn > 0:
            last = heap[hn]
            heap[0] = last
            pos[last] = 0
            heap_down(heap, pos, tval, 0, hn)
        pos[xb] = -1
        it += 1
    return tval


# --------------------------------------------------------------------------- result type
def _oum_tracer(field, start_cell):
    # module level (not a closure) so fields pickle across worker processes
    pts, _ = characteristic_path(
        field, field.data["drift"], field.data["speed"], field.grid.centre(*start_cell)
    )
    return pts


def make_field(values, source, grid, drift, speed):
    # the drift and speed travel as private data: path() follows the characteristics
    return ValueField(
        values,
        source,
        "oum",
        grid,
        tracer=_oum_tracer,
        data={"drift": drift, "speed": float(speed)},
    )


# --------------------------------------------------------------------------- public API
def check_headwind_inputs(free, drift, speed, grid, target_cell):
    """Validate and normalise the inputs every headwind solver takes (docs/model.md §5).

    Returns ``(free, drift, speed, (iy, ix), wmax)``: contiguous arrays, the speed as a float,
    the target cell, and the largest drift magnitude on free cells (below ``speed``).

    Raises
    ------
    ValueError
        For mismatched shapes, a non-positive speed, a blocked or outside target, a
        non-finite drift or a drift not below the own speed.
    """
    free = np.ascontiguousarray(free, dtype=bool)
    ny, nx = free.shape
    if (ny, nx) != (grid.ny, grid.nx):
        raise ValueError(f"free has shape {free.shape}, the grid is {(grid.ny, grid.nx)}")
    drift = np.ascontiguousarray(drift, dtype=np.float64)
    if drift.shape != (ny, nx, 2):
        raise ValueError(f"drift must have shape {(ny, nx, 2)}, got {drift.shape}")
    speed = float(speed)
    if not (speed > 0 and math.isfinite(speed)):
        raise ValueError(f"speed must be positive and finite, got {speed!r}")
    iy, ix = int(target_cell[0]), int(target_cell[1])
    if not (0 <= iy < ny and 0 <= ix < nx) or not free[iy, ix]:
        raise ValueError(f"target cell {(iy, ix)} is outside the grid or blocked")
    mag = np.hypot(drift[..., 0], drift[..., 1])
    if not np.all(np.isfinite(mag[free])):
        raise ValueError("drift must be finite on free cells")
    wmax = float(mag[free].max()) if free.any() else 0.0
    if wmax >= speed:
        raise ValueError(f"max |W| = {wmax:g} must be below the own speed V = {speed:g}")
    return free, drift, speed, (iy, ix), wmax


def solve_oum(free, drift, speed, grid, target_cell, *, radius_factor=1.0):
    """Minimum arrival time at ``target_cell`` under ``dx/dt = V a + W(x)``, ``|a| = 1``.

    The ordered upwind method of Sethian and Vladimirsky on the 8-neighbour triangulation of
    the cell centres. The value is computed outward from the target: a node ``x`` is updated
    from accepted front segments ``[y, z]`` by the semi-Lagrangian rule
    ``T(x) = min_lam tau(x_lam - x) + T(x_lam)``, where ``tau`` is the exact travel time with
    the drift frozen at ``W(x)`` (the forward motion, from ``x`` towards the target, so no sign
    flip is needed). For a drift constant on the simplex this is the same value as the paper's
    upwind quadratic ``|g|^2 V^2 = (1 + <g, W>)^2`` with ``g`` the simplex gradient whenever the
    characteristic lies inside the simplex; the 1-D minimisation is solved in closed form.

    Parameters
    ----------
    free : ndarray of bool, shape (ny, nx)
        Walkable cells; blocked cells are impassable and get ``inf``.
    drift : ndarray of float, shape (ny, nx, 2)
        ``W`` at the cell centres (m/s), ``(Wx, Wy)``. Must satisfy ``|W| < V`` on free cells.
    speed : float
        Own speed ``V`` (m/s).
    grid : placement.grid.Grid
        The grid; only ``h``, ``nx``, ``ny`` are used.
    target_cell : tuple of int
        ``(iy, ix)`` of the target; must be free.
    radius_factor : float, optional
        Multiplies the near-front radius ``Gamma * h_max`` (1 is the proven bound; smaller is
        faster and not guaranteed).

    Returns
    -------
    ValueField
        ``values`` (ny, nx) float64 with ``inf`` where blocked or unreachable, ``backend="oum"``,
        ``source=target_cell``; the drift and speed travel with it for path extraction.
    """
    free, drift, speed, (iy, ix), wmax = check_headwind_inputs(free, drift, speed, grid, target_cell)
    ny, nx = free.shape

    # near front: the disc of radius Gamma*h_max, widened by one edge so every front segment
    # with a point inside the disc has at least one end node in the scanned set
    rad = radius_factor * oum_radius(wmax, speed) + math.sqrt(2.0)
    rc = int(math.floor(rad))
    _check_near_front_memory(ny, nx, rc)
    oy, ox = np.mgrid[-rc : rc + 1, -rc : rc + 1]
    keep = (ox * ox + oy * oy <= rad * rad) & ((ox != 0) | (oy != 0))
    # row-major order: the disc scans then walk memory in contiguous runs
    odx = np.ascontiguousarray(ox[keep], dtype=np.int64)
    ody = np.ascontiguousarray(oy[keep], dtype=np.int64)

    pad = rc + 2
    nxp, nyp = nx + 2 * pad, ny + 2 * pad
    free_p = np.zeros((nyp, nxp), dtype=np.uint8)
    free_p[pad : pad + ny, pad : pad + nx] = free
    wx_p = np.zeros((nyp, nxp))
    wy_p = np.zeros((nyp, nxp))
    wx_p[pad : pad + ny, pad : pad + nx] = np.where(free, drift[..., 0], 0.0)
    wy_p[pad : pad + ny, pad : pad + nx] = np.where(free, drift[..., 1], 0.0)
    # line-of-sight tests only where a blocked cell is near enough to cut an update segment;
    # the grid's outer edge needs none (the rectangle is convex)
    nl_p = np.zeros((nyp, nxp), dtype=np.uint8)
    if not free.all():
        from scipy.ndimage import distance_transform_edt

        dist = distance_transform_edt(free)
        nl_p[pad : pad + ny, pad : pad + nx] = dist <= rad + 1.5
    src = (iy + pad) * nxp + (ix + pad)
    t = _oum_kernel(
        free_p.ravel(),
        wx_p.ravel(),
        wy_p.ravel(),
        nl_p.ravel(),
        src,
        nxp,
        float(grid.h),
        speed,
        odx,
        ody,
        float(rad * rad),
    )
    values = np.ascontiguousarray(t.reshape(nyp, nxp)[pad : pad + ny, pad : pad + nx])
    values[~free] = np.inf
    return make_field(values, (iy, ix), grid, drift, speed)


def _check_near_front_memory(ny: int, nx: int, rc: int) -> None:
    """Refuse, before allocating, a near front whose arrays would not fit (exit 2, not OOM).

    The grid is padded by ``rc + 2`` cells on each side, about 40 bytes per padded cell
    (masks, drift, values, heap); the disc of offsets takes about 40 bytes per square cell.
    ``rc`` grows like ``sqrt(2) (1 + cap) / (1 - cap)`` with the wind cap.
    """

    side = 2.0 * rc + 1.0
    padded = (ny + 2.0 * (rc + 2)) * (nx + 2.0 * (rc + 2))
    check_memory(
        40.0 * padded + 40.0 * side * side,
        what=f"the OUM near front (radius {rc} cells)",
        key="model.wind_cap",
    )


def solve_drift(free, drift, speed, grid, target_cell, *, radius_factor=1.0):
    """Minimum arrival time under any drift field: the public name of :func:`solve_oum`.

    See :func:`solve_oum` for the parameters; ``drift`` need not come from cameras.
    """
    return solve_oum(free, drift, speed, grid, target_cell, radius_factor=radius_factor)
