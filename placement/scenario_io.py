"""Reading and validating scenario files (docs/scenario-format.md) into frozen ``Scenario`` values.

Entry points
------------
``load_scenario(source)``
    ``source`` is a path (``str`` or ``pathlib.Path``) or a built-in name such as
    ``"office"``. A ``str`` with no directory separator and no ``.toml`` suffix that names a
    built-in (``placement.scenarios.builtin_names()``) is the built-in; anything else is a path.
    ``placement.scenario.load`` is this function.
``parse_scenario(data, *, source=None, base_dir=None)``
    The same from an already decoded TOML ``dict``; ``base_dir`` resolves ``[floorplan] image``.

The reader checks each key's structure and type as it builds the frozen types of
:mod:`placement.scenario_types`, then hands the whole scenario to
:func:`placement.scenario_rules.validate_scenario`, the rules that also hold for a scenario
built or changed in code (``validate_scenario`` and ``validate_model`` are importable from
here too). Every problem raises :class:`placement.errors.ScenarioError` whose message names
the file and the dotted key (``obstacles[1].polygon``, ``model.eta``, ``pairs[0].target``).
Everything is built first and checked, then returned: nothing is half-loaded. A closing
polygon vertex equal to the first is dropped. The types of values and the geometry rules are
in :mod:`placement.scenario_rules`.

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
"""

from __future__ import annotations

import math
import tomllib
from io import BytesIO
from pathlib import Path
from typing import Any

import numpy as np

from . import scenarios as builtins
from .camera import Camera
from .dxf import DxfError, read_dxf, region_around
from .errors import ScenarioError
from .floorplan import load_image_mask, rasterize_polygons
from .grid import Grid
from .hj import BACKENDS_FOR_KIND, MODEL_KINDS
from .io import LimitError, check_input_file, check_limit, limit, read_bytes_limited
from .scenario_rules import (
    OPTICS,
    Checker,
    describe,
    region_text,
    validate_model,
    validate_scenario,
)
from .scenario_types import (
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
_DEFAULTS_KEYS = ("aperture", "range", "price", *OPTICS)
_TYPE_KEYS = ("name", "aperture", "range", "price", *OPTICS)
_CAMERA_KEYS = ("x", "y", "heading", "aperture", "range", "type", *OPTICS)
_PLACEMENT_KEYS = ("count", "stride", "headings", "mount", "wall_spacing", "candidates")


# --------------------------------------------------------------------------- entry points
def load_scenario(source) -> Scenario:
    """Load a scenario from a TOML path or a built-in name (see ``placement.scenarios``).

    Users call it as ``placement.scenario.load``, which is this function.

    Parameters
    ----------
    source
        A path (``str`` or ``pathlib.Path``) of a scenario TOML file, or the name of a
        built-in scenario (``placement.scenarios.builtin_names()``).

    Returns
    -------
    Scenario
        Validated and frozen.

    Raises
    ------
    placement.errors.ScenarioError
        The file is missing, is not valid TOML, or breaks a rule of
        ``docs/scenario-format.md``; the message names the file and the key.

    Examples
    --------
    >>> from placement.scenario import load
    >>> sc = load("tiny-corridor")
    >>> sc.grid.shape, sc.model.kind, sc.model.backend, sc.placement.count
    ((8, 12), 'exposure', 'dijkstra8', 2)
    >>> int(sc.free.sum())
    90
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


class _Parser(Checker):
    """Turns the decoded TOML document into a ``Scenario`` (structure and types only)."""

    # ---- structure helpers
    def table(self, value, key: str) -> dict:
        if not isinstance(value, dict):
            self.fail(f"must be a table, got {describe(value)}", key)
        return value

    def tables(self, value, key: str) -> list[dict]:
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            self.fail(f"must be an array of tables ([[{key}]]), got {describe(value)}", key)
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
            self.fail(f"{what}must be a point [x, y], got {describe(value)}", key)
        return (self.number(value[0], key), self.number(value[1], key))

    def vertices(self, value, key: str) -> np.ndarray:
        if not isinstance(value, list):
            self.fail(f"must be an array of [x, y] vertices, got {describe(value)}", key)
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
                self.fail(f"must be a list of layer names, got {describe(v)}", f"floorplan.{k}")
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
                    f"the region {region_text(grid)} (the drawing spans x {e[0]:.6g}..{e[1]:.6g}, "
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
        for k in OPTICS:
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
