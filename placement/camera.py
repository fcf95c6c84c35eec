"""Cameras and layouts: immutable values that hash, so scopes can be cached by pose."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, fields, replace

__all__ = ["Camera", "Layout", "as_layout"]


@dataclass(frozen=True)
class Camera:
    """One camera: position (m), heading and aperture (degrees, CCW from +x), range (m).

    ``range`` may be ``math.inf``. ``type`` names an entry of ``[[camera_types]]`` (or ``None``);
    ``fixed`` marks the scenario's installed cameras, which optimisers keep.

    Optics (docs/model.md §3, all ``None`` by default, which changes nothing): ``pixels``,
    the horizontal resolution that ``[model] quality`` turns into a useful range; ``height``
    (m), ``tilt`` (degrees below horizontal) and ``vertical_aperture`` (degrees), which put
    the footprint on the plane of ``[model] target_height`` between a near and a far
    distance.
    """

    x: float
    y: float
    heading: float
    aperture: float = 90.0
    range: float = math.inf
    type: str | None = None
    fixed: bool = False
    pixels: float | None = None
    height: float | None = None
    tilt: float | None = None
    vertical_aperture: float | None = None

    @property
    def optics(self) -> tuple | None:
        """``(pixels, height, tilt, vertical_aperture)``, or ``None`` when none is set."""
        o = (self.pixels, self.height, self.tilt, self.vertical_aperture)
        return None if o == (None, None, None, None) else o

    @property
    def pose(self) -> tuple:
        """What the scope depends on: ``(x, y, heading mod 360, aperture, range)``.

        A camera with optics set appends them (``pixels, height, tilt, vertical_aperture``),
        so a camera without keeps today's five-tuple.
        """
        p = (self.x, self.y, self.heading % 360.0, self.aperture, self.range)
        o = self.optics
        return p if o is None else p + o

    @classmethod
    def from_pose(cls, pose: tuple) -> Camera:
        """The camera of a :attr:`pose` (type and ``fixed`` are not part of it)."""
        cam = cls(*pose[:5])
        if len(pose) > 5:
            px, hh, tl, va = pose[5:9]
            cam = replace(cam, pixels=px, height=hh, tilt=tl, vertical_aperture=va)
        return cam

    @classmethod
    def from_dict(cls, d: dict) -> Camera:
        """Inverse of :meth:`to_dict` (``range`` ``None`` is infinite)."""
        rng = d.get("range")
        return cls(
            float(d["x"]), float(d["y"]), float(d["heading"]), float(d["aperture"]),
            math.inf if rng is None else float(rng), type=d.get("type"),
            fixed=bool(d.get("fixed", False)),
            **{k: (None if d.get(k) is None else float(d[k])) for k in _OPTICS},
        )  # fmt: skip

    def moved(self, **changes) -> Camera:
        """A copy with some fields changed (``dataclasses.replace``, without its per-call
        walk over the fields: the annealing polish makes tens of thousands of these a run)."""
        if type(self) is not Camera or not changes.keys() <= _FIELDS:
            # a subclass (its own __init__ or __post_init__), or an unknown name (replace
            # raises its TypeError)
            return replace(self, **changes)
        d = self.__dict__.copy()
        d.update(changes)
        new = object.__new__(Camera)
        object.__setattr__(new, "__dict__", d)
        return new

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
        for k in _OPTICS:  # only when set, so layouts without optics read as before
            if getattr(self, k) is not None:
                d[k] = float(getattr(self, k))
        return d


_OPTICS = ("pixels", "height", "tilt", "vertical_aperture")
_FIELDS = frozenset(f.name for f in fields(Camera))


Layout = tuple[Camera, ...]
"""A layout is an immutable tuple of cameras (placed ones; fixed ones are added by the evaluator)."""


def as_layout(cameras: Iterable[Camera]) -> Layout:
    """Normalise any iterable of cameras into a ``Layout`` tuple."""
    out = tuple(cameras)
    for c in out:
        if not isinstance(c, Camera):
            raise TypeError(f"layout entries must be Camera, got {type(c).__name__}")
    return out
