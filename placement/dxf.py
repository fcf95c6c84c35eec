"""DXF floor plans (CAD drawings) to obstacle polygons, read with ezdxf.

A scenario names a drawing with ``[floorplan] dxf = "plan.dxf"`` and says which layers hold
walls and which hold glazing (see ``docs/scenario-format.md``). This module turns the
drawing's geometry into :class:`placement.scenario.Obstacle` polygons in metres; the
scenario loader then rasterises them exactly like TOML polygons (docs/model.md §2: a cell is
blocked when its centre lies inside, or on the boundary of, an obstacle; glass blocks walking,
not sight).

Geometry rules
--------------
* **Closed shapes become filled polygons**: closed LWPOLYLINE / POLYLINE (the DXF "closed"
  flag, not coincident end points), CIRCLE, full ELLIPSE and closed SPLINE. Curved edges
  (polyline bulges, circles) are flattened to chords no farther than ``flatten`` metres from
  the curve.
* **Open shapes are walls drawn as single lines**: LINE, ARC, open polylines, partial
  ellipses and open splines. Each straight piece (after flattening) becomes a rectangle of
  width ``wall_thickness`` centred on it; the entity's two ends are extended by half the
  thickness ("square caps", so two lines meeting at a right-angled corner leave no gap) and
  its interior vertices get mitre joints (:func:`thick_polyline`). A drawing with lines on a
  wall or glass layer needs ``wall_thickness``, except an open LWPOLYLINE drawn with a
  constant width (``const_width``, CAD's "wide polyline"): that width is its thickness, and
  its ends stop flush as CAD draws them. (Per-vertex widths are not read; a closed
  polyline's width is ignored, its inside is filled.)
* **Blocks**: an INSERT is exploded with its transform (ezdxf's ``virtual_entities``;
  nested blocks recursively, MINSERT arrays included). Following the DXF convention, block
  content on layer ``0`` takes the layer of the INSERT. An INSERT on an ignored layer is
  skipped with its content.
* **Layers** are matched case-insensitively (DXF layer names are) and may be shell-style
  patterns (``"A-GLAZ*"``). Every layer that carries geometry in model space must be listed
  under ``walls``, ``glass`` or ``ignore``: an unlisted layer is an error, so nothing in the
  drawing is dropped silently. A listed ``walls`` or ``glass`` layer without any supported
  entity is an error too (usually a misspelt layer name). Text, dimensions, hatches, points
  and other annotation may only sit on ignored layers.
* **Units**: coordinates are multiplied by the metres per drawing unit, from ``units``
  when given, else from the drawing's ``$INSUNITS`` header; a unitless drawing
  (``$INSUNITS = 0``) without ``units``, or a unit not in :data:`UNITS`, is an error.

Every problem raises :class:`DxfError` naming the DXF file, the scenario key and, where
there is one, the layer and the entity's handle.
"""

from __future__ import annotations

import fnmatch
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import KeyedInputError
from .floorplan import polygon_self_intersects
from .scenario_types import Obstacle

__all__ = [
    "UNITS",
    "DxfError",
    "DxfPlan",
    "read_dxf",
    "region_around",
    "thick_polyline",
    "thick_segment",
]

UNITS: dict[str, float] = {
    "mm": 0.001,
    "cm": 0.01,
    "dm": 0.1,
    "m": 1.0,
    "km": 1000.0,
    "in": 0.0254,
    "ft": 0.3048,
    "yd": 0.9144,
    "mi": 1609.344,
}
"""Metres per drawing unit for the ``units`` key."""

# $INSUNITS codes (DXF reference, header variables) of the units above.
_INSUNITS = {1: "in", 2: "ft", 3: "mi", 4: "mm", 5: "cm", 6: "m", 7: "km", 10: "yd", 14: "dm"}

_CLOSABLE = {"LWPOLYLINE", "POLYLINE", "SPLINE", "ELLIPSE"}
_SUPPORTED = {"LINE", "ARC", "CIRCLE"} | _CLOSABLE


class DxfError(KeyedInputError):
    """A DXF floor plan cannot be used; ``file`` is the DXF file, ``layer`` the layer."""

    def __init__(self, message: str, *, file=None, key=None, layer: str | None = None):
        self.layer = layer
        super().__init__(message, file=None if file is None else str(file), key=key)


@dataclass(frozen=True)
class DxfPlan:
    """Obstacles read from a drawing, in metres.

    Attributes
    ----------
    obstacles
        :class:`placement.scenario.Obstacle` polygons, walls first, then glass, each group in
        drawing order.
    layers
        The layer (as written in the drawing) each obstacle came from, one per obstacle.
    extent
        ``(xmin, xmax, ymin, ymax)`` of all obstacle vertices (thickness included).
    scale
        Metres per drawing unit that were applied.
    """

    obstacles: tuple
    layers: tuple[str, ...]
    extent: tuple[float, float, float, float]
    scale: float


def thick_segment(a, b, thickness: float) -> np.ndarray | None:
    """Rectangle of width ``thickness`` around segment ``a``-``b``, extended by half of it.

    Returns ``None`` for a zero-length segment (it has no direction to thicken along).
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    d = b - a
    n = math.hypot(d[0], d[1])
    if n == 0.0:
        return None
    u = d / n * (0.5 * thickness)  # half-thickness along the segment
    w = np.array([-u[1], u[0]])  # half-thickness across it
    a0, b0 = a - u, b + u
    return np.array([a0 - w, b0 - w, b0 + w, a0 + w])


def thick_polyline(points, thickness: float, *, caps: bool = True) -> list[np.ndarray]:
    """Convex pieces covering an open polyline drawn ``thickness`` wide.

    One rectangle per segment (with ``caps``, square caps at the polyline's two ends; without,
    the ends stop flush, as CAD draws a wide polyline) and, at each
    interior vertex where the line turns, a mitre joint filling the wedge on the outer side
    (a bevel when the mitre would reach farther than one thickness from the vertex, i.e.
    turns sharper than 120 degrees). Consecutive repeated points are dropped.
    """
    p = np.asarray(points, dtype=np.float64)
    if p.shape[0] > 1:
        keep = np.ones(p.shape[0], dtype=bool)
        keep[1:] = np.any(p[1:] != p[:-1], axis=1)
        p = p[keep]
    if p.shape[0] < 2:
        return []
    h = 0.5 * thickness
    d = np.diff(p, axis=0)
    d /= np.hypot(d[:, 0], d[:, 1])[:, None]
    n = np.column_stack([-d[:, 1], d[:, 0]])  # left normals
    pieces = []
    last = p.shape[0] - 2
    for i in range(p.shape[0] - 1):
        a = p[i] - (d[i] * h if caps and i == 0 else 0.0)
        b = p[i + 1] + (d[i] * h if caps and i == last else 0.0)
        pieces.append(np.array([a - h * n[i], b - h * n[i], b + h * n[i], a + h * n[i]]))
    for i in range(1, p.shape[0] - 1):
        d1, d2 = d[i - 1], d[i]
        cross = d1[0] * d2[1] - d1[1] * d2[0]
        turn = math.atan2(cross, float(d1 @ d2))
        if abs(turn) < 1e-6:
            continue  # straight on: the two rectangles already meet edge to edge
        side = -1.0 if cross > 0 else 1.0  # the outer side is opposite to the turn
        q1 = p[i] + side * h * n[i - 1]
        q2 = p[i] + side * h * n[i]
        reach = 1.0 / math.cos(0.5 * abs(turn))
        if reach <= 2.0:
            bis = side * (n[i - 1] + n[i])
            bis /= math.hypot(bis[0], bis[1])
            m = p[i] + h * reach * bis
            pieces.append(np.array([p[i], q1, m, q2]) if side > 0 else np.array([p[i], q2, m, q1]))
        else:
            pieces.append(np.array([p[i], q1, q2]))
    return pieces


def _matches(layer: str, patterns) -> bool:
    low = layer.casefold()
    return any(fnmatch.fnmatchcase(low, p.casefold()) for p in patterns)


def _scale(doc, units: str | None, file: Path) -> float:
    if units is not None:
        if units not in UNITS:
            raise DxfError(
                f"unknown unit {units!r}; use one of {', '.join(UNITS)}",
                file=file,
                key="floorplan.units",
            )
        return UNITS[units]
    code = doc.header.get("$INSUNITS", 0)
    if code not in _INSUNITS:
        what = "unitless ($INSUNITS = 0)" if code == 0 else f"in unit code $INSUNITS = {code}"
        raise DxfError(
            f"the drawing is {what}, which this reader does not map to metres; "
            f"give [floorplan] units (one of {', '.join(UNITS)})",
            file=file,
            key="floorplan.units",
        )
    return UNITS[_INSUNITS[code]]


def _is_closed(e) -> bool:
    kind = e.dxftype()
    if kind == "CIRCLE":
        return True
    if kind == "LWPOLYLINE":
        return bool(e.closed)
    if kind == "POLYLINE":
        return bool(e.is_closed)
    if kind == "SPLINE":
        return bool(e.closed)
    if kind == "ELLIPSE":
        span = (e.dxf.end_param - e.dxf.start_param) % (2 * math.pi)
        return span == 0.0 or math.isclose(span, 2 * math.pi)
    return False


def _walk(entities, layer_of_insert: str | None, ignore, depth: int = 0):
    """Yield ``(entity, effective layer)`` with INSERTs exploded (layer 0 inherits)."""
    for e in entities:
        layer = e.dxf.get("layer", "0")
        if layer == "0" and layer_of_insert is not None:
            layer = layer_of_insert
        if e.dxftype() == "INSERT":
            if _matches(layer, ignore):
                continue
            if depth > 32:  # a block that inserts itself: ezdxf guards too, be explicit
                continue
            # a MINSERT (rows x columns array) explodes one copy per cell of the array;
            # virtual_entities alone would give only the first
            copies = e.multi_insert() if e.mcount > 1 else (e,)
            for one in copies:
                yield from _walk(one.virtual_entities(), layer, ignore, depth + 1)
        else:
            yield e, layer


def read_dxf(
    path,
    *,
    walls,
    glass=(),
    ignore=(),
    units: str | None = None,
    wall_thickness: float | None = None,
    flatten: float = 0.01,
    min_thickness: float = 0.0,
) -> DxfPlan:
    """Read a DXF floor plan into obstacle polygons (rules in the module docstring).

    Parameters
    ----------
    path
        The ``.dxf`` file.
    walls, glass, ignore
        Layer names or shell patterns: opaque walls, see-through glazing, layers to skip.
    units
        The drawing's unit (a key of :data:`UNITS`); default: the ``$INSUNITS`` header.
    wall_thickness
        Metres; width given to entities drawn as single lines. Required when there are any.
    flatten
        Metres; largest distance between a curve and the chords that replace it.
    min_thickness
        Metres; an open LWPOLYLINE drawn with a constant width below this is an error (the
        loader passes the cell: a thinner band can miss every cell centre).

    Returns
    -------
    DxfPlan

    Raises
    ------
    DxfError
        Unreadable file, unknown unit, a layer listed twice, an unlisted layer with
        geometry, an empty walls/glass layer, an unsupported entity on a walls/glass layer, a
        line without ``wall_thickness``, or a closed shape that intersects itself.
    """
    import ezdxf
    from ezdxf import path as dxfpath


    file = Path(path)
    if not file.is_file():
        raise DxfError("no such DXF file", file=file, key="floorplan.dxf")
    try:
        doc = ezdxf.readfile(file)
    except (OSError, ezdxf.DXFError) as exc:
        raise DxfError(f"not a readable DXF file: {exc}", file=file, key="floorplan.dxf") from None
    scale = _scale(doc, units, file)
    lists = {"walls": list(walls), "glass": list(glass), "ignore": list(ignore)}
    if not lists["walls"]:
        raise DxfError("name at least one walls layer", file=file, key="floorplan.walls")
    seen: dict[str, str] = {}
    for key, names in lists.items():
        for name in names:
            other = seen.get(name.casefold())
            if other is not None and other != key:
                raise DxfError(
                    f"layer {name!r} is listed under both {other} and {key}",
                    file=file,
                    key=f"floorplan.{key}",
                    layer=name,
                )
            seen[name.casefold()] = key
    if wall_thickness is not None and not wall_thickness > 0:
        raise DxfError(
            f"wall_thickness must be > 0 metres, got {wall_thickness!r}",
            file=file,
            key="floorplan.wall_thickness",
        )
    tol = flatten / scale  # in drawing units

    polys: dict[str, list[tuple[np.ndarray, str]]] = {"walls": [], "glass": []}
    used: dict[str, int] = {}  # pattern -> entities found on it
    for e, layer in _walk(doc.modelspace(), None, lists["ignore"]):
        kind = e.dxftype()
        if _matches(layer, lists["ignore"]):
            continue
        group = next((g for g in ("walls", "glass") if _matches(layer, lists[g])), None)
        where = f"{kind} (handle {e.dxf.get('handle', '?')}) on layer {layer!r}"
        if group is None:
            raise DxfError(
                f"layer {layer!r} carries geometry ({kind}) but is not listed under walls, "
                "glass or ignore",
                file=file,
                key="floorplan.ignore",
                layer=layer,
            )
        if kind not in _SUPPORTED:
            raise DxfError(
                f"{where}: only lines, arcs, circles, polylines, ellipses and splines can be "
                "walls or glass; move it to an ignored layer",
                file=file,
                key=f"floorplan.{group}",
                layer=layer,
            )
        for p in lists[group]:
            if _matches(layer, [p]):
                used[p] = used.get(p, 0) + 1
        try:
            pts = np.array(
                [(v.x, v.y) for v in dxfpath.make_path(e).flattening(tol)], dtype=np.float64
            )
        except Exception as exc:  # noqa: BLE001 - ezdxf raises several types for bad entities
            raise DxfError(
                f"{where}: cannot read its geometry ({exc})",
                file=file,
                key=f"floorplan.{group}",
                layer=layer,
            ) from None
        if pts.shape[0] == 0:
            continue
        pts *= scale
        if _is_closed(e):
            if pts.shape[0] > 1 and np.array_equal(pts[0], pts[-1]):
                pts = pts[:-1]
            keep = np.ones(pts.shape[0], dtype=bool)
            keep[1:] = np.any(pts[1:] != pts[:-1], axis=1)
            pts = pts[keep]
            if pts.shape[0] < 3 or polygon_self_intersects(pts):
                raise DxfError(
                    f"{where}: a closed shape must be a simple polygon with an area "
                    "(it is degenerate or intersects itself)",
                    file=file,
                    key=f"floorplan.{group}",
                    layer=layer,
                )
            polys[group].append((pts, layer))
            continue
        width = 0.0
        if kind == "LWPOLYLINE":
            width = float(e.dxf.get("const_width", 0.0) or 0.0) * scale
        if width > 0.0:
            # a polyline drawn with its own width: that is the wall's thickness
            if width < min_thickness * (1 - 1e-9):
                raise DxfError(
                    f"{where} is {width:.6g} m wide, thinner than a cell "
                    f"({min_thickness:.6g} m): it could cover no cell centre",
                    file=file,
                    key=f"floorplan.{group}",
                    layer=layer,
                )
            for piece in thick_polyline(pts, width, caps=False):
                polys[group].append((piece, layer))
            continue
        if wall_thickness is None:
            raise DxfError(
                f"{where} is drawn as a single line; give [floorplan] wall_thickness "
                "(metres) to turn lines into walls",
                file=file,
                key="floorplan.wall_thickness",
                layer=layer,
            )
        for piece in thick_polyline(pts, wall_thickness):
            polys[group].append((piece, layer))

    for group in ("walls", "glass"):
        for p in lists[group]:
            if used.get(p, 0) == 0:
                raise DxfError(
                    f"layer {p!r} has no lines, arcs, circles or polylines in model space",
                    file=file,
                    key=f"floorplan.{group}",
                    layer=p,
                )
    obstacles, layers = [], []
    for group, see in (("walls", False), ("glass", True)):
        for pts, layer in polys[group]:
            obstacles.append(Obstacle(polygon=pts, see_through=see))
            layers.append(layer)
    if not obstacles:
        raise DxfError("the drawing has no wall geometry", file=file, key="floorplan.walls")
    allv = np.concatenate([o.polygon for o in obstacles])
    lo, hi = allv.min(axis=0), allv.max(axis=0)
    extent = (float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1]))
    return DxfPlan(obstacles=tuple(obstacles), layers=tuple(layers), extent=extent, scale=scale)


def region_around(extent, cell: float, margin: float) -> tuple[float, float, float, float]:
    """Default region: ``extent`` grown by ``margin`` on every side, snapped out to ``cell``.

    Bounds are whole multiples of ``cell`` (so the grid lines fall on round coordinates and
    the region is a whole number of cells, docs/model.md §2).
    """
    xmin, xmax, ymin, ymax = extent

    def down(v):
        return math.floor((v - margin) / cell + 1e-9) * cell

    def up(v):
        return math.ceil((v + margin) / cell - 1e-9) * cell

    return down(xmin), up(xmax), down(ymin), up(ymax)
