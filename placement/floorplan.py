"""Floor plans to masks: polygon rasterisation, polygon sanity checks and image floor plans.

Conventions (docs/model.md §2)
----------------------------
A cell is *blocked* when its centre lies inside an obstacle polygon. Inside means the
even-odd rule, so any simple polygon works, convex or not, listed clockwise or
counter-clockwise. A centre **on** a polygon's boundary (within ``1e-9 h``) counts as inside:
a wall drawn along a row of cell centres then blocks that row, instead of depending on
round-off in which side of the edge the centre falls. Several polygons are combined by
union (overlapping obstacles do not cancel out).

A blocked cell is *opaque* unless every obstacle that blocks it is glass
(``see_through = True``): glass stops walking, not sight.

Image floor plans: the image is stretched over the whole region, and each cell takes the
pixel under its centre (image row 0 is the top edge, ``y = ymax``; column 0 is ``x = xmin``).
The pixel's luminance in ``[0, 1]`` (Pillow's ``"L"`` conversion, ITU-R 601-2 luma, divided by
255; 16-bit grey images divided by 65535; transparent pixels are composited onto white) is
*dark* when it is below ``threshold``. Dark cells are blocked and opaque.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from .grid import Grid
from .io import check_memory

__all__ = [
    "load_image_mask",
    "point_in_polygon",
    "polygon_self_intersects",
    "rasterize_polygons",
]

# Relative tolerance, in cells, for "on the boundary" (the 1e-9 h used throughout docs/model.md).
_BOUNDARY_TOL = 1e-9


def _as_vertices(polygon) -> np.ndarray:
    v = np.asarray(polygon, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3:
        raise ValueError("a polygon needs an array of at least 3 (x, y) vertices")
    return v


def point_in_polygon(x, y, polygon, *, tol: float = 0.0) -> np.ndarray:
    """Even-odd point-in-polygon test, vectorised over the points.

    Parameters
    ----------
    x, y
        Point coordinates (arrays of one shape, or scalars).
    polygon
        ``(k, 2)`` vertices, ``k >= 3``; the closing edge is implied.
    tol
        Points within this distance of the boundary count as inside.

    Returns
    -------
    numpy.ndarray
        Boolean array with the broadcast shape of ``x`` and ``y``.
    """
    v = _as_vertices(polygon)
    px, py = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
    inside = np.zeros(px.shape, dtype=bool)
    on_edge = np.zeros(px.shape, dtype=bool)
    ax, ay = v[:, 0], v[:, 1]
    bx, by = np.roll(ax, -1), np.roll(ay, -1)
    tol2 = tol * tol
    for i in range(v.shape[0]):
        x0, y0, x1, y1 = ax[i], ay[i], bx[i], by[i]
        # Half-open crossing rule (y0 > py) != (y1 > py): each vertex is counted once,
        # so rays through vertices give the right parity.
        straddle = (y0 > py) != (y1 > py)
        if np.any(straddle):
            with np.errstate(divide="ignore", invalid="ignore"):
                xint = x0 + (py - y0) * (x1 - x0) / (y1 - y0)
            inside ^= straddle & (px < xint)
        # Distance to the segment, for the on-boundary rule.
        dx, dy = x1 - x0, y1 - y0
        len2 = dx * dx + dy * dy
        if len2 > 0.0:
            t = np.clip(((px - x0) * dx + (py - y0) * dy) / len2, 0.0, 1.0)
        else:
            t = np.zeros(px.shape)
        ex = px - (x0 + t * dx)
        ey = py - (y0 + t * dy)
        on_edge |= ex * ex + ey * ey <= tol2
    return inside | on_edge


def _polygon_mask(grid: Grid, vertices: np.ndarray) -> np.ndarray:
    """Cells of ``grid`` whose centre is inside or on ``vertices`` (bounding-box restricted).

    The same answer as :func:`point_in_polygon` on the cell centres with ``tol = 1e-9 h``,
    in ``O(k + cells + crossings)`` instead of ``O(k * cells)``: the crossing parity is
    counted per row of centres (each edge only meets the rows it spans), and the
    on-boundary rule only looks at the centres next to each edge.
    """
    h = grid.cell
    tol = _BOUNDARY_TOL * h
    mask = np.zeros(grid.shape, dtype=bool)
    lo = vertices.min(axis=0) - tol
    hi = vertices.max(axis=0) + tol
    # Centres xmin + (i + 0.5) h within [lo, hi]; one extra cell either side absorbs round-off.
    ix0 = max(int(np.floor((lo[0] - grid.xmin) / h - 0.5)) - 1, 0)
    ix1 = min(int(np.ceil((hi[0] - grid.xmin) / h - 0.5)) + 1, grid.nx - 1)
    iy0 = max(int(np.floor((lo[1] - grid.ymin) / h - 0.5)) - 1, 0)
    iy1 = min(int(np.ceil((hi[1] - grid.ymin) / h - 0.5)) + 1, grid.ny - 1)
    if ix0 > ix1 or iy0 > iy1:
        return mask
    xs = grid.xmin + (np.arange(ix0, ix1 + 1) + 0.5) * h
    ys = grid.ymin + (np.arange(iy0, iy1 + 1) + 0.5) * h
    inside = _crossing_parity(xs, ys, vertices)
    _mark_boundary(inside, xs, ys, vertices, tol)
    mask[iy0 : iy1 + 1, ix0 : ix1 + 1] = inside
    return mask


# (edge, row) or (edge, column) pairs handled at once: bounds the temporary arrays
_PAIR_BLOCK = 1 << 21


def _edge_spans(lo_idx: np.ndarray, hi_idx: np.ndarray):
    """Blocks of ``(edge, index)`` pairs for ``index in range(lo_idx[e], hi_idx[e])``."""
    n = np.maximum(hi_idx - lo_idx, 0)
    edges = np.flatnonzero(n)
    start = 0
    while start < edges.size:
        counts = np.cumsum(n[edges[start:]])
        stop = start + max(1, int(np.searchsorted(counts, _PAIR_BLOCK, side="right")))
        sel = edges[start:stop]
        e = np.repeat(sel, n[sel])
        first = np.repeat(np.cumsum(n[sel]) - n[sel], n[sel])
        yield e, lo_idx[e] + (np.arange(e.size) - first)
        start = stop


def _crossing_parity(xs: np.ndarray, ys: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Even-odd rule on the lattice ``xs x ys``, with :func:`point_in_polygon`'s crossing rule."""
    ax, ay = v[:, 0], v[:, 1]
    bx, by = np.roll(ax, -1), np.roll(ay, -1)
    # half-open rule (y0 > py) != (y1 > py): the rows with min(y0, y1) <= py < max(y0, y1)
    lo_idx = np.searchsorted(ys, np.minimum(ay, by), side="left")
    hi_idx = np.searchsorted(ys, np.maximum(ay, by), side="left")
    counts = np.zeros((ys.size, xs.size + 1), dtype=np.int32)
    for e, row in _edge_spans(lo_idx, hi_idx):
        py = ys[row]
        x0, y0, x1, y1 = ax[e], ay[e], bx[e], by[e]
        xint = x0 + (py - y0) * (x1 - x0) / (y1 - y0)
        # the centres with px < xint are the first `col` ones of the row: toggled
        col = np.searchsorted(xs, xint, side="left")
        np.add.at(counts, (row, col), 1)
    below = np.cumsum(counts, axis=1)  # crossings with col <= j, for centre j
    total = below[:, -1:]
    return ((total - below[:, :-1]) & 1).astype(bool)


def _mark_boundary(inside: np.ndarray, xs, ys, v: np.ndarray, tol: float) -> None:
    """Set the centres within ``tol`` of an edge (the test of :func:`point_in_polygon`)."""
    h = xs[1] - xs[0] if xs.size > 1 else (ys[1] - ys[0] if ys.size > 1 else 1.0)
    ax, ay = v[:, 0], v[:, 1]
    bx, by = np.roll(ax, -1), np.roll(ay, -1)
    flat = np.abs(bx - ax) >= np.abs(by - ay)  # walk mostly-horizontal edges by column
    for walk_x in (True, False):
        sel = np.flatnonzero(flat if walk_x else ~flat)
        if sel.size == 0:
            continue
        u0, u1 = (ax, bx) if walk_x else (ay, by)
        w0, w1 = (ay, by) if walk_x else (ax, bx)
        us, ws = (xs, ys) if walk_x else (ys, xs)
        lo_idx = np.zeros(v.shape[0], dtype=np.int64)
        hi_idx = np.zeros(v.shape[0], dtype=np.int64)
        lo_idx[sel] = np.searchsorted(us, np.minimum(u0, u1)[sel] - tol, side="left")
        hi_idx[sel] = np.searchsorted(us, np.maximum(u0, u1)[sel] + tol, side="right")
        for e, iu in _edge_spans(lo_idx, hi_idx):
            pu = us[iu]
            du = u1[e] - u0[e]
            with np.errstate(divide="ignore", invalid="ignore"):
                frac = np.where(du != 0, (pu - u0[e]) / du, 0.0)
            wline = w0[e] + np.clip(frac, 0.0, 1.0) * (w1[e] - w0[e])
            near = np.rint((wline - ws[0]) / h).astype(np.int64)
            for off in (-1, 0, 1):
                iw = near + off
                ok = (iw >= 0) & (iw < ws.size)
                ee, iuu, iww = e[ok], iu[ok], iw[ok]
                px, py = (us[iuu], ws[iww]) if walk_x else (ws[iww], us[iuu])
                x0, y0, x1, y1 = ax[ee], ay[ee], bx[ee], by[ee]
                dx, dy = x1 - x0, y1 - y0
                len2 = dx * dx + dy * dy
                with np.errstate(divide="ignore", invalid="ignore"):
                    t = np.clip(((px - x0) * dx + (py - y0) * dy) / len2, 0.0, 1.0)
                t = np.where(len2 > 0, t, 0.0)
                ex = px - (x0 + t * dx)
                ey = py - (y0 + t * dy)
                hit = ex * ex + ey * ey <= tol * tol
                rows, cols = (iww, iuu) if walk_x else (iuu, iww)
                inside[rows[hit], cols[hit]] = True


def rasterize_polygons(grid: Grid, obstacles: Iterable) -> tuple[np.ndarray, np.ndarray]:
    """Blocked and opaque masks of a set of obstacle polygons.

    Parameters
    ----------
    grid
        The grid to rasterise onto.
    obstacles
        Iterable of objects with ``.polygon`` (``(k, 2)`` vertices) and optional
        ``.see_through`` (e.g. :class:`placement.scenario.Obstacle`), or plain vertex arrays
        (treated as opaque).

    Returns
    -------
    blocked, opaque
        ``(ny, nx)`` boolean arrays. A cell is blocked when its centre is inside or on the
        boundary of any polygon; opaque when it is inside or on a polygon that is not glass.
    """
    blocked = np.zeros(grid.shape, dtype=bool)
    opaque = np.zeros(grid.shape, dtype=bool)
    for ob in obstacles:
        vertices = _as_vertices(getattr(ob, "polygon", ob))
        m = _polygon_mask(grid, vertices)
        blocked |= m
        if not bool(getattr(ob, "see_through", False)):
            opaque |= m
    return blocked, opaque


def polygon_self_intersects(vertices) -> bool:
    """Whether a closed polygon is not simple, in ``O(k log k)`` for ``k`` vertices.

    Reported as self-intersecting: two non-adjacent edges that cross properly (each one's
    interior meets the other's), and any two edges, adjacent or not, that overlap along a
    segment of positive length (collinear overlap, e.g. a spike that doubles back, or all
    vertices on one line). Non-adjacent edges that merely touch at a single point (a vertex
    on another edge, or a vertex visited twice) are *not* reported: the even-odd rule still
    gives such a polygon a well-defined inside.

    Only pairs of edges that come within the test's tolerance of each other can meet, so a
    spatial index (shapely's STRtree, a packed R-tree) lists those pairs and the exact test
    runs on them alone. For a simple polygon they are the adjacent pairs plus a few near
    ones; for one that is not, the pairs are examined in blocks and the first crossing ends
    the search, so neither time nor memory grows like ``k^2``.

    Parameters
    ----------
    vertices
        ``(k, 2)`` vertices, ``k >= 3``; the closing edge is implied.

    Returns
    -------
    bool
    """
    v = _as_vertices(vertices)
    if v.shape[0] <= _SMALL_POLYGON:
        # every pair is cheaper than building an index (and needs no shapely import)
        return polygon_self_intersects_bruteforce(v)
    return _self_intersects_indexed(v)


# up to this many vertices the O(k^2) pairs (about 2000) beat the spatial index
_SMALL_POLYGON = 64


def _self_intersects_indexed(v: np.ndarray) -> bool:
    """:func:`polygon_self_intersects` through the STRtree, for any ``k``."""
    scale = float(np.ptp(v, axis=0).max())
    if scale == 0.0:
        return True  # every vertex at one point: no area at all
    import shapely  # lazily: only large polygons need it

    k = v.shape[0]
    b = np.roll(v, -1, axis=0)
    edges = shapely.linestrings(np.stack([v, b], axis=1))
    length = np.hypot(*(b - v).T)
    eps = _orient_eps(scale)
    # a pair the exact test can flag is within eps / length of each other (collinear within
    # the area tolerance) or touching; never search closer than 1e-9 of the polygon's size
    reach = np.maximum(eps / np.maximum(length, 1e-300), 1e-9 * scale)
    reach = np.minimum(reach, 2.0 * scale)
    tree = shapely.STRtree(edges)
    block = max(1, 2**16 // max(1, int(math.log2(k + 1))))
    for lo in range(0, k, block):
        hi = min(k, lo + block)
        src, dst = tree.query(edges[lo:hi], predicate="dwithin", distance=reach[lo:hi])
        ei = src.astype(np.int64) + lo
        ej = dst.astype(np.int64)
        keep = ei < ej
        if np.any(keep) and _pairs_intersect(v, ei[keep], ej[keep], scale):
            return True
    return False


def _orient_eps(scale: float) -> float:
    # orientation values are areas; compared against a tolerance scaled to the polygon
    return 1e-12 * scale * scale


def _pairs_intersect(v: np.ndarray, ei: np.ndarray, ej: np.ndarray, scale: float) -> bool:
    """The exact test of :func:`polygon_self_intersects` on the edge pairs ``ei < ej``."""
    k = v.shape[0]
    a = v
    b = np.roll(v, -1, axis=0)
    d = b - a
    eps = _orient_eps(scale)

    def orient(p, q, r):
        # sign of cross(q - p, r - p), with broadcasting over edge pairs
        val = (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (
            r[..., 0] - p[..., 0]
        )
        return np.where(np.abs(val) <= eps, 0, np.sign(val)).astype(np.int8)

    adjacent = (ej == ei + 1) | ((ei == 0) & (ej == k - 1))
    A, B, C, D = a[ei], b[ei], a[ej], b[ej]
    o1 = orient(A, B, C)
    o2 = orient(A, B, D)
    o3 = orient(C, D, A)
    o4 = orient(C, D, B)
    proper = (o1 * o2 < 0) & (o3 * o4 < 0) & ~adjacent
    if np.any(proper):
        return True
    # Collinear overlap: both segments on one line, and their projections onto it overlap by
    # more than a touching point.
    collinear = (o1 == 0) & (o2 == 0) & (o3 == 0) & (o4 == 0)
    if np.any(collinear):
        dI = d[ei][collinear]
        n2 = np.einsum("ij,ij->i", dI, dI)
        ok = n2 > 0
        if np.any(~ok):
            return True  # zero-length edge collinear with another: degenerate
        tC = np.einsum("ij,ij->i", C[collinear] - A[collinear], dI) / n2
        tD = np.einsum("ij,ij->i", D[collinear] - A[collinear], dI) / n2
        lo = np.maximum(np.minimum(tC, tD), 0.0)
        hi = np.minimum(np.maximum(tC, tD), 1.0)
        length = (hi - lo) * np.sqrt(n2)
        if np.any(length > 1e-9 * scale):
            return True
    return False


def polygon_self_intersects_bruteforce(vertices) -> bool:
    """The same answer as :func:`polygon_self_intersects` from every pair of edges, ``O(k^2)``.

    A reference for tests; use :func:`polygon_self_intersects`.
    """
    v = _as_vertices(vertices)
    scale = float(np.ptp(v, axis=0).max())
    if scale == 0.0:
        return True
    ei, ej = np.triu_indices(v.shape[0], 1)
    return _pairs_intersect(v, ei.astype(np.int64), ej.astype(np.int64), scale)


def load_image_mask(path, grid: Grid, threshold: float = 0.5) -> np.ndarray:
    """Dark cells of an image floor plan (see the module docstring for the mapping).

    Parameters
    ----------
    path
        Image file readable by Pillow (PNG, BMP, ...), or a binary file object.
    grid
        The grid the image is stretched over.
    threshold
        Luminance in ``[0, 1]`` below which a pixel is dark.

    Returns
    -------
    numpy.ndarray
        ``(ny, nx)`` boolean array, True where the cell centre's pixel is dark.

    Raises
    ------
    FileNotFoundError
        The file does not exist.
    OSError
        Pillow cannot read it.
    """
    from PIL import Image  # lazily: only image floor plans need Pillow


    source = path if hasattr(path, "read") else Path(path)
    with Image.open(source) as img:
        # the header gives the size: refuse a decompression bomb before decoding it (the
        # luminance array is float64, and a conversion may hold two more copies)
        width, height = img.size
        check_memory(float(width) * height * 8 * 3, what=f"a {width} x {height} image")
        img.load()
        lum = _luminance(img)
    height, width = lum.shape
    # Pixel under each cell centre: fractions of the region, scaled to pixels, floored.
    fx = (grid.xc - grid.xmin) / (grid.xmax - grid.xmin)
    fy = (grid.ymax - grid.yc) / (grid.ymax - grid.ymin)
    cols = np.clip(np.floor(fx * width).astype(np.intp), 0, width - 1)
    rows = np.clip(np.floor(fy * height).astype(np.intp), 0, height - 1)
    sampled = lum[np.ix_(rows, cols)]  # (ny, nx): row iy of the grid is y = yc[iy]
    return np.ascontiguousarray(sampled < threshold)


def _luminance(img) -> np.ndarray:
    """Luminance in ``[0, 1]`` as a float array ``(height, width)``."""
    from PIL import Image

    mode = img.mode
    if mode.startswith("I;16"):
        return np.asarray(img, dtype=np.float64) / 65535.0
    if mode == "F":
        return np.asarray(img, dtype=np.float64)
    if mode == "I":
        return np.asarray(img, dtype=np.float64) / 65535.0
    if "A" in mode or (mode == "P" and "transparency" in img.info):
        # A transparent pixel is background, not wall: composite onto white.
        rgba = img.convert("RGBA")
        white = Image.new("RGBA", rgba.size, (255, 255, 255, 255))
        img = Image.alpha_composite(white, rgba)
    return np.asarray(img.convert("L"), dtype=np.float64) / 255.0
