"""The rules a scenario must keep (docs/scenario-format.md), checked on values however built.

``validate_model(model, source)`` checks one ``[model]`` and returns it with its numbers as
``float``; ``validate_scenario(scenario)`` runs every cross-field check on a whole scenario,
whether :mod:`placement.scenario_io` read it from a file or code built or changed it
(``Scenario.with_model``, ``Scenario.with_placement``). :class:`Checker` holds the type and
value checks both use, and the file reader builds on it. Every problem raises
:class:`placement.errors.ScenarioError` naming the file and the dotted key.

This module reads the scenario types by their attributes and never imports them: the types
(:mod:`placement.scenario_types`) call these rules to validate their changed copies, so the
rules stand below them and the import graph stays one-way (docs/architecture.md). The value
sets the rules admit (``WIND_LAWS``, ``MOUNTS``, ``QUALITY``) and the names of a camera's
optics keys (``OPTICS``) live here for the same reason.

Types: where a float is expected an int is accepted; a bool is never a number; where an int is
expected a float is rejected (``count = 2.0`` is an error). Numbers must be finite, except a
``range``, which may be ``inf``.

Geometry rules
--------------
* The region must be a whole number of cells (1e-9 relative, docs/model.md §2; the reader
  checks it as it builds the ``Grid``) and at most ``placement.io.limit("cells")`` cells.
* Polygons: at least 3 distinct vertices, no repeated consecutive vertex, not
  self-intersecting (:func:`placement.floorplan.polygon_self_intersects`), every vertex inside
  the closed region.
* Points (pair ends, cameras, candidates) inside the closed region. A camera or candidate may
  stand on the edge of a blocked cell but not more than ``1e-9 h`` inside one (docs/model.md §3).
* Pair ends in free cells, in different cells, and connected under 4-connectivity (the
  graph backends' no-corner-cutting guards give exactly 4-connected reachability).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import replace

import numpy as np

from .camera import Camera
from .errors import ScenarioError
from .floorplan import polygon_self_intersects
from .grid import Grid
from .hj import BACKENDS, BACKENDS_FOR_KIND, MODEL_KINDS
from .io import LimitError, check_limit, check_memory, limit

__all__ = [
    "MOUNTS",
    "OPTICS",
    "QUALITY",
    "WIND_LAWS",
    "Checker",
    "describe",
    "region_text",
    "validate_model",
    "validate_scenario",
]

WIND_LAWS = ("inverse_square", "constant")
MOUNTS = ("free", "walls")
OPTICS = ("pixels", "height", "tilt", "vertical_aperture")
# IEC/EN 62676-4 pixel densities (px/m) of the named [model] quality classes
QUALITY = {"detect": 25.0, "observe": 62.5, "recognise": 125.0, "identify": 250.0}

# Largest path cost the evaluators may meet: well inside float range, so sums of edge costs
# and the normalisations stay finite (docs/model.md §4 and §5).
_MAX_COST = 1e300
# |speed| range: V**2 (1 - cap**2) must stay a normal float and V**2 must not overflow.
_SPEED_RANGE = (1e-150, 1e150)
# Bytes per grid cell the evaluators hold at once (masks, value fields, visibility, drift):
# the estimate behind the memory check of a scenario's grid.
_BYTES_PER_CELL = 64

# Where a point counts as strictly inside a cell (docs/model.md §3): more than this many cells from
# each of its edges.
_INSIDE_TOL = 1e-9


def validate_model(model, source: str | None = None):
    """Check a ``Model`` (docs/model.md §4, §5) and return it with its numbers as ``float``.

    Parameters
    ----------
    model : placement.scenario.Model
        The model to check.
    source
        File name for error messages.

    Returns
    -------
    placement.scenario.Model
        A copy of ``model`` (its own type, through ``dataclasses.replace``) with every
        number a ``float`` and a named ``quality`` class turned into its px/m.
    """
    c = Checker(source)
    kind = c.choice(model.kind, "model.kind", MODEL_KINDS)
    backend = c.choice(model.backend, "model.backend", BACKENDS)
    if backend not in BACKENDS_FOR_KIND[kind]:
        c.fail(
            f"backend {backend!r} cannot solve the {kind!r} model; "
            f"valid backends for {kind!r}: {', '.join(BACKENDS_FOR_KIND[kind])}",
            "model.backend",
        )
    eta = c.number(model.eta, "model.eta")
    if eta < 0:
        c.fail(f"eta must be >= 0, got {eta!r}", "model.eta")
    speed = c.number(model.speed, "model.speed")
    if speed <= 0:
        c.fail(f"speed must be > 0, got {speed!r}", "model.speed")
    if not _SPEED_RANGE[0] <= speed <= _SPEED_RANGE[1]:
        c.fail(
            f"speed {speed!r} is outside [{_SPEED_RANGE[0]:g}, {_SPEED_RANGE[1]:g}]: "
            "travel times would overflow or underflow",
            "model.speed",
        )
    gain = c.number(model.gain, "model.gain")
    if gain < 0:
        c.fail(f"gain must be >= 0, got {gain!r}", "model.gain")
    cap = c.number(model.wind_cap, "model.wind_cap")
    if not 0.0 <= cap < 1.0:
        c.fail(f"wind_cap must lie in [0, 1), got {cap!r}", "model.wind_cap")
    if kind == "headwind" and cap > limit("wind_cap"):
        # the OUM's near-front radius is sqrt(2) (1 + cap) / (1 - cap) cells: its memory grows
        # like 1 / (1 - cap)^2 and its time like cells / (1 - cap)^2 (docs/model.md §5)
        raise LimitError(
            f"wind_cap {cap!r} exceeds the ceiling {limit('wind_cap')!r}: the OUM near front "
            f"radius would be {math.sqrt(2.0) * (1 + cap) / (1 - cap):.0f} cells (raise the "
            "ceiling with the environment variable PLACEMENT_MAX_WIND_CAP)",
            file=source,
            key="model.wind_cap",
        )
    law = c.choice(model.wind_law, "model.wind_law", WIND_LAWS)
    k = c.integer(model.min_views, "model.min_views")
    if k < 1:
        c.fail(f"min_views must be >= 1, got {k!r}", "model.min_views")
    a = c.number(model.min_angle, "model.min_angle")
    if not 0.0 <= a <= 90.0:
        # above 90 the window [a, 180 - a] is empty: no two views could ever be distinct
        c.fail(f"min_angle must lie in [0, 90] degrees, got {a!r}", "model.min_angle")
    quality = model.quality
    if quality is not None:
        if isinstance(quality, str):
            if quality not in QUALITY:
                c.fail(
                    f"quality must be one of {', '.join(QUALITY)} or a number of px/m, "
                    f"got {quality!r}",
                    "model.quality",
                )
            quality = QUALITY[quality]
        quality = c.number(quality, "model.quality")
        if quality <= 0:
            c.fail(f"quality must be > 0 px/m, got {quality!r}", "model.quality")
    th = c.number(model.target_height, "model.target_height")
    if th < 0:
        c.fail(f"target_height must be >= 0, got {th!r}", "model.target_height")
    return replace(
        model, kind=kind, eta=eta, backend=backend, speed=speed, gain=gain, wind_cap=cap,
        wind_law=law, min_views=k, min_angle=a, quality=quality, target_height=th,
    )  # fmt: skip


def _reachable_requirement(c: Checker, scenario, model) -> None:
    """Fail on a view or quality requirement no camera of the scenario could ever meet.

    Such a scenario would score every layout as ``J0`` without saying why.
    """
    from .visibility import footprint

    k, a = model.min_views, model.min_angle
    if k >= 2 and a > 0.0 and k > math.floor(180.0 / a + 1e-9):
        # at most floor(180 / a) orientations fit pairwise a apart on the 180-degree circle
        c.fail(
            f"min_views = {k} distinct views need min_angle <= {180.0 / k:g} degrees "
            f"(at most {math.floor(180.0 / a + 1e-9)} lines of sight can be pairwise "
            f"{a:g} degrees apart), got {a:g}",
            "model.min_views",
        )
    specs = [("camera_defaults", scenario.camera_defaults)] if not scenario.camera_types else []
    specs += [(f"camera_types[{i}]", t) for i, t in enumerate(scenario.camera_types)]
    specs += [(f"cameras[{i}]", cam) for i, cam in enumerate(scenario.cameras)]
    if scenario.placement.candidates is not None:
        specs = [(f"cameras[{i}]", cam) for i, cam in enumerate(scenario.cameras)]
        specs += [
            (f"placement.candidates[{i}]", cam)
            for i, cam in enumerate(scenario.placement.candidates)
        ]
    h = scenario.grid.h
    blind = []
    for key, spec in specs:
        cam = spec if isinstance(spec, Camera) else Camera(
            0.0, 0.0, 0.0, spec.aperture, spec.range,
            **{o: getattr(spec, o) for o in OPTICS},
        )  # fmt: skip
        if cam.optics is None:
            return  # some camera sees as it always did
        near, far = footprint(cam, model.quality, model.target_height)
        if far >= near and far >= 0.5 * h:
            return
        blind.append(f"{key} (useful from {near:g} m to {far:g} m)")
    if blind:
        what = "model.quality" if model.quality is not None else "model.target_height"
        c.fail(
            "no camera can watch anything under this requirement (its useful range is empty "
            "or shorter than half a cell): " + "; ".join(blind),
            what,
        )


def validate_scenario(scenario):
    """Cross-field checks on a scenario, however it was built; return it unchanged.

    Checks the masks against the grid, the model, camera defaults and types, obstacle
    polygons, every point against the region and the blocked cells, that each pair's ends
    are in different free cells joined by a 4-connected free path, and the placement rules.

    Parameters
    ----------
    scenario : placement.scenario.Scenario
        The scenario to check.

    Returns
    -------
    placement.scenario.Scenario
        The same object.

    Raises
    ------
    ScenarioError
        Naming ``scenario.source`` and the offending key.
    """
    c = Checker(scenario.source)
    if not isinstance(scenario.name, str):
        c.fail("must be a string", "name")
    if not isinstance(scenario.description, str):
        c.fail("must be a string", "description")
    grid = scenario.grid
    if not isinstance(grid, Grid):
        c.fail(f"must be a placement.grid.Grid, got {type(grid).__name__}", "region")
    for key in ("blocked", "opaque"):
        mask = getattr(scenario, key)
        if not isinstance(mask, np.ndarray) or mask.dtype != np.bool_ or mask.shape != grid.shape:
            c.fail(f"must be a boolean array of shape {grid.shape}", key)
    if np.any(scenario.opaque & ~scenario.blocked):
        c.fail("an opaque cell must also be blocked", "opaque")
    model = validate_model(scenario.model, scenario.source)
    _check_sizes(scenario)
    _check_cost_range(scenario, c)

    defaults = scenario.camera_defaults
    c.aperture(defaults.aperture, "camera_defaults.aperture")
    c.range(defaults.range, "camera_defaults.range")
    c.price(defaults.price, "camera_defaults.price")
    if model.quality is not None and not scenario.camera_types and defaults.pixels is None:
        c.fail(
            "model.quality needs the cameras' resolution: set pixels here or on camera types",
            "camera_defaults.pixels",
        )
    if defaults.height is not None or defaults.pixels is not None:
        c.optics(defaults, "camera_defaults", model)
    type_names: set[str] = set()
    for i, t in enumerate(scenario.camera_types):
        key = f"camera_types[{i}]"
        if not isinstance(t.name, str) or not t.name:
            c.fail("must be a non-empty string", f"{key}.name")
        if t.name in type_names:
            c.fail(f"duplicate camera type name {t.name!r}", f"{key}.name")
        type_names.add(t.name)
        c.aperture(t.aperture, f"{key}.aperture")
        c.range(t.range, f"{key}.range")
        c.price(t.price, f"{key}.price")
        c.optics(t, key, model)
        if model.quality is not None and t.pixels is None:
            c.fail("model.quality needs every camera type's pixels", f"{key}.pixels")

    for i, ob in enumerate(scenario.obstacles):
        c.polygon_ok(ob.polygon, f"obstacles[{i}].polygon", grid)
        if not isinstance(ob.see_through, bool | np.bool_):
            c.fail("must be a boolean", f"obstacles[{i}].see_through")

    if len(scenario.pairs) == 0:
        c.fail("at least one [[pairs]] entry is required", "pairs")
    free = ~scenario.blocked
    labels = _components(free)
    for i, pair in enumerate(scenario.pairs):
        key = f"pairs[{i}]"
        s = c.point_in_region(pair.start, f"{key}.start", grid)
        t = c.point_in_region(pair.target, f"{key}.target", grid)
        sc, tc = grid.cell_of(*s), grid.cell_of(*t)
        if scenario.blocked[sc]:
            c.fail(f"start {s} lies in blocked cell {sc}", f"{key}.start")
        if scenario.blocked[tc]:
            c.fail(f"target {t} lies in blocked cell {tc}", f"{key}.target")
        if sc == tc:
            c.fail(f"start and target lie in the same cell {sc}", f"{key}.target")
        if labels[sc] != labels[tc]:
            c.fail(
                f"target {t} cannot be reached from start {s} through free cells",
                f"{key}.target",
            )

    for i, cam in enumerate(scenario.cameras):
        key = f"cameras[{i}]"
        c.camera_ok(cam, key, scenario, type_names)
        if cam.fixed is not True:
            c.fail("installed cameras must have fixed=True", f"{key}.fixed")

    rules = scenario.placement
    count = c.integer(rules.count, "placement.count")
    if count < 0:
        c.fail(f"count must be >= 0, got {count}", "placement.count")
    check_limit(count, "cameras", what="count", file=scenario.source, key="placement.count")
    stride = c.integer(rules.stride, "placement.stride")
    if stride < 1:
        c.fail(f"stride must be >= 1, got {stride}", "placement.stride")
    if rules.headings != "exact":  # "exact": every heading that matters (solvers.headings)
        headings = c.integer(rules.headings, "placement.headings")
        if headings < 1:
            c.fail(f'headings must be >= 1 or "exact", got {headings}', "placement.headings")
    if rules.wall_spacing is not None:
        spacing = c.number(rules.wall_spacing, "placement.wall_spacing")
        if spacing <= 0:
            c.fail(f"wall_spacing must be > 0 m, got {spacing!r}", "placement.wall_spacing")
    c.choice(rules.mount, "placement.mount", MOUNTS)
    _reachable_requirement(c, scenario, model)
    k = scenario.model.min_views
    if k > len(scenario.cameras) + count:
        # no layout of `count` cameras (plus the installed ones) could watch a single cell
        c.fail(
            f"min_views = {k} needs at least {k} cameras on a cell, but the scenario has "
            f"{len(scenario.cameras)} installed and places {count}",
            "model.min_views",
        )
    if rules.candidates is not None:
        if len(rules.candidates) == 0:
            c.fail("an explicit candidate list must not be empty", "placement.candidates")
        for i, cam in enumerate(rules.candidates):
            key = f"placement.candidates[{i}]"
            c.camera_ok(cam, key, scenario, type_names)
            if cam.fixed:
                c.fail("candidates must not be fixed cameras", f"{key}.fixed")
    return scenario


# --------------------------------------------------------------------------- internals
def _components(free: np.ndarray) -> np.ndarray:
    """Labels of 4-connected components of free cells (0 = blocked)."""
    from scipy import ndimage

    labels, _ = ndimage.label(free)  # default structure: the 4-neighbour cross
    return labels


class Checker:
    """Type and value checks that raise ``ScenarioError`` naming the file and the key.

    Parameters
    ----------
    file
        The file named in every error (``None``: a scenario built in code).

    Notes
    -----
    ``validate_model`` and ``validate_scenario`` check with it, and the file reader of
    :mod:`placement.scenario_io` subclasses it, so a key read from a file and the same key
    set in code are held to the one rule.
    """

    def __init__(self, file: str | None):
        self.file = file

    def fail(self, message: str, key: str | None):
        raise ScenarioError(message, file=self.file, key=key)

    # ---- scalars
    def number(self, value, key: str, *, allow_inf: bool = False) -> float:
        if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
            self.fail(f"must be a number, got {describe(value)}", key)
        try:
            x = float(value)
        except OverflowError:  # an integer beyond the float range
            self.fail(f"must be a finite number, got an integer of {len(str(value))} digits", key)
        if math.isnan(x) or (math.isinf(x) and not allow_inf):
            self.fail(f"must be a finite number, got {x!r}", key)
        return x

    def integer(self, value, key: str) -> int:
        if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Integral):
            self.fail(f"must be an integer, got {describe(value)}", key)
        return int(value)

    def string(self, value, key: str) -> str:
        if not isinstance(value, str):
            self.fail(f"must be a string, got {describe(value)}", key)
        return value

    def boolean(self, value, key: str) -> bool:
        if not isinstance(value, bool | np.bool_):
            self.fail(f"must be true or false, got {describe(value)}", key)
        return bool(value)

    def choice(self, value, key: str, allowed) -> str:
        if not isinstance(value, str) or value not in allowed:
            self.fail(f"must be one of {', '.join(allowed)}; got {value!r}", key)
        return value

    # ---- camera quantities
    def aperture(self, value, key: str) -> float:
        a = self.number(value, key)
        if not 0.0 < a <= 360.0:
            self.fail(f"aperture must lie in (0, 360] degrees, got {a!r}", key)
        return a

    def range(self, value, key: str) -> float:
        r = self.number(value, key, allow_inf=True)
        if not r > 0.0:
            self.fail(f"range must be > 0 (inf allowed), got {r!r}", key)
        return r

    def optics(self, spec, key: str, model) -> None:
        """Check ``pixels``, ``height``, ``tilt``, ``vertical_aperture`` of one camera or spec."""
        if spec.pixels is not None:
            if self.number(spec.pixels, f"{key}.pixels") <= 0:
                self.fail(f"pixels must be > 0, got {spec.pixels!r}", f"{key}.pixels")
            if model.quality is not None and not spec.aperture < 180.0:
                self.fail(
                    f"pixel density needs an aperture below 180 degrees, got {spec.aperture!r}",
                    f"{key}.aperture",
                )
        if spec.tilt is not None:
            t = self.number(spec.tilt, f"{key}.tilt")
            if not -90.0 <= t <= 90.0:
                self.fail(f"tilt must lie in [-90, 90] degrees, got {t!r}", f"{key}.tilt")
        if spec.vertical_aperture is not None:
            va = self.number(spec.vertical_aperture, f"{key}.vertical_aperture")
            if not 0.0 < va < 180.0:
                self.fail(
                    f"vertical_aperture must lie in (0, 180) degrees, got {va!r}",
                    f"{key}.vertical_aperture",
                )
        if spec.height is not None:
            hh = self.number(spec.height, f"{key}.height")
            if not hh > model.target_height:
                self.fail(
                    f"height must exceed model.target_height = {model.target_height!r} m, "
                    f"got {hh!r}",
                    f"{key}.height",
                )
            if spec.vertical_aperture is None:
                self.fail("a camera with a height needs a vertical_aperture", f"{key}.height")

    def price(self, value, key: str) -> float:
        p = self.number(value, key)
        if p < 0.0:
            self.fail(f"price must be >= 0, got {p!r}", key)
        return p

    # ---- geometry
    def point_in_region(self, point, key: str, grid: Grid) -> tuple[float, float]:
        if not isinstance(point, tuple | list | np.ndarray) or len(point) != 2:
            self.fail(f"must be a point [x, y], got {describe(point)}", key)
        x = self.number(point[0], key)
        y = self.number(point[1], key)
        if not grid.contains(x, y):
            self.fail(f"point ({x!r}, {y!r}) lies outside the region {region_text(grid)}", key)
        return (x, y)

    def polygon_ok(self, polygon, key: str, grid: Grid) -> None:

        v = np.asarray(polygon)
        numeric = np.issubdtype(v.dtype, np.number) and v.dtype != np.bool_
        if v.ndim != 2 or v.shape[1] != 2 or not numeric:
            self.fail("must be an array of [x, y] vertices", key)
        if not np.all(np.isfinite(v)):
            self.fail("vertices must be finite numbers", key)
        if v.shape[0] < 3:
            self.fail(f"a polygon needs at least 3 vertices, got {v.shape[0]}", key)
        if np.any(np.all(v == np.roll(v, -1, axis=0), axis=1)):
            self.fail("repeated consecutive vertex (zero-length edge)", key)
        outside = ~(
            (v[:, 0] >= grid.xmin)
            & (v[:, 0] <= grid.xmax)
            & (v[:, 1] >= grid.ymin)
            & (v[:, 1] <= grid.ymax)
        )
        if np.any(outside):
            j = int(np.argmax(outside))
            self.fail(
                f"vertex {j} ({float(v[j, 0])!r}, {float(v[j, 1])!r}) lies outside "
                f"the region {region_text(grid)}",
                key,
            )
        if polygon_self_intersects(v):
            self.fail("the polygon intersects itself (it must be simple)", key)

    def camera_ok(self, cam, key: str, scenario, type_names: set[str]) -> None:
        grid = scenario.grid
        if not isinstance(cam, Camera):
            self.fail(f"must be a placement.camera.Camera, got {describe(cam)}", key)
        x = self.number(cam.x, f"{key}.x")
        y = self.number(cam.y, f"{key}.y")
        self.number(cam.heading, f"{key}.heading")
        self.aperture(cam.aperture, f"{key}.aperture")
        self.range(cam.range, f"{key}.range")
        self.optics(cam, key, scenario.model)
        if cam.height is None:
            # a resolved camera's tilt or vertical field means nothing without a height: refuse
            # it rather than ignore it (a spec may carry them for types that add the height)
            for k in ("tilt", "vertical_aperture"):
                if getattr(cam, k) is not None:
                    self.fail(f"{k} needs a height (the camera has none)", f"{key}.{k}")
        if cam.type is not None:
            if not isinstance(cam.type, str) or cam.type not in type_names:
                valid = ", ".join(sorted(type_names)) or "(none declared)"
                self.fail(
                    f"unknown camera type {cam.type!r}; declared types: {valid}", f"{key}.type"
                )
        if not grid.contains(x, y):
            self.fail(f"camera ({x!r}, {y!r}) lies outside the region {region_text(grid)}", key)
        cell = grid.cell_of(x, y)
        if scenario.blocked[cell] and _strictly_inside(grid, cell, x, y):
            self.fail(
                f"camera ({x!r}, {y!r}) stands inside blocked cell {cell} "
                "(cameras may stand on an obstacle's edge, not inside it)",
                key,
            )
        if not _touches_free_cell(grid, scenario.blocked, x, y):
            self.fail(
                f"camera ({x!r}, {y!r}) touches no free cell: every cell whose closure holds "
                "it is blocked (a camera must touch at least one free cell, docs/model.md §3)",
                key,
            )


def _touches_free_cell(grid: Grid, blocked: np.ndarray, x: float, y: float) -> bool:
    """Whether ``(x, y)`` lies in the closure of a free cell, within ``1e-9 h`` (docs/model.md §3).

    A point strictly inside a cell touches that cell only; one on an edge touches the two
    cells of the edge, one on a vertex the (up to) four cells around it.
    """
    h = grid.cell
    tol = _INSIDE_TOL * h
    fx = (x - grid.xmin) / h
    fy = (y - grid.ymin) / h
    lo_x, hi_x = math.floor(fx - _INSIDE_TOL), math.floor(fx + _INSIDE_TOL)
    lo_y, hi_y = math.floor(fy - _INSIDE_TOL), math.floor(fy + _INSIDE_TOL)
    ix = range(max(lo_x, 0), min(hi_x, grid.nx - 1) + 1)
    iy = range(max(lo_y, 0), min(hi_y, grid.ny - 1) + 1)
    for j in iy:
        for i in ix:
            x0, y0 = grid.xmin + i * h, grid.ymin + j * h
            inside = x0 - tol <= x <= x0 + h + tol and y0 - tol <= y <= y0 + h + tol
            if inside and not blocked[j, i]:
                return True
    return False


def _check_sizes(scenario) -> None:
    """Limits of ``placement.io.LIMITS`` on what a scenario may hold, and its memory estimate."""
    file = scenario.source
    grid = scenario.grid
    what = f"the grid's {grid.nx} x {grid.ny} cells"
    check_limit(grid.size, "cells", what=what, file=file, key="region.cell")
    check_memory(
        float(grid.size) * _BYTES_PER_CELL,
        what=f"evaluating the {grid.nx} x {grid.ny} grid",
        file=file,
        key="region.cell",
    )
    n_vertices = sum(len(ob.polygon) for ob in scenario.obstacles)
    check_limit(n_vertices, "vertices", what="obstacle vertices", file=file, key="obstacles")
    check_limit(len(scenario.pairs), "pairs", what="pairs", file=file, key="pairs")
    rules = scenario.placement
    n_cams = len(scenario.cameras) + len(rules.candidates or ())
    key = "placement.candidates" if rules.candidates else "cameras"
    check_limit(n_cams, "cameras", what="installed cameras and candidates", file=file, key=key)
    headings, stride = rules.headings, rules.stride
    if _is_int(headings) and _is_int(stride) and headings >= 1 and stride >= 1:
        check_limit(headings, "headings", what="headings", file=file, key="placement.headings")
        if rules.candidates is None:
            kept = -(-grid.nx // stride) * -(-grid.ny // stride)
            check_limit(
                kept * headings,
                "candidates",
                what=f"candidates ({kept} cells at stride {stride} x {headings} headings)",
                file=file,
                key="placement.headings",
            )


def _is_int(v) -> bool:
    return isinstance(v, numbers.Integral) and not isinstance(v, bool | np.bool_)


def _check_cost_range(scenario, c: Checker) -> None:
    """Refuse a model whose path costs could overflow (not a target "unreachable" later).

    A grid path visits each cell at most once, so its length is below ``sqrt(2) h`` per cell;
    its cost is below that times the largest cost per metre: ``1 + eta`` for exposure
    (docs/model.md §4), ``1 / (V (1 - cap))`` seconds for headwind, normalised by ``V``
    (docs/model.md §5).
    """
    grid = scenario.grid
    m = scenario.model
    length = math.sqrt(2.0) * grid.cell * grid.size
    if not length <= _MAX_COST:
        c.fail(f"the region is so large that path lengths overflow ({length:g} m)", "region.cell")
    if m.kind == "exposure":
        if not (1.0 + m.eta) * length <= _MAX_COST:
            c.fail(
                f"eta {m.eta!r} makes path costs overflow (above {_MAX_COST:g} on this grid)",
                "model.eta",
            )
    else:
        worst = length / (m.speed * (1.0 - m.wind_cap))
        if not (worst <= _MAX_COST and m.speed * worst <= _MAX_COST):
            c.fail(
                f"speed {m.speed!r} makes travel times overflow (above {_MAX_COST:g} s on "
                "this grid)",
                "model.speed",
            )


def _strictly_inside(grid: Grid, cell: tuple[int, int], x: float, y: float) -> bool:
    """Whether ``(x, y)`` is more than ``1e-9 h`` from every edge of ``cell``."""
    iy, ix = cell
    h = grid.cell
    x0 = grid.xmin + ix * h
    y0 = grid.ymin + iy * h
    tol = _INSIDE_TOL * h
    return min(x - x0, x0 + h - x, y - y0, y0 + h - y) > tol


def describe(value) -> str:
    """How an error message names a value of the wrong kind (``"boolean true"``, ``"a table"``)."""
    if isinstance(value, bool):
        return f"boolean {str(value).lower()}"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list | tuple):
        return f"an array of length {len(value)}"
    return f"{type(value).__name__} {value!r}"


def region_text(grid: Grid) -> str:
    """The region of a grid as error messages print it: ``[xmin, xmax] x [ymin, ymax]``."""
    return f"[{grid.xmin:g}, {grid.xmax:g}] x [{grid.ymin:g}, {grid.ymax:g}]"
