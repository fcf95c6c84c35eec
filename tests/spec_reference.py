"""An independent, slow, obviously-correct implementation of docs/model.md §2, §3, §4 and §6.

It shares no code with ``placement``: its own grid arithmetic, its own brute-force line of
sight (every opaque cell against every segment), its own graph built edge by edge and
solved with scipy. Tests compare the toolkit's command-line output against it, the way an
outside reviewer would.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

EPS = 1e-9


def centre(g, iy, ix):
    return (g["xmin"] + (ix + 0.5) * g["cell"], g["ymin"] + (iy + 0.5) * g["cell"])


def cell_of(g, x, y):
    ix = min(math.floor((x - g["xmin"]) / g["cell"]), g["nx"] - 1)
    iy = min(math.floor((y - g["ymin"]) / g["cell"]), g["ny"] - 1)
    return iy, ix


def inside_polygon(x, y, poly):
    """Even-odd rule; the test scenarios never put a centre on an edge."""
    inside = False
    n = len(poly)
    for i in range(n):
        x1, y1 = poly[i]
        x2, y2 = poly[(i + 1) % n]
        if (y1 > y) != (y2 > y):
            xc = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
            if xc > x:
                inside = not inside
    return inside


def masks(g, obstacles):
    blocked = np.zeros((g["ny"], g["nx"]), bool)
    opaque = np.zeros_like(blocked)
    for iy in range(g["ny"]):
        for ix in range(g["nx"]):
            x, y = centre(g, iy, ix)
            for ob in obstacles:
                if inside_polygon(x, y, ob["polygon"]):
                    blocked[iy, ix] = True
                    if not ob.get("see_through", False):
                        opaque[iy, ix] = True
    return blocked, opaque


def _segment_enters_box(p, q, lo, hi):
    """Liang-Barsky: does the open segment p-q pass through the open box with positive length?"""
    t0, t1 = 0.0, 1.0
    for k in range(2):
        d = q[k] - p[k]
        if abs(d) < 1e-300:
            if not (lo[k] < p[k] < hi[k]):
                return False
            continue
        a = (lo[k] - p[k]) / d
        b = (hi[k] - p[k]) / d
        if a > b:
            a, b = b, a
        t0 = max(t0, a)
        t1 = min(t1, b)
        if t0 >= t1:
            return False
    return t1 - t0 > 0


def visible(g, opaque, p, c):
    h = g["cell"]
    e = EPS * h
    for iy, ix in zip(*np.nonzero(opaque), strict=True):
        x0 = g["xmin"] + ix * h
        y0 = g["ymin"] + iy * h
        if _segment_enters_box(p, c, (x0 + e, y0 + e), (x0 + h - e, y0 + h - e)):
            return False
    return True


def scope(g, blocked, opaque, cam):
    x, y, heading, aperture, rng = cam
    out = np.zeros_like(blocked)
    own = cell_of(g, x, y)
    for iy in range(g["ny"]):
        for ix in range(g["nx"]):
            if blocked[iy, ix]:
                continue
            if (iy, ix) == own:
                out[iy, ix] = True
                continue
            cx, cy = centre(g, iy, ix)
            d = math.hypot(cx - x, cy - y)
            if d > rng + EPS * max(1.0, rng if math.isfinite(rng) else 1.0):
                continue
            if aperture < 360:
                ang = math.atan2(cy - y, cx - x)
                diff = (ang - math.radians(heading) + math.pi) % (2 * math.pi) - math.pi
                if abs(diff) > math.radians(aperture) / 2 + EPS:
                    continue
            if visible(g, opaque, (x, y), (cx, cy)):
                out[iy, ix] = True
    return out


def graph_values(g, blocked, v, eta, backend, target):
    ny, nx = blocked.shape
    h = g["cell"]
    moves = [(1, 0), (-1, 0), (0, 1), (0, -1)]
    if backend in ("dijkstra8", "dijkstra16"):
        moves += [(1, 1), (1, -1), (-1, 1), (-1, -1)]
    if backend == "dijkstra16":
        moves += [(1, 2), (2, 1), (-1, 2), (-2, 1), (1, -2), (2, -1), (-1, -2), (-2, -1)]
    rows, cols, w = [], [], []

    def free(iy, ix):
        return 0 <= iy < ny and 0 <= ix < nx and not blocked[iy, ix]

    for iy in range(ny):
        for ix in range(nx):
            if blocked[iy, ix]:
                continue
            for dx, dy in moves:
                jx, jy = ix + dx, iy + dy
                if not free(jy, jx):
                    continue
                if abs(dx) == 1 and abs(dy) == 1:
                    if not (free(iy, ix + dx) and free(iy + dy, ix)):
                        continue
                    length = h * math.sqrt(2.0)
                elif abs(dx) + abs(dy) == 3:
                    sx, sy = int(math.copysign(1, dx)), int(math.copysign(1, dy))
                    if abs(dx) == 1:
                        need = [(iy + sy, ix), (iy + sy, ix + sx)]
                    else:
                        need = [(iy, ix + sx), (iy + sy, ix + sx)]
                    if not all(free(a, b) for a, b in need):
                        continue
                    length = h * math.sqrt(5.0)
                else:
                    length = h
                rows.append(iy * nx + ix)
                cols.append(jy * nx + jx)
                w.append(length * (1 + eta * (v[iy, ix] + v[jy, jx]) / 2))
    m = coo_matrix((w, (rows, cols)), shape=(nx * ny, nx * ny)).tocsr()
    d = dijkstra(m, indices=target[0] * nx + target[1])
    return d.reshape(ny, nx)


def evaluate(g, obstacles, cameras, pairs, eta, backend):
    """Return (J, per-pair values, per-pair normalised) for the exposure model."""
    blocked, opaque = masks(g, obstacles)
    v = np.zeros(blocked.shape)
    for cam in cameras:
        v = np.maximum(v, scope(g, blocked, opaque, cam))
    vals, norms = [], []
    for s, t in pairs:
        sc, tc = cell_of(g, *s), cell_of(g, *t)
        d = graph_values(g, blocked, v, eta, backend, tc)
        vals.append(d[sc])
        a, b = centre(g, *sc), centre(g, *tc)
        norms.append(d[sc] / math.hypot(a[0] - b[0], a[1] - b[1]))
    return float(np.mean(norms)), vals, norms
