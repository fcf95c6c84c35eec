"""Search spaces: continuous poses under the mount rule, and docs/model.md §7 candidate sets."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from placement.camera import Camera, Layout
from placement.errors import PlacementInputError

from .headings import heading_exact_candidates
from .mounts import mount_cells, nearest_on_edges, wall_edges

__all__ = [
    "CandidateSpace",
    "ContinuousSpace",
    "generate_candidates",
    "mount_cells",
    "wall_edges",
]


def generate_candidates(scenario) -> tuple[Camera, ...]:
    """The docs/model.md §7 candidate set of a scenario.

    The explicit ``[[placement.candidates]]`` list when given; else the centres of free cells
    ``(iy, ix)`` with ``ix % stride == 0`` and ``iy % stride == 0`` (only those 4-adjacent to
    a blocked cell or the region edge when ``mount = "walls"``), each with ``headings``
    headings ``k * 360 / headings``, aperture and range from ``[camera_defaults]``. Order:
    row-major over cells, then heading index; stable, so candidate indices are reproducible.

    Raises
    ------
    PlacementInputError
        When the rules yield no candidate.
    """
    rules = scenario.placement
    if rules.candidates is not None:
        cams = tuple(rules.candidates)
    elif rules.headings == "exact":
        cams = heading_exact_candidates(scenario).cameras  # every heading that matters
    else:
        stride = int(rules.stride)
        headings = int(rules.headings)
        if stride < 1 or headings < 1:
            raise PlacementInputError(
                f"placement.stride and placement.headings must be >= 1, got {stride}, {headings}"
            )
        cells = mount_cells(scenario, rules.mount)
        keep = (cells[:, 0] % stride == 0) & (cells[:, 1] % stride == 0)
        cams = []
        for iy, ix in cells[keep]:
            x, y = scenario.grid.centre(int(iy), int(ix))
            for k in range(headings):
                cams.append(scenario.make_camera(x, y, k * 360.0 / headings))
        cams = tuple(cams)
    if not cams:
        raise PlacementInputError(
            f"{scenario.source or scenario.name}: the candidate set is empty "
            "(check placement.stride, placement.mount, placement.headings)"
        )
    return cams


class ContinuousSpace:
    """Poses drawn by the mount rule: uniform over the free area, or over the wall edges.

    Headings are uniform in ``[0, 360)``; aperture and range come from the camera type (drawn
    uniformly from ``[[camera_types]]`` when the scenario has any) or ``[camera_defaults]``.

    Parameters
    ----------
    scenario
        The scenario.
    mount
        ``"free"`` (x, y uniform over free cells) or ``"walls"`` (uniform along the sides
        between free cells and blocked cells or the region edge).
    """

    kind = "continuous"

    def __init__(self, scenario, *, mount: str = "free"):
        self.scenario = scenario
        self.grid = scenario.grid
        self.mount = mount
        self.free = ~np.asarray(scenario.blocked, dtype=bool)
        self.cells = mount_cells(scenario, mount)
        self.n_positions = len(self.cells)
        self.edges = wall_edges(scenario) if mount == "walls" else None
        self.types: tuple[str | None, ...] = tuple(t.name for t in scenario.camera_types) or (None,)
        h = scenario.placement.headings
        # "exact" has no fixed count; 8 stands in for the nominal size below
        self.headings = 8 if h == "exact" else max(1, int(h))

    @property
    def size(self) -> int:
        """A nominal count of distinct options (mount cells x headings x types).

        Used as ``K`` in the reversible-jump proposal ratio: it treats the continuum as that
        many cells of equal prior mass, so the birth/death entropy term is that of the
        corresponding discrete problem.
        """
        return self.n_positions * self.headings * len(self.types)

    # ---------------------------------------------------------------- sampling
    def _camera(self, x: float, y: float, heading: float, rng, type_: str | None = None):
        if type_ is None and self.types != (None,):
            type_ = self.types[int(rng.integers(len(self.types)))]
        return self.scenario.make_camera(float(x), float(y), float(heading) % 360.0, type_)

    def sample_point(self, rng: np.random.Generator) -> tuple[float, float]:
        """A mount point: uniform over free area, or uniform along the wall edges."""
        if self.n_positions == 0:
            raise PlacementInputError("no mount positions in this scenario")
        if self.mount == "walls":
            x0, y0, x1, y1 = self.edges[int(rng.integers(len(self.edges)))]
            t = rng.random()
            return (x0 + t * (x1 - x0), y0 + t * (y1 - y0))
        iy, ix = self.cells[int(rng.integers(self.n_positions))]
        h = self.grid.h
        return (
            self.grid.xmin + (ix + rng.random()) * h,
            self.grid.ymin + (iy + rng.random()) * h,
        )

    def sample(self, rng: np.random.Generator) -> Camera:
        """One camera with a uniformly random pose (and type)."""
        x, y = self.sample_point(rng)
        heading = rng.uniform(0.0, 360.0)
        return self._camera(x, y, heading, rng)

    def sample_layout(self, n: int, rng: np.random.Generator) -> Layout:
        """``n`` independent uniform cameras."""
        return tuple(self.sample(rng) for _ in range(n))

    def valid_point(self, x: float, y: float) -> bool:
        """Whether ``(x, y)`` obeys the mount rule (free mount: in a free cell's closure)."""
        g = self.grid
        if not (g.xmin <= x <= g.xmax and g.ymin <= y <= g.ymax):
            return False
        iy, ix = g.cell_of(x, y)
        return bool(self.free[iy, ix])

    def snap_to_wall(self, x: float, y: float) -> tuple[float, float]:
        """The nearest point on a wall edge (walls mount)."""
        return nearest_on_edges(self.edges, x, y)

    def perturb(
        self,
        camera: Camera,
        rng: np.random.Generator,
        *,
        sigma_xy: float,
        sigma_heading: float,
        tries: int = 20,
    ) -> Camera | None:
        """A Gaussian step of position (m) and heading (deg); keeps the camera's type.

        Free mount: a step leaving the free area is redrawn (up to ``tries`` times, then
        ``None``). Walls mount: the stepped point is snapped to the nearest wall edge. Both
        make the kernel only approximately symmetric near walls; it is used as a heuristic.
        """
        for _ in range(tries):
            x = camera.x + sigma_xy * rng.standard_normal()
            y = camera.y + sigma_xy * rng.standard_normal()
            heading = (camera.heading + sigma_heading * rng.standard_normal()) % 360.0
            if self.mount == "walls":
                x, y = self.snap_to_wall(x, y)
            elif not self.valid_point(x, y):
                continue
            return self.scenario.make_camera(x, y, heading, camera.type)
        return None

    def rotate(self, camera: Camera, rng: np.random.Generator) -> Camera:
        """The same camera with a uniformly random new heading (symmetric kernel)."""
        return camera.moved(heading=float(rng.uniform(0.0, 360.0)))

    def seeing(
        self, cell: tuple[int, int], evaluator, rng: np.random.Generator, *, tries: int = 12
    ) -> Camera | None:
        """A random camera whose scope contains ``cell`` (rejection sampling; ``None`` if none found).

        Position: uniform over mount points within the camera's range of the cell centre;
        heading: towards the cell, jittered within the aperture. Line of sight is checked
        with ``evaluator.sees`` (the scope's own test of that one cell, not counted as an
        evaluation).
        """
        g = self.grid
        cx, cy = g.centre(int(cell[0]), int(cell[1]))
        diag = math.hypot(g.xmax - g.xmin, g.ymax - g.ymin)
        # a rejected camera's scope is never used: test the one cell instead of filling it
        sees = evaluator.sees
        for _ in range(tries):
            type_ = self.types[int(rng.integers(len(self.types)))]
            proto = self.scenario.make_camera(cx, cy, 0.0, type_)
            radius = min(float(proto.range), diag)
            if self.mount == "walls":
                e = self.edges
                mx, my = 0.5 * (e[:, 0] + e[:, 2]), 0.5 * (e[:, 1] + e[:, 3])
                near = np.flatnonzero(np.hypot(mx - cx, my - cy) <= radius)
                if near.size == 0:
                    return None
                x0, y0, x1, y1 = e[near[int(rng.integers(near.size))]]
                t = rng.random()
                x, y = x0 + t * (x1 - x0), y0 + t * (y1 - y0)
            else:
                r = radius * math.sqrt(rng.random())
                a = rng.uniform(0.0, 2.0 * math.pi)
                x, y = cx + r * math.cos(a), cy + r * math.sin(a)
                if not self.valid_point(x, y):
                    continue
            toward = math.degrees(math.atan2(cy - y, cx - x)) if (x, y) != (cx, cy) else 0.0
            half = 0.5 * min(float(proto.aperture), 360.0)
            heading = toward + rng.uniform(-half, half) * 0.9
            cam = self.scenario.make_camera(float(x), float(y), heading % 360.0, type_)
            if sees(cam, cell):
                return cam
        return None


class CandidateSpace:
    """A finite candidate set; layouts are sets of distinct candidates.

    Parameters
    ----------
    scenario
        The scenario.
    candidates
        The candidate cameras (``generate_candidates`` or an explicit list).
    evaluator
        Used lazily for scopes (path-guided proposals need which candidates see a cell).
    """

    kind = "candidates"

    def __init__(self, scenario, candidates: Sequence[Camera], evaluator=None):
        self.scenario = scenario
        self.candidates: tuple[Camera, ...] = tuple(candidates)
        self.evaluator = evaluator
        self.index: dict[Camera, int] = {}
        for i, c in enumerate(self.candidates):
            self.index.setdefault(c, i)
        self.xy = np.array([(c.x, c.y) for c in self.candidates], dtype=float).reshape(-1, 2)
        self._groups = None
        self._tree = None
        self._neighbours: dict[tuple[int, float], np.ndarray] = {}
        self._seers = None

    @property
    def size(self) -> int:
        return len(self.candidates)

    @property
    def n_positions(self) -> int:
        return self.size

    def indices(self, layout: Layout) -> list[int]:
        """Candidate index of each camera of a layout (``KeyError`` if not a candidate)."""
        return [self.index[c] for c in layout]

    def sample_layout(self, n: int, rng: np.random.Generator) -> Layout:
        """``n`` distinct candidates, uniformly."""
        if n > self.size:
            raise PlacementInputError(f"cannot place {n} cameras: only {self.size} candidates")
        idx = rng.choice(self.size, size=n, replace=False)
        return tuple(self.candidates[int(i)] for i in idx)

    def sample_absent(self, present: set[int], rng: np.random.Generator) -> int | None:
        """A uniform candidate index not in ``present`` (``None`` when all are present)."""
        n_free = self.size - len(present)
        if n_free <= 0:
            return None
        if len(present) < 0.5 * self.size:
            while True:  # rejection is cheap while most candidates are absent
                i = int(rng.integers(self.size))
                if i not in present:
                    return i
        absent = np.setdiff1d(np.arange(self.size), np.fromiter(present, int, len(present)))
        return int(absent[int(rng.integers(absent.size))])

    # ---------------------------------------------------------------- structure
    def same_position(self, i: int) -> np.ndarray:
        """Indices of candidates at the same (x, y) as candidate ``i`` (itself included)."""
        if self._groups is None:
            groups: dict[tuple[float, float], list[int]] = {}
            for k, c in enumerate(self.candidates):
                groups.setdefault((c.x, c.y), []).append(k)
            self._groups = {key: np.array(v) for key, v in groups.items()}
        c = self.candidates[i]
        return self._groups[(c.x, c.y)]

    def neighbours(self, i: int, radius: float) -> np.ndarray:
        """Indices of candidates within ``radius`` metres of candidate ``i`` (itself excluded)."""
        key = (i, float(radius))
        got = self._neighbours.get(key)
        if got is None:
            if self._tree is None:
                from scipy.spatial import cKDTree

                self._tree = cKDTree(self.xy)
            got = np.array(sorted(self._tree.query_ball_point(self.xy[i], radius + 1e-9)))
            got = got[got != i]
            self._neighbours[key] = got
        return got

    def seers(self):
        """``(indptr, cand)``: which candidates see each cell (CSR over flat cells).

        Candidates seeing flat cell ``f`` are ``cand[indptr[f]:indptr[f+1]]``. Built on first
        use from the evaluator's cached scopes (one scope per candidate; not evaluations).
        """
        if self._seers is None:
            if self.evaluator is None:
                raise RuntimeError("CandidateSpace needs an evaluator for path-guided moves")
            ny, nx = self.scenario.grid.shape
            rows, cols = [], []
            for k, c in enumerate(self.candidates):
                flat = np.flatnonzero(np.asarray(self.evaluator.scope(c)).ravel())
                rows.append(flat)
                cols.append(np.full(flat.size, k, dtype=np.int64))
            r = np.concatenate(rows) if rows else np.zeros(0, np.int64)
            cc = np.concatenate(cols) if cols else np.zeros(0, np.int64)
            order = np.argsort(r, kind="stable")
            r, cc = r[order], cc[order]
            indptr = np.zeros(ny * nx + 1, dtype=np.int64)
            np.add.at(indptr, r + 1, 1)
            indptr = np.cumsum(indptr)
            self._seers = (indptr, cc)
        return self._seers

    def scope_flat(self, i: int) -> np.ndarray:
        """Flat (raveled) int8 scope of candidate ``i`` (from the evaluator's cache)."""
        return np.asarray(self.evaluator.scope(self.candidates[i])).ravel().view(np.int8)

    def seers_of(self, flat_cell: int) -> np.ndarray:
        indptr, cand = self.seers()
        return cand[indptr[flat_cell] : indptr[flat_cell + 1]]
