"""Backend ``fmm``: the continuous exposure eikonal ``|grad u| = 1 + eta v`` by fast marching."""

from __future__ import annotations

import math

import numpy as np

from ..grid import Grid
from ..paths import polyline_cells
from .field import ValueField

__all__ = ["R0_FRACTION", "STEP_FRACTION", "STOP_RADIUS", "descend", "solve_fmm"]

R0_FRACTION = 0.25
"""Radius of the initial front around the target centre, in cells. It stays inside the
target cell, where the slowness is the target cell's, so the time to cross it is known
exactly and is added back (see :func:`solve_fmm`)."""

STEP_FRACTION = 0.5
"""Descent step, in cells."""

STOP_RADIUS = 1.5
"""Descent stops this many cells from the target centre and joins it with a straight
segment: closer in, the discrete gradient points at the source only roughly and the path
would circle it."""


def solve_fmm(free, v, eta, grid: Grid, target_cell, *, order: int = 1) -> ValueField:
    """Solve ``|grad u| = 1 + eta v(x)`` from the target cell centre with scikit-fmm.

    Parameters
    ----------
    free
        ``(ny, nx)`` bool mask of walkable cells; blocked cells are masked out (impassable).
    v
        ``(ny, nx)`` visibility indicator (bool or float), constant per cell.
    eta
        Exposure weight, finite and ``>= 0``.
    grid
        The grid; nodes of the scheme are the cell centres.
    target_cell
        ``(iy, ix)`` of the (free) target.
    order
        ``1`` (default) or ``2``, the finite-difference stencil. Order 2 falls back to
        order 1 if scikit-fmm raises (it has had "negative discriminant" failures of its
        order-2 update next to very slow cells) or returns a plainly wrong value
        (non-positive away from the target, or below half the straight-line distance, a
        bound every true value respects since the slowness is at least 1); the order used
        is recorded in ``field.data["order"]``.

    Returns
    -------
    ValueField
        ``values`` is ``inf`` where blocked or unreachable; ``path`` descends the gradient.

    Notes
    -----
    Initialisation: the zero level set is the circle of radius ``r0 = R0_FRACTION * h``
    around the target centre, ``phi = |x - c_t| - r0``; scikit-fmm then measures the time
    from that circle, and ``r0 * (1 + eta v(target))`` (the exact time from the centre to the
    circle, which lies in the target cell) is added back, so ``u`` approximates the
    continuous value from the centre itself. The target's own value is set to 0.

    Why order 1 is the default although order 2 is more accurate. Measured (see
    ``tests/test_fmm.py``): against the Euclidean distance the maximum error converges
    with observed order 0.72-0.79 (order 1) and 1.0 (order 2; the point source caps it),
    and across a straight visibility edge order 2 is 5-10x more accurate. But the order-2
    scheme is not monotone and scikit-fmm's order-2 update is direction-biased next to
    blocks of slow cells: on camera scopes, adding a camera *lowered* an objective by
    about 1 %, and mirroring a plan with a random 0/1 mask changed values by up to 5 %.
    The objective compares fields of different layouts (``J0 <= J <= J1``, gain in
    ``[0, 1]``, "at most N" = "exactly N"), which needs a monotone scheme: order 1 is
    monotone (raising ``v`` never lowers ``u``) and mirror-symmetric to round-off. Use
    ``order=2`` for a single accurate field (plots, reference values) on plans whose
    scopes are large regions with straight edges, where it is symmetric to round-off too.
    Neither order matches the graph backends; only the continuous value is approximated.
    """
    import skfmm

    free = np.asarray(free, dtype=bool)
    v = np.asarray(v, dtype=np.float64)
    if free.shape != grid.shape or v.shape != grid.shape:
        raise ValueError(f"free and v must have the grid's shape {grid.shape}")
    eta = float(eta)
    if not (math.isfinite(eta) and eta >= 0.0):
        raise ValueError(f"eta must be finite and >= 0, got {eta!r}")
    if np.any(~np.isfinite(v[free])) or np.any(v[free] < 0):
        raise ValueError("v must be finite and >= 0 on free cells")
    ty, tx = (int(c) for c in target_cell)
    if not (0 <= ty < grid.ny and 0 <= tx < grid.nx):
        raise ValueError(f"target cell {target_cell!r} lies outside the grid")
    if not free[ty, tx]:
        raise ValueError(f"target cell {target_cell!r} is blocked")
    if order not in (1, 2):
        raise ValueError(f"order must be 1 or 2, got {order!r}")

    h = grid.h
    X, Y = grid.centres()
    cx, cy = grid.centre(ty, tx)
    dist = np.hypot(X - cx, Y - cy)
    r0 = R0_FRACTION * h
    phi = np.ma.MaskedArray(dist - r0, mask=~free)
    slowness = 1.0 + eta * v
    speed = 1.0 / slowness
    speed[~free] = 1.0  # masked anyway; keeps the array free of inf/nan

    def run(o: int) -> np.ndarray:
        t = skfmm.travel_time(phi, speed, dx=h, order=o)
        u = np.ma.filled(np.ma.masked_invalid(np.ma.asarray(t, dtype=np.float64)), np.inf)
        u = np.array(u, dtype=np.float64)
        u[~free] = np.inf
        u += r0 * slowness[ty, tx]
        u[ty, tx] = 0.0
        return u

    used = order
    if order == 1:
        u = run(1)
    else:
        try:
            u = run(2)
            ok = np.isfinite(u)
            ok[ty, tx] = False
            bad = bool(np.any(u[ok] <= 0.0) or np.any(u[ok] < 0.5 * dist[ok]))
        except RuntimeError:
            bad = True
        if bad:
            u = run(1)
            used = 1
    data = {"free": free, "v": v, "eta": eta, "order": used}
    return ValueField(u, (ty, tx), "fmm", grid, tracer=descend, data=data, copy=False)


# ---------------------------------------------------------------------- path extraction
def _gradient(u: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Gradient at the cell centres: central where both neighbours are finite, else one-sided."""

    def axis_grad(a: np.ndarray) -> np.ndarray:
        # differences along axis 1 of a
        g = np.zeros_like(a)
        fin = np.isfinite(a)
        left = np.full_like(a, np.inf)
        right = np.full_like(a, np.inf)
        left[:, 1:] = a[:, :-1]
        right[:, :-1] = a[:, 1:]
        fl = np.isfinite(left) & fin
        fr = np.isfinite(right) & fin
        both = fl & fr
        with np.errstate(invalid="ignore"):
            g[both] = (right[both] - left[both]) / (2.0 * h)
            only_r = fr & ~fl
            g[only_r] = (right[only_r] - a[only_r]) / h
            only_l = fl & ~fr
            g[only_l] = (a[only_l] - left[only_l]) / h
        return g

    gx = axis_grad(u)
    gy = axis_grad(u.T).T
    return gx, gy


class _Descent:
    """Gradient descent on one field (the gradient is computed once and cached)."""

    def __init__(self, field: ValueField):
        self.f = field
        self.g = field.grid
        self.u = field.values
        self.free = field.data["free"]
        self.gx, self.gy = _gradient(self.u, self.g.h)

    def direction(self, x: float, y: float):
        """Unit descent direction ``-grad u / |grad u|`` by bilinear interpolation, or None."""
        g = self.g
        fx = (x - g.xmin) / g.h - 0.5
        fy = (y - g.ymin) / g.h - 0.5
        i0 = min(max(math.floor(fx), 0), max(g.nx - 2, 0))
        j0 = min(max(math.floor(fy), 0), max(g.ny - 2, 0))
        tx = min(max(fx - i0, 0.0), 1.0)
        ty = min(max(fy - j0, 0.0), 1.0)
        sx = sy = wsum = 0.0
        for dj, wy in ((0, 1.0 - ty), (1, ty)):
            j = min(j0 + dj, g.ny - 1)
            for di, wx in ((0, 1.0 - tx), (1, tx)):
                i = min(i0 + di, g.nx - 1)
                w = wx * wy
                # blocked or unreachable centres carry no gradient: renormalise over the rest
                if w > 0.0 and math.isfinite(self.u[j, i]):
                    sx += w * self.gx[j, i]
                    sy += w * self.gy[j, i]
                    wsum += w
        if wsum == 0.0:
            return None
        n = math.hypot(sx, sy)
        if n == 0.0:
            return None
        return (-sx / n, -sy / n)

    def admissible(self, p, q) -> bool:
        """Whether segment p-q stays in the region and enters no blocked cell's interior."""
        g = self.g
        tol = 1e-9 * g.h
        if not (g.xmin - tol <= q[0] <= g.xmax + tol and g.ymin - tol <= q[1] <= g.ymax + tol):
            return False
        ca, cb, ln = polyline_cells(np.array([p, q]), g)
        if ln.size == 0:
            return True
        # along a shared edge only both sides blocked is a wall (walking along it is fine)
        blocked = ~self.free[ca[:, 0], ca[:, 1]] & ~self.free[cb[:, 0], cb[:, 1]]
        return not np.any(blocked & (ln > tol))

    def rk4(self, p, s):
        k1 = self.direction(*p)
        if k1 is None:
            return None
        k2 = self.direction(p[0] + 0.5 * s * k1[0], p[1] + 0.5 * s * k1[1]) or k1
        k3 = self.direction(p[0] + 0.5 * s * k2[0], p[1] + 0.5 * s * k2[1]) or k2
        k4 = self.direction(p[0] + s * k3[0], p[1] + s * k3[1]) or k3
        dx = (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0]) / 6.0
        dy = (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1]) / 6.0
        return (p[0] + s * dx, p[1] + s * dy)

    def value(self, p) -> float:
        iy, ix = self.g.cell_of(
            min(max(p[0], self.g.xmin), self.g.xmax), min(max(p[1], self.g.ymin), self.g.ymax)
        )
        return float(self.u[iy, ix])

    def discrete_step(self, cell):
        """The 8-neighbour (no corner cutting) with the smallest value below this cell's."""
        iy, ix = cell
        g = self.g
        best, bu = None, self.u[iy, ix]
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                jy, jx = iy + dy, ix + dx
                if (dx == 0 and dy == 0) or not (0 <= jy < g.ny and 0 <= jx < g.nx):
                    continue
                if not self.free[jy, jx]:
                    continue
                if dx and dy and not (self.free[iy, jx] and self.free[jy, ix]):
                    continue
                if self.u[jy, jx] < bu:
                    best, bu = (jy, jx), self.u[jy, jx]
        return best

    def trace(self, start_cell) -> np.ndarray:
        g = self.g
        h = g.h
        target = g.centre(*self.f.source)
        p = g.centre(*start_cell)
        pts = [p]
        step = STEP_FRACTION * h
        # each healthy step of h/2 lowers u by at least h/2 (slowness >= 1), so this bounds
        # the number of steps of a descent that is making progress
        budget = int(4.0 * self.u[start_cell] / step) + 4 * (g.nx + g.ny) + 16
        for _ in range(budget):
            if math.hypot(
                p[0] - target[0], p[1] - target[1]
            ) <= STOP_RADIUS * h and self.admissible(p, target):
                break
            q = None
            for s in (step, 0.5 * step, 0.25 * step):
                cand = self.rk4(p, s)
                if cand is not None and self.admissible(p, cand):
                    q = cand
                    break
            if q is None:
                # against a wall (or at a kink of u): fall back to one discrete move, via the
                # current cell's centre so that both segments stay in free cells
                cell = g.cell_of(min(max(p[0], g.xmin), g.xmax), min(max(p[1], g.ymin), g.ymax))
                if not self.free[cell]:
                    cell = start_cell
                nxt = self.discrete_step(cell)
                if nxt is None:
                    break
                c = g.centre(*cell)
                if c != p:
                    pts.append(c)
                q = g.centre(*nxt)
            pts.append(q)
            p = q
        else:
            # no convergence within the budget: finish with discrete descent from here
            cell = g.cell_of(*p)
            pts.append(g.centre(*cell))
            while cell != self.f.source:
                nxt = self.discrete_step(cell)
                if nxt is None:
                    break
                cell = nxt
                pts.append(g.centre(*cell))
        if pts[-1] != target:
            pts.append(target)
        return np.asarray(pts, dtype=np.float64)


def descend(field: ValueField, start_cell) -> np.ndarray:
    """Optimal path of an ``fmm`` field by descent along ``-grad u``.

    RK4 on the unit direction field ``-grad u/|grad u|`` (bilinear interpolation of the
    centred-difference gradient at the cell centres), fixed step ``STEP_FRACTION * h``,
    stopping within ``STOP_RADIUS * h`` of the target centre and joining it straight.
    A step that would enter a blocked cell's interior (checked exactly, segment against
    cells) is halved twice, then replaced by one discrete move to the best 8-neighbour
    (no corner cutting), so the path never crosses an obstacle.

    Parameters
    ----------
    field
        A field returned by :func:`solve_fmm`.
    start_cell
        ``(iy, ix)`` of a free cell with a finite value.

    Returns
    -------
    float64 array (k, 2)
        World points from the start cell centre to the target cell centre.
    """
    d = field._cache.get("descent")
    if d is None:
        d = _Descent(field)
        field._cache["descent"] = d
    return d.trace((int(start_cell[0]), int(start_cell[1])))
