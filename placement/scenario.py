"""Scenarios (docs/scenario-format.md): the one import for the types, ``load`` and ``validate``.

``from placement.scenario import load, Scenario, Model, Pair, ...`` is how the rest of the
project and its users reach scenarios. Nothing is defined here: each name has one home, below
this module, and this module only gathers them, so that it can import the file reader without
the reader ever importing it back (docs/architecture.md):

* the frozen types ``Scenario``, ``Model``, ``Pair``, ``Obstacle``, ``CameraSpec``,
  ``CameraType``, ``PlacementRules`` and their methods live in :mod:`placement.scenario_types`
  (``Scenario.with_model`` and ``Scenario.with_placement`` return validated copies);
* ``validate`` is :func:`placement.scenario_rules.validate_scenario`, the cross-field rules any
  scenario must keep, and the value sets ``WIND_LAWS``, ``MOUNTS``, ``QUALITY``, ``OPTICS``
  live in :mod:`placement.scenario_rules` too;
* ``load`` is :func:`placement.scenario_io.load_scenario`: a TOML file or a built-in name in,
  a validated ``Scenario`` out; nothing is half-loaded: any problem raises ``ScenarioError``
  naming the file and the key.

``Camera`` (:mod:`placement.camera`) and ``Grid`` (:mod:`placement.grid`), the parts a
scenario is made of, are importable from here as well.
"""

from __future__ import annotations

from .camera import Camera
from .grid import Grid
from .scenario_io import load_scenario as load
from .scenario_rules import MOUNTS, OPTICS, QUALITY, WIND_LAWS
from .scenario_rules import validate_scenario as validate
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
    "MOUNTS",
    "OPTICS",
    "QUALITY",
    "WIND_LAWS",
    "Camera",
    "CameraSpec",
    "CameraType",
    "Grid",
    "Model",
    "Obstacle",
    "Pair",
    "PlacementRules",
    "Scenario",
    "load",
    "validate",
]
