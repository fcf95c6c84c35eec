"""Heading-exact candidates: every maximal scope a camera can have at a point, and dense points.

For a camera of fixed aperture and range at a fixed point, the scope of ``docs/model.md §3``
as a function of the heading changes only where an edge of the closed sector passes through
the direction of a cell centre that is in range and in line of sight. Sorting those
directions, the cells seen at a heading form a cyclic run of the sorted directions that fits
in a window of width ``aperture + 2 * ANGLE_TOL``; every such run is contained in a run that
*starts* at a direction (turn the sector counter-clockwise until its clockwise edge meets the
first cell it holds), and the run starting at direction ``k`` is a subset of the one starting
at ``k - 1`` exactly when both end at the same direction. So the maximal scopes at the point
are the runs whose end advances, found with two pointers in ``O(m log m)`` for ``m`` visible
cells, and each is realised by a heading in the open interval of headings that give exactly
that run. The heading chosen is the midpoint of that interval, so the scope computed here
agrees with :func:`placement.visibility.scope` at that heading with a margin of half the
interval (far above round-off); when the interval is degenerate (two directions exactly one
window apart, or directions closer than 1e-12 rad) the scope is recomputed with the kernel
itself, so the two always agree.

``docs/model.md §7`` candidates built from these are "heading-exact": the optimum over them
is the optimum over *every* heading at their points.
"""

from __future__ import annotations

import math
import time

import numpy as np

from placement.camera import Camera
from placement.errors import ScenarioError
from placement.visibility import ANGLE_TOL, ScopeCache, scope

from .mounts import mount_cells

__all__ = [
    "HeadingCandidates",
    "cells_to_mask",
    "dense_points",
    "exact_heading_cells",
    "exact_headings",
    "heading_exact_candidates",
    "scope_cells_at_headings",
    "wall_points",
]

# directions closer than this (radians) are one direction: a run never separates them
_SAME_DIRECTION = 1e-12
# a chosen heading whose nearest sector edge is closer than this (radians) to a cell
# direction is not trusted to reproduce the kernel's decision: its scope is recomputed
_SAFE_MARGIN = 1e-11


def _visible(grid, opaque, free, x, y, rng, cache) -> np.ndarray:
    """Flat indices of the cells an all-round camera of range ``rng`` at ``(x, y)`` sees."""
    cam = Camera(float(x), float(y), 0.0, 360.0, float(rng))
    mask = cache.get(cam) if cache is not None else scope(cam, grid, opaque, free)
    return np.flatnonzero(np.asarray(mask).ravel())


def exact_heading_cells(
    grid,
    opaque: np.ndarray,
    free: np.ndarray,
    x: float,
    y: float,
    aperture: float,
    range: float,  # noqa: A002 - the camera's field name
    *,
    cache: ScopeCache | None = None,
) -> list[tuple[float, np.ndarray]]:
    """The maximal scopes at a point over all headings, as flat cell indices.

    Parameters
    ----------
    grid
        The :class:`placement.grid.Grid`.
    opaque, free
        Boolean ``(ny, nx)`` masks as for :func:`placement.visibility.scope`.
    x, y
        The camera point in metres (a cell interior, or a wall edge for wall mounts).
    aperture, range
        The camera's aperture (degrees) and range (metres, may be ``inf``).
    cache
        A :class:`placement.visibility.ScopeCache` over the same masks (e.g. an evaluator's
        ``scope_cache``), to reuse its summed-area table; optional.

    Returns
    -------
    list of (heading, cells)
        ``heading`` in degrees, in ``[0, 360)``, increasing; ``cells`` the sorted ``int64``
        row-major flat indices (``iy * nx + ix``) of ``scope(Camera(x, y, heading, aperture,
        range))``. No entry's cells are a subset of another's, and every scope any heading
        gives at this point is a subset of some entry's cells (up to headings at which a
        sector edge lies within 1e-11 rad of a cell direction *and* that direction is exactly
        one window from another, a set of measure zero).

    Notes
    -----
    An all-round aperture (``>= 360``), or a point that sees no cell except its own, gives a
    single entry at heading 0.
    """
    rng_ = float(range)
    aperture = float(aperture)
    flat = _visible(grid, opaque, free, x, y, rng_, cache)
    half = math.radians(aperture) / 2.0 + ANGLE_TOL  # as placement.visibility
    if aperture >= 360.0 or flat.size == 0 or 2.0 * half >= 2.0 * math.pi:
        return [(0.0, flat)]
    nx = grid.nx
    h = grid.h
    # the kernel's arithmetic: grid units, centres at i + 0.5
    pu = (float(x) - grid.xmin) / h
    pv = (float(y) - grid.ymin) / h
    iy, ix = grid.cell_of(float(x), float(y))
    own = iy * nx + ix
    cx = (flat % nx).astype(np.float64) + 0.5 - pu
    cy = (flat // nx).astype(np.float64) + 0.5 - pv
    always = (flat == own) | ((cx == 0.0) & (cy == 0.0))
    tested = np.flatnonzero(~always)
    base = flat[always]
    if tested.size == 0:
        return [(0.0, flat)]
    theta = np.arctan2(cy[tested], cx[tested])
    order = np.argsort(theta, kind="stable")
    ts = theta[order]
    # groups of (numerically) one direction
    starts = np.concatenate([[True], np.diff(ts) > _SAME_DIRECTION])
    g = ts[starts]  # group directions (the smallest member), increasing in [-pi, pi]
    m = g.size
    width = 2.0 * half
    two_pi = 2.0 * math.pi
    ext = np.concatenate([g, g + two_pi])
    # e[k]: last (extended) group index whose direction lies within the window from g[k]
    e = np.searchsorted(ext, g + width, side="right") - 1
    e = np.minimum(e, np.arange(m) + m - 1)
    if np.any(e - np.arange(m) + 1 >= m):
        # one window holds every direction: a single maximal scope
        kept = np.flatnonzero(e - np.arange(m) + 1 >= m)[:1]
    else:
        prev_e = np.concatenate([[e[m - 1] - m], e[:-1]])
        kept = np.flatnonzero(e > prev_e)
    gstart = np.flatnonzero(starts)
    gend = np.append(gstart[1:], ts.size)
    cs = flat[tested][order]  # the tested cells in direction order
    ek = e[kept]
    right = g[kept] + half  # last heading that still holds direction k
    prev_right = np.where(kept > 0, g[kept - 1], g[m - 1] - two_pi) + half
    last_left = ext[ek] - half  # the heading at which the run's last direction enters
    lo = np.maximum(prev_right, last_left)
    gap = right - lo
    mid = np.where(gap > 0.0, 0.5 * (lo + right), right)
    headings = np.degrees(mid) % 360.0
    headings[headings >= 360.0] = 0.0  # -tiny % 360 rounds to 360
    # check the kernel's decision for the groups at the sector's edges (the first and last
    # of the run, and their outer neighbours), at both ends of each group
    hrad = np.radians(headings % 360.0)
    near = np.stack([kept - 1, kept, ek, ek + 1]) % m
    want = ((near - kept) % m) <= (ek - kept)
    safe = gap / 2.0 > _SAFE_MARGIN
    for t in (ts[gstart[near]], ts[gend[near] - 1]):
        diff = t - hrad
        diff = np.where(diff > math.pi, diff - two_pi, diff)
        diff = np.where(diff < -math.pi, diff + two_pi, diff)
        ad = np.abs(diff)
        safe &= np.all((ad <= half) == want, axis=0)
        safe &= np.all(np.abs(ad - half) > _SAFE_MARGIN, axis=0)
    out: list[tuple[float, np.ndarray]] = []
    recomputed = False
    for w in np.arange(kept.size):
        heading = float(headings[w])
        if safe[w]:
            a, b = gstart[kept[w]], ek[w]
            if b < m:
                cells = np.concatenate([base, cs[a : gend[b]]])
            else:
                cells = np.concatenate([base, cs[a:], cs[: gend[b - m]]])
            cells = np.sort(cells)
        else:
            mask = scope(Camera(float(x), float(y), heading, aperture, rng_), grid, opaque, free)
            cells = np.flatnonzero(mask.ravel())
            recomputed = True
        out.append((heading, cells.astype(np.int64, copy=False)))
    out.sort(key=lambda t: t[0])
    if not recomputed:
        return out  # the two-pointer rule gives an antichain
    return _drop_subsets(out)


def scope_cells_at_headings(
    grid,
    opaque: np.ndarray,
    free: np.ndarray,
    x: float,
    y: float,
    aperture: float,
    range: float,  # noqa: A002 - the camera's field name
    headings,
    *,
    cache: ScopeCache | None = None,
) -> list[np.ndarray]:
    """Scopes of one point at several headings, from one all-round visibility pass.

    Line of sight does not depend on the heading, so the cells an all-round camera sees are
    computed once and each heading's sector test is applied to them with the kernel's own
    arithmetic. A heading at which some cell direction lies within 1e-11 rad of a sector edge
    (beyond the 1e-9 tolerance both tests share) is recomputed with the kernel, so every
    returned scope equals :func:`placement.visibility.scope` exactly.

    Returns
    -------
    list of numpy.ndarray
        Per heading, the sorted ``int64`` flat indices of the scope.
    """
    headings = [float(hd) for hd in headings]
    rng_ = float(range)
    aperture = float(aperture)
    flat = _visible(grid, opaque, free, x, y, rng_, cache)
    if aperture >= 360.0 or flat.size == 0:
        return [flat.copy() for _ in headings]
    nx = grid.nx
    h = grid.h
    pu = (float(x) - grid.xmin) / h
    pv = (float(y) - grid.ymin) / h
    iy, ix = grid.cell_of(float(x), float(y))
    cx = (flat % nx).astype(np.float64) + 0.5 - pu
    cy = (flat // nx).astype(np.float64) + 0.5 - pv
    always = (flat == iy * nx + ix) | ((cx == 0.0) & (cy == 0.0))
    theta = np.arctan2(cy, cx)
    half = math.radians(aperture) / 2.0 + ANGLE_TOL
    two_pi = 2.0 * math.pi
    out = []
    for hd in headings:
        diff = theta - math.radians(hd % 360.0)
        diff = np.where(diff > math.pi, diff - two_pi, diff)
        diff = np.where(diff < -math.pi, diff + two_pi, diff)
        ad = np.abs(diff)
        tested = ~always
        if tested.any() and float(np.min(np.abs(ad[tested] - half))) <= _SAFE_MARGIN:
            mask = scope(Camera(float(x), float(y), hd, aperture, rng_), grid, opaque, free)
            out.append(np.flatnonzero(mask.ravel()).astype(np.int64, copy=False))
        else:
            out.append(flat[always | (ad <= half)].astype(np.int64, copy=False))
    return out


def _drop_subsets(entries: list[tuple[float, np.ndarray]]) -> list[tuple[float, np.ndarray]]:
    """Remove entries whose cells are a subset of another's (ties keep the first).

    The two-pointer rule already gives an antichain; this guards the recomputed degenerate
    headings, and costs little since it only compares entries of one point.
    """
    if len(entries) <= 1:
        return entries
    sets = [frozenset(c.tolist()) for _, c in entries]
    keep = []
    for i, s in enumerate(sets):
        dominated = False
        for j, t in enumerate(sets):
            if i != j and s <= t and (len(s) < len(t) or j < i):
                dominated = True
                break
        if not dominated:
            keep.append(entries[i])
    return keep


def cells_to_mask(cells: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """A boolean ``(ny, nx)`` mask of flat cell indices."""
    mask = np.zeros(shape[0] * shape[1], dtype=bool)
    mask[np.asarray(cells, dtype=np.int64)] = True
    return mask.reshape(shape)


def exact_headings(
    grid,
    opaque: np.ndarray,
    free: np.ndarray,
    x: float,
    y: float,
    aperture: float,
    range: float,  # noqa: A002 - the camera's field name
    *,
    cache: ScopeCache | None = None,
) -> list[tuple[float, np.ndarray]]:
    """The maximal scopes at a point over all headings, as boolean masks.

    Same as :func:`exact_heading_cells` with each scope as a boolean ``(ny, nx)`` mask
    (equal to ``placement.visibility.scope`` of the camera at that heading).
    """
    return [
        (hd, cells_to_mask(c, grid.shape))
        for hd, c in exact_heading_cells(
            grid, opaque, free, x, y, aperture, range, cache=cache
        )
    ]


# ---------------------------------------------------------------------------- dense points
def wall_points(scenario, spacing: float) -> np.ndarray:
    """``(n, 2)`` points on the wall edges at most ``spacing`` metres apart.

    The wall edges are the cell sides between a free cell and a blocked cell or the region
    edge (where :class:`placement.solvers.space.ContinuousSpace` puts ``mount = "walls"`` cameras).
    Collinear edges that touch are merged into straight runs; each run gets both its ends
    and evenly spaced points between them, no two more than ``spacing`` apart. Points shared
    by runs (corners) appear once. Order: vertical runs by x then y, then horizontal runs.
    """
    if not (spacing > 0 and math.isfinite(spacing)):
        raise ValueError(f"spacing must be a positive finite number, got {spacing!r}")
    g = scenario.grid
    free = ~np.asarray(scenario.blocked, dtype=bool)
    ny, nx = free.shape
    pad = np.zeros((ny + 2, nx + 2), dtype=bool)
    pad[1:-1, 1:-1] = free
    # vertical sides: line a in 0..nx between cells (., a-1) and (., a); a wall where exactly
    # one side is free
    vert = pad[1:-1, :-1] != pad[1:-1, 1:]  # (ny, nx + 1): row b, line a
    horz = pad[:-1, 1:-1] != pad[1:, 1:-1]  # (ny + 1, nx): line b, column a
    h = g.h
    pts: list[tuple[float, float]] = []
    seen: set[tuple[int, int]] = set()

    def emit(u: float, v: float) -> None:
        key = (round(u * 1e6), round(v * 1e6))  # grid units, so the key is scale-free
        if key in seen:
            return
        seen.add(key)
        x = min(max(g.xmin + u * h, g.xmin), g.xmax)
        y = min(max(g.ymin + v * h, g.ymin), g.ymax)
        pts.append((x, y))

    def runs(flags: np.ndarray):
        idx = np.flatnonzero(flags)
        if idx.size == 0:
            return
        breaks = np.flatnonzero(np.diff(idx) > 1)
        for s, t in zip(
            np.concatenate([[0], breaks + 1]), np.concatenate([breaks, [idx.size - 1]]), strict=True
        ):
            yield int(idx[s]), int(idx[t]) + 1  # cells [lo, hi) -> run from lo to hi

    step = spacing / h
    for a in range(nx + 1):
        for lo, hi in runs(vert[:, a]):
            n = max(1, math.ceil((hi - lo) / step - 1e-9))
            for t in np.linspace(lo, hi, n + 1):
                emit(float(a), float(t))
    for b in range(ny + 1):
        for lo, hi in runs(horz[b, :]):
            n = max(1, math.ceil((hi - lo) / step - 1e-9))
            for t in np.linspace(lo, hi, n + 1):
                emit(float(t), float(b))
    return np.array(pts, dtype=np.float64).reshape(-1, 2)


def dense_points(
    scenario, *, stride: int = 1, mount: str | None = None, wall_spacing: float | None = None
) -> np.ndarray:
    """``(n, 2)`` candidate points: mount-cell centres on the stride lattice, plus wall points.

    Cell centres of the ``docs/model.md §7`` mount cells with ``ix % stride == 0`` and
    ``iy % stride == 0`` (row-major), then, for ``mount = "walls"`` with ``wall_spacing``
    set, :func:`wall_points` at that spacing (metres).
    """
    mount = scenario.placement.mount if mount is None else mount
    cells = mount_cells(scenario, mount)
    keep = (cells[:, 0] % stride == 0) & (cells[:, 1] % stride == 0)
    g = scenario.grid
    centres = np.array([g.centre(int(iy), int(ix)) for iy, ix in cells[keep]], dtype=np.float64)
    centres = centres.reshape(-1, 2)
    if mount == "walls" and wall_spacing is not None:
        centres = np.concatenate([centres, wall_points(scenario, float(wall_spacing))])
    return centres


class HeadingCandidates:
    """Heading-exact candidates of a scenario with their scopes (flat cell indices).

    Attributes
    ----------
    cameras
        The candidate cameras, point by point (in :func:`dense_points` order), camera type by
        type (``[[camera_types]]`` in file order, else ``[camera_defaults]``), then by heading.
    cells
        ``cells[k]``: sorted flat indices of the scope of ``cameras[k]``.
    n_points
        Points processed.
    complete
        ``False`` when ``deadline`` stopped the generation early (the lists hold the
        candidates of the points done so far).
    """

    def __init__(self, cameras, cells, n_points, complete):
        self.cameras = tuple(cameras)
        self.cells = list(cells)
        self.n_points = int(n_points)
        self.complete = bool(complete)

    def __len__(self) -> int:
        return len(self.cameras)


#: Default ceiling on the scope entries (candidate x cell pairs) of a heading-exact set.
#: The exact solvers' preparation holds about 60-80 bytes per entry at its peak (scopes,
#: coverage matrix, its transpose, the kept copy), so this is about 2-2.5 GB. Open halls
#: with long ranges have thousands of maximal scopes per point (concourse: about 1,500 per
#: point, 2 million candidates and 3e9 entries at stride 4), which no default should allow.
MAX_SCOPE_ENTRIES = 30_000_000


def heading_exact_candidates(
    scenario,
    *,
    points: np.ndarray | None = None,
    cache: ScopeCache | None = None,
    deadline: float | None = None,
    max_entries: int | None = MAX_SCOPE_ENTRIES,
) -> HeadingCandidates:
    """Heading-exact candidates at every point (default: the scenario's dense points).

    Parameters
    ----------
    scenario
        The scenario; ``[placement] stride``, ``mount`` and ``wall_spacing`` choose the
        default points.
    points
        ``(n, 2)`` points instead of the default ones.
    cache
        A scope cache over the scenario's masks (reuses its summed-area table).
    deadline
        A ``time.perf_counter()`` value; past it the generation stops after the current
        point and the result says ``complete = False``.
    max_entries
        Ceiling on the total scope size (candidate x cell pairs), checked as points are
        done and, after a tenth of them, against the projected total; ``None``: none.

    Raises
    ------
    PlacementInputError
        The set would exceed ``max_entries`` (names ``placement.headings``).
    """
    rules = scenario.placement
    key = None
    if points is None:
        key = _memo_key(scenario)
        hit = _MEMO.get("last")
        if hit is not None and hit[0] == key and hit[1].complete:
            return hit[1]
        points = dense_points(
            scenario,
            stride=int(rules.stride),
            mount=rules.mount,
            wall_spacing=getattr(rules, "wall_spacing", None),
        )
    free = np.ascontiguousarray(~np.asarray(scenario.blocked, dtype=bool))
    opaque = np.ascontiguousarray(np.asarray(scenario.opaque, dtype=bool))
    if cache is None:
        cache = ScopeCache(scenario.grid, opaque, free, maxsize=1)
    types = [(t.name, t.aperture, t.range) for t in scenario.camera_types] or [
        (None, scenario.camera_defaults.aperture, scenario.camera_defaults.range)
    ]
    cams, cells = [], []
    done = 0
    entries = 0
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    for x, y in pts:
        if deadline is not None and time.perf_counter() > deadline:
            break
        if max_entries is not None and done:
            projected = entries / done * len(pts)
            if entries > max_entries or (done >= max(10, len(pts) // 10) and projected > 2 * max_entries):
                raise _too_big(scenario, entries, done, len(pts), max_entries)
        for name, aperture, rng_ in types:
            for heading, c in exact_heading_cells(
                scenario.grid, opaque, free, float(x), float(y), aperture, rng_, cache=cache
            ):
                cams.append(scenario.make_camera(float(x), float(y), heading, name))
                cells.append(c)
                entries += c.size
        done += 1
    if max_entries is not None and entries > max_entries:
        raise _too_big(scenario, entries, done, len(pts), max_entries)
    out = HeadingCandidates(cams, cells, done, done == len(points))
    if key is not None and out.complete:
        # the last complete set is kept: a Problem over candidates generates it before an
        # exact solver asks again for the same set with its scopes
        _MEMO["last"] = (key, out)
    return out


def _too_big(scenario, entries, done, n_points, max_entries):

    projected = entries / max(done, 1) * n_points
    return ScenarioError(
        f"heading-exact candidates would hold about {projected:.3g} scope entries "
        f"({entries} after {done} of {n_points} points), above the ceiling of "
        f"{max_entries:g}: raise placement.stride or wall_spacing, use a whole number of "
        "headings, or raise the ceiling (exact solvers' max_scope_entries)",
        file=scenario.source,
        key="placement.headings",
    )


_MEMO: dict = {}


def forget() -> None:
    """Drop the kept candidate set (its scopes can take hundreds of megabytes)."""
    _MEMO.clear()


def _memo_key(scenario) -> tuple:
    """What the default candidate set depends on: the plan's masks, camera kinds, the rules."""
    r = scenario.placement
    d = scenario.camera_defaults
    return (
        scenario.grid,
        np.asarray(scenario.blocked).tobytes(),
        np.asarray(scenario.opaque).tobytes(),
        tuple((t.name, t.aperture, t.range) for t in scenario.camera_types),
        (d.aperture, d.range),
        (r.stride, r.mount, r.wall_spacing),
    )
