"""Randers fast marching with adaptive stencils: the fast headwind solver (docs/model.md §5).

The arrival time under ``dx/dt = V a + W(x)``, ``|a| = 1``, is the distance of the Randers
metric ``tau_x(p) = (sqrt(<p,W>^2 + (V^2 - |W|^2) |p|^2) - <p,W>) / (V^2 - |W|^2)``. The
ordered upwind method (:mod:`placement.hj.oum`, kept as the reference) updates a node from its
whole near front, a disc of radius ``Gamma h_max``; with ``|W|/V = 0.9`` that disc holds
thousands of nodes. Here each node instead owns a small stencil of lattice vectors built for
its own metric, as in Mirebeau's fast marching with adaptive stencils:

* start from the 8-neighbour cycle and insert the Stern-Brocot mediant ``u + v`` between two
  consecutive vectors while (a) ``max(|u+v|_inf) <= order`` (a base accuracy: longer levers,
  smaller interpolation error), or (b) the wavefront normals ``grad tau(u)`` and
  ``grad tau(v)`` differ by more than ``angle`` (resolve strongly curved parts of the unit
  ball), or (c) the pair is not ``tau``-acute: ``<grad tau(u), v> >= 0`` and
  ``<grad tau(v), u> >= 0``. (c) is what makes the scheme causal: the two-point update from
  the simplex ``(x, x+u, x+v)`` then never falls below either vertex value, so nodes can be
  accepted in increasing order, one pass, like Dijkstra.
* Zero drift (most of a plan: the drift vanishes outside camera scopes) gets the isotropic
  stencil; only cells inside scopes pay for anisotropy, and only as much as their own
  ``|W|/V`` needs (the local ratio, not the global cap).
* The update is the same closed-form semi-Lagrangian two-point rule as the OUM's
  (:func:`placement.hj.oum.two_point_update`); when ``y`` is accepted only the nodes whose stencil
  holds ``y`` are updated, through the two simplices that have ``y`` as a vertex (reverse
  stencils, built once per solve).
* Obstacles: consecutive stencil vectors have determinant 1, so the triangle ``(x, x+u, x+v)``
  holds no lattice point but its vertices; a blocked cell's square meets the triangle only if
  it meets one of its three edges. Each edge is checked once, at build time, with the OUM's
  supercover line of sight (only for nodes near an obstacle), so the marching loop does no
  geometry at all.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .oum import (
    check_headwind_inputs,
    edge_tau,
    heap_down,
    heap_up,
    make_field,
    segment_clear,
    two_point_update,
)

__all__ = ["RANDERS_DEFAULTS", "solve_randers", "stencil_of"]

#: default stencil parameters: measured on the constant-wind benchmark (benchmarks/bench_oum.py)
#: as the cheapest pair within the OUM's accuracy at |W|/V = 0.9
RANDERS_DEFAULTS = {"order": 2, "angle": 12.0}

# the 8-neighbour cycle, counter-clockwise from +x
_B8X = np.array([1, 1, 0, -1, -1, -1, 0, 1], dtype=np.int64)
_B8Y = np.array([0, 1, 1, 1, 0, -1, -1, -1], dtype=np.int64)

_MAXDEPTH = 60  # Stern-Brocot depth cap per base pair (never reached below |W|/V = 0.99)


@njit(cache=True, inline="always")
def _refine(ux, uy, vx, vy, wx, wy, al, order, cmin):
    # True when the mediant u + v must be inserted between u and v (see the module docstring)
    if max(abs(ux + vx), abs(uy + vy)) <= order:
        return True
    uw = ux * wx + uy * wy
    vw = vx * wx + vy * wy
    su = math.sqrt(uw * uw + al * (ux * ux + uy * uy))
    sv = math.sqrt(vw * vw + al * (vx * vx + vy * vy))
    uv = ux * vx + uy * vy
    # tau-acuteness: al * <grad tau(u), v> = (uw vw + al <u,v>) / su - vw, and symmetrically
    if uw * vw + al * uv < vw * su or uw * vw + al * uv < uw * sv:
        return True
    gux = (uw * wx + al * ux) / su - wx
    guy = (uw * wy + al * uy) / su - wy
    gvx = (vw * wx + al * vx) / sv - wx
    gvy = (vw * wy + al * vy) / sv - wy
    return gux * gvx + guy * gvy < cmin * math.sqrt(
        (gux * gux + guy * guy) * (gvx * gvx + gvy * gvy)
    )


@njit(cache=True)
def _stencil(wx, wy, al, order, cmin, outx, outy):
    # the refined cycle, counter-clockwise, written to outx/outy; returns its length
    n = 0
    cap = outx.size
    stx = np.empty(_MAXDEPTH + 2, np.int64)
    sty = np.empty(_MAXDEPTH + 2, np.int64)
    for j in range(8):
        j2 = (j + 1) % 8
        cx = _B8X[j]
        cy = _B8Y[j]
        top = 0
        stx[0] = _B8X[j2]
        sty[0] = _B8Y[j2]
        # depth-first over the Stern-Brocot tree between two base vectors: the stack holds the
        # right ends still to visit, cx/cy the left end; emit left ends in order
        while top >= 0:
            tx = stx[top]
            ty = sty[top]
            if (
                top < _MAXDEPTH
                and n + top + 2 < cap
                and _refine(cx, cy, tx, ty, wx, wy, al, order, cmin)
            ):
                top += 1
                stx[top] = cx + tx
                sty[top] = cy + ty
            else:
                outx[n] = cx
                outy[n] = cy
                n += 1
                cx = tx
                cy = ty
                top -= 1
    return n


@njit(cache=True)
def _stencils(wx, wy, speed, order, cmin, cap):
    """Stencils of the given drift vectors (CSR) and a 64-bit hash of each one's shape."""
    m = wx.size
    bufx = np.empty(cap, np.int64)
    bufy = np.empty(cap, np.int64)
    start = np.zeros(m + 1, np.int64)
    size = max(64, 16 * m)
    sx = np.empty(size, np.int64)
    sy = np.empty(size, np.int64)
    hsh = np.empty(m, np.int64)
    for i in range(m):
        al = speed * speed - wx[i] * wx[i] - wy[i] * wy[i]
        c = _stencil(wx[i], wy[i], al, order, cmin, bufx, bufy)
        e = start[i]
        if e + c > size:  # grow by doubling: one pass, no second stencil computation
            size = max(2 * size, e + c)
            nx_ = np.empty(size, np.int64)
            ny_ = np.empty(size, np.int64)
            nx_[:e] = sx[:e]
            ny_[:e] = sy[:e]
            sx = nx_
            sy = ny_
        hv = np.int64(c)
        for k in range(c):
            sx[e + k] = bufx[k]
            sy[e + k] = bufy[k]
            # wrapping polynomial hash; shapes sharing a hash are compared in full later
            hv = hv * np.int64(1000003) + np.int64(bufx[k] * 4099 + bufy[k])
        hsh[i] = hv
        start[i + 1] = e + c
    return start, sx[: start[m]], sy[: start[m]], hsh


@njit(cache=True)
def _nl_flags(free, shape, nlidx, nxp, tstart, tsx, tsy, nflag):
    """Visibility of each stencil vertex and simplex edge, for the nodes near an obstacle."""
    vis = np.zeros(nflag, np.uint8)
    seg = np.zeros(nflag, np.uint8)
    for p in range(free.size):
        f0 = nlidx[p]
        if f0 < 0:
            continue
        s = shape[p]
        s0 = tstart[s]
        c = tstart[s + 1] - s0
        for k in range(c):
            y = p + tsy[s0 + k] * nxp + tsx[s0 + k]
            if free[y] and segment_clear(free, nxp, p, y):
                vis[f0 + k] = 1
        for k in range(c):
            k2 = k + 1 if k + 1 < c else 0
            if vis[f0 + k] and vis[f0 + k2]:
                y = p + tsy[s0 + k] * nxp + tsx[s0 + k]
                z = p + tsy[s0 + k2] * nxp + tsx[s0 + k2]
                if segment_clear(free, nxp, y, z):
                    seg[f0 + k] = 1
    return vis, seg


@njit(cache=True)
def _shape_table(ust, usx, usy, rep, sinv):
    """One stencil per shape (CSR), and whether every drift's stencil equals its shape's."""
    ns = rep.size
    tstart = np.zeros(ns + 1, np.int64)
    for s in range(ns):
        tstart[s + 1] = tstart[s] + ust[rep[s] + 1] - ust[rep[s]]
    tsx = np.empty(tstart[ns], np.int64)
    tsy = np.empty(tstart[ns], np.int64)
    for s in range(ns):
        r0 = ust[rep[s]]
        for k in range(tstart[s + 1] - tstart[s]):
            tsx[tstart[s] + k] = usx[r0 + k]
            tsy[tstart[s] + k] = usy[r0 + k]
    same = True
    for i in range(sinv.size):
        s = sinv[i]
        c = ust[i + 1] - ust[i]
        if c != tstart[s + 1] - tstart[s]:
            same = False
            break
        for k in range(c):
            if usx[ust[i] + k] != tsx[tstart[s] + k] or usy[ust[i] + k] != tsy[tstart[s] + k]:
                same = False
        if not same:
            break
    return tstart, tsx, tsy, same


@njit(cache=True)
def _reverse(free, shape, uni, nlidx, vis, nxp, tstart, tsx, tsy):
    """For nodes y whose neighbourhood mixes shapes: the (x, entry) pairs with y in x's stencil."""
    n = free.size
    rstart = np.zeros(n + 1, np.int64)
    for x in range(n):
        if not free[x]:
            continue
        s = shape[x]
        s0 = tstart[s]
        f0 = nlidx[x]
        for k in range(tstart[s + 1] - s0):
            y = x + tsy[s0 + k] * nxp + tsx[s0 + k]
            if free[y] and not uni[y] and (f0 < 0 or vis[f0 + k]):
                rstart[y + 1] += 1
    for y in range(n):
        rstart[y + 1] += rstart[y]
    rnode = np.empty(rstart[n], np.int32)
    rentry = np.empty(rstart[n], np.int32)
    fill = rstart[:n].copy()
    for x in range(n):
        if not free[x]:
            continue
        s = shape[x]
        s0 = tstart[s]
        f0 = nlidx[x]
        for k in range(tstart[s + 1] - s0):
            y = x + tsy[s0 + k] * nxp + tsx[s0 + k]
            if free[y] and not uni[y] and (f0 < 0 or vis[f0 + k]):
                rnode[fill[y]] = x
                rentry[fill[y]] = k
                fill[y] += 1
    return rstart, rnode, rentry


@njit(cache=True, inline="always")
def _relax(x, k, y, ty, tval, state, wx, wy, speed, h, nxp, s0, c, tsx, tsy, f0, seg):
    # value of x through the stencil vertex k (= y) and the two simplices around it
    ux = wx[x]
    uy = wy[x]
    al = speed * speed - ux * ux - uy * uy
    ax = tsx[s0 + k] * h
    ay = tsy[s0 + k] * h
    v = ty + edge_tau(ax, ay, ux, uy, al)
    k2 = k + 1 if k + 1 < c else 0
    if f0 < 0 or seg[f0 + k]:
        z = x + tsy[s0 + k2] * nxp + tsx[s0 + k2]
        if state[z] == 2:
            v2 = two_point_update(ax, ay, ty, tsx[s0 + k2] * h, tsy[s0 + k2] * h, tval[z], ux, uy, al)
            if v2 < v:
                v = v2
    k0 = k - 1 if k > 0 else c - 1
    if f0 < 0 or seg[f0 + k0]:
        z = x + tsy[s0 + k0] * nxp + tsx[s0 + k0]
        if state[z] == 2:
            v2 = two_point_update(ax, ay, ty, tsx[s0 + k0] * h, tsy[s0 + k0] * h, tval[z], ux, uy, al)
            if v2 < v:
                v = v2
    return v


@njit(cache=True)
def _march(free, wx, wy, src, nxp, h, speed, shape, uni, nlidx, vis, seg, tstart, tsx, tsy,
           rstart, rnode, rentry):
    """Fast marching from ``src`` over the adaptive stencils; returns the padded values."""
    n = free.size
    tval = np.full(n, np.inf)
    state = np.zeros(n, np.int8)  # 0 far, 1 considered, 2 accepted
    heap = np.empty(n, np.int64)
    pos = np.full(n, -1, np.int64)
    tval[src] = 0.0
    heap[0] = src
    pos[src] = 0
    hn = 1
    state[src] = 1
    while hn > 0:
        y = heap[0]
        hn -= 1
        if hn > 0:
            last = heap[hn]
            heap[0] = last
            pos[last] = 0
            heap_down(heap, pos, tval, 0, hn)
        pos[y] = -1
        state[y] = 2
        ty = tval[y]
        # the nodes x with y in their stencil: where every node within reach shares y's
        # stencil shape they are y - u for u in that shape; elsewhere y's reverse list
        if uni[y]:
            s = shape[y]
            s0 = tstart[s]
            c = tstart[s + 1] - s0
            for k in range(c):
                x = y - (tsy[s0 + k] * nxp + tsx[s0 + k])
                if free[x] == 0 or state[x] == 2:
                    continue
                f0 = nlidx[x]
                if f0 >= 0 and vis[f0 + k] == 0:
                    continue
                v = _relax(x, k, y, ty, tval, state, wx, wy, speed, h, nxp, s0, c, tsx, tsy,
                           f0, seg)
                if v < tval[x]:
                    tval[x] = v
                    if state[x] == 0:
                        state[x] = 1
                        heap[hn] = x
                        pos[x] = hn
                        hn += 1
                        heap_up(heap, pos, tval, hn - 1)
                    else:
                        heap_up(heap, pos, tval, pos[x])
        else:
            for r in range(rstart[y], rstart[y + 1]):
                x = rnode[r]
                if state[x] == 2:
                    continue
                k = rentry[r]
                s = shape[x]
                s0 = tstart[s]
                c = tstart[s + 1] - s0
                v = _relax(x, k, y, ty, tval, state, wx, wy, speed, h, nxp, s0, c, tsx, tsy,
                           nlidx[x], seg)
                if v < tval[x]:
                    tval[x] = v
                    if state[x] == 0:
                        state[x] = 1
                        heap[hn] = x
                        pos[x] = hn
                        hn += 1
                        heap_up(heap, pos, tval, hn - 1)
                    else:
                        heap_up(heap, pos, tval, pos[x])
    return tval


def stencil_of(wind, speed, *, order=RANDERS_DEFAULTS["order"], angle=RANDERS_DEFAULTS["angle"]):
    """The adaptive stencil for a constant drift ``wind`` (m/s): ``(k, 2)`` int lattice vectors.

    Counter-clockwise from ``+x``; consecutive vectors have determinant 1. For inspection and
    tests; the solver builds the same stencils inside its kernel.
    """
    wx, wy = float(wind[0]), float(wind[1])
    al = float(speed) ** 2 - wx * wx - wy * wy
    if not al > 0:
        raise ValueError("the drift must be slower than the own speed (|W| < V)")
    cap = 8 * (_MAXDEPTH + 2) * 4
    ox = np.empty(cap, np.int64)
    oy = np.empty(cap, np.int64)
    k = _stencil(wx, wy, al, int(order), math.cos(math.radians(float(angle))), ox, oy)
    return np.stack([ox[:k], oy[:k]], axis=1)


def solve_randers(
    free,
    drift,
    speed,
    grid,
    target_cell,
    *,
    order=RANDERS_DEFAULTS["order"],
    angle=RANDERS_DEFAULTS["angle"],
):
    """Minimum arrival time at ``target_cell`` under ``dx/dt = V a + W(x)``: adaptive stencils.

    Same problem, inputs and result type as :func:`placement.hj.oum.solve_oum` (the reference
    solver), with ``backend="randers"``; paths follow the characteristics the same way.

    Parameters
    ----------
    free, drift, speed, grid, target_cell
        As for :func:`placement.hj.oum.solve_oum`.
    order : int, optional
        Base stencil: every primitive lattice vector with ``max(|u_x|, |u_y|) <= order``
        (1: the 8 neighbours, 2: 16, 3: 32). Larger is more accurate and slower.
    angle : float, optional
        Degrees: refine the stencil until the wavefront normals of consecutive vectors differ
        by at most this (only matters where the drift is strong).

    Returns
    -------
    ValueField
    """
    order = int(order)
    angle = float(angle)
    if order < 1:
        raise ValueError(f"order must be >= 1, got {order}")
    if not (0.0 < angle <= 180.0):
        raise ValueError(f"angle must lie in (0, 180] degrees, got {angle!r}")
    free, drift, speed, (iy, ix), wmax = check_headwind_inputs(free, drift, speed, grid, target_cell)
    ny, nx = free.shape

    cap = 8 * (_MAXDEPTH + 2) * 4
    cmin = math.cos(math.radians(angle))
    # one stencil per distinct drift vector, then one table entry per distinct stencil shape
    # (zero drift everywhere outside the scopes: usually a handful of shapes)
    # (distinct rows via complex numbers: a 1-D sort, several times faster than axis=0)
    wc = drift[..., 0][free] + 1j * drift[..., 1][free]
    uw, winv = np.unique(wc, return_inverse=True)
    ust, usx, usy, uh = _stencils(
        np.ascontiguousarray(uw.real), np.ascontiguousarray(uw.imag), speed, order, cmin, cap
    )
    _, rep, sinv = np.unique(uh, return_index=True, return_inverse=True)
    sinv = np.ascontiguousarray(sinv.ravel(), dtype=np.int64)
    tstart, tsx, tsy, same = _shape_table(ust, usx, usy, rep.astype(np.int64), sinv)
    if not same:  # pragma: no cover - a 64-bit hash collision merged two shapes
        raise RuntimeError("stencil shape hash collision")
    lens = np.diff(tstart)
    reach = int(max(np.abs(tsx).max(), np.abs(tsy).max()))

    pad = reach + 1
    nxp, nyp = nx + 2 * pad, ny + 2 * pad
    inner = (slice(pad, pad + ny), slice(pad, pad + nx))
    free_p = np.zeros((nyp, nxp), dtype=np.uint8)
    free_p[inner] = free
    wx_p = np.zeros((nyp, nxp))
    wy_p = np.zeros((nyp, nxp))
    wx_p[inner] = np.where(free, drift[..., 0], 0.0)
    wy_p[inner] = np.where(free, drift[..., 1], 0.0)
    shape_c = np.full((ny, nx), -1, dtype=np.int64)
    shape_c[free] = sinv[winv.ravel()]
    shape_p = np.full((nyp, nxp), -1, dtype=np.int64)
    shape_p[inner] = shape_c
    from scipy import ndimage

    if rep.size == 1:
        uni_p = np.ones((nyp, nxp), dtype=np.uint8)
    else:
        big = np.where(shape_p >= 0, shape_p, rep.size)
        low = np.where(shape_p >= 0, shape_p, -1)
        w = 2 * reach + 1
        uni_p = (
            ndimage.minimum_filter(big, size=w, mode="constant", cval=rep.size)
            == ndimage.maximum_filter(low, size=w, mode="constant", cval=-1)
        ).astype(np.uint8)
    nlidx_p = np.full((nyp, nxp), -1, dtype=np.int64)
    if not free.all():
        # a stencil edge can only be cut by a blocked cell within reach (+ a half diagonal)
        near = free & (ndimage.distance_transform_edt(free) <= reach + 1.5)
        ln = lens[shape_c[near]]
        offs = np.concatenate([[0], np.cumsum(ln)[:-1]]) if ln.size else ln
        nlidx_p[inner][near] = offs
        nflag = int(ln.sum())
    else:
        nflag = 0
    free_f = free_p.ravel()
    shape_f = shape_p.ravel()
    nlidx_f = nlidx_p.ravel()
    vis, seg = _nl_flags(free_f, shape_f, nlidx_f, nxp, tstart, tsx, tsy, nflag)
    uni_f = uni_p.ravel()
    rstart, rnode, rentry = _reverse(free_f, shape_f, uni_f, nlidx_f, vis, nxp, tstart, tsx, tsy)
    src = (iy + pad) * nxp + (ix + pad)
    t = _march(
        free_f,
        wx_p.ravel(),
        wy_p.ravel(),
        src,
        nxp,
        float(grid.h),
        speed,
        shape_f,
        uni_f,
        nlidx_f,
        vis,
        seg,
        tstart,
        tsx,
        tsy,
        rstart,
        rnode,
        rentry,
    )
    values = np.ascontiguousarray(t.reshape(nyp, nxp)[pad : pad + ny, pad : pad + nx])
    values[~free] = np.inf
    f = make_field(values, (iy, ix), grid, drift, speed)
    f.backend = "randers"
    return f
