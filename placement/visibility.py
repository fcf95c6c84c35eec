"""Camera scope with exact line of sight over the grid (docs/model.md §3), and a pose cache."""

from __future__ import annotations

import math
from collections import OrderedDict

import numpy as np
from numba import njit

from .camera import Camera
from .errors import PlacementInputError
from .grid import Grid

__all__ = ["ScopeCache", "footprint", "line_of_sight", "mask_box", "scope", "scope_reference"]

#: Relative tolerance of the range test: ``|c_q - p| <= range + RANGE_TOL * max(1, range)``.
RANGE_TOL = 1e-9
#: Angular tolerance of the sector test, in radians.
ANGLE_TOL = 1e-9
#: Depth, in units of ``h``, by which an opaque cell's square is shrunk before clipping:
#: a segment that enters a cell by less than this (grazing an edge or corner) is not occluded.
EDGE_TOL = 1e-9
# Margin (in cells) added when listing the rows a segment spans in one column strip. It only
# enlarges the candidate set, which the shrunk-square test then decides exactly, so any value
# well above round-off (1e-13 at 1000 cells) and below 1 - 2 * EDGE_TOL is correct.
_ROW_SLACK = 1e-7
# Columns per block in the summed-area skip of the strip walk (see _segment_clear).
_BLOCK = 8
# scope() builds the summed-area table (O(ny nx)) only when the range box holds more cells
# than this; below it the table would cost more than it saves. ScopeCache builds it once.
_SAT_MIN_CELLS = 4096


# ---------------------------------------------------------------------------- numba kernels
# All kernels work in grid units: u = (x - xmin) / h, v = (y - ymin) / h, so cell (j, i) is the
# unit square [i, i+1] x [j, j+1]. That makes the tolerances scale-free and keeps the
# coordinates small, so round-off stays far below EDGE_TOL even on large plans.


@njit(cache=True)
def _enters_interior(px, py, dx, dy, i, j, eps):
    """Whether segment ``P + t D, t in [0, 1]`` meets the square of cell (j, i) shrunk by eps
    in a piece of positive length (Liang-Barsky clip)."""
    t0 = 0.0
    t1 = 1.0
    # x slab
    lo = i + eps
    hi = i + 1.0 - eps
    if dx == 0.0:
        if px < lo or px > hi:
            return False
    else:
        ta = (lo - px) / dx
        tb = (hi - px) / dx
        if ta > tb:
            ta, tb = tb, ta
        if ta > t0:
            t0 = ta
        if tb < t1:
            t1 = tb
        if t1 <= t0:
            return False
    # y slab
    lo = j + eps
    hi = j + 1.0 - eps
    if dy == 0.0:
        if py < lo or py > hi:
            return False
    else:
        ta = (lo - py) / dy
        tb = (hi - py) / dy
        if ta > tb:
            ta, tb = tb, ta
        if ta > t0:
            t0 = ta
        if tb < t1:
            t1 = tb
    return t1 > t0


@njit(cache=True)
def _opaque_in(sat, j0, j1, i0, i1):
    """Number of opaque cells in rows j0..j1, columns i0..i1 (summed-area table ``sat``)."""
    return sat[j1 + 1, i1 + 1] - sat[j0, i1 + 1] - sat[j1 + 1, i0] + sat[j0, i0]


@njit(cache=True)
def _segment_clear(opaque, sat, use_sat, px, py, qx, qy, eps):
    """True when the open segment (P, Q) (grid units) enters the interior of no opaque cell.

    Walks the column strips the segment spans, from P's end towards Q's, and in each strip
    every row its y-interval touches, so every cell the segment could enter is tested; the walk
    starts at P so that the walls nearest the camera, the usual occluders, end it early. With
    ``use_sat`` the strips go in blocks of ``_BLOCK`` columns and a block whose bounding
    rectangle holds no opaque cell (summed-area table ``sat``) is skipped whole: long sight
    lines across open rooms then cost a few lookups instead of one per column.
    """
    ny, nx = opaque.shape
    dx = qx - px
    dy = qy - py
    if dx == 0.0 and dy == 0.0:
        return True
    xmin_s = min(px, qx)
    xmax_s = max(px, qx)
    # A column i can hold a positive-length piece only if i < xmax_s and i + 1 > xmin_s.
    ilo = math.floor(xmin_s)
    ihi = math.floor(xmax_s)
    if ilo < 0:
        ilo = 0
    if ihi > nx - 1:
        ihi = nx - 1
    if ilo > ihi:
        return True
    slope = dy / dx if dx != 0.0 else 0.0
    ncol = ihi - ilo + 1
    block = _BLOCK if use_sat else ncol
    nblock = (ncol + block - 1) // block
    for b in range(nblock):
        # Columns ia..ib of this block, in walking order (towards Q).
        if dx >= 0.0:
            ia = ilo + b * block
            ib = min(ia + block - 1, ihi)
        else:
            ib = ihi - b * block
            ia = max(ib - block + 1, ilo)
        if use_sat:
            if dx == 0.0:
                ya = py
                yb = qy
            else:
                ya = py + (max(xmin_s, float(ia)) - px) * slope
                yb = py + (min(xmax_s, float(ib + 1)) - px) * slope
            ylo = min(ya, yb) - _ROW_SLACK
            yhi = max(ya, yb) + _ROW_SLACK
            if yhi < 0.0 or ylo > ny:
                continue
            jlo = max(math.floor(ylo), 0)
            jhi = min(math.floor(yhi), ny - 1)
            if _opaque_in(sat, jlo, jhi, ia, ib) == 0:
                continue
        for k in range(ib - ia + 1):
            i = ia + k if dx >= 0.0 else ib - k
            if dx == 0.0:
                ya = py
                yb = qy
            else:
                ya = py + (max(xmin_s, float(i)) - px) * slope
                yb = py + (min(xmax_s, float(i + 1)) - px) * slope
            ylo = min(ya, yb) - _ROW_SLACK
            yhi = max(ya, yb) + _ROW_SLACK
            if yhi < 0.0 or ylo > ny:
                continue
            jlo = max(math.floor(ylo), 0)
            jhi = min(math.floor(yhi), ny - 1)
            nrow = jhi - jlo + 1
            for m in range(nrow):
                j = jlo + m if dy >= 0.0 else jhi - m
                if opaque[j, i] and _enters_interior(px, py, dx, dy, i, j, eps):
                    return False
    return True


@njit(cache=True)
def _scope_kernel(opaque, sat, free, fpar, ipar, out):
    """Fill ``out`` with the scope of a camera at (pu, pv) (grid units); see ``scope``.

    ``fpar = (pu, pv, ru, rtol, hrad, half, eps)``, ``ipar = (use_sat, all_dirs, own_j,
    own_i)``: packed, because on a small plan the call's argument handling would otherwise
    cost more than the scope.
    """
    _scope_fill(opaque, sat, free, fpar, ipar, out)


@njit(cache=True, inline="always")
def _miss_params(free, cam, gpar, fpar, ipar):
    """The checks of :func:`_check_camera` and the ``fpar`` / ``ipar`` of
    :func:`_scope_kernel` for ``cam`` (x, y, heading, aperture, range) on the grid ``gpar``
    (xmin, xmax, ymin, ymax, h): False, filling nothing, when the camera is not allowed."""
    ny, nx = free.shape
    xmin, xmax, ymin, ymax, h = gpar[0], gpar[1], gpar[2], gpar[3], gpar[4]
    x, y, hd, ap, rg = cam[0], cam[1], cam[2], cam[3], cam[4]
    if not math.isfinite(hd) or not (math.isfinite(ap) and ap >= 0.0) or not (rg >= 0.0):
        return False
    if not (math.isfinite(x) and math.isfinite(y)) or not (
        xmin <= x <= xmax and ymin <= y <= ymax
    ):
        return False
    ix = min(_floor_snapped_nb((x - xmin) / h), nx - 1)
    iy = min(_floor_snapped_nb((y - ymin) / h), ny - 1)
    if not free[iy, ix]:
        fu = (x - xmin) / h - ix
        fv = (y - ymin) / h - iy
        if EDGE_TOL < fu < 1.0 - EDGE_TOL and EDGE_TOL < fv < 1.0 - EDGE_TOL:
            return False
    fpar[0] = (x - xmin) / h
    fpar[1] = (y - ymin) / h
    fpar[2] = rg / h
    fpar[3] = RANGE_TOL * max(1.0, rg) / h if math.isfinite(rg) else 0.0
    fpar[4] = math.radians(hd % 360.0)
    fpar[5] = math.radians(ap) / 2.0 + ANGLE_TOL
    fpar[6] = EDGE_TOL
    ipar[0] = 1
    ipar[1] = 1 if ap >= 360.0 else 0
    ipar[2] = iy
    ipar[3] = ix
    return True


@njit(cache=True)
def _scope_miss_kernel(opaque, sat, free, cam, gpar, out, box):
    """The cache's miss in one call: the camera checked as :func:`_check_camera` checks it,
    then its scope filled as :func:`_scope_kernel` fills it.

    ``cam``: x, y, heading, aperture, range; ``gpar``: xmin, xmax, ymin, ymax, h; ``out``
    ``(ny, nx)`` zeros; ``box`` int64 (4,), set to the filled mask's bounding box (see
    :meth:`ScopeCache.box`). Returns False, filling nothing, when the camera is not allowed
    (a check of ``_check_camera`` fails: heading, aperture, range, outside the region,
    inside a blocked cell). The same arithmetic as the Python checks and
    ``_scope_checked``: the same cells and parameters, bit for bit (tested).
    """
    fpar = np.empty(7)
    ipar = np.empty(4, np.int64)
    if not _miss_params(free, cam, gpar, fpar, ipar):
        return False
    box[0], box[1], box[2], box[3] = _scope_fill(opaque, sat, free, fpar, ipar, out)
    return True


@njit(cache=True)
def _cells_miss_kernel(opaque, sat, free, cam, gpar, cells):
    """How many of the flat ``cells`` (repeats counted) the scope :func:`_scope_miss_kernel`
    fills holds, from those cells' own tests; -1 when the camera is not allowed, -2 when a
    cell lies outside the grid."""
    ny, nx = free.shape
    for q in cells:
        if not 0 <= q < ny * nx:
            return -2
    fpar = np.empty(7)
    ipar = np.empty(4, np.int64)
    if not _miss_params(free, cam, gpar, fpar, ipar):
        return -1
    n = 0
    for q in cells:
        if _scope_holds(opaque, sat, free, fpar, ipar, q // nx, q % nx):
            n += 1
    return n


@njit(cache=True)
def _floor_snapped_nb(f):
    # placement.grid._floor_snapped: an integer within 1e-9 counts as that integer
    n = np.rint(f)
    if abs(f - n) <= 1e-9:
        return np.int64(n)
    return np.int64(math.floor(f))


@njit(cache=True, inline="always")
def _scope_box(pu, pv, ru, rtol, nx, ny):
    """``(i0, i1, j0, j1, rmax)``: the cells :func:`_scope_fill` tests and the range bound."""
    if math.isinf(ru):
        return 0, nx - 1, 0, ny - 1, math.inf
    rmax = ru + rtol
    # Cell centres sit at i + 0.5; the box of the range circle, widened by one cell.
    i0 = max(0, int(math.floor(max(pu - 0.5 - rmax, -1.0))) - 1)
    i1 = min(nx - 1, int(math.ceil(min(pu - 0.5 + rmax, nx + 1.0))) + 1)
    j0 = max(0, int(math.floor(max(pv - 0.5 - rmax, -1.0))) - 1)
    j1 = min(ny - 1, int(math.ceil(min(pv - 0.5 + rmax, ny + 1.0))) + 1)
    return i0, i1, j0, j1, rmax


@njit(cache=True, inline="always")
def _cell_seen(opaque, sat, free, use_sat, all_dirs, pu, pv, rmax, hrad, half, eps, i, j):
    # one cell of the fill: free, within range and aperture, its centre in line of sight
    if not free[j, i]:
        return False
    cx = i + 0.5 - pu
    cy = j + 0.5 - pv
    d = math.sqrt(cx * cx + cy * cy)
    if d > rmax:
        return False
    if not all_dirs and d > 0.0:
        diff = math.atan2(cy, cx) - hrad
        # atan2 is in [-pi, pi] and hrad in [0, 2 pi): one turn at most brings it back.
        if diff > math.pi:
            diff -= 2.0 * math.pi
        elif diff < -math.pi:
            diff += 2.0 * math.pi
        if abs(diff) > half:
            return False
    return _segment_clear(opaque, sat, use_sat, pu, pv, i + 0.5, j + 0.5, eps)


@njit(cache=True)
def _scope_fill(opaque, sat, free, fpar, ipar, out):
    # the body of _scope_kernel and _scope_miss_kernel: one code, the same masks
    pu, pv, ru, rtol = fpar[0], fpar[1], fpar[2], fpar[3]
    hrad, half, eps = fpar[4], fpar[5], fpar[6]
    use_sat = ipar[0] != 0
    all_dirs = ipar[1] != 0
    own_j = ipar[2]
    own_i = ipar[3]
    ny, nx = free.shape
    i0, i1, j0, j1, rmax = _scope_box(pu, pv, ru, rtol, nx, ny)
    # the rows and columns of the cells set: the mask's bounding box, returned
    r0, r1, c0, c1 = ny, -1, nx, -1
    for j in range(j0, j1 + 1):
        for i in range(i0, i1 + 1):
            if _cell_seen(opaque, sat, free, use_sat, all_dirs, pu, pv, rmax, hrad, half, eps, i, j):
                out[j, i] = True
                r0 = min(r0, j)
                r1 = max(r1, j)
                c0 = min(c0, i)
                c1 = max(c1, i)
    if free[own_j, own_i]:
        out[own_j, own_i] = True
        r0 = min(r0, own_j)
        r1 = max(r1, own_j)
        c0 = min(c0, own_i)
        c1 = max(c1, own_i)
    if r1 < 0:  # nothing set
        return 0, 0, 0, 0
    return r0, r1 + 1, c0, c1 + 1


@njit(cache=True)
def _scope_holds(opaque, sat, free, fpar, ipar, j, i):
    # cell (j, i) of what _scope_fill fills, by the same tests on that cell alone
    pu, pv, ru, rtol = fpar[0], fpar[1], fpar[2], fpar[3]
    ny, nx = free.shape
    if j == ipar[2] and i == ipar[3] and free[j, i]:
        return True
    i0, i1, j0, j1, rmax = _scope_box(pu, pv, ru, rtol, nx, ny)
    if not (i0 <= i <= i1 and j0 <= j <= j1):
        return False
    return _cell_seen(
        opaque, sat, free, ipar[0] != 0, ipar[1] != 0, pu, pv, rmax, fpar[4], fpar[5], fpar[6],
        i, j,
    )  # fmt: skip


# ---------------------------------------------------------------------------- checks
_NO_SAT = np.zeros((1, 1), dtype=np.int32)


def _summed_area(opaque: np.ndarray) -> np.ndarray:
    """``sat[j, i]`` = opaque cells in rows < j and columns < i, shape ``(ny+1, nx+1)``."""
    sat = np.zeros((opaque.shape[0] + 1, opaque.shape[1] + 1), dtype=np.int32)
    np.cumsum(np.cumsum(opaque, axis=0, dtype=np.int32), axis=1, out=sat[1:, 1:])
    return sat


def _as_mask(a, grid: Grid, name: str) -> np.ndarray:
    arr = np.asarray(a)
    if arr.shape != grid.shape:
        raise ValueError(f"{name} has shape {arr.shape}, expected the grid's {grid.shape}")
    if arr.dtype != np.bool_:
        raise TypeError(f"{name} must be a boolean array, got dtype {arr.dtype}")
    return np.ascontiguousarray(arr)


def _check_masks(grid: Grid, opaque, free) -> tuple[np.ndarray, np.ndarray]:
    opaque = _as_mask(opaque, grid, "opaque")
    free = _as_mask(free, grid, "free")
    # Opaque cells are blocked cells (docs/model.md §2); a free opaque cell would hide its centre.
    if np.any(opaque & free):
        raise ValueError("opaque cells must be blocked (opaque & free is not empty)")
    return opaque, free


def _check_camera(camera: Camera, grid: Grid, free: np.ndarray) -> tuple[int, int]:
    """Validate a camera against docs/model.md §3 and return its cell ``(iy, ix)``."""
    x, y = float(camera.x), float(camera.y)
    if not math.isfinite(camera.heading):
        raise PlacementInputError(f"camera heading must be finite, got {camera.heading!r}")
    if not (math.isfinite(camera.aperture) and camera.aperture >= 0.0):
        raise PlacementInputError(
            f"camera aperture must be finite and >= 0, got {camera.aperture!r}"
        )
    if not (camera.range >= 0.0):  # rejects NaN too; inf is allowed
        raise PlacementInputError(f"camera range must be >= 0, got {camera.range!r}")
    try:
        iy, ix = grid.cell_of(x, y)
    except ValueError as exc:
        raise PlacementInputError(f"camera at ({x!r}, {y!r}) lies outside the region") from exc
    if not free[iy, ix]:
        # Allowed on a blocked cell's edge or corner (wall mount), not strictly inside it.
        fu = (x - grid.xmin) / grid.h - ix
        fv = (y - grid.ymin) / grid.h - iy
        if EDGE_TOL < fu < 1.0 - EDGE_TOL and EDGE_TOL < fv < 1.0 - EDGE_TOL:
            raise PlacementInputError(
                f"camera at ({x!r}, {y!r}) stands inside blocked cell {(iy, ix)}"
            )
    return iy, ix


# ---------------------------------------------------------------------------- footprint
def footprint(camera: Camera, quality=None, target_height: float = 1.7) -> tuple[float, float]:
    """The horizontal distances ``(near, far)`` between which a camera is useful (§3).

    ``far`` starts as ``camera.range``. With ``quality`` (px/m) and ``camera.pixels``, the
    horizontal pixel density at slant distance ``r`` is ``pixels / (2 r tan(aperture / 2))``,
    so the camera resolves ``quality`` out to ``R = pixels / (2 quality tan(aperture / 2))``
    (slant); without a height that is the horizontal distance, with one the horizontal
    ``sqrt(R^2 - D^2)``, ``D = height - target_height``. With ``camera.height``, the lines of
    sight to the plane at ``target_height`` are ``atan(D / d)`` below horizontal, inside the
    vertical field ``[tilt - vertical_aperture / 2, tilt + vertical_aperture / 2]`` exactly
    when ``near <= d <= far`` with ``near = D / tan(tilt + vertical_aperture / 2)`` (0 when
    that angle reaches 90: the camera sees straight down) and ``far = D / tan(tilt -
    vertical_aperture / 2)`` (no limit when that angle is <= 0). ``far < 0`` means the camera
    sees nothing at all. A camera without optics gives ``(0.0, range)``.

    Raises
    ------
    PlacementInputError
        A height at or below the target plane, a missing vertical aperture, or pixels on an
        aperture of 180 degrees or more (the flat-sensor density formula needs less).
    """
    near, far = 0.0, float(camera.range)
    if camera.optics is None:
        return near, far
    drop = None
    if camera.height is not None:
        drop = float(camera.height) - float(target_height)
        if not drop > 0.0:
            raise PlacementInputError(
                f"camera height {camera.height!r} must exceed the target height {target_height!r}"
            )
    if quality is not None and camera.pixels is not None:
        if not float(camera.aperture) < 180.0:
            raise PlacementInputError(
                f"pixel density needs an aperture below 180 degrees, got {camera.aperture!r}"
            )
        half_ap = math.radians(float(camera.aperture)) / 2.0
        r = float(camera.pixels) / (2.0 * float(quality) * math.tan(half_ap))
        if drop is None:
            far = min(far, r)
        elif r >= drop:
            far = min(far, math.sqrt(r * r - drop * drop))
        else:
            return near, -1.0  # too coarse even straight below
    if drop is not None:
        if camera.vertical_aperture is None:
            raise PlacementInputError("a camera with a height needs a vertical_aperture")
        tilt = 0.0 if camera.tilt is None else float(camera.tilt)
        half = float(camera.vertical_aperture) / 2.0
        lo, hi = tilt - half, tilt + half
        if hi <= 0.0:
            return near, -1.0  # looks at or above the target plane
        if hi < 90.0:
            near = drop / math.tan(math.radians(hi))
        if lo > 0.0:
            far = min(far, drop / math.tan(math.radians(lo)))
    return near, far


def _limited(camera: Camera, quality, target_height: float, grid, free, scope_fn):
    # the scope of a camera with optics: the plain scope with range = far, then the cells
    # nearer than `near` (the blind zone) taken out, the camera's own cell included
    near, far = footprint(camera, quality, target_height)
    if far < 0.0 or far < near:
        _check_camera(camera, grid, free)
        return np.zeros(grid.shape, dtype=np.bool_)
    cam = camera if far >= camera.range else Camera(
        camera.x, camera.y, camera.heading, camera.aperture, far
    )  # fmt: skip
    out = scope_fn(cam)
    if near > 0.0:
        X, Y = grid.centres()
        d2 = (X - float(camera.x)) ** 2 + (Y - float(camera.y)) ** 2
        out &= d2 >= (near * (1.0 - RANGE_TOL)) ** 2
    return out


# ---------------------------------------------------------------------------- public API
def scope(
    camera: Camera,
    grid: Grid,
    opaque: np.ndarray,
    free: np.ndarray,
    *,
    quality: float | None = None,
    target_height: float = 1.7,
) -> np.ndarray:
    """The free cells a camera sees (docs/model.md §3).

    A free cell ``q`` with centre ``c_q`` is in scope when (1) ``|c_q - p| <= range`` with
    tolerance ``1e-9 * max(1, range)``; (2) the direction of ``c_q - p`` lies in the closed
    sector ``heading +- aperture/2`` (tolerance 1e-9 rad; ``aperture >= 360`` means every
    direction; ``c_q == p`` counts as inside); (3) the open segment ``(p, c_q)`` enters the
    interior of no opaque cell, where entering by less than ``1e-9 h`` (grazing an edge or a
    corner) does not count. The camera's own cell (``Grid.cell_of``) is in scope whenever it is
    free. Blocked cells, glass included, are never in scope; glass (blocked, not opaque) lets
    sight through.

    Parameters
    ----------
    camera
        The camera; it may stand on the edge or corner of a blocked cell (wall mount).
    grid
        The grid.
    opaque, free
        Boolean ``(ny, nx)`` masks; opaque cells must be blocked (not free).
    quality, target_height
        ``[model] quality`` (px/m, or ``None``) and ``target_height`` (m): with a camera's
        optics they limit the scope to the annulus of :func:`footprint`. A camera without
        optics ignores them (its scope is the same, bit for bit).

    Returns
    -------
    numpy.ndarray
        Boolean ``(ny, nx)`` mask of the scope (a new, writeable array).

    Raises
    ------
    PlacementInputError
        The camera lies outside the region, strictly inside a blocked cell, or has a
        non-finite heading, negative aperture or negative range.
    ValueError, TypeError
        The masks have the wrong shape or dtype, or a free cell is opaque.

    Notes
    -----
    Line of sight is exact, not sampled: for each candidate cell (only those in the bounding
    box of the range circle) the segment's column strips are walked and every cell it could
    touch is clipped against its shrunk square. Cost is ``O(cells in range x segment length)``
    in the worst case, much less when nearby walls end the walks early.
    """
    opaque, free = _check_masks(grid, opaque, free)
    if camera.optics is None:
        return _scope_checked(camera, grid, opaque, free, None)
    return _limited(
        camera, quality, target_height, grid, free,
        lambda c: _scope_checked(c, grid, opaque, free, None),
    )  # fmt: skip


def _scope_checked(
    camera: Camera, grid: Grid, opaque: np.ndarray, free: np.ndarray, sat: np.ndarray | None
) -> np.ndarray:
    """``scope`` on validated masks; ``sat`` is the summed-area table, or None to decide here."""
    iy, ix = _check_camera(camera, grid, free)
    h = grid.h
    rng = float(camera.range)
    if sat is None:
        side = 2.0 * rng / h + 3.0
        if side * side > _SAT_MIN_CELLS and grid.size > _SAT_MIN_CELLS:
            sat = _summed_area(opaque)
    out = np.zeros(grid.shape, dtype=np.bool_)
    fpar = np.array(
        [
            (float(camera.x) - grid.xmin) / h,
            (float(camera.y) - grid.ymin) / h,
            rng / h,
            RANGE_TOL * max(1.0, rng) / h if math.isfinite(rng) else 0.0,
            math.radians(float(camera.heading) % 360.0),
            math.radians(float(camera.aperture)) / 2.0 + ANGLE_TOL,
            EDGE_TOL,
        ]
    )
    ipar = np.array([sat is not None, camera.aperture >= 360.0, iy, ix], dtype=np.int64)
    _scope_kernel(opaque, _NO_SAT if sat is None else sat, free, fpar, ipar, out)
    return out


def line_of_sight(p, q, grid: Grid, opaque: np.ndarray) -> bool:
    """Whether the open segment ``(p, q)`` enters the interior of no opaque cell.

    Same test as condition (3) of ``scope``: touching an opaque cell along an edge or at a
    corner (entering it by less than ``1e-9 h``) does not occlude.

    Parameters
    ----------
    p, q
        Points ``(x, y)`` in metres. They may lie anywhere; there is nothing opaque outside
        the grid.
    grid
        The grid.
    opaque
        Boolean ``(ny, nx)`` mask of the opaque cells.

    Returns
    -------
    bool
        ``True`` when nothing opaque lies in the way (always for ``p == q``).
    """
    opaque = _as_mask(opaque, grid, "opaque")
    h = grid.h
    return bool(
        _segment_clear(
            opaque,
            _NO_SAT,
            False,
            (float(p[0]) - grid.xmin) / h,
            (float(p[1]) - grid.ymin) / h,
            (float(q[0]) - grid.xmin) / h,
            (float(q[1]) - grid.ymin) / h,
            EDGE_TOL,
        )
    )


def mask_box(mask: np.ndarray) -> tuple[int, int, int, int]:
    """``(r0, r1, c0, c1)``: the bounding box of the set cells of a boolean ``(ny, nx)`` mask,
    rows ``r0:r1`` and columns ``c0:c1``; ``(0, 0, 0, 0)`` when none is set."""
    rows = np.flatnonzero(np.any(mask, axis=1))
    if rows.size == 0:
        return 0, 0, 0, 0
    cols = np.flatnonzero(np.any(mask, axis=0))
    return int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1


class ScopeCache:
    """Least-recently-used cache of scopes keyed by ``camera.pose``.

    The masks are copied on construction, so later changes to the caller's arrays cannot
    make cached scopes stale.

    Parameters
    ----------
    grid
        The grid.
    opaque, free
        Boolean ``(ny, nx)`` masks, as for ``scope``.
    maxsize
        Most scopes kept.
    max_bytes
        Memory budget for the stored masks (keyword-only): the cache keeps at most
        ``max(1, max_bytes // (ny * nx))`` scopes, so a large grid cannot exhaust memory
        (4096 scopes of a 300 x 300 grid would take 370 MB). Read the result in ``capacity``.

    Attributes
    ----------
    hits, misses : int
        Lookups answered from the cache, and scopes computed.
    capacity : int
        The number of scopes the cache keeps.
    """

    def __init__(
        self,
        grid: Grid,
        opaque: np.ndarray,
        free: np.ndarray,
        maxsize: int = 4096,
        *,
        max_bytes: int = 256 * 2**20,
        quality: float | None = None,
        target_height: float = 1.7,
    ):
        if int(maxsize) < 1:
            raise ValueError(f"maxsize must be >= 1, got {maxsize!r}")
        opaque, free = _check_masks(grid, opaque, free)
        self.grid = grid
        self._opaque = opaque.copy()
        self._free = free.copy()
        # Private copies stay writeable: numba types read-only arrays apart, and a second
        # specialisation of every kernel would double the cold compile time.
        self._sat = _summed_area(self._opaque)
        self._gpar = np.array([grid.xmin, grid.xmax, grid.ymin, grid.ymax, grid.h])
        self.maxsize = int(maxsize)
        self.capacity = max(1, min(self.maxsize, int(max_bytes) // max(1, grid.size)))
        self._store: OrderedDict[tuple, np.ndarray] = OrderedDict()
        # each stored mask's bounding box, by the same key as the mask (see ``box``)
        self._boxes: dict[tuple, tuple[int, int, int, int]] = {}
        self.hits = 0
        self.misses = 0
        # the model's limits on cameras with optics (see ``footprint``)
        self.quality = None if quality is None else float(quality)
        self.target_height = float(target_height)

    @staticmethod
    def _key(camera: Camera) -> tuple:
        if (
            camera.pixels is None
            and camera.height is None
            and camera.tilt is None
            and camera.vertical_aperture is None
        ):
            # no optics, the common case (an annealing step's lookup): the key of the
            # general branch below, without building the pose and optics tuples first and
            # without the float() calls (an int or numpy number equals, and hashes as, the
            # float of it, so the look-up finds the same entry)
            aperture = camera.aperture
            heading = 0.0 if aperture >= 360.0 else camera.heading % 360.0
            return (camera.x, camera.y, heading, aperture, camera.range)
        pose = camera.pose
        x, y, heading, aperture, rng = pose[:5]
        # With the full circle the heading is irrelevant: one entry for every heading.
        if aperture >= 360.0:
            heading = 0.0
        key = (float(x), float(y), float(heading), float(aperture), float(rng))
        return key if len(pose) == 5 else key + pose[5:]

    def get(self, camera: Camera) -> np.ndarray:
        """The camera's scope as a read-only boolean ``(ny, nx)`` array."""
        # A view of a read-only base cannot be made writeable again by the caller.
        return self.stored(camera).view()

    def stored(self, camera: Camera) -> np.ndarray:
        """:meth:`get` without the view: the stored read-only mask itself, the same object
        on every hit, so a caller can compare scopes by identity (the evaluator's annealing
        step). For callers that do not hand the mask out."""
        key = self._key(camera)
        mask = self._store.get(key)
        if mask is not None:
            self._store.move_to_end(key)
            self.hits += 1
        else:
            self.misses += 1
            if camera.optics is None:
                mask, box = self._plain(camera)
            else:
                mask = _limited(
                    camera, self.quality, self.target_height, self.grid, self._free,
                    lambda c: _scope_checked(c, self.grid, self._opaque, self._free, self._sat),
                )  # fmt: skip
                box = mask_box(mask)
            mask.flags.writeable = False
            self._store[key] = mask
            self._boxes[key] = box
            if len(self._store) > self.capacity:
                gone, _ = self._store.popitem(last=False)
                del self._boxes[gone]
        return mask

    def box(self, camera: Camera, mask: np.ndarray) -> tuple[int, int, int, int]:
        """``(r0, r1, c0, c1)``: rows ``r0:r1`` and columns ``c0:c1`` hold every set cell of
        ``camera``'s scope ``mask`` (as :meth:`stored` returned it, now or before): the tight
        box, ``(0, 0, 0, 0)`` for an empty scope. Known without a pass over the plan while
        the camera's scope is stored; otherwise ``mask`` is measured (:func:`mask_box`).
        Keyed by pose as the scopes are, so copies and pickles of the cache keep it right.
        What the evaluator's annealing step confines its coverage update and changed-cell
        scan to (docs/architecture.md)."""
        box = self._boxes.get(self._key(camera))
        return mask_box(mask) if box is None else box

    def holds(self, camera: Camera, cell) -> bool:
        """Whether the camera's scope holds ``cell`` (``(iy, ix)``): ``stored(camera)[cell]``
        (see :meth:`count`)."""
        j, i = int(cell[0]), int(cell[1])
        ny, nx = self.grid.shape
        if not (0 <= j < ny and 0 <= i < nx):
            raise IndexError(f"cell {cell!r} is outside the {ny} x {nx} grid")
        return self.count(camera, np.array([j * nx + i], dtype=np.int64)) == 1

    def count(self, camera: Camera, cells: np.ndarray) -> int:
        """How many of the flat ``cells`` (int64 indices, repeats counted) the camera's scope
        holds: ``count_nonzero(stored(camera).ravel()[cells])``, without filling and storing
        the whole scope when it is not stored yet (a camera without optics; then only those
        cells are tested, by the fill's own test). For draws of which most are thrown away
        (``ContinuousSpace.seeing``, the path-cover proposals)."""
        mask = self._store.get(self._key(camera))
        if mask is not None or camera.optics is not None:
            return int(np.count_nonzero(self.stored(camera).ravel()[cells]))
        cells = np.asarray(cells, dtype=np.int64).reshape(-1)
        cam = np.array([camera.x, camera.y, camera.heading, camera.aperture, camera.range], float)
        got = _cells_miss_kernel(self._opaque, self._sat, self._free, cam, self._gpar, cells)
        if got == -2:
            raise IndexError(f"cells outside the grid's {self.grid.size} cells")
        if got < 0:  # raises as _check_camera does
            return int(np.count_nonzero(self.stored(camera).ravel()[cells]))
        return got

    def _plain(self, camera: Camera) -> tuple[np.ndarray, tuple[int, int, int, int]]:
        # the scope of a camera without optics, checked and filled by one compiled call
        # (_scope_miss_kernel); raises as _check_camera does when it is not allowed
        cam = np.array([camera.x, camera.y, camera.heading, camera.aperture, camera.range], float)
        out = np.zeros(self.grid.shape, dtype=np.bool_)
        box = np.zeros(4, np.int64)
        if not _scope_miss_kernel(self._opaque, self._sat, self._free, cam, self._gpar, out, box):
            _check_camera(camera, self.grid, self._free)  # raises, with its message
            raise AssertionError(f"the compiled camera check refused {camera!r}")  # pragma: no cover
        return out, (int(box[0]), int(box[1]), int(box[2]), int(box[3]))

    def __len__(self) -> int:
        return len(self._store)

    def __contains__(self, camera: Camera) -> bool:
        return self._key(camera) in self._store

    def clear(self) -> None:
        """Drop every stored scope (the counters are kept)."""
        self._store.clear()
        self._boxes.clear()


# ---------------------------------------------------------------------------- reference
def scope_reference(camera: Camera, grid: Grid, opaque: np.ndarray, free: np.ndarray) -> np.ndarray:
    """Slow, plainly correct ``scope``: every free cell against every opaque cell, in metres.

    For tests and benchmarks only. It shares no code with ``scope`` beyond the camera checks:
    world coordinates instead of grid units, degrees instead of radians for the sector, and
    each target segment clipped against *every* opaque cell's shrunk square (Liang-Barsky), so
    a bug in the strip walk or the unit conversion shows up as a disagreement.
    """
    opaque, free = _check_masks(grid, opaque, free)
    own = _check_camera(camera, grid, free)
    h = grid.h
    eps = EDGE_TOL * h
    px, py = float(camera.x), float(camera.y)
    heading = float(camera.heading) % 360.0
    aperture = float(camera.aperture)
    rng = float(camera.range)
    walls = [
        (
            grid.xmin + i * h + eps,
            grid.xmin + (i + 1) * h - eps,
            grid.ymin + j * h + eps,
            grid.ymin + (j + 1) * h - eps,
        )
        for j, i in zip(*np.nonzero(opaque), strict=True)
    ]

    def clipped_positive(dx, dy, box):
        t0, t1 = 0.0, 1.0
        for d, start, lo, hi in ((dx, px, box[0], box[1]), (dy, py, box[2], box[3])):
            if d == 0.0:
                if start < lo or start > hi:
                    return False
                continue
            ta, tb = sorted(((lo - start) / d, (hi - start) / d))
            t0, t1 = max(t0, ta), min(t1, tb)
        return t1 > t0

    out = np.zeros(grid.shape, dtype=bool)
    for j in range(grid.ny):
        for i in range(grid.nx):
            if not free[j, i]:
                continue
            cx, cy = grid.centre(j, i)
            dx, dy = cx - px, cy - py
            dist = math.hypot(dx, dy)
            if dist > rng + RANGE_TOL * max(1.0, rng):
                continue
            if aperture < 360.0 and dist > 0.0:
                off = (math.degrees(math.atan2(dy, dx)) - heading) % 360.0
                if min(off, 360.0 - off) > aperture / 2.0 + math.degrees(ANGLE_TOL):
                    continue
            if dist > 0.0 and any(clipped_positive(dx, dy, box) for box in walls):
                continue
            out[j, i] = True
    if free[own]:
        out[own] = True
    return out
