"""Scenarios (docs/scenario-format.md): the frozen description of a floor plan, model and pairs.

The dataclasses here are the in-memory form every other module reads. ``load`` turns a TOML
file (or a built-in name) into a validated ``Scenario``; nothing is half-loaded: any problem
raises ``ScenarioError`` naming the file and the key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from .camera import Camera
from .grid import Grid

__all__ = [
    "CameraSpec",
    "CameraType",
    "Model",
    "Obstacle",
    "Pair",
    "PlacementRules",
    "Scenario",
]

WIND_LAWS = ("inverse_square", "constant")
MOUNTS = ("free", "walls")
OPTICS = ("pixels", "height", "tilt", "vertical_aperture")
# IEC/EN 62676-4 pixel densities (px/m) of the named [model] quality classes
QUALITY = {"detect": 25.0, "observe": 62.5, "recognise": 125.0, "identify": 250.0}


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
        from .scenario_io import validate_model

        return validate(
            replace(self, model=validate_model(replace(self.model, **changes), self.source))
        )

    def with_placement(self, **changes) -> Scenario:
        """A copy with ``[placement]`` fields changed (e.g. ``count``); validated."""
        return validate(replace(self, placement=replace(self.placement, **changes)))


def validate(scenario: Scenario) -> Scenario:
    """Check cross-field rules (points, cameras, pairs reachable); return the scenario."""
    from .scenario_io import validate_scenario

    return validate_scenario(scenario)


def load(source) -> Scenario:
    """Load a scenario from a TOML path or a built-in name (see ``placement.scenarios``).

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
        The file is missing or breaks a rule of ``docs/scenario-format.md``; the message
        names the file and the key.

    Examples
    --------
    >>> from placement.scenario import load
    >>> sc = load("tiny-corridor")
    >>> sc.grid.shape, sc.model.kind, sc.model.backend, sc.placement.count
    ((8, 12), 'exposure', 'dijkstra8', 2)
    >>> int(sc.free.sum())
    90
    """
    from .scenario_io import load_scenario

    return load_scenario(source)
