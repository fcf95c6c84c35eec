"""Cameras and layouts: immutable values that hash, so scopes can be cached by pose."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, replace

__all__ = ["Camera", "Layout", "as_layout"]


@dataclass(frozen=True)
class Camera:
    """One camera: position (m), heading and aperture (degrees, CCW from +x), range (m).

    ``range`` may be ``math.inf``. ``type`` names an entry of ``[[camera_types]]`` (or ``None``);
    ``fixed`` marks the scenario's installed cameras, which optimisers keep.
    """

    x: float
    y: float
    heading: float
    aperture: float = 90.0
    range: float = math.inf
    type: str | None = None
    fixed: bool = False

    @property
    def pose(self) -> tuple[float, float, float, float, float]:
        """What the scope depends on: ``(x, y, heading mod 360, aperture, range)``."""
        return (self.x, self.y, self.heading % 360.0, self.aperture, self.range)

    def moved(self, **changes) -> Camera:
        """A copy with some fields changed."""
        return replace(self, **changes)

    def to_dict(self) -> dict:
        """JSON form (docs/cli.md: ``x, y, heading, aperture, range``, ``type``, ``fixed``)."""
        d = {
            "x": float(self.x),
            "y": float(self.y),
            "heading": float(self.heading),
            "aperture": float(self.aperture),
            "range": None if math.isinf(self.range) else float(self.range),
            "type": self.type,
        }
        if self.fixed:
            d["fixed"] = True
        return d


Layout = tuple[Camera, ...]
"""A layout is an immutable tuple of cameras (placed ones; fixed ones are added by the evaluator)."""


def as_layout(cameras: Iterable[Camera]) -> Layout:
    """Normalise any iterable of cameras into a ``Layout`` tuple."""
    out = tuple(cameras)
    for c in out:
        if not isinstance(c, Camera):
            raise TypeError(f"layout entries must be Camera, got {type(c).__name__}")
    return out
