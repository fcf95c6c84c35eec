"""Figures of plans, cameras, value maps, paths and drifts: compute the data, then render."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import matplotlib as mpl
import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.colors import to_rgba
from matplotlib.patches import PathPatch, Polygon, Rectangle, Wedge
from matplotlib.path import Path as MplPath

from .camera import Camera
from .grid import Grid
from .io import atomic_write
from .paths import piece_v, polyline_pieces, walk_v
from .scenario_rules import QUALITY

__all__ = [
    "COLOURS",
    "DORI_CLASSES",
    "dori_classes",
    "drift_arrows",
    "fov_wedge_polygon",
    "plan_rgba",
    "plot_cameras",
    "plot_drift",
    "plot_evaluation",
    "plot_path",
    "plot_refined",
    "plot_plan",
    "plot_value",
    "plot_views",
    "save_figure",
    "scope_rgba",
    "split_path_by_exposure",
    "wedge_radius",
]

COLOURS = {
    "wall": "#3a3a3a",  # opaque blocked cells
    "glass": "#a6d8f0",  # see-through blocked cells
    "glass_hatch": "#2b7bb9",
    "frame": "black",
    "exposed": "#b0179b",  # path inside some scope (the paper's magenta/purple)
    "unexposed": "#1b9e3a",  # path outside every scope (green)
    "start": "white",
    "target": "#ffcc00",
    "drift": "#d95f02",
}
"""The fixed colours of every figure; cameras cycle through ``_CAMERA_PALETTE``."""

# Draw order: value map < scopes < plan < wedge outlines < paths < markers < labels.
_Z_VALUE, _Z_SCOPE, _Z_PLAN, _Z_WEDGE, _Z_DRIFT, _Z_PATH, _Z_MARK, _Z_TEXT = range(8)

_SCOPE_ALPHA = 0.30


# --------------------------------------------------------------------------- helpers
def _new_axes(grid: Grid, *, extra_w: float = 1.6, extra_h: float = 1.4):
    """A fresh figure and axes sized from the grid's aspect ratio (long side ~7 in)."""
    import matplotlib.pyplot as plt

    width = grid.xmax - grid.xmin
    height = grid.ymax - grid.ymin
    aspect = height / width
    long_side = 7.0
    if aspect <= 1.0:
        fw, fh = long_side, max(long_side * aspect, 2.5)
    else:
        fw, fh = max(long_side / aspect, 2.5), long_side
    fig, ax = plt.subplots(figsize=(fw + extra_w, fh + extra_h), layout="constrained")
    return ax


def _frame_axes(ax, grid: Grid) -> None:
    """Equal aspect, region limits with a small margin, axis labels."""
    mx = 0.02 * (grid.xmax - grid.xmin)
    my = 0.02 * (grid.ymax - grid.ymin)
    m = max(mx, my)
    ax.set_xlim(grid.xmin - m, grid.xmax + m)
    ax.set_ylim(grid.ymin - m, grid.ymax + m)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def _legend_outside(ax) -> None:
    """(Re)build the axes legend below the plot, one entry per distinct label."""
    handles, labels = ax.get_legend_handles_labels()
    seen: dict[str, object] = {}
    for h, lab in zip(handles, labels, strict=True):
        seen.setdefault(lab, h)
    if not seen:
        return
    ncol = min(len(seen), 4)
    ax.legend(
        list(seen.values()),
        list(seen.keys()),
        loc="upper center",
        bbox_to_anchor=(0.5, -0.13),
        ncol=ncol,
        frameon=False,
        fontsize="small",
    )


def _check_mask(mask, grid: Grid, name: str) -> np.ndarray:
    arr = np.asarray(mask)
    if arr.shape != grid.shape:
        raise ValueError(f"{name} has shape {arr.shape}, expected the grid's {grid.shape}")
    return arr


# tab10 without its green, purple and pink (the path colours) and grey (the walls)
_CAMERA_PALETTE = ("#1f77b4", "#ff7f0e", "#d62728", "#8c564b", "#bcbd22", "#17becf")


def _camera_colour(k: int):
    return to_rgba(_CAMERA_PALETTE[k % len(_CAMERA_PALETTE)])


def _cells_path(mask: np.ndarray, grid: Grid) -> MplPath:
    """One compound path made of the squares of the ``True`` cells of ``mask``."""
    iy, ix = np.nonzero(mask)
    h = grid.cell
    x0 = grid.xmin + ix * h
    y0 = grid.ymin + iy * h
    n = len(ix)
    verts = np.empty((n, 5, 2))
    verts[:, 0] = np.c_[x0, y0]
    verts[:, 1] = np.c_[x0 + h, y0]
    verts[:, 2] = np.c_[x0 + h, y0 + h]
    verts[:, 3] = np.c_[x0, y0 + h]
    verts[:, 4] = verts[:, 0]
    codes = np.tile(
        [MplPath.MOVETO, MplPath.LINETO, MplPath.LINETO, MplPath.LINETO, MplPath.CLOSEPOLY], n
    )
    return MplPath(verts.reshape(-1, 2), codes)


def _fmt(x) -> str:
    try:
        xf = float(x)
    except (TypeError, ValueError):
        return "n/a"
    return "n/a" if not math.isfinite(xf) else f"{xf:.3f}"


# --------------------------------------------------------------------------- data
def plan_rgba(blocked: np.ndarray, opaque: np.ndarray) -> np.ndarray:
    """RGBA image of the blocked cells: walls dark grey, glass light blue, free transparent.

    Parameters
    ----------
    blocked, opaque
        ``(ny, nx)`` bool masks (docs/model.md §2); glass is ``blocked & ~opaque``.

    Returns
    -------
    ndarray
        ``(ny, nx, 4)`` float in [0, 1], for ``imshow(..., origin="lower")``.
    """
    blocked = np.asarray(blocked, dtype=bool)
    opaque = np.asarray(opaque, dtype=bool)
    if blocked.shape != opaque.shape:
        raise ValueError(f"blocked {blocked.shape} and opaque {opaque.shape} differ in shape")
    img = np.zeros(blocked.shape + (4,))
    img[blocked & opaque] = to_rgba(COLOURS["wall"])
    img[blocked & ~opaque] = to_rgba(COLOURS["glass"])
    return img


def scope_rgba(scopes: Sequence[np.ndarray], colours: Sequence, alpha: float = _SCOPE_ALPHA):
    """Translucent scope cells, camera by camera, composited "over": overlaps come out darker.

    Parameters
    ----------
    scopes
        One ``(ny, nx)`` bool mask per camera (already occlusion-aware, docs/model.md §3).
    colours
        One matplotlib colour per camera.
    alpha
        Opacity of one camera's layer; a cell seen by ``n`` cameras has opacity
        ``1 - (1 - alpha) ** n``.

    Returns
    -------
    ndarray
        ``(ny, nx, 4)`` straight (not premultiplied) RGBA; alpha is 0 exactly where no scope
        reaches.
    """
    if len(scopes) != len(colours):
        raise ValueError(f"{len(scopes)} scopes but {len(colours)} colours")
    if not scopes:
        raise ValueError("scope_rgba needs at least one scope")
    shape = np.asarray(scopes[0]).shape
    rgb = np.zeros(shape + (3,))
    a = np.zeros(shape)
    for mask, colour in zip(scopes, colours, strict=True):
        m = np.asarray(mask, dtype=bool)
        if m.shape != shape:
            raise ValueError(f"scope masks differ in shape: {m.shape} vs {shape}")
        c = np.asarray(to_rgba(colour)[:3])
        new_a = alpha + a * (1.0 - alpha)
        # "over": src over dst, un-premultiplied
        blend = (c * alpha + rgb * (a * (1.0 - alpha))[..., None]) / np.where(new_a > 0, new_a, 1)[
            ..., None
        ]
        rgb = np.where(m[..., None], blend, rgb)
        a = np.where(m, new_a, a)
    return np.concatenate([rgb, a[..., None]], axis=-1)


def wedge_radius(camera: Camera, grid: Grid) -> float:
    """Radius to draw a camera's wedge: its range, capped at the region diagonal.

    An infinite range is drawn as the diagonal; so is any longer one, which from a point in
    the region looks the same.
    """
    diag = math.hypot(grid.xmax - grid.xmin, grid.ymax - grid.ymin)
    return float(min(camera.range, diag))


def fov_wedge_polygon(camera: Camera, grid: Grid, *, resolution: float = 3.0) -> np.ndarray:
    """Vertices of the camera's nominal field-of-view wedge (before occlusion).

    Parameters
    ----------
    camera
        The camera; ``heading`` and ``aperture`` in degrees CCW from +x.
    grid
        Supplies the region diagonal that caps an infinite range.
    resolution
        Largest angular step between arc vertices, degrees.

    Returns
    -------
    ndarray
        ``(k, 2)`` world points, not closed (the first vertex is not repeated). For an
        aperture below 360 the first vertex is the camera and the rest run along the arc
        from ``heading - aperture/2`` to ``heading + aperture/2``; for 360 it is a circle.
    """
    r = wedge_radius(camera, grid)
    ap = float(camera.aperture)
    if ap >= 360.0:
        n = max(16, math.ceil(360.0 / resolution))
        th = np.deg2rad(np.linspace(0.0, 360.0, n, endpoint=False))
        return np.c_[camera.x + r * np.cos(th), camera.y + r * np.sin(th)]
    n = max(2, math.ceil(ap / resolution) + 1)
    th = np.deg2rad(np.linspace(camera.heading - ap / 2, camera.heading + ap / 2, n))
    arc = np.c_[camera.x + r * np.cos(th), camera.y + r * np.sin(th)]
    return np.vstack([[camera.x, camera.y], arc])


def _point_cell(x: float, y: float, grid: Grid) -> tuple[int, int]:
    # docs/model.md §2 location (shared edges to the larger index), clamped so round-off at the
    # region's border cannot index outside.
    ix = min(max(math.floor((x - grid.xmin) / grid.cell), 0), grid.nx - 1)
    iy = min(max(math.floor((y - grid.ymin) / grid.cell), 0), grid.ny - 1)
    return iy, ix


def split_path_by_exposure(
    points, grid: Grid, v_mask, *, free=None
) -> list[tuple[np.ndarray, bool]]:
    """Cut a polyline into maximal runs that are inside / outside the scope.

    Every segment is cut into the pieces of :func:`placement.paths.polyline_pieces`, the
    traversal the exact cost uses, and each piece is exposed exactly when the cost charges it
    (:func:`placement.paths.exposure_split`): a piece inside a cell by that cell's ``v``, a
    piece running along an edge shared by two cells only when both are seen (docs/model.md
    §4). Consecutive pieces with the same exposure are merged, so the exposed runs' length is
    ``exposure_split(points, grid, v_mask, free=free)[0]``.

    Parameters
    ----------
    points
        ``(k, 2)`` world points, start to target (``Evaluation.paths()`` entries).
    grid
        The grid ``v_mask`` lives on.
    v_mask
        ``(ny, nx)`` bool or 0/1: the visibility indicator ``v`` (docs/model.md §3).
    free
        Optional ``(ny, nx)`` walkable mask: a blocked cell beside an edge is no unseen side
        (as in :func:`placement.paths.exposure_split`).

    Returns
    -------
    list of (ndarray, bool)
        ``(segment_points, exposed)`` runs in path order; ``segment_points`` is ``(m, 2)``
        with ``m >= 2`` and each run starts where the previous one ended. The original
        vertices are kept. A one-point path gives one run of one point, exposed by the
        cell the point belongs to (docs/model.md §2); an empty one, an empty list.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    v = _check_mask(v_mask, grid, "v_mask").astype(bool)
    if len(pts) == 0:
        return []
    w = walk_v(v, None if free is None else _check_mask(free, grid, "free").astype(bool))

    pc = polyline_pieces(pts, grid)
    exposed = (piece_v(w, pc.cell_a, pc.cell_b) >= 1.0).tolist()
    runs: list[tuple[list[np.ndarray], bool]] = []
    for s, ta, tb, ex in zip(pc.segment.tolist(), pc.t0, pc.t1, exposed, strict=True):
        p0, p1 = pts[s], pts[s + 1]
        d = p1 - p0
        a = p0 + ta * d
        b = p1 if tb == 1.0 else p0 + tb * d
        if runs and runs[-1][1] == ex:
            runs[-1][0].append(b)
        else:
            start = runs[-1][0][-1] if runs else a
            runs.append(([start, b], ex))
    if not runs:  # every point coincides
        return [(pts[:1].copy(), bool(v[_point_cell(pts[0, 0], pts[0, 1], grid)]))]
    return [(np.array(seg), ex) for seg, ex in runs]


def drift_arrows(drift, grid: Grid, every: int | None = None):
    """The arrows ``plot_drift`` draws: subsampled cell centres with a non-zero finite drift.

    Parameters
    ----------
    drift
        ``(ny, nx, 2)`` drift ``W`` at the cell centres (docs/model.md §5).
    grid
        Its grid.
    every
        Keep every ``every``-th cell along each axis (offset to centre the lattice); default
        gives about 25 arrows along the longer side.

    Returns
    -------
    x, y, u, w : ndarray
        1-D arrays of arrow tails and components.
    """
    W = np.asarray(drift, dtype=float)
    if W.shape != grid.shape + (2,):
        raise ValueError(f"drift has shape {W.shape}, expected {grid.shape + (2,)}")
    if every is None:
        every = max(1, round(max(grid.nx, grid.ny) / 25))
    every = int(every)
    if every < 1:
        raise ValueError(f"every must be >= 1, got {every}")
    X, Y = grid.centres()
    sel = np.zeros(grid.shape, dtype=bool)
    sel[every // 2 :: every, every // 2 :: every] = True
    mag = np.hypot(W[..., 0], W[..., 1])
    sel &= np.isfinite(mag) & (mag > 0)
    return X[sel], Y[sel], W[..., 0][sel], W[..., 1][sel]


# --------------------------------------------------------------------------- figures
def plot_plan(scenario, ax=None, *, show_cameras: bool = True):
    """Draw the floor plan: walls, glass, region frame, obstacle outlines, pairs, fixed cameras.

    Parameters
    ----------
    scenario
        A ``placement.scenario.Scenario`` (reads ``grid``, ``blocked``, ``opaque``,
        ``obstacles``, ``pairs``, ``cameras``, ``name``).
    ax
        Axes to draw into; a new figure sized from the plan when ``None``.
    show_cameras
        Mark the scenario's installed (fixed) cameras with black squares.

    Returns
    -------
    matplotlib.axes.Axes
    """
    grid = scenario.grid
    if ax is None:
        ax = _new_axes(grid)
    blocked = _check_mask(scenario.blocked, grid, "blocked").astype(bool)
    opaque = _check_mask(scenario.opaque, grid, "opaque").astype(bool)
    glass = blocked & ~opaque

    img = plan_rgba(blocked, opaque)
    ax.imshow(
        img,
        extent=grid.extent(),
        origin="lower",
        interpolation="nearest",
        zorder=_Z_PLAN,
        gid="plan",
    )
    if glass.any():
        ax.add_patch(
            PathPatch(
                _cells_path(glass, grid),
                facecolor="none",
                edgecolor=COLOURS["glass_hatch"],
                hatch="///",
                linewidth=0.0,
                zorder=_Z_PLAN,
                gid="glass-hatch",
            )
        )
    # zero-size stand-ins: they draw nothing but give the legend a swatch
    origin = (grid.xmin, grid.ymin)
    if (blocked & opaque).any():
        ax.add_patch(Rectangle(origin, 0, 0, facecolor=COLOURS["wall"], linewidth=0, label="wall"))
    if glass.any():
        ax.add_patch(
            Rectangle(
                origin,
                0,
                0,
                facecolor=COLOURS["glass"],
                edgecolor=COLOURS["glass_hatch"],
                hatch="///",
                linewidth=0,
                label="glass",
            )
        )
    ax.add_patch(
        Rectangle(
            (grid.xmin, grid.ymin),
            grid.xmax - grid.xmin,
            grid.ymax - grid.ymin,
            fill=False,
            edgecolor=COLOURS["frame"],
            linewidth=1.5,
            zorder=_Z_WEDGE,
            gid="frame",
        )
    )
    for ob in scenario.obstacles:
        see = bool(getattr(ob, "see_through", False))
        ax.add_patch(
            Polygon(
                np.asarray(ob.polygon, dtype=float),
                closed=True,
                fill=False,
                edgecolor=COLOURS["glass_hatch"] if see else "black",
                linestyle="--" if see else "-",
                linewidth=1.0,
                zorder=_Z_WEDGE,
                gid="obstacle",
            )
        )

    _draw_pairs(ax, scenario.pairs, grid)

    fixed = [c for c in scenario.cameras] if show_cameras else []
    if fixed:
        ax.scatter(
            [c.x for c in fixed],
            [c.y for c in fixed],
            marker="s",
            s=55,
            facecolor="black",
            edgecolor="white",
            linewidth=1.0,
            zorder=_Z_MARK,
            label="fixed camera",
            gid="fixed-cameras",
        )
    _frame_axes(ax, grid)
    if not ax.get_title():
        ax.set_title(str(scenario.name))
    _legend_outside(ax)
    return ax


def _group_points(points) -> list[tuple[tuple[float, float], list[int]]]:
    """Distinct points with the 1-based pair numbers that use them, in first-seen order."""
    groups: dict[tuple[float, float], list[int]] = {}
    for i, p in enumerate(points, start=1):
        groups.setdefault((float(p[0]), float(p[1])), []).append(i)
    return list(groups.items())


def _draw_pairs(ax, pairs, grid: Grid) -> None:
    """Starts as circles, targets as stars, each labelled with its pair number(s)."""
    if not pairs:
        return
    starts = _group_points([p.start for p in pairs])
    targets = _group_points([p.target for p in pairs])
    ax.scatter(
        [p[0] for p, _ in starts],
        [p[1] for p, _ in starts],
        marker="o",
        s=60,
        facecolor=COLOURS["start"],
        edgecolor="black",
        linewidth=1.3,
        zorder=_Z_MARK,
        label="start",
        gid="starts",
    )
    ax.scatter(
        [p[0] for p, _ in targets],
        [p[1] for p, _ in targets],
        marker="*",
        s=200,
        facecolor=COLOURS["target"],
        edgecolor="black",
        linewidth=0.9,
        zorder=_Z_MARK,
        label="target",
        gid="targets",
    )
    cx = 0.5 * (grid.xmin + grid.xmax)
    cy = 0.5 * (grid.ymin + grid.ymax)
    for prefix, groups in (("s", starts), ("t", targets)):
        for (x, y), ids in groups:
            # put the label on the side facing the plan's centre so it stays inside the frame
            dx = 7 if x <= cx else -7
            dy = 7 if y <= cy else -7
            ax.annotate(
                prefix + ",".join(str(i) for i in ids),
                (x, y),
                xytext=(dx, dy),
                textcoords="offset points",
                ha="left" if dx > 0 else "right",
                va="bottom" if dy > 0 else "top",
                fontsize=9,
                zorder=_Z_TEXT,
                bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.75},
                gid="pair-label",
            )


def plot_cameras(scenario, cameras, scopes=None, ax=None):
    """Draw each camera's scope cells, nominal wedge, marker and heading arrow.

    Parameters
    ----------
    scenario
        Supplies ``grid`` (and ``opaque``, ``free`` when scopes are computed here).
    cameras
        Iterable of ``Camera``; those with ``fixed=True`` get square markers, placed ones
        circles. Camera ``k`` takes the ``k``-th colour of a tab10 subset that avoids the
        path and wall colours.
    scopes
        One ``(ny, nx)`` bool mask per camera, already occlusion-aware. ``None`` computes them
        with ``placement.visibility.scope``.
    ax
        Axes to draw into; a new figure when ``None``.

    Returns
    -------
    matplotlib.axes.Axes
    """
    grid = scenario.grid
    cameras = list(cameras)
    if ax is None:
        ax = _new_axes(grid)
    if scopes is None:
        from .visibility import scope

        m = scenario.model
        scopes = [
            scope(c, grid, scenario.opaque, scenario.free, quality=m.quality,
                  target_height=m.target_height)
            for c in cameras
        ]  # fmt: skip
    scopes = [_check_mask(s, grid, "scope").astype(bool) for s in scopes]
    if len(scopes) != len(cameras):
        raise ValueError(f"{len(cameras)} cameras but {len(scopes)} scopes")
    if not cameras:
        _frame_axes(ax, grid)
        return ax
    colours = [_camera_colour(k) for k in range(len(cameras))]

    ax.imshow(
        scope_rgba(scopes, colours),
        extent=grid.extent(),
        origin="lower",
        interpolation="nearest",
        zorder=_Z_SCOPE,
        gid="scopes",
    )
    # wedges longer than the region are clipped to its frame, not to the axes margin
    clip = Rectangle(
        (grid.xmin, grid.ymin),
        grid.xmax - grid.xmin,
        grid.ymax - grid.ymin,
        transform=ax.transData,
    )
    arrow_len = max(1.5 * grid.cell, 0.06 * max(grid.xmax - grid.xmin, grid.ymax - grid.ymin))
    for cam, colour in zip(cameras, colours, strict=True):
        r = wedge_radius(cam, grid)
        if cam.aperture >= 360.0:
            t1, t2 = 0.0, 360.0
        else:
            t1 = cam.heading - cam.aperture / 2
            t2 = cam.heading + cam.aperture / 2
        wedge = ax.add_patch(
            Wedge(
                (cam.x, cam.y),
                r,
                t1,
                t2,
                fill=False,
                edgecolor=colour,
                linestyle="--",
                linewidth=1.1,
                zorder=_Z_WEDGE,
                gid="fov-wedge",
            )
        )
        wedge.set_clip_path(clip)
        if cam.aperture < 360.0:
            th = math.radians(cam.heading)
            ax.annotate(
                "",
                xy=(cam.x + arrow_len * math.cos(th), cam.y + arrow_len * math.sin(th)),
                xytext=(cam.x, cam.y),
                arrowprops={
                    "arrowstyle": "-|>",
                    "color": "black",
                    "lw": 1.4,
                    "shrinkA": 0,
                    "shrinkB": 0,
                },
                zorder=_Z_MARK,
                gid="heading-arrow",
            )
    for fixed, marker, label in ((False, "o", "placed camera"), (True, "s", "fixed camera")):
        idx = [k for k, c in enumerate(cameras) if bool(c.fixed) == fixed]
        if not idx:
            continue
        ax.scatter(
            [cameras[k].x for k in idx],
            [cameras[k].y for k in idx],
            marker=marker,
            s=70 if fixed else 60,
            facecolor=[colours[k] for k in idx],
            edgecolor="black",
            linewidth=1.6 if fixed else 1.0,
            zorder=_Z_MARK + 0.5,
            label=label,
            gid="fixed-cameras" if fixed else "placed-cameras",
        )
    _frame_axes(ax, grid)
    _legend_outside(ax)
    return ax


def plot_value(
    field_values,
    grid: Grid,
    ax=None,
    contours=12,
    *,
    cmap="viridis",
    label="u",
    contour_colour="white",
):
    """Draw a value map as a colour field with contour lines and a colour bar.

    Parameters
    ----------
    field_values
        ``(ny, nx)`` values (``inf`` where blocked or unreachable; masked), or anything with a
        ``.values`` array such as a ``ValueField``.
    grid
        Its grid.
    ax
        Axes to draw into; a new figure when ``None``.
    contours
        Number of contour levels, evenly spaced strictly between the finite minimum and
        maximum, or an explicit sequence of levels; 0 or ``None`` for none.
    cmap, label
        Colour map and colour-bar label.
    contour_colour
        Colour of the contour lines.

    Returns
    -------
    matplotlib.axes.Axes
    """
    u = (
        field_values
        if isinstance(field_values, np.ndarray)
        else getattr(field_values, "values", field_values)
    )
    u = _check_mask(np.asarray(u, dtype=float), grid, "field_values")
    if ax is None:
        ax = _new_axes(grid)
    masked = np.ma.masked_invalid(u)
    im = ax.imshow(
        masked,
        extent=grid.extent(),
        origin="lower",
        interpolation="nearest",
        cmap=cmap,
        zorder=_Z_VALUE,
        gid="value",
    )
    ax.figure.colorbar(im, ax=ax, shrink=0.85, label=label)
    levels = _contour_levels(masked, contours)
    if levels is not None and len(levels):
        cs = ax.contour(
            grid.xc,
            grid.yc,
            masked,
            levels=levels,
            colors=contour_colour,
            linewidths=0.6,
            alpha=0.8,
            zorder=_Z_VALUE + 0.5,
        )
        cs.set_gid("value-contours")
    _frame_axes(ax, grid)
    return ax


def _contour_levels(masked, contours):
    if contours is None or (np.isscalar(contours) and int(contours) <= 0):
        return None
    finite = masked.compressed()
    if finite.size < 4:
        return None
    lo, hi = float(finite.min()), float(finite.max())
    if np.isscalar(contours):
        if not hi > lo:
            return None
        return np.linspace(lo, hi, int(contours) + 2)[1:-1]
    return np.sort(np.asarray(contours, dtype=float))


def plot_path(points, grid: Grid, v_mask, ax=None, *, linewidth: float = 2.2, free=None):
    """Draw a path coloured by exposure: magenta inside the scope, green outside.

    Parameters
    ----------
    points
        ``(k, 2)`` world points, start to target.
    grid
        Its grid.
    v_mask
        ``(ny, nx)`` visibility indicator (union of all scopes).
    ax
        Axes to draw into; a new figure when ``None``.
    linewidth
        Line width in points.
    free
        Optional walkable mask: a piece along a wall is then coloured by its free side, as
        the exact cost reads it (see ``split_path_by_exposure``).

    Returns
    -------
    matplotlib.axes.Axes
        With up to two coloured ``LineCollection`` children, gids ``path-exposed`` and
        ``path-unexposed``, whose segments are the runs of ``split_path_by_exposure``, over a
        white casing (gid ``path-casing``).
    """
    runs = split_path_by_exposure(points, grid, v_mask, free=free)
    if ax is None:
        ax = _new_axes(grid)
    drawn = [seg for seg, _ in runs if len(seg) >= 2]
    if drawn:
        # one white casing under the whole path keeps it readable on any value map or scope
        # colour, without cutting gaps where the colour changes
        casing = LineCollection(
            drawn,
            colors="white",
            linewidths=linewidth + 1.8,
            capstyle="round",
            joinstyle="round",
            zorder=_Z_PATH - 0.1,
        )
        casing.set_gid("path-casing")
        ax.add_collection(casing)
    # unexposed first, so the exposed runs (what the figure is about) end up on top
    for exposed, key, label in (
        (False, "unexposed", "unexposed path"),
        (True, "exposed", "exposed path"),
    ):
        segs = [seg for seg, ex in runs if ex == exposed and len(seg) >= 2]
        if not segs:
            continue
        lc = LineCollection(
            segs,
            colors=COLOURS[key],
            linewidths=linewidth,
            capstyle="butt",
            joinstyle="round",
            zorder=_Z_PATH,
            label=label,
        )
        lc.set_gid("path-" + key)
        ax.add_collection(lc)
    _frame_axes(ax, grid)
    _legend_outside(ax)
    return ax


def plot_drift(drift, grid: Grid, ax=None, every=None):
    """Draw the headwind drift ``W`` as arrows over the plan.

    Parameters
    ----------
    drift
        ``(ny, nx, 2)`` drift at the cell centres (``placement.wind.headwind_drift``).
    grid
        Its grid.
    ax
        Axes to draw into; a new figure when ``None``.
    every
        Subsampling stride (see ``drift_arrows``).

    Returns
    -------
    matplotlib.axes.Axes
        The longest arrow spans 0.8 of the arrow spacing; a legend entry gives its magnitude.
    """
    x, y, u, w = drift_arrows(drift, grid, every)
    if every is None:
        every = max(1, round(max(grid.nx, grid.ny) / 25))
    if ax is None:
        ax = _new_axes(grid)
    if len(x):
        mag = float(np.hypot(u, w).max())
        ax.quiver(
            x,
            y,
            u,
            w,
            angles="xy",
            scale_units="xy",
            scale=mag / (0.8 * every * grid.cell),
            color=COLOURS["drift"],
            width=0.004,
            zorder=_Z_DRIFT,
            gid="drift",
        )
        # the scale goes into the legend below the plot, where it cannot collide with a title
        ax.plot(
            [],
            [],
            linestyle="none",
            marker=r"$\rightarrow$",
            markersize=14,
            color=COLOURS["drift"],
            label=f"headwind drift (max |W| = {mag:.3g} m/s)",
        )
    _frame_axes(ax, grid)
    _legend_outside(ax)
    return ax


DORI_CLASSES = ("none", "detect", "observe", "recognise", "identify")
"""Labels of :func:`dori_classes`' values 0-4 (IEC/EN 62676-4 densities 25-250 px/m)."""


def dori_classes(scenario, cameras) -> np.ndarray:
    """The best DORI class any camera reaches on each cell (docs/model.md §3).

    A camera counts on the cells of its scope without the quality limit (the height limits
    stay); there its horizontal density is ``pixels / (2 r tan(aperture / 2))`` at the slant
    distance ``r`` to the cell centre (on the plane of ``target_height`` when the camera
    has a height). The class is how many of 25, 62.5, 125, 250 px/m that density reaches.

    Returns
    -------
    numpy.ndarray
        ``int8 (ny, nx)``: 0 (no camera with ``pixels`` reaches ``detect``, or none sees the
        cell) to 4 (``identify``); ``-1`` on blocked cells.
    """
    from .visibility import scope

    grid = scenario.grid
    th = float(scenario.model.target_height)
    X, Y = grid.centres()
    best = np.zeros(grid.shape)
    for cam in cameras:
        if cam.pixels is None:
            continue
        mask = scope(cam, grid, scenario.opaque, scenario.free, quality=None, target_height=th)
        r2 = (X - cam.x) ** 2 + (Y - cam.y) ** 2
        if cam.height is not None:
            r2 = r2 + (float(cam.height) - th) ** 2
        with np.errstate(divide="ignore"):
            dens = float(cam.pixels) / (
                2.0 * np.sqrt(r2) * math.tan(math.radians(float(cam.aperture)) / 2.0)
            )
        np.maximum(best, np.where(mask, dens, 0.0), out=best)
    out = np.zeros(grid.shape, np.int8)
    for q in QUALITY.values():
        out += (best >= q).astype(np.int8)
    out[scenario.blocked] = -1
    return out


def plot_views(scenario, cameras, ax=None, *, by: str = "views", evaluator=None):
    """Colour the free cells by the number of views, or by the DORI class reached.

    Parameters
    ----------
    scenario
        The scenario (its grid, plan and model).
    cameras
        The cameras to count: fixed and placed together.
    ax
        Axes to draw into; a new figure when ``None``.
    by
        ``"views"``: how many cameras see each cell, with the watched cells of the model's
        ``min_views`` / ``min_angle`` (docs/model.md §3) outlined; ``"dori"``: the best class
        of :func:`dori_classes`.
    evaluator
        Optional :class:`placement.objective.Evaluator` of ``scenario`` whose scope cache
        is used (built here when ``None``).

    Returns
    -------
    matplotlib.axes.Axes
    """
    from matplotlib.colors import BoundaryNorm, ListedColormap

    if by not in ("views", "dori"):
        raise ValueError(f"by must be 'views' or 'dori', got {by!r}")
    grid = scenario.grid
    cameras = list(cameras)
    if ax is None:
        ax = _new_axes(grid)
    if by == "views":
        from .coverage import Coverage, watched_mask

        if evaluator is None:
            from .objective import Evaluator

            evaluator = Evaluator(scenario)
        scopes = [evaluator.scope(c) for c in cameras]
        cov = Coverage.from_masks(scopes, grid.shape)
        counts = np.array(cov.counts)
        m = scenario.model
        watched = watched_mask(counts, cov.union, cameras, scopes, grid, m.min_views, m.min_angle)
        top = max(2, int(counts.max()))
        data = np.ma.masked_where(scenario.blocked, counts)
        blues = mpl.colormaps["Blues"]
        colours = ["white"] + [blues(0.3 + 0.7 * i / top) for i in range(1, top + 1)]
        labels = [str(i) for i in range(top + 1)]
        label = "cameras seeing the cell"
    else:
        data = np.ma.masked_where(scenario.blocked, dori_classes(scenario, cameras))
        top = 4
        colours = ["white", "#fee391", "#fdae61", "#f46d43", "#a50026"]
        labels = list(DORI_CLASSES)
        label = "best DORI class"
        watched = None
    cmap = ListedColormap(colours)
    norm = BoundaryNorm(np.arange(-0.5, top + 1.5), cmap.N)
    im = ax.imshow(
        data, extent=grid.extent(), origin="lower", interpolation="nearest", cmap=cmap,
        norm=norm, zorder=_Z_VALUE, gid=f"views-{by}",
    )  # fmt: skip
    bar = ax.figure.colorbar(im, ax=ax, shrink=0.85, label=label, ticks=range(top + 1))
    bar.ax.set_yticklabels(labels)
    if watched is not None and watched.any():
        patch = PathPatch(
            _cells_path(watched, grid), facecolor="none", edgecolor=COLOURS["exposed"],
            linewidth=1.4, zorder=_Z_WEDGE, gid="watched", label="watched",
        )  # fmt: skip
        ax.add_patch(patch)
    ax.imshow(
        plan_rgba(scenario.blocked, scenario.opaque), extent=grid.extent(), origin="lower",
        interpolation="nearest", zorder=_Z_PLAN,
    )  # fmt: skip
    for k, cam in enumerate(cameras):
        ax.plot(
            [cam.x], [cam.y], marker="s" if cam.fixed else "o", color=_camera_colour(k),
            markeredgecolor="black", markersize=7, zorder=_Z_MARK, linestyle="none",
        )  # fmt: skip
        rad = math.radians(cam.heading)
        ax.annotate(
            "", xy=(cam.x + 0.8 * math.cos(rad), cam.y + 0.8 * math.sin(rad)),
            xytext=(cam.x, cam.y),
            arrowprops={"arrowstyle": "->", "color": "black"}, zorder=_Z_MARK,
        )  # fmt: skip
    _frame_axes(ax, grid)
    _legend_outside(ax)
    return ax


def plot_evaluation(scenario, evaluation, evaluator, ax=None, show_value=True, *, show_drift=True):
    """Everything together: value map of pair 1, plan, cameras with scopes, every pair's path.

    Parameters
    ----------
    scenario
        The evaluated ``Scenario``; ``scenario.cameras`` are the fixed cameras.
    evaluation
        An ``Evaluation``: reads ``objective``, ``gain``, ``layout`` (placed cameras; fixed ones
        found there too are not drawn twice), ``fields[0].values`` and ``paths()``; and, when
        present, ``coverage`` (else ``evaluator.coverage_mask(layout)`` is asked) and
        ``drifts`` (headwind: the first pair's drift is drawn as arrows).
    evaluator
        The ``Evaluator`` that produced it: ``scope(camera)`` and, without
        ``evaluation.coverage``, ``coverage_mask(layout)``.
    ax
        Axes to draw into; a new figure when ``None``.
    show_value
        Draw the first pair's value map (with colour bar) underneath.
    show_drift
        Draw the first pair's headwind drift, when the evaluation carries one.

    Returns
    -------
    matplotlib.axes.Axes
    """
    grid = scenario.grid
    if ax is None:
        ax = _new_axes(grid, extra_w=1.8 if show_value else 0.6)
    fixed = tuple(scenario.cameras)
    placed = tuple(c for c in evaluation.layout if c not in fixed)
    cameras = fixed + placed
    fields = getattr(evaluation, "fields", None) or ()
    if show_value and len(fields):
        # a light grey ramp, so the camera colours and the path colours stay readable on it
        greys = mpl.colors.LinearSegmentedColormap.from_list(
            "placement_value", ["#ffffff", "#8c8c8c"]
        )
        plot_value(
            fields[0].values, grid, ax=ax, label="u, pair 1", cmap=greys, contour_colour="#555555"
        )
    plot_plan(scenario, ax=ax, show_cameras=False)
    if cameras:
        plot_cameras(scenario, cameras, [evaluator.scope(c) for c in cameras], ax=ax)
    drifts = getattr(evaluation, "drifts", None) or ()
    if show_drift and len(drifts) and drifts[0] is not None:
        plot_drift(drifts[0], grid, ax=ax)
    v = getattr(evaluation, "coverage", None)
    if v is None:
        v = evaluator.coverage_mask(evaluation.layout)
    v = np.asarray(v, dtype=bool)
    for pts in evaluation.paths():
        plot_path(pts, grid, v, ax=ax)
    ax.set_title(
        f"{scenario.name}: J = {_fmt(evaluation.objective)}, gain = {_fmt(evaluation.gain)}"
        f"  ({len(placed)} placed" + (f", {len(fixed)} fixed)" if fixed else ")")
    )
    _legend_outside(ax)
    return ax


def plot_refined(paths, ax, *, label: str = "refined path"):
    """Overlay continuous (refined) paths as dashed lines on an existing figure.

    Parameters
    ----------
    paths
        Iterable of ``(k, 2)`` point arrays (e.g. ``placement.refine.refine_evaluation``'s
        ``points``).
    ax
        The axes of a figure drawn by :func:`plot_evaluation`.
    label
        Legend entry.

    Returns
    -------
    matplotlib.axes.Axes
    """
    for pts in paths:
        pts = np.asarray(pts, dtype=float).reshape(-1, 2)
        if len(pts) < 2:
            continue
        ax.plot(
            pts[:, 0],
            pts[:, 1],
            color="black",
            linestyle=(0, (4, 2)),
            linewidth=1.6,
            zorder=6,
            label=label,
        )
    _legend_outside(ax)
    return ax


def save_figure(fig_or_ax, path, dpi: int = 150, *, close: bool = False) -> Path:
    """Write a figure atomically: render to a temporary file beside ``path``, then rename.

    Parameters
    ----------
    fig_or_ax
        A ``Figure`` or an ``Axes`` of it.
    path
        Destination; the format follows its suffix (``.png`` when none). Parent folders are
        created.
    dpi
        Resolution.
    close
        Close the figure in pyplot afterwards (study runners that draw many figures).

    Returns
    -------
    pathlib.Path
        The written path. A reader never sees a half-written file; on failure nothing is left.
    """
    fig = fig_or_ax if hasattr(fig_or_ax, "savefig") else fig_or_ax.figure

    path = Path(path)
    fmt = path.suffix[1:].lower() or "png"
    atomic_write(path, lambda fh: fig.savefig(fh, dpi=dpi, format=fmt, bbox_inches="tight"))
    if close:
        import matplotlib.pyplot as plt

        plt.close(fig)
    return path
