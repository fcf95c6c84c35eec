"""The regular grid of docs/model.md §2: cell indices, centres and point location."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Grid"]


def _floor_snapped(f: float) -> int:
    """``floor(f)``, but a value within 1e-9 of an integer counts as that integer.

    docs/model.md §2 puts a point on a shared edge in the cell with the larger index. In floating
    point an edge coordinate such as ``y = 1.2`` with ``h = 0.3`` gives ``3.9999999999999996``
    cells, and a plain floor would put the point in the smaller cell; the model's 1e-9 tolerance
    is applied here so that edge-mounted cameras land where their author meant.
    """
    n = round(f)
    if abs(f - n) <= 1e-9:
        return int(n)
    return math.floor(f)


@dataclass(frozen=True)
class Grid:
    """A regular grid over ``[xmin, xmax] x [ymin, ymax]`` with square cells of side ``cell``.

    Arrays over the grid have shape ``(ny, nx)``: row index ``iy`` is y, column ``ix`` is x.
    """

    xmin: float
    xmax: float
    ymin: float
    ymax: float
    cell: float
    nx: int
    ny: int

    @classmethod
    def from_extent(cls, xmin: float, xmax: float, ymin: float, ymax: float, cell: float) -> Grid:
        """Build a grid, checking that the extent is a whole number of cells (1e-9 relative)."""
        if not (cell > 0 and math.isfinite(cell)):
            raise ValueError(f"cell must be a positive finite number, got {cell!r}")
        if not (xmax > xmin and ymax > ymin):
            raise ValueError("region must have xmax > xmin and ymax > ymin")
        fx = (xmax - xmin) / cell
        fy = (ymax - ymin) / cell
        nx, ny = round(fx), round(fy)
        for n, f, axis in ((nx, fx, "x"), (ny, fy, "y")):
            if n < 1 or abs(f - n) > 1e-9 * max(1.0, abs(f)):
                raise ValueError(
                    f"the {axis} extent is not a whole number of cells ({f!r} cells of {cell!r})"
                )
        return cls(
            float(xmin), float(xmax), float(ymin), float(ymax), float(cell), int(nx), int(ny)
        )

    # ------------------------------------------------------------------ geometry
    @property
    def h(self) -> float:
        """Cell side (alias of ``cell``)."""
        return self.cell

    @property
    def shape(self) -> tuple[int, int]:
        """``(ny, nx)``."""
        return (self.ny, self.nx)

    @property
    def size(self) -> int:
        return self.nx * self.ny

    @property
    def xc(self) -> np.ndarray:
        """x of the cell centres, length ``nx``."""
        return self.xmin + (np.arange(self.nx) + 0.5) * self.cell

    @property
    def yc(self) -> np.ndarray:
        """y of the cell centres, length ``ny``."""
        return self.ymin + (np.arange(self.ny) + 0.5) * self.cell

    def centres(self) -> tuple[np.ndarray, np.ndarray]:
        """``(X, Y)`` arrays of shape ``(ny, nx)`` with the cell centres."""
        return np.meshgrid(self.xc, self.yc)

    def centre(self, iy: int, ix: int) -> tuple[float, float]:
        """Centre of cell ``(iy, ix)``."""
        return (self.xmin + (ix + 0.5) * self.cell, self.ymin + (iy + 0.5) * self.cell)

    def contains(self, x: float, y: float) -> bool:
        """Whether the point lies in the closed region."""
        return self.xmin <= x <= self.xmax and self.ymin <= y <= self.ymax

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        """The cell ``(iy, ix)`` of a point (docs/model.md §2: shared edges go to the larger index).

        Raises ``ValueError`` for points outside the region.
        """
        if not (math.isfinite(x) and math.isfinite(y)) or not self.contains(x, y):
            raise ValueError(f"point ({x!r}, {y!r}) lies outside the region")
        ix = min(_floor_snapped((x - self.xmin) / self.cell), self.nx - 1)
        iy = min(_floor_snapped((y - self.ymin) / self.cell), self.ny - 1)
        return (int(iy), int(ix))

    def centre_of_point(self, x: float, y: float) -> tuple[float, float]:
        """Centre of the cell containing the point (docs/model.md §6: ``c(.)``)."""
        return self.centre(*self.cell_of(x, y))

    def flat(self, iy: int, ix: int) -> int:
        """Row-major flat index of a cell."""
        return iy * self.nx + ix

    def extent(self) -> tuple[float, float, float, float]:
        """``(xmin, xmax, ymin, ymax)`` for ``imshow(..., origin="lower")``."""
        return (self.xmin, self.xmax, self.ymin, self.ymax)
