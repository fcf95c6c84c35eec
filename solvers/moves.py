"""Proposal kernels for annealing: resample, perturb, rotate, path-guided, and their mixture."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from placement.camera import Layout

from .space import CandidateSpace

__all__ = [
    "FIXED_SIZE_MOVES",
    "MOVES",
    "MoveContext",
    "Proposal",
    "propose",
]

FIXED_SIZE_MOVES = (
    "resample",
    "resample_all",
    "perturb",
    "rotate",
    "path_guided",
    "aim",
    "path_cover",
    "snap",
    "exact_aim",
    "exact_slide",
    "exact_cover",
)
MOVES = (*FIXED_SIZE_MOVES, "mixed")


@dataclass(frozen=True)
class Proposal:
    """A proposed layout and its Hastings term.

    ``log_ratio`` is ``log q(new -> old) - log q(old -> new)`` when ``reverse`` is ``None``.
    When the reverse density needs the new layout's evaluation (path-guided moves on a
    candidate set), ``log_ratio`` holds ``-log q(old -> new)`` and ``reverse(evaluation)``
    returns ``log q(new -> old)``.
    """

    layout: Layout
    move: str
    log_ratio: float = 0.0
    reverse: object = None

    def total_log_ratio(self, new_evaluation) -> float:
        if self.reverse is None:
            return self.log_ratio
        return self.log_ratio + self.reverse(new_evaluation)


@dataclass(frozen=True)
class MoveContext:
    """What kernels need besides the state: the space, the evaluator and step sizes.

    Attributes
    ----------
    space
        ``ContinuousSpace`` or ``CandidateSpace``.
    evaluator
        For scopes (path-guided moves); never asked to evaluate here.
    sigma_xy
        Perturbation step in metres (continuous) or neighbour radius (candidates).
    sigma_heading
        Perturbation of heading in degrees (continuous).
    weights
        ``{move: weight}`` of the ``mixed`` kernel.
    hastings
        Apply the exact Hastings ratio where it is computable (candidate sets).
    pool
        A ``PathPool`` of the adversary's paths seen so far (exposure model), used by the
        heading-exact kernels to bound and rank poses; ``None``: rank by the current path.
    sites
        ``RelocationSites`` for ``exact_relocate`` (continuous space); ``None``: none.
    """

    space: object
    evaluator: object
    sigma_xy: float
    sigma_heading: float
    weights: dict
    hastings: bool = True
    pool: object = None
    sites: object = None


def _replace(layout: Layout, slot: int, camera) -> Layout:
    return layout[:slot] + (camera,) + layout[slot + 1 :]


# ------------------------------------------------------------------ continuous kernels
def _c_resample(layout, evaluation, ctx, rng):
    i = int(rng.integers(len(layout)))
    return Proposal(_replace(layout, i, ctx.space.sample(rng)), "resample")


def _c_perturb(layout, evaluation, ctx, rng):
    i = int(rng.integers(len(layout)))
    cam = ctx.space.perturb(layout[i], rng, sigma_xy=ctx.sigma_xy, sigma_heading=ctx.sigma_heading)
    return None if cam is None else Proposal(_replace(layout, i, cam), "perturb")


def _c_rotate(layout, evaluation, ctx, rng):
    i = int(rng.integers(len(layout)))
    return Proposal(_replace(layout, i, ctx.space.rotate(layout[i], rng)), "rotate")


def _path_cells_flat(evaluation, nx: int) -> np.ndarray:
    cells = [np.asarray(c, dtype=np.int64).reshape(-1, 2) for c in evaluation.path_cells()]
    if not cells:
        return np.zeros(0, dtype=np.int64)
    c = np.concatenate(cells)
    return c[:, 0] * nx + c[:, 1]


def _uncovered_first(flat: np.ndarray, evaluation) -> np.ndarray:
    """Path cells not yet seen (all path cells when every one is seen)."""
    cov = getattr(evaluation, "coverage", None)
    if cov is None or flat.size == 0:
        return flat
    seen = np.asarray(cov).ravel()[flat]
    return flat[~seen] if not seen.all() else flat


def _c_aim(layout, evaluation, ctx, rng):
    """Keep one camera's position, turn it to face a cell of the adversary's current path.

    Heading-only moves matter: at the optima seen on the built-ins the cameras stand in a
    corner or by a door and the right heading is what makes them block the route. The target
    cell is an uncovered path cell within the camera's range (any one when none is), the
    heading points at it, jittered within a quarter of the aperture. Heuristic (no Hastings).
    """
    nx = ctx.space.grid.nx
    flat = _uncovered_first(_path_cells_flat(evaluation, nx), evaluation)
    if flat.size == 0:
        return None
    i = int(rng.integers(len(layout)))
    cam = layout[i]
    g = ctx.space.grid
    cx = g.xmin + (flat % nx + 0.5) * g.h
    cy = g.ymin + (flat // nx + 0.5) * g.h
    d = np.hypot(cx - cam.x, cy - cam.y)
    near = np.flatnonzero((d <= float(cam.range)) & (d > 1e-9))
    if near.size == 0:
        return None
    k = int(near[int(rng.integers(near.size))])
    toward = math.degrees(math.atan2(cy[k] - cam.y, cx[k] - cam.x))
    quarter = 0.25 * min(float(cam.aperture), 360.0)
    heading = (toward + rng.uniform(-quarter, quarter)) % 360.0
    return Proposal(_replace(layout, i, cam.moved(heading=float(heading))), "aim")


def edge_step(space, cam, rng):
    """Turn ``cam`` to the next heading breakpoint: a sector edge exactly on a cell centre.

    ``J`` is piecewise constant in a camera's heading and changes only where an edge of
    the (closed) sector crosses a cell centre; at such a breakpoint the cell on the edge is
    in scope. One side is chosen at random, and the camera turns by the smallest angle that
    puts either the first centre outside that edge, or the last one inside it, exactly on it.
    """
    a = float(cam.aperture)
    if a >= 360.0:
        return None
    g = space.grid
    iy, ix = np.nonzero(space.free)
    cx = g.xmin + (ix + 0.5) * g.h
    cy = g.ymin + (iy + 0.5) * g.h
    d = np.hypot(cx - cam.x, cy - cam.y)
    ok = (d <= float(cam.range)) & (d > 1e-9)
    if not ok.any():
        return None
    theta = np.degrees(np.arctan2(cy[ok] - cam.y, cx[ok] - cam.x))
    rel = (theta - cam.heading + 180.0) % 360.0 - 180.0  # in [-180, 180)
    side = 1.0 if rng.random() < 0.5 else -1.0
    off = side * rel - 0.5 * a  # > 0: outside that edge; <= 0: inside
    eps = 1e-7
    if rng.random() < 0.5:
        cand = off[off > eps]
        if cand.size == 0:
            return None
        turn = float(cand.min())  # bring the first outside centre onto the edge
    else:
        cand = off[off < -eps]
        if cand.size == 0:
            return None
        turn = float(cand.max())  # bring the last inside centre onto the edge
    return cam.moved(heading=float((cam.heading + side * turn) % 360.0))


def _c_snap(layout, evaluation, ctx, rng):
    """Snap one camera: to a heading breakpoint, or to the candidate lattice.

    Half the time the heading goes to the next breakpoint (``edge_step``); otherwise the
    pose is snapped to the lattice:
    headings go to the nearest multiple of ``360 / placement.headings`` (or a neighbouring
    one when already there); positions to the nearest point of the half-cell lattice (cell
    centres, edge midpoints and corners; walls mount: then onto the nearest wall). Why: the
    scope test is a closed sector with a 1e-9 tolerance, so symmetric poses (a camera in a
    corner looking along the diagonal) pick up whole rows of cells that every nearby generic
    pose misses. On paper-20 the optimum J = 2.541 needs the heading within about 2 degrees
    of 225; 5 degrees off gives 2.42. Gaussian steps find such poses rarely; snapping hits them.
    """
    sp = ctx.space
    g = sp.grid
    i = int(rng.integers(len(layout)))
    cam = layout[i]
    if rng.random() < 0.5:
        new = edge_step(sp, cam, rng)
        return None if new is None else Proposal(_replace(layout, i, new), "snap")
    what = int(rng.integers(3))  # 0 heading, 1 position, 2 both
    heading, x, y = float(cam.heading), float(cam.x), float(cam.y)
    if what != 1:
        step = 360.0 / max(1, int(getattr(sp, "headings", 8)))
        snapped = round(heading / step) * step
        if abs((snapped - heading + 180.0) % 360.0 - 180.0) < 1e-9:
            snapped = heading + step * (1 if rng.random() < 0.5 else -1)
        heading = snapped % 360.0
    if what != 0:
        half = 0.5 * g.h
        sx = g.xmin + round((x - g.xmin) / half) * half
        sy = g.ymin + round((y - g.ymin) / half) * half
        if abs(sx - x) < 1e-9 and abs(sy - y) < 1e-9:
            sx += half * int(rng.integers(-1, 2))
            sy += half * int(rng.integers(-1, 2))
        sx = min(max(sx, g.xmin), g.xmax)
        sy = min(max(sy, g.ymin), g.ymax)
        if sp.mount == "walls":
            sx, sy = sp.snap_to_wall(sx, sy)
        elif not sp.valid_point(sx, sy):
            return None
        x, y = sx, sy
    new = cam.moved(x=float(x), y=float(y), heading=float(heading))
    if new == cam:
        return None
    return Proposal(_replace(layout, i, new), "snap")


PATH_COVER_DRAWS = 12


def _behind_end(space, path: np.ndarray, rng):
    """A camera behind one end of a path (start or target), looking along the path.

    The adversary has to leave its start and reach its target whatever route it takes, so a
    camera looking at an end from behind covers a cone that every route crosses in full
    (the optima of paper-20 and tiny-corridor are such layouts). The direction is from the
    end to a path cell a few steps along; the camera stands up to half its range behind.
    """
    if path.size < 2:
        return None
    g = space.grid
    nx = g.nx
    if rng.random() < 0.5:
        path = path[::-1]
    k = int(rng.integers(1, min(len(path), 6)))
    ex, ey = g.xmin + (path[0] % nx + 0.5) * g.h, g.ymin + (path[0] // nx + 0.5) * g.h
    ax, ay = g.xmin + (path[k] % nx + 0.5) * g.h, g.ymin + (path[k] // nx + 0.5) * g.h
    ux, uy = ax - ex, ay - ey
    norm = math.hypot(ux, uy)
    if norm == 0.0:
        return None
    ux, uy = ux / norm, uy / norm
    cam = space._camera(ex, ey, 0.0, rng)
    reach = min(float(cam.range), math.hypot(g.xmax - g.xmin, g.ymax - g.ymin))
    r = 0.5 * reach * rng.random()
    x = min(max(ex - r * ux, g.xmin), g.xmax)
    y = min(max(ey - r * uy, g.ymin), g.ymax)
    if space.mount == "walls":
        x, y = space.snap_to_wall(x, y)
    elif not space.valid_point(x, y):
        return None
    heading = math.degrees(math.atan2(ay - y, ax - x)) + rng.normal(0.0, 5.0)
    return cam.moved(x=float(x), y=float(y), heading=float(heading % 360.0))


def _along_path(space, path: np.ndarray, f: int, rng):
    """A camera standing in path cell ``f`` (walls mount: the nearest wall point), looking
    along the path at another path cell within its range (jittered by a quarter aperture)."""
    g = space.grid
    nx = g.nx
    x = g.xmin + (f % nx + rng.random()) * g.h
    y = g.ymin + (f // nx + rng.random()) * g.h
    if space.mount == "walls":
        x, y = space.snap_to_wall(x, y)
    elif not space.valid_point(x, y):
        return None
    cam = space._camera(x, y, 0.0, rng)
    px = g.xmin + (path % nx + 0.5) * g.h
    py = g.ymin + (path // nx + 0.5) * g.h
    dist = np.hypot(px - x, py - y)
    ok = np.flatnonzero((dist <= float(cam.range)) & (dist > 0.5 * g.h))
    if ok.size == 0:
        return None
    k = int(ok[int(rng.integers(ok.size))])
    quarter = 0.25 * min(float(cam.aperture), 360.0)
    heading = math.degrees(math.atan2(py[k] - y, px[k] - x)) + rng.uniform(-quarter, quarter)
    return cam.moved(heading=float(heading % 360.0))


def _c_path_cover(layout, evaluation, ctx, rng, draws: int = PATH_COVER_DRAWS, exact=False):
    """Replace one camera by the best of ``draws`` path-guided cameras (best-of-m proposal).

    The cells each draw aims at are the current path cells that the *other* cameras leave
    uncovered (all path cells when none is), half the draws weighted towards the ends of
    the path; a third of the draws are ``seeing`` cameras, a third stand in a path cell
    looking along the path (``_along_path``), a third stand behind a start or target
    (``_behind_end``). The winner is the draw that sees most of those cells (ties: the
    first drawn). Why: a camera that blocks a route usually stands on
    or beyond the path and looks along it; a single uniform draw lands there rarely (about
    3e-4 per step on paper-20, so 2,000 evaluations often miss the optimum's basin), while
    scoring draws by how much of the adversary's path they see costs only scope look-ups,
    which are cached and not objective evaluations. Heuristic: no Hastings term.
    """
    nx = ctx.space.grid.nx
    paths = [np.asarray(c, dtype=np.int64).reshape(-1, 2) for c in evaluation.path_cells()]
    paths = [c[:, 0] * nx + c[:, 1] for c in paths if len(c)]
    if not paths:
        return None
    flat = np.concatenate(paths)
    # weight 1/(1 + steps to the nearer end): the cells next to a start or a target lie on
    # every route the adversary has, so a camera seeing them cannot be evaded by rerouting
    weight = np.concatenate(
        [1.0 / (1.0 + np.minimum(np.arange(len(c)), np.arange(len(c))[::-1])) for c in paths]
    )
    i = int(rng.integers(len(layout)))
    others = layout[:i] + layout[i + 1 :]
    cov = getattr(ctx.evaluator, "coverage_mask", None)
    if cov is not None:
        seen = np.asarray(cov(others)).ravel()[flat]
        if not seen.all():
            flat, weight = flat[~seen], weight[~seen]
    weight = weight / weight.sum()
    path = _path_cells_flat(evaluation, nx)
    # only the winner's scope is needed later: the draws' path cells are tested alone
    count = ctx.evaluator.seen_count
    best, best_n = None, -1
    for d in range(draws):
        f = (
            int(flat[int(rng.choice(flat.size, p=weight))])
            if d % 4 < 2
            else int(flat[int(rng.integers(flat.size))])
        )
        if d % 3 == 2:
            cam = _behind_end(ctx.space, paths[int(rng.integers(len(paths)))], rng)
        elif d % 3 == 1:
            cam = _along_path(ctx.space, path, f, rng)
        else:
            cam = ctx.space.seeing((f // nx, f % nx), ctx.evaluator, rng, tries=4)
        if cam is None:
            continue
        n = count(cam, flat)
        if n > best_n:
            best, best_n = cam, n
    if best is None:
        return None
    if exact:  # the winning position, turned to a heading-exact scope that could raise J
        cams, scores = heading_choices(ctx, layout, i, evaluation, best)
        if cams:
            best = cams[_pick(scores, rng)]
    return Proposal(_replace(layout, i, best), "path_cover")


# ------------------------------------------------------------------ heading-exact kernels
EXACT_TOP = 4
HEADING_NUDGE = 1e-9  # degrees: inside the scope test's 1e-9 rad tolerance of a sector edge
AREA_WEIGHT = 1e-5  # per cell: breaks ties towards larger scopes, never outweighs a path cell


def critical_headings(space, evaluator, cam, weight_of=None):
    """Headings of ``cam``'s maximal scopes at its position, and the weight of each scope.

    ``J`` is piecewise constant in a camera's heading; the scope changes only where an edge
    of the closed sector passes through the centre of a cell in range and in sight. Every
    scope any heading gives is contained in one whose clockwise edge passes through such a
    centre, so the headings ``theta_k + aperture / 2`` (nudged inwards by ``HEADING_NUDGE``)
    over the centres ``theta_k`` give every maximal scope at that point (docs/model.md §3);
    windows contained in the previous one are dropped. The cells in range and sight come
    from the camera's 360-degree scope (cached, not an evaluation).

    Parameters
    ----------
    weight_of
        Array of weights over flat cells (default 1 each).

    Returns
    -------
    ``(headings, weights)`` of the maximal scopes (each weight summed over the scope, the
    camera's own cell included), or ``None`` when the camera sees all around or nothing
    besides its own cell.
    """
    win = _windows(space, evaluator, cam)
    if win is None:
        return None
    if weight_of is None:
        w, base = np.ones(win.flat.size), 0.0
    else:
        w = np.asarray(weight_of[win.flat], dtype=float)
        # the own cell counts where the scope holds it (the 360-degree scope is cached)
        full = np.asarray(evaluator.scope(cam.moved(aperture=360.0))).ravel()
        base = float(weight_of[win.own]) * bool(full[win.own])
    # window j covers sorted cells start[j]..stop[j] cyclically: prefix sums over the
    # doubled list give each window's weight
    c2 = np.concatenate([[0.0], np.cumsum(np.concatenate([w, w]))])
    return win.headings, c2[win.stop] - c2[win.start] + base


def path_weights(layout, i, evaluation, ctx) -> np.ndarray:
    """Weight per flat cell for re-posing camera ``i``: 1 on each current path cell the other
    cameras leave uncovered, ``AREA_WEIGHT`` on every other cell.

    The adversary's current paths bound the new value from above (each keeps its cost plus
    what the moved camera adds on it), so a pose whose scope sees fewer of those cells than
    the camera's present pose cannot raise ``J``; the small area term prefers larger scopes.
    """
    g = ctx.space.grid
    w = np.full(g.ny * g.nx, AREA_WEIGHT)
    path = _path_cells_flat(evaluation, g.nx)
    if path.size:
        others = layout[:i] + layout[i + 1 :]
        cov = getattr(ctx.evaluator, "coverage_mask", None)
        seen = (
            np.asarray(cov(others)).ravel()[path] if cov is not None else np.zeros(path.size, bool)
        )
        w[path[~seen]] = 1.0
    return w


class PathPool:
    """The adversary's optimal paths from the evaluations seen so far, per pair (exposure model).

    Every such path is a route the adversary may still take, so for any layout ``J`` is at
    most the mean over pairs of the cheapest pooled path's cost under that layout's coverage,
    divided by the pair's normalisation (docs/model.md §4, §6); with a graph backend the
    cost is the backend's own edge cost ``length (1 + eta (v_u + v_w) / 2)``, written per
    cell as ``eta`` times the cell's half-sum of adjacent edge lengths. This is the path
    relaxation the interdiction solver iterates on; here it ranks and prunes heading-exact
    poses before any objective evaluation. Paths are kept first-seen-first-dropped, at most
    ``size`` per pair.
    """

    def __init__(self, scenario, size: int = 24):
        self.grid = scenario.grid
        self.eta = float(scenario.model.eta)
        self.exposure = scenario.model.kind == "exposure"
        self.size = int(size)
        self.paths: list[list[tuple[np.ndarray, np.ndarray, float]]] = []
        self.keys: list[dict] = []
        self.norm: np.ndarray | None = None
        self._packs: dict = {}  # per pair, its paths as flat arrays (``_packed``)
        self._pos: np.ndarray | None = None  # scratch of bounds: -1 per cell

    def add(self, evaluation) -> None:
        """Pool the paths of an evaluation (no objective evaluation is made)."""
        if not self.exposure:
            return
        vals = np.asarray(evaluation.values, dtype=float)
        nrm = np.asarray(evaluation.normalised, dtype=float)
        if self.norm is None:
            with np.errstate(divide="ignore", invalid="ignore"):
                self.norm = np.where(nrm > 0, vals / nrm, 1.0)
            self.paths = [[] for _ in vals]
            self.keys = [{} for _ in vals]
        g = self.grid
        for p, cells in enumerate(evaluation.path_cells()):
            c = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
            if len(c) < 2:
                continue
            flat = c[:, 0] * g.nx + c[:, 1]
            key = flat.tobytes()
            if key in self.keys[p]:
                continue
            step = g.h * np.hypot(np.diff(c[:, 0]), np.diff(c[:, 1]))
            half = np.zeros(len(c))
            half[:-1] += 0.5 * step
            half[1:] += 0.5 * step
            self.keys[p][key] = True
            self._packs.pop(p, None)
            self.paths[p].append((flat, half, float(step.sum())))
            if len(self.paths[p]) > self.size:
                old = self.paths[p].pop(0)
                self.keys[p].pop(old[0].tobytes(), None)

    @property
    def ready(self) -> bool:
        return self.norm is not None and all(self.paths)

    def _packed(self, p: int):
        """Pair ``p``'s paths as flat arrays: ``(cells, half, lengths, row, first)``, path
        ``r`` holding ``cells[first[r]:first[r + 1]]`` (``row`` the path of each entry)."""
        got = self._packs.get(p)
        if got is None:
            paths = self.paths[p]
            sizes = np.array([c.size for c, _, _ in paths], dtype=np.int64)
            got = (
                np.concatenate([c for c, _, _ in paths]),
                np.concatenate([h for _, h, _ in paths]),
                np.array([n for _, _, n in paths]),
                np.repeat(np.arange(len(paths)), sizes),
                np.concatenate([[0], np.cumsum(sizes)]),
            )
            self._packs[p] = got
        return got

    def bounds(self, covered: np.ndarray, windows) -> np.ndarray:
        """Upper bounds on ``J`` for the poses of one camera given by ``windows``.

        ``covered`` is the flat coverage of the other cameras (fixed ones included) and
        ``windows`` a ``Windows`` of the camera's maximal scopes. Returns one bound per
        window: the mean over pairs of the cheapest pooled path's normalised cost when that
        window is added to ``covered``. Each pair's paths are costed by one compiled call
        (:func:`placement.solvers.move_kernels.pool_best`), with NumPy's sums: the bounds are
        those of :meth:`bounds_numpy` to the bit.
        """
        from .move_kernels import pool_best

        w = windows
        pos = self._pos
        if pos is None or pos.size != covered.size:
            pos = self._pos = np.full(covered.size, -1, dtype=np.int64)
        total = np.zeros(w.start.size)
        best = np.empty(w.start.size)
        flat = np.ascontiguousarray(w.flat, dtype=np.int64)
        start = np.ascontiguousarray(w.start, dtype=np.int64)
        stop = np.ascontiguousarray(w.stop, dtype=np.int64)
        for p in range(len(self.paths)):
            cells, half, lengths, _row, first = self._packed(p)
            pool_best(cells, half, lengths, first, covered, flat, start, stop, self.eta, pos, best)
            total += best / self.norm[p]
        return total / len(self.paths)

    def bounds_numpy(self, covered: np.ndarray, windows) -> np.ndarray:
        """:meth:`bounds` in NumPy alone: the reference the compiled kernel is tested against."""
        w = windows
        pos = np.full(covered.size, -1, dtype=np.int64)
        pos[w.flat] = np.arange(w.flat.size)
        total = np.zeros(w.start.size)
        span = 2 * w.n + 1  # row keys: ranks (< 2 n) and queries (<= 2 n) stay in their row
        for p in range(len(self.paths)):
            # all of the pair's paths at once (rows), the arithmetic of one path at a time
            # kept: each path's base sum over its own cells, each path's prefix sums along
            # its row (cumsum is sequential), each window's min over the paths; so the bounds
            # are bit-identical to a loop over the paths
            cells, half, lengths, row, first = self._packed(p)
            cov = covered[cells]
            base = np.empty(lengths.size)
            for r in range(lengths.size):
                a, b = first[r], first[r + 1]
                base[r] = lengths[r] + self.eta * float(np.sum(half[a:b][cov[a:b]]))
            k = pos[cells]
            vis = np.flatnonzero((k >= 0) & ~cov)
            # the visible uncovered cells by path, then angular rank (stable: path order)
            vis = vis[np.lexsort((k[vis], row[vis]))]
            kr, kk, ww = row[vis], k[vis], half[vis]
            count = np.bincount(kr, minlength=lengths.size)
            # twice round the circle per path: ranks kk then kk + n, each row's own cells
            start_r = np.concatenate([[0], np.cumsum(2 * count)])
            within = np.arange(vis.size) - np.repeat(start_r[:-1] // 2, count)
            rows2 = np.concatenate([kr, kr])
            cols2 = np.concatenate([within, within + count[kr]])
            keys2 = np.concatenate([kk, kk + w.n]) + rows2 * span
            wts2 = np.concatenate([ww, ww])
            order = np.lexsort((cols2, rows2))
            keys2, rows2, cols2, wts2 = keys2[order], rows2[order], cols2[order], wts2[order]
            c2 = np.zeros((lengths.size, 2 * int(count.max(initial=0)) + 1))
            c2[rows2, cols2 + 1] = wts2
            np.cumsum(c2, axis=1, out=c2)
            rr = np.arange(lengths.size)[:, None] * span
            hi = np.searchsorted(keys2, rr + w.stop[None, :]) - start_r[:-1, None]
            lo = np.searchsorted(keys2, rr + w.start[None, :]) - start_r[:-1, None]
            ar = np.arange(lengths.size)[:, None]
            added = c2[ar, hi] - c2[ar, lo]
            best = np.min(base[:, None] + self.eta * added, axis=0)
            total += best / self.norm[p]
        return total / len(self.paths)


class Windows:
    """The maximal heading-exact scopes of a camera at one position (``_windows``).

    ``flat`` are the visible cells (in range and sight, the own cell excepted) sorted by
    angle, ``n`` their number; window ``j`` holds ``flat[start[j]:stop[j]]`` taken
    cyclically (indices ``>= n`` wrap), at heading ``headings[j]``; ``own`` is the flat
    index of the camera's own cell.
    """

    def __init__(self, headings, flat, start, stop, own):
        self.headings, self.flat, self.start, self.stop, self.own = (
            headings,
            flat,
            start,
            stop,
            own,
        )
        self.n = flat.size

    def sums(self, weights: np.ndarray) -> np.ndarray:
        """Per window, the sum of ``weights`` (one per visible cell, in ``flat`` order)."""
        w = np.asarray(weights, dtype=float)
        c = np.concatenate([[0.0], np.cumsum(np.concatenate([w, w]))])
        return c[self.stop] - c[self.start]


def _windows(space, evaluator, cam):
    """The maximal heading-exact scopes of ``cam`` at its position (see ``critical_headings``)
    as a ``Windows``; ``None`` when the camera sees all around or nothing but its own cell."""
    a = float(cam.aperture)
    if a >= 360.0:
        return None
    g = space.grid
    nx = g.nx
    full = np.asarray(evaluator.scope(cam.moved(aperture=360.0))).ravel()
    flat = np.flatnonzero(full)
    own_iy, own_ix = g.cell_of(cam.x, cam.y)
    own = own_iy * nx + own_ix
    flat = flat[flat != own]
    if flat.size == 0:
        return None
    cx = g.xmin + (flat % nx + 0.5) * g.h
    cy = g.ymin + (flat // nx + 0.5) * g.h
    theta = np.degrees(np.arctan2(cy - cam.y, cx - cam.x)) % 360.0
    order = np.argsort(theta, kind="stable")
    theta, flat = theta[order], flat[order]
    n = theta.size
    t2 = np.concatenate([theta, theta + 360.0])
    end = np.searchsorted(t2, theta + a + 4e-8, side="right")
    end = np.minimum(end, np.arange(n) + n)
    prev_end = np.concatenate([[end[-1] - n], end[:-1]])
    keep = np.flatnonzero(end > prev_end)
    if keep.size == 0 or (end - np.arange(n) >= n).any():
        keep = np.array([int(np.argmax(end - np.arange(n)))])
    headings = (theta[keep] + 0.5 * a - HEADING_NUDGE) % 360.0
    return Windows(headings, flat, keep, end[keep], own)


class _Turned(Sequence):
    """``cam`` turned to each of ``headings``, each camera made when it is asked for.

    The choices of ``heading_choices`` differ only in their headings, and the kernels
    take one of them (``exact_aim``, ``exact_slide``, ``path_cover``) or a few
    (``exact_sweep``, ``exact_relocate``): making every camera up front was 206,000
    ``Camera.moved`` calls in a 120-evaluation ``sa`` run on the site plan, 0.8 of its 9.9 s.
    """

    __slots__ = ("cam", "headings")

    def __init__(self, cam, headings):
        self.cam = cam
        self.headings = headings

    def __len__(self) -> int:
        return len(self.headings)

    def __getitem__(self, k):
        if isinstance(k, slice):
            return [self[j] for j in range(*k.indices(len(self)))]
        return self.cam.moved(heading=float(self.headings[k]))


def heading_choices(ctx, layout, i, evaluation, cam):
    """Cameras at ``cam``'s position turned to maximal heading-exact scopes that could raise
    ``J``, best first, and a rank weight of each.

    With a ready ``ctx.pool`` (exposure model): the weight is the pooled-path upper bound on
    ``J`` and poses whose bound is below the current ``J`` are dropped (they cannot improve
    it, as no pooled path gets dearer than the current value). Otherwise: the weight counts
    the uncovered current-path cells seen, and poses seeing fewer than camera ``i`` does now
    are dropped.
    """
    pool = ctx.pool
    if pool is None or not pool.ready:
        return _count_choices(ctx, layout, i, evaluation, cam)
    win = _windows(ctx.space, ctx.evaluator, cam)
    if win is None:
        return [], np.zeros(0)
    headings = win.headings
    others = layout[:i] + layout[i + 1 :]
    covered = np.asarray(ctx.evaluator.coverage_mask(others)).ravel().copy()
    covered[win.own] = True  # the own cell is in every scope of this position
    ub = pool.bounds(covered, win)
    ok = np.flatnonzero(ub >= float(evaluation.objective) - 1e-12)
    ok = ok[np.lexsort((headings[ok], -ub[ok]))]
    return _Turned(cam, headings[ok]), ub[ok]


def _count_choices(ctx, layout, i, evaluation, cam):
    """Cameras at ``cam``'s position turned to maximal heading-exact scopes that could raise
    ``J`` (they see at least as many uncovered current-path cells as camera ``i`` does now),
    sorted by weight, heaviest first (ties: by heading). Returns ``(cameras, weights)``."""
    w = path_weights(layout, i, evaluation, ctx)
    got = critical_headings(ctx.space, ctx.evaluator, cam, w)
    if got is None:
        return [], np.zeros(0)
    headings, score = got
    now = float(np.sum(w[np.asarray(ctx.evaluator.scope(layout[i])).ravel()]))
    ok = np.flatnonzero(np.floor(score) >= np.floor(now))
    ok = ok[np.lexsort((headings[ok], -score[ok]))]
    return _Turned(cam, headings[ok]), score[ok]


def _pick(scores: np.ndarray, rng, top: int = EXACT_TOP) -> int:
    """Index of a heavy choice: half the time among the heaviest, else one of the ``top``
    heaviest distinct weights (so repeated proposals explore)."""
    levels = np.unique(scores)[::-1][:top]
    level = levels[0] if rng.random() < 0.5 else levels[int(rng.integers(levels.size))]
    pick = np.flatnonzero(np.abs(scores - level) <= 1e-12)
    return int(pick[int(rng.integers(pick.size))])


def c_exact_aim(layout, evaluation, ctx, rng):
    """Keep one camera's position and turn it to a heading-exact maximal scope that could
    raise ``J`` (``heading_choices``). The optima of the built-ins have a cell centre exactly
    on a sector edge, a needle in heading that a continuous draw never hits; this kernel
    lands on such headings by construction."""
    i = int(rng.integers(len(layout)))
    cams, scores = heading_choices(ctx, layout, i, evaluation, layout[i])
    if not cams:
        return None
    return Proposal(_replace(layout, i, cams[_pick(scores, rng)]), "exact_aim")


def c_exact_slide(layout, evaluation, ctx, rng):
    """Move one camera a small step (along its wall for ``mount = "walls"``), then turn it to
    a heading-exact maximal scope (as ``exact_aim``)."""
    i = int(rng.integers(len(layout)))
    step = ctx.space.perturb(layout[i], rng, sigma_xy=ctx.sigma_xy, sigma_heading=0.0)
    if step is None:
        return None
    cams, scores = heading_choices(ctx, layout, i, evaluation, step)
    if not cams:
        return None
    return Proposal(_replace(layout, i, cams[_pick(scores, rng)]), "exact_slide")


def c_exact_cover(layout, evaluation, ctx, rng):
    """``path_cover`` with every draw turned to a heavy heading-exact scope before the draws
    are compared (by the uncovered path cells each sees)."""
    prop = _c_path_cover(layout, evaluation, ctx, rng, exact=True)
    return None if prop is None else Proposal(prop.layout, "exact_cover")


def exact_sweep(layout, evaluation, ctx, rng, *, sigma_xy: float, limit: int, positions: int = 4):
    """Several proposals for one camera: its heading-exact maximal scopes that could raise
    ``J`` (``heading_choices``) at its own position and at ``positions`` small steps away
    (Gaussian, ``sigma_xy`` m; along the walls for ``mount = "walls"``), the ``limit`` best
    ranked over all those positions. A greedy phase evaluates them all and keeps the best:
    the ranking is only a bound (the adversary reroutes), so the objective decides."""
    i = int(rng.integers(len(layout)))
    spots = [layout[i]]
    for _ in range(positions):
        cam = ctx.space.perturb(layout[i], rng, sigma_xy=sigma_xy, sigma_heading=0.0)
        if cam is not None:
            spots.append(cam)
    choices, ranks = [], []  # (the spot's choices, index in them) per choice
    for spot in spots:
        c, r = heading_choices(ctx, layout, i, evaluation, spot)
        choices.extend((c, j) for j in range(len(c)))
        ranks.extend(np.asarray(r, dtype=float).tolist())
    if not choices:
        return []
    order = np.argsort(-np.asarray(ranks), kind="stable")[:limit]
    picked = (choices[int(k)] for k in order)
    return [Proposal(_replace(layout, i, c[j]), "exact_sweep") for c, j in picked]


RELOCATE_SITES = 24  # mount points kept by the path-cell prefilter of ``exact_relocate``
# Bounds on what ``RelocationSites`` holds, so a site-sized plan cannot exhaust memory (an
# unbounded build on the 200 x 120 concourse took over 20 GB: ~94,000 lattice points, each
# with thousands of visible cells stored twice). The lattice is thinned to at most
# RELOCATE_POINTS points, and a camera kind's windows stop at RELOCATE_ENTRIES cells in all,
# the sites being taken in a spread order (every prefix covers the plan evenly). Every
# built-in of the comparison study fits under both, so its runs are unchanged.
RELOCATE_POINTS = 100_000
RELOCATE_ENTRIES = 1 << 23


def spread_order(n: int) -> np.ndarray:
    """``0 .. n-1`` in bit-reversed order: every prefix of it is spread evenly over the
    range (a van der Corput sequence), so a prefix of lattice points covers the plan."""
    n = int(n)
    if n <= 1:
        return np.arange(n, dtype=np.int64)
    bits = int(n - 1).bit_length()
    i = np.arange(1 << bits, dtype=np.int64)
    r = np.zeros_like(i)
    for b in range(bits):
        r |= ((i >> b) & 1) << (bits - 1 - b)
    return r[r < n]


@dataclass(frozen=True)
class _KindSites:
    """The windows of one camera kind at every built site of ``RelocationSites``, as one set
    of arrays: ``flat`` (each site's visible cells twice round, at ``offset``, ``size`` cells),
    ``start``/``stop`` into it and ``headings`` per window, the site index ``site``, the
    first window ``first`` and the own cell ``own`` per built site (in site order)."""

    flat: np.ndarray
    start: np.ndarray
    stop: np.ndarray
    headings: np.ndarray
    site: np.ndarray
    first: np.ndarray
    offset: np.ndarray
    size: np.ndarray
    own: np.ndarray


class RelocationSites:
    """Mount points spread over the whole plan and the maximal heading-exact scopes at each,
    for ``exact_relocate``: wall points ``h`` apart (``mount = "walls"``, as the dense
    exact candidates place them) or the valid points of the half-cell lattice (free mount).

    The scopes at a point depend on the camera's aperture and range only, so they are built
    once per camera kind (scope look-ups, cached, not objective evaluations) and kept as one
    concatenated array: ``prefilter`` then scores every site at once. Memory is bounded
    (``RELOCATE_POINTS``, ``RELOCATE_ENTRIES``; docs/solvers.md, ``polish_relocate``): on a
    large plan the points are thinned and a kind's windows cover a spread subset of them.
    The points are built on first use, so a run that never relocates does not pay for them.
    """

    def __init__(self, space):
        self._space = space
        self._points = None
        self._kinds: dict = {}
        self._visited: set = set()

    @property
    def points(self) -> np.ndarray:
        """The mount points, ``(n, 2)`` in metres."""
        if self._points is None:
            self._points = self._build_points(self._space)
        return self._points

    @staticmethod
    def _build_points(space) -> np.ndarray:
        from .headings import wall_points

        g = space.grid
        if space.mount == "walls":
            pts = wall_points(space.scenario, g.h)
            if len(pts) > RELOCATE_POINTS:
                pts = pts[:: -(-len(pts) // RELOCATE_POINTS)]
            return pts
        half = 0.5 * g.h
        nxs = int(round((g.xmax - g.xmin) / half)) + 1
        nys = int(round((g.ymax - g.ymin) / half)) + 1
        # thin a lattice beyond the bound by a whole factor, keeping it a lattice
        step = max(1, math.ceil(math.sqrt(nxs * nys / RELOCATE_POINTS)))
        while -(-nxs // step) * -(-nys // step) > RELOCATE_POINTS:
            step += 1
        xs = g.xmin + half * np.arange(0, nxs, step)
        ys = g.ymin + half * np.arange(0, nys, step)
        return np.array(
            [(x, y) for y in ys for x in xs if space.valid_point(float(x), float(y))]
        ).reshape(-1, 2)

    def first_visit(self, layout, slot: int) -> bool:
        """Whether ``(layout, slot)`` is asked for the first time (then it is remembered)."""
        key = (layout, slot)
        if key in self._visited:
            return False
        if len(self._visited) > 100_000:  # a bound on memory; forgetting only costs time
            self._visited.clear()
        self._visited.add(key)
        return True

    def _kind(self, space, evaluator, cam):
        key = (float(cam.aperture), float(cam.range), cam.type)
        if key in self._kinds:
            return self._kinds[key]
        built = {}
        total = 0
        for k in spread_order(len(self.points)):
            x, y = self.points[int(k)]
            win = _windows(space, evaluator, cam.moved(x=float(x), y=float(y)))
            if win is None:
                continue
            if built and total + 2 * win.n > RELOCATE_ENTRIES:
                break  # the bound on memory: the sites built so far are spread evenly
            built[int(k)] = win
            total += 2 * win.n
        got = None
        if built:
            flats, starts, stops, heads = [], [], [], []
            ids, first, offsets, sizes, owns = [], [], [], [], []
            offset = nwin = 0
            for k in sorted(built):  # site order, as ``prefilter`` breaks ties by it
                win = built[k]
                # each site's cells twice round (windows wrap), at this site's offset
                flats.append(np.concatenate([win.flat, win.flat]))
                starts.append(win.start + offset)
                stops.append(win.stop + offset)
                heads.append(win.headings)
                ids.append(k)
                first.append(nwin)
                offsets.append(offset)
                sizes.append(win.n)
                owns.append(win.own)
                offset += 2 * win.n
                nwin += win.start.size
            got = _KindSites(
                flat=np.concatenate(flats),
                start=np.concatenate(starts),
                stop=np.concatenate(stops),
                headings=np.concatenate(heads),
                site=np.array(ids, dtype=np.int64),
                first=np.array(first, dtype=np.int64),
                offset=np.array(offsets, dtype=np.int64),
                size=np.array(sizes, dtype=np.int64),
                own=np.array(owns, dtype=np.int64),
            )
        self._kinds[key] = got
        return got

    def windows(self, space, evaluator, cam, k: int):
        """The ``Windows`` of ``cam``'s kind at site ``k`` (a site ``prefilter`` returned), as
        ``_windows`` gives them at that point: rebuilt from the kind's arrays (views, no
        copy), since the scopes at a point do not depend on the heading."""
        got = self._kind(space, evaluator, cam)
        if got is None:
            return None
        r = int(np.searchsorted(got.site, int(k)))
        if r >= got.site.size or got.site[r] != int(k):
            return None
        a = int(got.first[r])
        b = int(got.first[r + 1]) if r + 1 < got.first.size else got.start.size
        off, n = int(got.offset[r]), int(got.size[r])
        return Windows(
            got.headings[a:b],
            got.flat[off : off + n],
            got.start[a:b] - off,
            got.stop[a:b] - off,
            int(got.own[r]),
        )

    def prefilter(self, space, evaluator, cam, weights, keep: int) -> np.ndarray:
        """Indices of the ``keep`` sites whose best window holds most ``weights`` (flat, per
        cell), best first (ties: by site order)."""
        from .move_kernels import site_best

        got = self._kind(space, evaluator, cam)
        if got is None:
            return np.zeros(0, dtype=np.int64)
        best = np.full(len(self.points), -np.inf)
        # one pass over the kind's cells, the sums of prefilter_numpy to the bit
        w = np.ascontiguousarray(weights, dtype=float)
        site_best(w, got.flat, got.start, got.stop, got.first, got.offset, got.size, got.site, best)
        order = np.lexsort((np.arange(best.size), -best))
        order = order[np.isfinite(best[order])]
        return order[:keep]

    def prefilter_numpy(self, space, evaluator, cam, weights, keep: int) -> np.ndarray:
        """:meth:`prefilter` in NumPy alone: the reference the compiled kernel is tested against."""
        got = self._kind(space, evaluator, cam)
        if got is None:
            return np.zeros(0, dtype=np.int64)
        c = np.concatenate([[0.0], np.cumsum(weights[got.flat])])
        score = c[got.stop] - c[got.start]
        best = np.full(len(self.points), -np.inf)
        # each site's windows are contiguous: a segmented max
        best[got.site] = np.maximum.reduceat(score, got.first)
        order = np.lexsort((np.arange(best.size), -best))
        order = order[np.isfinite(best[order])]
        return order[:keep]


def _site_bounds(ctx, cam, k: int, covered0: np.ndarray):
    """``(windows, bounds)`` of ``cam``'s kind at relocation site ``k``: its maximal
    heading-exact scopes and, for each, the pooled-path upper bound on ``J`` with the other
    cameras' flat coverage ``covered0`` (the site's own cell counted as covered, as it is in
    every scope there); ``None`` when the site has no window."""
    win = ctx.sites.windows(ctx.space, ctx.evaluator, cam, k)
    if win is None:
        return None
    covered = covered0.copy()
    covered[win.own] = True
    return win, ctx.pool.bounds(covered, win)


def exact_relocate(layout, evaluation, ctx, rng, *, limit: int):
    """Several proposals that move one camera anywhere on the plan: the ``limit`` best ranked
    heading-exact poses over the mount points of ``ctx.sites``.

    The sites are prefiltered by how many of the current paths' cells, left uncovered by the
    other cameras, their best maximal scope holds (``path_weights``); the ``RELOCATE_SITES``
    best are ranked as ``heading_choices`` ranks poses (by the pooled-path upper bound on
    ``J``, dropping poses that cannot raise it). Why: a chain's local optimum often has all
    but one camera right (office: two of the best layout's three), and the missing pose is
    far from the misplaced camera, where no small step or path-guided draw goes; ranking the
    whole plan by the escape paths costs scope look-ups, not evaluations.
    """
    sites = ctx.sites
    if sites is None or not len(layout):
        return []
    i = int(rng.integers(len(layout)))
    # the proposals depend on the layout and the slot only (the pool changes little), and a
    # greedy phase never evaluates a layout twice: a second call would only cost time
    if not sites.first_visit(layout, i):
        return []
    cam = layout[i]
    w = path_weights(layout, i, evaluation, ctx)
    picked = sites.prefilter(ctx.space, ctx.evaluator, cam, w, RELOCATE_SITES)
    pool = ctx.pool
    ranked = []  # (rank, site order, heading)
    if pool is not None and pool.ready:
        covered0 = np.asarray(ctx.evaluator.coverage_mask(layout[:i] + layout[i + 1 :])).ravel()
    for n, k in enumerate(picked):
        x, y = sites.points[int(k)]
        spot = cam.moved(x=float(x), y=float(y))
        if pool is None or not pool.ready:
            c, r = _count_choices(ctx, layout, i, evaluation, spot)
            ranked.extend((float(r[j]), n, c[j].heading) for j in range(min(2, len(c))))
            continue
        got = _site_bounds(ctx, cam, int(k), covered0)
        if got is None:
            continue
        win, ub = got
        ok = np.flatnonzero(ub >= float(evaluation.objective) - 1e-12)
        ok = ok[np.lexsort((win.headings[ok], -ub[ok]))][:2]
        ranked.extend((float(ub[j]), n, float(win.headings[j])) for j in ok)
    ranked.sort(key=lambda t: (-t[0], t[1]))
    out = []
    for _, n, heading in ranked[:limit]:
        x, y = sites.points[int(picked[n])]
        new = cam.moved(x=float(x), y=float(y), heading=float(heading))
        out.append(Proposal(_replace(layout, i, new), "exact_relocate"))
    return out


# mount points per camera kept by the prefilter of ``exact_relocate_pair`` (measured on a
# tiny-corridor miss: 24 never reached the better basin, 48 did in the third round)
PAIR_SITES = 48
PAIR_HEADINGS = 3  # maximal scopes kept per mount point (best single-camera bounds first)


def _pair_poses(ctx, cam, covered0, weights):
    """Heading-exact poses of ``cam``'s kind over the relocation sites for one camera of a
    pair: the ``PAIR_SITES`` sites whose best window holds most ``weights``, at each the
    ``PAIR_HEADINGS`` windows with the highest single-camera pooled bound given ``covered0``
    (ties: by heading). Returns ``(cameras, scopes)``: ``scopes`` a boolean ``(m, cells)``
    matrix of each pose's scope (its window and its own cell, as ``PathPool.bounds`` counts
    them)."""
    sites = ctx.sites
    picked = sites.prefilter(ctx.space, ctx.evaluator, cam, weights, PAIR_SITES)
    cams, rows = [], []
    for k in picked:
        got = _site_bounds(ctx, cam, int(k), covered0)
        if got is None:
            continue
        win, ub = got
        top = np.lexsort((win.headings, -ub))[:PAIR_HEADINGS]
        x, y = sites.points[int(k)]
        for j in top:
            cams.append(cam.moved(x=float(x), y=float(y), heading=float(win.headings[j])))
            sel = np.arange(int(win.start[j]), int(win.stop[j])) % win.n
            row = np.zeros(covered0.size, dtype=bool)
            row[win.flat[sel]] = True
            row[win.own] = True
            rows.append(row)
    if not rows:
        return [], np.zeros((0, covered0.size), dtype=bool)
    return cams, np.array(rows)


def pair_bounds(
    pool, covered0: np.ndarray, scopes_a: np.ndarray, scopes_b: np.ndarray, memo=None
):
    """Pooled-path upper bounds on ``J`` for every pair of poses ``(a, b)``: ``(ma, mb)``.

    ``covered0`` is the flat coverage of the cameras that stay, ``scopes_a`` / ``scopes_b``
    boolean ``(m, cells)`` scopes of the two moved cameras' candidate poses. As
    ``PathPool.bounds``, for two cameras at once: per pooled path, its cost under
    ``covered0`` plus ``eta`` times the half-lengths of its cells that either pose newly
    covers (inclusion-exclusion: a's share plus b's minus their overlap, matrix products
    over the path's cells); the cheapest path per pair of endpoints, normalised, averaged.

    ``memo``: a dict kept by a caller that asks again with the same ``covered0`` and scopes
    while the pool grows (``_pair_rounds``): each pooled path's ``(ma, mb)`` costs are
    computed once and read back afterwards (the same arrays, so the same bounds).
    """
    ma, mb = scopes_a.shape[0], scopes_b.shape[0]
    total = np.zeros((ma, mb))
    eta = pool.eta
    for p, paths in enumerate(pool.paths):
        best = np.full((ma, mb), np.inf)
        for path in paths:
            # keyed by the pooled tuple's identity, which the entry keeps alive (so the id
            # cannot pass to another path)
            got = None if memo is None else memo.get(id(path))
            if got is None:
                cells, half, length = path
                cov = covered0[cells]
                base = length + eta * float(np.sum(half[cov]))
                u = np.where(cov, 0.0, half)
                a = scopes_a[:, cells].astype(float)
                b = scopes_b[:, cells].astype(float)
                added = (a @ u)[:, None] + (b @ u)[None, :] - (a * u) @ b.T
                cost = base + eta * added
                if memo is not None:
                    memo[id(path)] = (path, cost)
            else:
                cost = got[1]
            np.minimum(best, cost, out=best)
        total += best / pool.norm[p]
    return total / len(pool.paths)


def exact_relocate_pair(layout, evaluation, ctx, rng, *, limit: int):
    """Several proposals that move two cameras at once anywhere on the plan: the ``limit``
    pairs of heading-exact poses over ``ctx.sites`` with the highest pooled-path bound on
    ``J`` for the pair (``pair_bounds``), pairs that cannot raise ``J`` dropped.

    Two random slots; the poses of each are those of ``_pair_poses``, prefiltered by the
    current paths' cells that the cameras staying leave uncovered. Why: on tiny-corridor
    the misses are layouts where no single camera can move to a better place (each camera
    blocks one side of the corridor, and the better pair blocks it differently), so any
    one-camera kernel, ``exact_relocate`` included, is stuck there; the pair bound ranks
    joint moves by the adversary's pooled escape routes before any evaluation. Needs a
    ready ``ctx.pool`` (exposure model, graph backend); each ``(layout, pair)`` is proposed
    once.
    """
    sites, pool = ctx.sites, ctx.pool
    if sites is None or pool is None or not pool.ready or len(layout) < 2:
        return []
    i, j = sorted(int(v) for v in rng.choice(len(layout), size=2, replace=False))
    if not sites.first_visit(layout, (i, j)):
        return []
    stay = tuple(c for k, c in enumerate(layout) if k not in (i, j))
    covered0 = np.asarray(ctx.evaluator.coverage_mask(stay)).ravel().copy()
    g = ctx.space.grid
    w = np.full(g.ny * g.nx, AREA_WEIGHT)
    path = _path_cells_flat(evaluation, g.nx)
    w[path[~covered0[path]]] = 1.0
    cams_a, sa = _pair_poses(ctx, layout[i], covered0, w)
    if not cams_a:
        return []
    same = (layout[i].aperture, layout[i].range, layout[i].type) == (
        layout[j].aperture,
        layout[j].range,
        layout[j].type,
    )
    cams_b, sb = (cams_a, sa) if same else _pair_poses(ctx, layout[j], covered0, w)
    if not cams_b:
        return []
    return _pair_rounds(layout, evaluation, pool, covered0, (i, j), cams_a, sa, cams_b, sb, limit)


def _pair_rounds(layout, evaluation, pool, covered0, slots, cams_a, sa, cams_b, sb, limit):
    """Up to ``limit`` proposals, one at a time: each the pair with the highest pooled bound
    under the pool as it is then (the caller evaluates a proposal and pools its paths
    before asking for the next, so each evaluation cuts its pair's bound down to its value:
    a row-generation round per proposal); stops when no pair's bound reaches ``J``."""
    i, j = slots
    same = cams_a is cams_b
    tried = np.zeros((len(cams_a), len(cams_b)), dtype=bool)
    if same:  # (a, b) and (b, a) are the same layout up to the order of two equal kinds
        tried[np.tril_indices(len(cams_a))] = True
    target = float(evaluation.objective) - 1e-9
    memo = {}  # the pooled paths' costs for these scopes, computed once over the rounds
    for _ in range(limit):
        ub = pair_bounds(pool, covered0, sa, sb, memo)
        ub[tried] = -np.inf
        flat = ub.ravel()
        f = int(np.argmax(flat))  # ties: the first pair in order
        if not flat[f] >= target:
            return
        a, b = divmod(f, ub.shape[1])
        tried[a, b] = True
        new = list(layout)
        new[i], new[j] = cams_a[a], cams_b[b]
        yield Proposal(tuple(new), "exact_relocate_pair")


def _c_path_guided(layout, evaluation, ctx, rng):
    # Heuristic in the continuous space: the reverse density of a rejection-sampled pose
    # has no closed form, so no Hastings term is applied (documented in annealing.py).
    nx = ctx.space.grid.nx
    flat = _uncovered_first(_path_cells_flat(evaluation, nx), evaluation)
    if flat.size == 0:
        return None
    f = int(flat[int(rng.integers(flat.size))])
    cam = ctx.space.seeing((f // nx, f % nx), ctx.evaluator, rng)
    if cam is None:
        return None
    i = int(rng.integers(len(layout)))
    return Proposal(_replace(layout, i, cam), "path_guided")


# ------------------------------------------------------------------ candidate kernels
def _d_resample(layout, evaluation, ctx, rng):
    sp: CandidateSpace = ctx.space
    present = set(sp.indices(layout))
    j = sp.sample_absent(present, rng)
    if j is None:
        return None
    i = int(rng.integers(len(layout)))
    # symmetric: 1 / (n (K - n)) both ways
    return Proposal(_replace(layout, i, sp.candidates[j]), "resample")


def _d_local(layout, ctx, rng, pool_of, move):
    sp: CandidateSpace = ctx.space
    idx = sp.indices(layout)
    present = set(idx)
    i = int(rng.integers(len(layout)))
    old = idx[i]
    avail = [int(j) for j in pool_of(old) if int(j) not in present]
    if not avail:
        return None
    new = avail[int(rng.integers(len(avail)))]
    present_new = (present - {old}) | {new}
    back = [int(j) for j in pool_of(new) if int(j) not in present_new]
    # q(x->y) = 1/(n |avail_x|), q(y->x) = 1/(n |avail_y|): the pools differ in size
    log_ratio = math.log(len(avail)) - math.log(len(back)) if ctx.hastings else 0.0
    return Proposal(_replace(layout, i, sp.candidates[new]), move, log_ratio)


def _d_perturb(layout, evaluation, ctx, rng):
    return _d_local(layout, ctx, rng, lambda k: ctx.space.neighbours(k, ctx.sigma_xy), "perturb")


def _d_rotate(layout, evaluation, ctx, rng):
    return _d_local(layout, ctx, rng, ctx.space.same_position, "rotate")


def _eligible(sp: CandidateSpace, evaluation, present: set[int]):
    """Path cells (uncovered ones first) with a candidate not in ``present`` seeing them.

    Returns ``(cells, n_available)``: flat cells (with multiplicity over pairs) and how many
    absent candidates see each (vectorised over the path: this runs twice per proposal).
    """
    nx = sp.scenario.grid.nx
    flat = _uncovered_first(_path_cells_flat(evaluation, nx), evaluation)
    if flat.size == 0:  # no path to guide by: nothing eligible (no scope look-up needed)
        return flat, np.zeros(0, dtype=np.int64)
    indptr, _ = sp.seers()
    n = (indptr[flat + 1] - indptr[flat]).astype(np.int64)
    for j in present:
        n -= sp.scope_flat(j)[flat]
    keep = n > 0
    return flat[keep], n[keep]


def _path_density(sp, evaluation, present: set[int], target: int) -> float:
    """q(choose candidate ``target``) of the path-guided kernel in a state (slot factor cancels)."""
    cells, counts = _eligible(sp, evaluation, present)
    if cells.size == 0:
        return 0.0
    sees = sp.scope_flat(target)[cells]
    return float(np.sum(sees / counts)) / cells.size


def _d_path_guided(layout, evaluation, ctx, rng):
    sp: CandidateSpace = ctx.space
    idx = sp.indices(layout)
    present = set(idx)
    cells, counts = _eligible(sp, evaluation, present)
    if cells.size == 0:
        return None
    f = int(cells[int(rng.integers(cells.size))])
    seers = [int(j) for j in sp.seers_of(f) if int(j) not in present]
    new = seers[int(rng.integers(len(seers)))]
    i = int(rng.integers(len(layout)))
    old = idx[i]
    new_layout = _replace(layout, i, sp.candidates[new])
    if not ctx.hastings:
        return Proposal(new_layout, "path_guided")
    forward = _path_density(sp, evaluation, present, new)
    present_new = (present - {old}) | {new}

    def reverse(new_evaluation, _present=present_new, _old=old):
        q = _path_density(sp, new_evaluation, _present, _old)
        return math.log(q) if q > 0.0 else -math.inf

    return Proposal(new_layout, "path_guided", -math.log(forward), reverse)


def _resample_all(layout, evaluation, ctx, rng):
    return Proposal(ctx.space.sample_layout(len(layout), rng), "resample_all")


CONTINUOUS_KERNELS = {
    "resample": _c_resample,
    "resample_all": _resample_all,
    "perturb": _c_perturb,
    "rotate": _c_rotate,
    "path_guided": _c_path_guided,
    "aim": _c_aim,
    "path_cover": _c_path_cover,
    "snap": _c_snap,
    "exact_aim": c_exact_aim,
    "exact_slide": c_exact_slide,
    "exact_cover": c_exact_cover,
}
DISCRETE_KERNELS = {
    "resample": _d_resample,
    "resample_all": _resample_all,
    "perturb": _d_perturb,
    "rotate": _d_rotate,
    "path_guided": _d_path_guided,
    # on a candidate set the headings at a position are few: "aim" is the exact rotate kernel
    "aim": _d_rotate,
    # and "path_cover" the exact path-guided kernel (its Hastings ratio is computable)
    "path_cover": _d_path_guided,
    "snap": _d_rotate,
    # a candidate set has its headings already: the exact kernels are its local kernels
    "exact_aim": _d_rotate,
    "exact_slide": _d_perturb,
    "exact_cover": _d_path_guided,
}


def propose(
    move: str, layout: Layout, evaluation, ctx: MoveContext, rng: np.random.Generator
) -> Proposal | None:
    """Draw a fixed-size proposal from the current ``layout`` (non-empty).

    ``move`` is one of ``MOVES``. ``mixed`` picks a kernel with ``ctx.weights`` (independent
    of the state, so each kernel's own Hastings term keeps detailed balance). A kernel that
    finds nothing to propose (no free neighbour, no path cell a camera can see) returns
    ``None`` and ``propose`` falls back to ``resample``; that fallback is state-dependent,
    so in those rare states the chain is a heuristic.
    """
    table = DISCRETE_KERNELS if isinstance(ctx.space, CandidateSpace) else CONTINUOUS_KERNELS
    if move == "mixed":
        names = list(ctx.weights)
        w = np.array([ctx.weights[m] for m in names], dtype=float)
        move = names[int(rng.choice(len(names), p=w / w.sum()))]
    prop = table[move](layout, evaluation, ctx, rng)
    if prop is None and move != "resample":
        prop = table["resample"](layout, evaluation, ctx, rng)
    return prop
