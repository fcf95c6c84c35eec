"""Shared parts of path refinement: the result type, exact raster geometry, CasADi interpolants."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..grid import Grid
from ..paths import SegmentPieces, piece_v, segment_pieces, walk_v
from ..visibility import line_of_sight

__all__ = [
    "MAX_SAMPLES",
    "Raster",
    "RefinedPath",
    "cell_box",
    "cell_interpolant",
    "ipopt_options",
    "path_admissible",
    "sdf_interpolant",
    "segment_admissible",
]

# the bspline fits of casadi are O(n log n) but slow in absolute terms (7 s at 400 x 400):
# interpolants are built on a box around the path, at most this many samples
MAX_SAMPLES = 10_000


@dataclass(frozen=True, eq=False)
class RefinedPath:
    """A refined path and how it compares with the path it started from.

    Every field is always present; those that do not apply to a model are ``nan``.

    Attributes
    ----------
    points
        ``(k, 2)`` float64 world points, start first.
    cost
        The refined path's cost: exposure cost ``length + eta * exposed_length`` measured
        exactly on the raster, or the arrival time (headwind).
    initial_cost
        The starting path measured the same way. ``cost <= initial_cost`` always.
    length
        Euclidean length of ``points``.
    exposed_length
        Exact length inside cells with ``v = 1`` (exposure; ``nan`` for headwind).
    time
        Arrival time under the continuous drift model (headwind; ``nan`` for exposure).
    status
        ``"refined"`` (cheaper than the initial path) or ``"initial"`` (the initial path is
        returned unchanged: the refinement failed or did not improve it; see ``message``).
    method
        Which candidate won: ``"initial"``, ``"shortcut"``, ``"ipopt"``, ``"ipopt+shortcut"``,
        ``"polish"`` (exposure) or ``"ipopt"`` (headwind).
    solver_status
        IPOPT's return status, or ``"skipped"`` / ``"error: ..."``.
    message
        A human-readable account of the decision.
    info
        Further measurements (wall times, IPOPT iterations, raster time, ...).
    """

    points: np.ndarray
    cost: float
    initial_cost: float
    length: float
    exposed_length: float
    time: float
    status: str
    method: str
    solver_status: str
    message: str
    info: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """JSON-ready summary (``points`` as a list of ``[x, y]``)."""
        return {
            "cost": float(self.cost),
            "initial_cost": float(self.initial_cost),
            "length": float(self.length),
            "exposed_length": float(self.exposed_length),
            "time": float(self.time),
            "status": self.status,
            "method": self.method,
            "solver_status": self.solver_status,
            "message": self.message,
            "points": [[float(x), float(y)] for x, y in self.points],
        }


# =========================================================================== exact geometry
class Raster:
    """Exact segment tests and costs on one grid (masks prepared once per refinement)."""

    def __init__(self, grid: Grid, free, v=None):
        self.grid = grid
        self.free = np.ascontiguousarray(np.asarray(free, dtype=bool))
        if self.free.shape != grid.shape:
            raise ValueError(f"free has shape {self.free.shape}, the grid is {grid.shape}")
        self.blocked = ~self.free
        self._memo: dict = {}
        self.lo = np.array([grid.xmin, grid.ymin])
        self.hi = np.array([grid.xmax, grid.ymax])
        # pinch[j, i]: grid vertex (i, j) where two diagonally opposite cells are blocked (the
        # outside counts as blocked). A straight segment through such a vertex squeezes through
        # a wall of zero width: the graph backends forbid it (no corner cutting), so do we.
        b = np.ones((grid.ny + 2, grid.nx + 2), dtype=bool)
        b[1:-1, 1:-1] = self.blocked
        ll, lr, ul, ur = b[:-1, :-1], b[:-1, 1:], b[1:, :-1], b[1:, 1:]
        self.pinch = (ll & ur) | (lr & ul)
        if v is not None:
            v = np.asarray(v, dtype=np.float64)
            if v.shape != grid.shape:
                raise ValueError(f"v has shape {v.shape}, the grid is {grid.shape}")
            # the exact cost's reading of v (placement.paths.walk_v): a piece along an edge
            # takes the smaller v of its free sides, so a blocked neighbour hides no wall-hugger
            self.v_eff = walk_v(v, self.free)
        else:
            self.v_eff = None

    def pieces(self, p, q) -> SegmentPieces:
        """The pieces of segment ``[p, q]`` (:func:`placement.paths.segment_pieces`)."""
        # the shortcut and polish loops ask about the same segment for its admissibility
        # and then for its cost: remember recent answers
        key = (float(p[0]), float(p[1]), float(q[0]), float(q[1]))
        hit = self._memo.get(key)
        if hit is None:
            if len(self._memo) > 20_000:
                self._memo.clear()
            hit = self._memo[key] = segment_pieces(p, q, self.grid)
        return hit

    def segment_ok(self, p, q) -> bool:
        """Exact: the closed segment stays in the region and in the closure of free cells."""
        tol = 1e-9 * self.grid.h
        for pt in (p, q):
            if np.any(np.asarray(pt) < self.lo - tol) or np.any(np.asarray(pt) > self.hi + tol):
                return False
        # no positive-length piece inside a blocked cell's interior
        if not line_of_sight(p, q, self.grid, self.blocked):
            return False
        pc = self.pieces(p, q)
        ca, cb, verts = pc.cell_a, pc.cell_b, pc.vertices
        # pieces along an edge need one free side (not the crack between two blocked cells)
        if not np.all(self.free[ca[:, 0], ca[:, 1]] | self.free[cb[:, 0], cb[:, 1]]):
            return False
        if verts.size:
            vy = np.clip(verts[:, 0], 0, self.grid.ny)
            vx = np.clip(verts[:, 1], 0, self.grid.nx)
            if np.any(self.pinch[vy, vx]):
                return False
        return True

    def piece_weights(self, p, q) -> tuple[np.ndarray, np.ndarray]:
        """Piece lengths of segment ``[p, q]`` and the ``v`` the exact cost charges on each."""
        pc = self.pieces(p, q)
        return pc.length, piece_v(self.v_eff, pc.cell_a, pc.cell_b)

    def segment_cost(self, p, q, eta) -> tuple[float, float]:
        """``(length, exposed length)`` of one segment, exactly."""
        ln, w = self.piece_weights(p, q)
        return float(np.sum(ln)), float(np.sum(ln * w))


def segment_admissible(p, q, grid: Grid, free) -> bool:
    """Whether the straight segment ``[p, q]`` may be walked (exact, no sampling).

    The segment must stay inside the region, enter the interior of no blocked cell (the
    segment-vs-cell-interior test of :func:`placement.visibility.line_of_sight`, with the
    blocked mask as the opaque one), not run along the crack between two blocked cells, and
    not pass through a grid vertex where two diagonally opposite cells are blocked (the
    zero-width gap the graph backends forbid as corner cutting).

    Parameters
    ----------
    p, q
        ``(x, y)`` end points in metres.
    grid
        The grid.
    free
        ``(ny, nx)`` bool mask of walkable cells.

    Returns
    -------
    bool
    """
    return Raster(grid, free).segment_ok(p, q)


def path_admissible(points, grid: Grid, free) -> bool:
    """Whether every segment of a polyline is admissible (see :func:`segment_admissible`)."""
    r = Raster(grid, free)
    pts = np.asarray(points, dtype=float)
    return all(r.segment_ok(pts[k], pts[k + 1]) for k in range(len(pts) - 1))


# =========================================================================== interpolants
def cell_box(grid: Grid, pts, pad_cells) -> tuple[int, int, int, int]:
    """Cell index box ``(iy0, iy1, ix0, ix1)`` (half open) around points, padded, clipped."""
    ix = np.floor((pts[:, 0] - grid.xmin) / grid.h).astype(int)
    iy = np.floor((pts[:, 1] - grid.ymin) / grid.h).astype(int)
    return (
        max(0, iy.min() - pad_cells),
        min(grid.ny, iy.max() + 1 + pad_cells),
        max(0, ix.min() - pad_cells),
        min(grid.nx, ix.max() + 1 + pad_cells),
    )


def cell_interpolant(name, grid, arr, box, method, ring=2):
    """CasADi interpolant of a cell-centred array on a box, padded by edge values.

    The ring of padding (edge mode) keeps every point of the box inside the knot range:
    casadi's splines extrapolate polynomially, which would misbehave at the region edge.
    """
    import casadi

    iy0, iy1, ix0, ix1 = box
    sub = arr[iy0:iy1, ix0:ix1]
    pad = [(ring, ring), (ring, ring)] + [(0, 0)] * (sub.ndim - 2)
    sub = np.pad(sub, pad, mode="edge")
    xs = grid.xmin + (np.arange(ix0 - ring, ix1 + ring) + 0.5) * grid.h
    ys = grid.ymin + (np.arange(iy0 - ring, iy1 + ring) + 0.5) * grid.h
    # casadi wants the first grid axis fastest: (ny, nx[, m]) in C order is exactly that,
    # with a vector output's components fastest of all
    return casadi.interpolant(name, method, [xs, ys], np.ascontiguousarray(sub).ravel())


def sdf_interpolant(grid: Grid, free, box):
    """Smooth signed distance to the blocked cells (and the region edge), metres, + outside walls.

    Computed on a sub-cell raster (up to 4 samples per cell side) with exact Euclidean distance
    transforms, corrected by half a sample so that it measures to the cell boundaries, then
    fitted by a cubic spline. Errors are of the order of half a sample; the raster check of the
    result is what guarantees feasibility, this only guides IPOPT.
    """
    import casadi
    from scipy.ndimage import distance_transform_edt

    iy0, iy1, ix0, ix1 = box
    ring = 2
    ny, nx = iy1 - iy0 + 2 * ring, ix1 - ix0 + 2 * ring
    s = int(max(1, min(4, math.floor(math.sqrt(MAX_SAMPLES / (nx * ny))))))
    f = np.zeros((ny, nx), dtype=bool)
    # cells outside the region stay blocked: the region edge is a wall
    gy0, gx0 = iy0 - ring, ix0 - ring
    sy0, sy1 = max(0, gy0), min(grid.ny, iy1 + ring)
    sx0, sx1 = max(0, gx0), min(grid.nx, ix1 + ring)
    f[sy0 - gy0 : sy1 - gy0, sx0 - gx0 : sx1 - gx0] = free[sy0:sy1, sx0:sx1]
    # cells beyond the box but inside the region are free or not as the plan says; cut at
    # the box they would look like walls, which only makes IPOPT more careful near the box edge
    fine = np.repeat(np.repeat(f, s, axis=0), s, axis=1)
    hs = grid.h / s
    if fine.all():
        sdf = np.full(fine.shape, 10.0 * grid.h * max(nx, ny))
    else:
        d_out = distance_transform_edt(fine, sampling=hs)
        d_in = distance_transform_edt(~fine, sampling=hs)
        sdf = np.where(fine, d_out - 0.5 * hs, -(d_in - 0.5 * hs))
    xs = grid.xmin + gx0 * grid.h + (np.arange(nx * s) + 0.5) * hs
    ys = grid.ymin + gy0 * grid.h + (np.arange(ny * s) + 0.5) * hs
    return casadi.interpolant("sdf", "bspline", [xs, ys], np.ascontiguousarray(sdf).ravel())


def ipopt_options(max_iter, tol):
    return {
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "print_time": False,
        "ipopt.max_iter": int(max_iter),
        "ipopt.tol": float(tol),
    }
