"""The frozen scenario types (docs/scenario-format.md): plan, model, pairs, cameras, rules.

The dataclasses here are the in-memory form every other module reads: ``Scenario`` and the
parts it holds (``Model``, ``Pair``, ``Obstacle``, ``CameraSpec``, ``CameraType``,
``PlacementRules``), with their pure methods. ``Scenario.with_model`` and
``Scenario.with_placement`` return validated copies through :mod:`placement.scenario_rules`,
which reads these types without importing them, so the graph stays one-way
(docs/architecture.md). Users import them from :mod:`placement.scenario`, the public face that
also gives ``load`` and ``validate``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from .camera import Camera
from .grid import Grid
from .scenario_rules import OPTICS, validate_model, validate_scenario

__all__ = [
    "CameraSpec",
    "CameraType",
    "Model",
    "Obstacle",
    "Pair",
    "PlacementRules",
    "Scenario",
]


@dataclass(frozen=True)
class Obstacle:
    """A polygon (``(k, 2)`` float array of vertices, metres); glass when ``see_through``."""

    polygon: np.ndarray
    see_through: bool = False

    def __hash__(self) -> int:  # arrays do not hash; identity is enough for a frozen scenario
        return id(self)


@dataclass(frozen=True)
class Model:
    """``[model]``: which HJ problem and backend; headwind parameters are ignored for exposure."""

    kind: str = "exposure"
    eta: float = 1.0
    backend: str = "dijkstra8"
    speed: float = 1.0
    gain: float = 1.0
    wind_cap: float = 0.9
    wind_law: str = "inverse_square"
    # docs/model.md §3: "watched" needs min_views distinct views (min_angle degrees apart)
    min_views: int = 1
    min_angle: float = 0.0
    # docs/model.md §3: px/m a camera must resolve (None: no limit) and the plane it watches
    quality: float | None = None
    target_height: float = 1.7

    @property
    def views_model(self) -> bool:
        """Whether "watched" differs from "seen by one camera" (``min_views >= 2``)."""
        return self.min_views >= 2


@dataclass(frozen=True)
class Pair:
    """One adversary task: walk from ``start`` to ``target`` (metres)."""

    start: tuple[float, float]
    target: tuple[float, float]


@dataclass(frozen=True)
class CameraSpec:
    """``[camera_defaults]``: aperture (deg), range (m, may be inf), price (for tdsa)."""

    aperture: float = 90.0
    range: float = math.inf
    price: float = 1.0
    pixels: float | None = None
    height: float | None = None
    tilt: float | None = None
    vertical_aperture: float | None = None


@dataclass(frozen=True)
class CameraType:
    """One ``[[camera_types]]`` entry."""

    name: str
    aperture: float
    range: float
    price: float = 1.0
    pixels: float | None = None
    height: float | None = None
    tilt: float | None = None
    vertical_aperture: float | None = None

    @property
    def optics(self) -> dict:
        """The optics keys (``pixels``, ``height``, ``tilt``, ``vertical_aperture``)."""
        return {k: getattr(self, k) for k in OPTICS}


@dataclass(frozen=True)
class PlacementRules:
    """``[placement]``: what optimisers choose."""

    count: int = 1
    stride: int = 1
    headings: int | str = 8
    mount: str = "free"
    wall_spacing: float | None = None
    candidates: tuple[Camera, ...] | None = None


@dataclass(frozen=True)
class Scenario:
    """A validated scenario.

    Attributes
    ----------
    blocked
        ``(ny, nx)`` bool: impassable cells.
    opaque
        ``(ny, nx)`` bool: cells that block sight (blocked and not glass).
    cameras
        Installed (fixed) cameras, with ``fixed=True``, aperture and range resolved.
    """

    name: str
    description: str
    grid: Grid
    blocked: np.ndarray
    opaque: np.ndarray
    model: Model
    pairs: tuple[Pair, ...]
    obstacles: tuple[Obstacle, ...] = ()
    camera_defaults: CameraSpec = field(default_factory=CameraSpec)
    camera_types: tuple[CameraType, ...] = ()
    cameras: tuple[Camera, ...] = ()
    placement: PlacementRules = field(default_factory=PlacementRules)
    source: str | None = None

    def __hash__(self) -> int:
        return id(self)

    @property
    def free(self) -> np.ndarray:
        """``(ny, nx)`` bool: walkable cells."""
        return ~self.blocked

    def camera_type(self, name: str) -> CameraType:
        for t in self.camera_types:
            if t.name == name:
                return t
        raise KeyError(name)

    def price_of(self, camera: Camera) -> float:
        """Price of one camera: its type's price, else the defaults' price."""
        if camera.type is not None:
            return self.camera_type(camera.type).price
        return self.camera_defaults.price

    def make_camera(self, x: float, y: float, heading: float, type: str | None = None) -> Camera:
        """A camera at a pose with aperture and range from its type or the defaults."""
        if type is not None:
            t = self.camera_type(type)
            return Camera(x, y, heading, t.aperture, t.range, type=t.name, **t.optics)
        d = self.camera_defaults
        return Camera(x, y, heading, d.aperture, d.range, **{k: getattr(d, k) for k in OPTICS})

    def with_model(self, **changes) -> Scenario:
        """A copy with ``[model]`` fields changed (e.g. ``eta``, ``backend``); validated."""
        model = validate_model(replace(self.model, **changes), self.source)
        return validate_scenario(replace(self, model=model))

    def with_placement(self, **changes) -> Scenario:
        """A copy with ``[placement]`` fields changed (e.g. ``count``); validated."""
        return validate_scenario(replace(self, placement=replace(self.placement, **changes)))
