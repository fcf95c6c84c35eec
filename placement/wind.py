"""Camera headwind drift fields of docs/model.md §5 (and the all-covered field used for J1)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = ["WIND_LAWS", "full_drift", "headwind_drift"]

WIND_LAWS = ("inverse_square", "constant")


def _away_from_target(grid, free, target, magnitude):
    # W(x) = -m(x) (t - x)/|t - x|: pointing from the target through x. The target point itself
    # is used (docs/model.md §5), not its cell centre; the target's own cell gets W = 0
    # (same section), which also covers every x where |t - x| could vanish. Blocked cells get 0 too:
    # nothing walks there, and a clean array is easier to plot and compare.
    tx, ty = float(target[0]), float(target[1])
    X, Y = grid.centres()
    dx = tx - X
    dy = ty - Y
    dist = np.hypot(dx, dy)
    iy, ix = grid.cell_of(tx, ty)
    m = np.where(free, magnitude, 0.0)
    m[iy, ix] = 0.0
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = np.where(dist > 0.0, -m / dist, 0.0)
    out = np.empty((grid.ny, grid.nx, 2))
    out[..., 0] = scale * dx
    out[..., 1] = scale * dy
    return out


def _check_model(model):
    speed = float(model.speed)
    cap = float(model.wind_cap)
    if not (speed > 0 and math.isfinite(speed)):
        raise ValueError(f"model.speed must be positive and finite, got {model.speed!r}")
    if not (0.0 <= cap < 1.0):
        raise ValueError(f"model.wind_cap must lie in [0, 1), got {model.wind_cap!r}")
    return speed, cap


def headwind_drift(grid, free, scopes: Sequence[np.ndarray], cameras, target, model) -> np.ndarray:
    """docs/model.md §5 drift at the cell centres, shape ``(ny, nx, 2)``.

    ``W(x) = -min(cap V, sum_k 1[x in scope_k] w_k(x)) (t - x)/|t - x|``, with
    ``w_k = gain / max(d_k, h)^2`` (``"inverse_square"``) or ``w_k = gain`` (``"constant"``),
    ``d_k`` the distance from camera ``k`` to the cell centre, and ``W = 0`` in the target's
    own cell and on blocked cells.

    Parameters
    ----------
    grid : placement.grid.Grid
        The grid.
    free : ndarray of bool, shape (ny, nx)
        Walkable cells.
    scopes : sequence of ndarray of bool, shape (ny, nx)
        One scope mask per camera, aligned with ``cameras`` (fixed and placed alike).
    cameras : sequence of placement.camera.Camera
        The cameras whose positions give ``d_k``.
    target : tuple of float
        The target point ``(x, y)`` (metres); the drift points away from it.
    model : placement.scenario.Model
        Supplies ``speed``, ``gain``, ``wind_cap`` and ``wind_law``.

    Returns
    -------
    numpy.ndarray
        ``(ny, nx, 2)`` float64, ``(Wx, Wy)`` per cell.
    """
    speed, cap = _check_model(model)
    law = model.wind_law
    if law not in WIND_LAWS:
        raise ValueError(f"model.wind_law must be one of {WIND_LAWS}, got {law!r}")
    gain = float(model.gain)
    if not (gain >= 0 and math.isfinite(gain)):
        raise ValueError(f"model.gain must be non-negative and finite, got {model.gain!r}")
    cameras = list(cameras)
    scopes = list(scopes)
    if len(scopes) != len(cameras):
        raise ValueError(f"{len(scopes)} scopes for {len(cameras)} cameras")
    total = np.zeros(grid.shape)
    if law == "inverse_square":
        X, Y = grid.centres()
        h2 = grid.h * grid.h
    for cam, mask in zip(cameras, scopes, strict=True):
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != grid.shape:
            raise ValueError(f"scope has shape {mask.shape}, the grid is {grid.shape}")
        if law == "constant":
            total[mask] += gain
        else:
            d2 = (X[mask] - cam.x) ** 2 + (Y[mask] - cam.y) ** 2
            # max(d, h)^2 == max(d^2, h^2): the camera's own cell is not a singularity
            total[mask] += gain / np.maximum(d2, h2)
    magnitude = np.minimum(total, cap * speed)
    return _away_from_target(grid, np.asarray(free, dtype=bool), target, magnitude)


def full_drift(grid, free, target, model) -> np.ndarray:
    """Drift ``cap V`` on each free cell, away from the target (docs/model.md §6, ``J1``).

    Same conventions as :func:`headwind_drift`: zero in the target's cell and on blocked cells.
    """
    speed, cap = _check_model(model)
    return _away_from_target(grid, np.asarray(free, dtype=bool), target, cap * speed)
