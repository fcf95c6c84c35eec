"""Reading and validating scenario files (docs/scenario-format.md) into frozen ``Scenario`` values.

Entry points
------------
``load_scenario(source)``
    ``source`` is a path (``str`` or ``pathlib.Path``) or a built-in name such as
    ``"office"``. A ``str`` with no directory separator and no ``.toml`` suffix that names a
    built-in (``placement.scenarios.builtin_names()``) is the built-in; anything else is a path.
``parse_scenario(data, *, source=None, base_dir=None)``
    The same from an already decoded TOML ``dict``; ``base_dir`` resolves ``[floorplan] image``.
``validate_scenario(scenario)``
    Cross-field checks on any ``Scenario`` (also ones built or modified in code).
``validate_model(model, source)``
    Checks one ``Model``; returns it with numbers as ``float``.

Every problem raises :class:`placement.errors.ScenarioError` whose message names the file and
the dotted key (``obstacles[1].polygon``, ``model.eta``, ``pairs[0].target``). Everything is
built first and checked, then returned: nothing is half-loaded.

Types: where a float is expected an int is accepted; a bool is never a number; where an int is
expected a float is rejected (``count = 2.0`` is an error). Numbers must be finite, except a
``range``, which may be ``inf``.

Defaults of optional keys
-------------------------
* ``name``: the file's stem (``"scenario"`` without a file); ``description``: ``""``.
* ``[model]``: ``kind = "exposure"``, ``eta = 1.0``, ``backend = "dijkstra8"`` for exposure and
  ``"oum"`` for headwind, ``speed = 1.0``, ``gain = 1.0``, ``wind_cap = 0.9``,
  ``wind_law = "inverse_square"``. The whole table may be omitted.
* ``[camera_defaults]``: ``aperture = 90.0``, ``range = inf``, ``price = 1.0``.
* ``[[camera_types]]``: ``name`` is required; ``aperture``, ``range`` and ``price`` default
  to ``[camera_defaults]``.
* ``[[cameras]]`` (installed, ``fixed=True``): ``x``, ``y``, ``heading`` required; ``aperture``
  and ``range`` from the camera, else its ``type``, else ``[camera_defaults]`` (docs/model.md §3).
* ``[placement]``: ``count = 1``, ``stride = 1``, ``headings = 8`` (or ``"exact"``),
  ``mount = "free"``, ``wall_spacing`` (metres, optional: wall-edge candidate points);
  ``[[placement.candidates]]`` entries need ``x``, ``y``, ``heading`` and may give
  ``aperture``, ``range``, ``type`` (resolved like installed cameras, ``fixed=False``).
* ``[obstacles]``: ``see_through = false``.
* ``[floorplan]``: either ``image`` (relative to the scenario file), ``threshold = 0.5``:
  dark pixels are blocked and opaque, see :mod:`placement.floorplan` for the mapping; or
  ``dxf`` (relative to the scenario file) with ``walls`` (required), ``glass = []``,
  ``ignore = []`` layer lists, ``units`` (default: the drawing's ``$INSUNITS``),
  ``wall_thickness`` (metres, at least one cell, needed for walls drawn as lines) and
  ``margin = 1.0`` (metres):
  the drawing's shapes become obstacles, see :mod:`placement.dxf`. With ``dxf``, ``[region]``
  may give ``cell`` alone: the region is then the drawing's extent grown by ``margin`` on every
  side and snapped outwards to whole multiples of ``cell``.

Geometry rules
--------------
* The region must be a whole number of cells (1e-9 relative, docs/model.md §2) and at most
  ``MAX_CELLS`` cells.
* Polygons: at least 3 distinct vertices (a closing vertex equal to the first is dropped),
  no repeated consecutive vertex, not self-intersecting
  (:func:`placement.floorplan.polygon_self_intersects`), every vertex inside the closed region.
* Points (pair ends, cameras, candidates) inside the closed region. A camera or candidate may
  stand on the edge of a blocked cell but not more than ``1e-9 h`` inside one (docs/model.md §3).
* Pair ends in free cells, in different cells, and connected under 4-connectivity (the
  graph backends' no-corner-cutting guards give exactly 4-connected reachability).
"""

from __future__ import annotations

import math
import numbers
import tomllib
from io import BytesIO
from pathlib import Path
from typing import Any

import numpy as np

from . import scenarios as builtins
from .camera import Camera
from .dxf import DxfError, read_dxf, region_around
from .errors import ScenarioError
from .floorplan import load_image_mask, polygon_self_intersects, rasterize_polygons
from .grid import Grid
from .hj import BACKENDS, BACKENDS_FOR_KIND, MODEL_KINDS
from .io import (
    LimitError,
    check_input_file,
    check_limit,
    check_memory,
    limit,
    read_bytes_limited,
)
from .scenario import (
    MOUNTS,
    QUALITY,
    WIND_LAWS,
    CameraSpec,
    CameraType,
    Model,
    Obstacle,
    Pair,
    PlacementRules,
    Scenario,
)

__all__ = [
    "BACKENDS_FOR_KIND",
    "DEFAULT_BACKEND",
    "MAX_CELLS",
    "load_scenario",
    "parse_scenario",
    "validate_model",
    "validate_scenario",
]


DEFAULT_BACKEND = {"exposure": "dijkstra8", "headwind": "oum"}
"""Backend used when ``[model] backend`` is not given."""

MAX_CELLS = 25_000_000
"""Default largest grid: a typo in ``cell`` should be an error, not an out-of-memory crash.

The limit in force is ``placement.io.limit("cells")`` (raise it with ``PLACEMENT_MAX_CELLS``).
"""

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

_TOP_KEYS = (
    "name",
    "description",
    "region",
    "obstacles",
    "floorplan",
    "model",
    "pairs",
    "camera_defaults",
    "camera_types",
    "cameras",
    "placement",
)
_REGION_KEYS = ("xmin", "xmax", "ymin", "ymax", "cell")
_OBSTACLE_KEYS = ("polygon", "see_through")
_FLOORPLAN_KEYS = ("image", "threshold")
_DXF_KEYS = ("dxf", "walls", "glass", "ignore", "units", "wall_thickness", "margin")
_MODEL_KEYS = (
    "kind", "eta", "backend", "speed", "gain", "wind_cap", "wind_law", "min_views", "min_angle",
    "quality", "target_height",
)  # fmt: skip
_PAIR_KEYS = ("start", "target")
_OPTICS_KEYS = ("pixels", "height", "tilt", "vertical_aperture")
_DEFAULTS_KEYS = ("aperture", "range", "price", *_OPTICS_KEYS)
_TYPE_KEYS = ("name", "aperture", "range", "price", *_OPTICS_KEYS)
_CAMERA_KEYS = ("x", "y", "heading", "aperture", "range", "type", *_OPTICS_KEYS)
_PLACEMENT_KEYS = ("count", "stride", "headings", "mount", "wall_spacing", "candidates")


# --------------------------------------------------------------------------- entry points
def load_scenario(source) -> Scenario:
    """Load and validate a scenario from a TOML file or a built-in name.

    Parameters
    ----------
    source
        ``str`` or ``pathlib.Path`` of a TOML file, or the name of a built-in scenario.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        The file is missing, is not valid TOML, or breaks any rule of docs/scenario-format.md.
    """
    path = _resolve_source(source)
    file = str(path)
    if not path.exists() and not path.is_symlink():
        raise ScenarioError("no such scenario file", file=file)
    raw = read_bytes_limited(
        path, max_bytes=limit("file_bytes"), what="scenario file", error=ScenarioError
    )
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"the file is not UTF-8 text ({exc.reason})", file=file) from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"invalid TOML: {exc}", file=file) from None
    except RecursionError:
        raise ScenarioError(
            "invalid TOML: arrays or tables are nested too deeply", file=file
        ) from None
    return parse_scenario(data, source=file, base_dir=path.parent)


def parse_scenario(data: dict, *, source: str | None = None, base_dir=None) -> Scenario:
    """Build a validated ``Scenario`` from a decoded TOML document.

    Parameters
    ----------
    data
        The document, as returned by ``tomllib``.
    source
        File name used in error messages and stored as ``Scenario.source``.
    base_dir
        Directory that ``[floorplan] image`` is relative to (default: the current directory).

    Returns
    -------
    Scenario
    """
    p = _Parser(source)
    scenario = p.scenario(data, Path(base_dir) if base_dir is not None else Path.cwd())
    return validate_scenario(scenario)


def validate_model(model: Model, source: str | None = None) -> Model:
    """Check a ``Model`` (docs/model.md §4, §5) and return it with its numbers as ``float``.

    Parameters
    ----------
    model
        The model to check.
    source
        File name for error messages.

    Returns
    -------
    Model
    """
    c = _Checker(source)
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
    return Model(
        kind=kind, eta=eta, backend=backend, speed=speed, gain=gain, wind_cap=cap, wind_law=law,
        min_views=k, min_angle=a, quality=quality, target_height=th,
    )  # fmt: skip


def _reachable_requirement(c, scenario: Scenario, model: Model) -> None:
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
            **{o: getattr(spec, o) for o in _OPTICS_KEYS},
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


def validate_scenario(scenario: Scenario) -> Scenario:
    """Cross-field checks on a scenario, however it was built; return it unchanged.

    Checks the masks against the grid, the model, camera defaults and types, obstacle
    polygons, every point against the region and the blocked cells, that each pair's ends
    are in different free cells joined by a 4-connected free path, and the placement rules.

    Parameters
    ----------
    scenario
        The scenario to check.

    Returns
    -------
    Scenario
        The same object.

    Raises
    ------
    ScenarioError
        Naming ``scenario.source`` and the offending key.
    """
    c = _Checker(scenario.source)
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
            c.fail(f"headings must be >= 1 or \"exact\", got {headings}", "placement.headings")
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
def _resolve_source(source) -> Path:

    if isinstance(source, Path):
        return source
    if not isinstance(source, str):
        raise ScenarioError(
            f"a scenario source must be a path or a built-in name, got {type(source).__name__}"
        )
    looks_like_name = "/" not in source and "\\" not in source and not source.endswith(".toml")
    if looks_like_name:
        if source in builtins.builtin_names():
            return builtins.builtin_path(source)
        if not Path(source).is_file():
            raise ScenarioError(
                f"no scenario file or built-in scenario named {source!r}; "
                f"built-ins: {', '.join(builtins.builtin_names())}",
                file=source,
            )
    return Path(source)


def _components(free: np.ndarray) -> np.ndarray:
    """Labels of 4-connected components of free cells (0 = blocked)."""
    from scipy import ndimage

    labels, _ = ndimage.label(free)  # default structure: the 4-neighbour cross
    return labels


class _Checker:
    """Type and value checks that raise ``ScenarioError`` naming the file and the key."""

    def __init__(self, file: str | None):
        self.file = file

    def fail(self, message: str, key: str | None):
        raise ScenarioError(message, file=self.file, key=key)

    # ---- scalars
    def number(self, value, key: str, *, allow_inf: bool = False) -> float:
        if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
            self.fail(f"must be a number, got {_describe(value)}", key)
        try:
            x = float(value)
        except OverflowError:  # an integer beyond the float range
            self.fail(f"must be a finite number, got an integer of {len(str(value))} digits", key)
        if math.isnan(x) or (math.isinf(x) and not allow_inf):
            self.fail(f"must be a finite number, got {x!r}", key)
        return x

    def integer(self, value, key: str) -> int:
        if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Integral):
            self.fail(f"must be an integer, got {_describe(value)}", key)
        return int(value)

    def string(self, value, key: str) -> str:
        if not isinstance(value, str):
            self.fail(f"must be a string, got {_describe(value)}", key)
        return value

    def boolean(self, value, key: str) -> bool:
        if not isinstance(value, bool | np.bool_):
            self.fail(f"must be true or false, got {_describe(value)}", key)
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
            self.fail(f"must be a point [x, y], got {_describe(point)}", key)
        x = self.number(point[0], key)
        y = self.number(point[1], key)
        if not grid.contains(x, y):
            self.fail(f"point ({x!r}, {y!r}) lies outside the region {_region(grid)}", key)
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
                f"the region {_region(grid)}",
                key,
            )
        if polygon_self_intersects(v):
            self.fail("the polygon intersects itself (it must be simple)", key)

    def camera_ok(self, cam, key: str, scenario: Scenario, type_names: set[str]) -> None:
        grid = scenario.grid
        if not isinstance(cam, Camera):
            self.fail(f"must be a placement.camera.Camera, got {_describe(cam)}", key)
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
            self.fail(f"camera ({x!r}, {y!r}) lies outside the region {_region(grid)}", key)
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


def _check_sizes(scenario: Scenario) -> None:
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


def _check_cost_range(scenario: Scenario, c: _Checker) -> None:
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


def _describe(value) -> str:
    if isinstance(value, bool):
        return f"boolean {str(value).lower()}"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list | tuple):
        return f"an array of length {len(value)}"
    return f"{type(value).__name__} {value!r}"


def _region(grid: Grid) -> str:
    return f"[{grid.xmin:g}, {grid.xmax:g}] x [{grid.ymin:g}, {grid.ymax:g}]"


class _Parser(_Checker):
    """Turns the decoded TOML document into a ``Scenario`` (structure and types only)."""

    # ---- structure helpers
    def table(self, value, key: str) -> dict:
        if not isinstance(value, dict):
            self.fail(f"must be a table, got {_describe(value)}", key)
        return value

    def tables(self, value, key: str) -> list[dict]:
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            self.fail(f"must be an array of tables ([[{key}]]), got {_describe(value)}", key)
        return value

    def keys(self, table: dict, allowed, prefix: str | None, required=()) -> None:
        for k in table:
            if k not in allowed:
                where = f"[{prefix}]" if prefix else "the top level"
                self.fail(
                    f"unknown key {k!r} in {where}; valid keys: {', '.join(allowed)}",
                    f"{prefix}.{k}" if prefix else k,
                )
        for k in required:
            if k not in table:
                self.fail("required key is missing", f"{prefix}.{k}" if prefix else k)

    def point(self, value, key: str, what: str = "") -> tuple[float, float]:
        if not isinstance(value, list) or len(value) != 2:
            self.fail(f"{what}must be a point [x, y], got {_describe(value)}", key)
        return (self.number(value[0], key), self.number(value[1], key))

    def vertices(self, value, key: str) -> np.ndarray:
        if not isinstance(value, list):
            self.fail(f"must be an array of [x, y] vertices, got {_describe(value)}", key)
        check_limit(len(value), "vertices", what="vertices", file=self.file, key=key)
        pts = [self.point(v, key, f"vertex {i} ") for i, v in enumerate(value)]
        # A closing vertex equal to the first is a common way to write a ring: drop it.
        if len(pts) >= 2 and pts[0] == pts[-1]:
            pts = pts[:-1]
        arr = np.array(pts, dtype=np.float64).reshape(-1, 2)
        arr.setflags(write=False)
        return arr

    # ---- sections
    def scenario(self, data: dict, base_dir: Path) -> Scenario:
        data = self.table(data, None)
        self.keys(data, _TOP_KEYS, None, required=("region", "pairs"))
        default_name = Path(self.file).stem if self.file else "scenario"
        name = self.string(data.get("name", default_name), "name")
        description = self.string(data.get("description", ""), "description")
        plan, margin = None, 0.0
        if isinstance(data.get("floorplan"), dict) and "dxf" in data["floorplan"]:
            plan, margin = self.dxf_plan(data["floorplan"], data.get("region"), base_dir)
        grid = self.region(data["region"], plan=plan, margin=margin)

        obstacles = tuple(
            self.obstacle(ob, f"obstacles[{i}]", grid)
            for i, ob in enumerate(self.tables(data.get("obstacles", []), "obstacles"))
        )
        if plan is not None:
            self.dxf_inside(plan, grid, data["floorplan"]["dxf"])
            obstacles += plan.obstacles

        blocked, opaque = rasterize_polygons(grid, obstacles)
        if "floorplan" in data and plan is None:
            dark = self.floorplan(data["floorplan"], grid, base_dir, load_image_mask)
            blocked |= dark
            opaque |= dark
        blocked.setflags(write=False)
        opaque.setflags(write=False)

        model = self.model(data.get("model", {}))
        pairs_raw = self.tables(data["pairs"], "pairs")
        if not pairs_raw:
            self.fail("at least one [[pairs]] entry is required", "pairs")
        check_limit(len(pairs_raw), "pairs", what="pairs", file=self.file, key="pairs")
        pairs = tuple(self.pair(p, f"pairs[{i}]") for i, p in enumerate(pairs_raw))

        defaults = self.defaults(data.get("camera_defaults", {}))
        types = tuple(
            self.camera_type(t, f"camera_types[{i}]", defaults)
            for i, t in enumerate(self.tables(data.get("camera_types", []), "camera_types"))
        )
        cameras = tuple(
            self.camera(cam, f"cameras[{i}]", defaults, types, fixed=True)
            for i, cam in enumerate(self.tables(data.get("cameras", []), "cameras"))
        )
        placement = self.placement(data.get("placement", {}), defaults, types)
        return Scenario(
            name=name,
            description=description,
            grid=grid,
            blocked=blocked,
            opaque=opaque,
            model=model,
            pairs=pairs,
            obstacles=obstacles,
            camera_defaults=defaults,
            camera_types=types,
            cameras=cameras,
            placement=placement,
            source=self.file,
        )

    def region(self, value, *, plan=None, margin: float = 0.0) -> Grid:
        t = self.table(value, "region")
        if plan is not None and set(t) == {"cell"}:
            # bounds omitted next to a DXF plan: the drawing's extent plus the margin

            cell = self.number(t["cell"], "region.cell")
            if not cell > 0:
                self.fail(f"cell must be > 0, got {cell!r}", "region.cell")
            t = dict(zip(_REGION_KEYS[:4], region_around(plan.extent, cell, margin), strict=True))
            t["cell"] = cell
        self.keys(t, _REGION_KEYS, "region", required=_REGION_KEYS)
        xmin, xmax, ymin, ymax, cell = (self.number(t[k], f"region.{k}") for k in _REGION_KEYS)
        if not xmax > xmin:
            self.fail(f"xmax must exceed xmin ({xmax!r} <= {xmin!r})", "region.xmax")
        if not ymax > ymin:
            self.fail(f"ymax must exceed ymin ({ymax!r} <= {ymin!r})", "region.ymax")
        if not cell > 0:
            self.fail(f"cell must be > 0, got {cell!r}", "region.cell")
        # count the cells before building anything: 1e308 / 1e-308 is not a grid
        fx, fy = (xmax - xmin) / cell, (ymax - ymin) / cell
        if not (math.isfinite(fx) and math.isfinite(fy)):
            self.fail(
                f"the region is not a countable number of cells of {cell!r} "
                "(the extent or the cell size overflows)",
                "region.cell",
            )
        cap = limit("cells")
        if round(fx) * round(fy) > cap:
            self.fail(
                f"about {fx:.4g} x {fy:.4g} cells exceeds the limit of {cap:g} cells "
                "(raise it with the environment variable PLACEMENT_MAX_CELLS)",
                "region.cell",
            )
        try:
            grid = Grid.from_extent(xmin, xmax, ymin, ymax, cell)
        except ValueError as exc:
            self.fail(str(exc), "region.cell")
        return grid

    def obstacle(self, value: dict, key: str, grid: Grid) -> Obstacle:
        self.keys(value, _OBSTACLE_KEYS, key, required=("polygon",))
        poly = self.vertices(value["polygon"], f"{key}.polygon")
        # Checked here, before rasterising, and again by validate_scenario (cheap).
        self.polygon_ok(poly, f"{key}.polygon", grid)
        see = self.boolean(value.get("see_through", False), f"{key}.see_through")
        return Obstacle(polygon=poly, see_through=see)

    def dxf_plan(self, value: dict, region, base_dir: Path):
        """Read ``[floorplan] dxf``; returns the plan and the region margin (metres)."""

        t = value
        self.keys(t, _DXF_KEYS, "floorplan", required=("dxf", "walls"))
        name = self.string(t["dxf"], "floorplan.dxf")
        layers = {}
        for k in ("walls", "glass", "ignore"):
            v = t.get(k, [])
            if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
                self.fail(f"must be a list of layer names, got {_describe(v)}", f"floorplan.{k}")
            layers[k] = v
        units = self.string(t["units"], "floorplan.units") if "units" in t else None
        thickness = None
        if "wall_thickness" in t:
            thickness = self.number(t["wall_thickness"], "floorplan.wall_thickness")
        margin = self.number(t.get("margin", 1.0), "floorplan.margin")
        if margin < 0:
            self.fail(f"margin must be >= 0 metres, got {margin!r}", "floorplan.margin")
        cell = region.get("cell") if isinstance(region, dict) else None
        # chords within 1 % of a cell of the true curve: far below what a cell centre resolves
        ok_cell = isinstance(cell, int | float) and not isinstance(cell, bool) and cell > 0
        flatten = 0.01 * cell if ok_cell else 0.01
        if thickness is not None and ok_cell and thickness < cell * (1 - 1e-9):
            # a band thinner than a cell can fall between two rows of cell centres
            # (docs/model.md §2) and leave a wall the adversary walks through
            self.fail(
                f"wall_thickness {thickness!r} m is thinner than the cell ({cell!r} m): a wall "
                "drawn as a line could cover no cell centre; use at least one cell",
                "floorplan.wall_thickness",
            )
        path = Path(name)
        if not path.is_absolute():
            path = base_dir / path
        if path.exists():  # a missing file is read_dxf's to report
            check_input_file(
                path,
                max_bytes=limit("image_bytes"),
                what="DXF file",
                key="floorplan.dxf",
                file=self.file,
                error=ScenarioError,
            )
        try:
            plan = read_dxf(
                path,
                walls=layers["walls"],
                glass=layers["glass"],
                ignore=layers["ignore"],
                units=units,
                wall_thickness=thickness,
                min_thickness=float(cell) if ok_cell else 0.0,
                flatten=flatten,
            )
        except DxfError as exc:
            self.fail(f"{path}: {exc.reason}", exc.key)
        return plan, margin

    def dxf_inside(self, plan, grid: Grid, name: str) -> None:
        """Every vertex of the drawing's obstacles inside the closed region, else name the layer."""
        tol = 1e-9 * grid.cell
        for ob, layer in zip(plan.obstacles, plan.layers, strict=True):
            v = ob.polygon
            out = ~(
                (v[:, 0] >= grid.xmin - tol)
                & (v[:, 0] <= grid.xmax + tol)
                & (v[:, 1] >= grid.ymin - tol)
                & (v[:, 1] <= grid.ymax + tol)
            )
            if np.any(out):
                j = int(np.argmax(out))
                e = plan.extent
                self.fail(
                    f"{name}: layer {layer!r} reaches ({v[j, 0]:.6g}, {v[j, 1]:.6g}) m, outside "
                    f"the region {_region(grid)} (the drawing spans x {e[0]:.6g}..{e[1]:.6g}, "
                    f"y {e[2]:.6g}..{e[3]:.6g} m, thickness included); widen [region] or omit "
                    "its bounds",
                    "region",
                )

    def floorplan(self, value, grid: Grid, base_dir: Path, load_image_mask) -> np.ndarray:
        t = self.table(value, "floorplan")
        self.keys(t, _FLOORPLAN_KEYS, "floorplan", required=("image",))
        image = self.string(t["image"], "floorplan.image")
        threshold = self.number(t.get("threshold", 0.5), "floorplan.threshold")
        if not 0.0 <= threshold <= 1.0:
            self.fail(f"threshold must lie in [0, 1], got {threshold!r}", "floorplan.threshold")
        path = Path(image)
        if not path.is_absolute():
            path = base_dir / path
        data = read_bytes_limited(
            path,
            max_bytes=limit("image_bytes"),
            what="image file",
            key="floorplan.image",
            file=self.file,
            error=ScenarioError,
        )
        try:
            return load_image_mask(BytesIO(data), grid, threshold)
        except LimitError as exc:
            self.fail(f"image {str(path)!r}: {exc.reason}", "floorplan.image")
        except Exception as exc:  # Pillow raises several types for unreadable images
            why = str(exc).split(" <_io.BytesIO")[0]  # Pillow names the in-memory file
            self.fail(f"cannot read image {str(path)!r}: {why}", "floorplan.image")

    def model(self, value) -> Model:
        t = self.table(value, "model")
        self.keys(t, _MODEL_KEYS, "model")
        kind = self.choice(t.get("kind", "exposure"), "model.kind", MODEL_KINDS)
        backend = self.string(t.get("backend", DEFAULT_BACKEND[kind]), "model.backend")
        fields: dict[str, Any] = {"kind": kind, "backend": backend}
        for k in ("eta", "speed", "gain", "wind_cap", "min_angle", "target_height"):
            if k in t:
                fields[k] = self.number(t[k], f"model.{k}")
        if "quality" in t:
            q = t["quality"]
            fields["quality"] = q if isinstance(q, str) else self.number(q, "model.quality")
        if "min_views" in t:
            fields["min_views"] = self.integer(t["min_views"], "model.min_views")
        if "wind_law" in t:
            fields["wind_law"] = self.string(t["wind_law"], "model.wind_law")
        return validate_model(Model(**fields), self.file)

    def pair(self, value: dict, key: str) -> Pair:
        self.keys(value, _PAIR_KEYS, key, required=_PAIR_KEYS)
        return Pair(
            start=self.point(value["start"], f"{key}.start"),
            target=self.point(value["target"], f"{key}.target"),
        )

    def defaults(self, value) -> CameraSpec:
        t = self.table(value, "camera_defaults")
        self.keys(t, _DEFAULTS_KEYS, "camera_defaults")
        base = CameraSpec()
        return CameraSpec(
            **self.optics_keys(t, "camera_defaults", base),
            aperture=self.aperture(t.get("aperture", base.aperture), "camera_defaults.aperture"),
            range=self.range(t.get("range", base.range), "camera_defaults.range"),
            price=self.price(t.get("price", base.price), "camera_defaults.price"),
        )

    def camera_type(self, value: dict, key: str, defaults: CameraSpec) -> CameraType:
        self.keys(value, _TYPE_KEYS, key, required=("name",))
        name = self.string(value["name"], f"{key}.name")
        if not name:
            self.fail("must be a non-empty string", f"{key}.name")
        return CameraType(
            name=name,
            **self.optics_keys(value, key, defaults),
            aperture=self.aperture(value.get("aperture", defaults.aperture), f"{key}.aperture"),
            range=self.range(value.get("range", defaults.range), f"{key}.range"),
            price=self.price(value.get("price", defaults.price), f"{key}.price"),
        )

    def camera(
        self,
        value: dict,
        key: str,
        defaults: CameraSpec,
        types: tuple[CameraType, ...],
        *,
        fixed: bool,
    ) -> Camera:
        self.keys(value, _CAMERA_KEYS, key, required=("x", "y", "heading"))
        x = self.number(value["x"], f"{key}.x")
        y = self.number(value["y"], f"{key}.y")
        heading = self.number(value["heading"], f"{key}.heading")
        type_name = None
        aperture, rng = defaults.aperture, defaults.range
        optics = self.optics_keys({}, key, defaults)
        if "type" in value:
            type_name = self.string(value["type"], f"{key}.type")
            match = [t for t in types if t.name == type_name]
            if not match:
                valid = ", ".join(t.name for t in types) or "(none declared)"
                self.fail(
                    f"unknown camera type {type_name!r}; declared types: {valid}", f"{key}.type"
                )
            aperture, rng = match[0].aperture, match[0].range
            optics = match[0].optics
        if "aperture" in value:
            aperture = self.aperture(value["aperture"], f"{key}.aperture")
        if "range" in value:
            rng = self.range(value["range"], f"{key}.range")
        optics = self.optics_keys(value, key, optics)
        return Camera(x, y, heading, aperture, rng, type=type_name, fixed=fixed, **optics)

    def optics_keys(self, table: dict, key: str, base) -> dict:
        """The optics of one table, each key from the table else from ``base`` (a spec)."""
        out = {}
        for k in _OPTICS_KEYS:
            v = base.get(k) if isinstance(base, dict) else getattr(base, k)
            if k in table:
                v = self.number(table[k], f"{key}.{k}")
            out[k] = v
        return out

    def placement(self, value, defaults: CameraSpec, types) -> PlacementRules:
        t = self.table(value, "placement")
        self.keys(t, _PLACEMENT_KEYS, "placement")
        base = PlacementRules()
        candidates = None
        if "candidates" in t:
            raw = self.tables(t["candidates"], "placement.candidates")
            candidates = tuple(
                self.camera(c, f"placement.candidates[{i}]", defaults, types, fixed=False)
                for i, c in enumerate(raw)
            )
        return PlacementRules(
            count=self.integer(t.get("count", base.count), "placement.count"),
            stride=self.integer(t.get("stride", base.stride), "placement.stride"),
            headings=self._headings(t.get("headings", base.headings)),
            mount=self.string(t.get("mount", base.mount), "placement.mount"),
            wall_spacing=None
            if "wall_spacing" not in t
            else self.number(t["wall_spacing"], "placement.wall_spacing"),
            candidates=candidates,
        )

    def _headings(self, value):
        """``placement.headings``: a whole number, or ``"exact"`` (heading-exact candidates)."""
        if value == "exact":
            return "exact"
        if isinstance(value, str):
            self.fail(f'must be a whole number or "exact", got {value!r}', "placement.headings")
        return self.integer(value, "placement.headings")
