"""placement.scenario, the public face: names from their one home, validated copies, pickles.

The scenario code stands in four modules, lowest first (docs/architecture.md):
``scenario_rules`` (the checks, duck-typed), ``scenario_types`` (the frozen dataclasses),
``scenario_io`` (the file reader) and ``scenario`` (the one import users write). These tests
hold the face to what it promised before the split.
"""

from __future__ import annotations

import pickle
import subprocess
import sys
from dataclasses import FrozenInstanceError

import numpy as np
import pytest

import placement.scenario as face
from placement import camera, grid, scenario_io, scenario_rules, scenario_types
from placement.errors import ScenarioError

# every name the face gives, and the module that defines it
HOMES = {
    "Camera": camera,
    "Grid": grid,
    "CameraSpec": scenario_types,
    "CameraType": scenario_types,
    "Model": scenario_types,
    "Obstacle": scenario_types,
    "Pair": scenario_types,
    "PlacementRules": scenario_types,
    "Scenario": scenario_types,
    "MOUNTS": scenario_rules,
    "OPTICS": scenario_rules,
    "QUALITY": scenario_rules,
    "WIND_LAWS": scenario_rules,
}


def test_the_face_gives_the_names_it_always_gave():
    from placement.scenario import (  # noqa: F401  (the import itself is the check)
        MOUNTS,
        QUALITY,
        WIND_LAWS,
        Camera,
        CameraSpec,
        CameraType,
        Model,
        Obstacle,
        Pair,
        PlacementRules,
        Scenario,
        load,
        validate,
    )

    assert set(face.__all__) == set(HOMES) | {"load", "validate"}


@pytest.mark.parametrize("name", sorted(HOMES))
def test_each_name_is_the_object_at_its_home(name):
    # one home a name: the face re-exports, it never redefines
    assert getattr(face, name) is getattr(HOMES[name], name)
    if isinstance(getattr(face, name), type):
        assert getattr(face, name).__module__ == HOMES[name].__name__


def test_load_and_validate_are_the_reader_and_the_rules():
    assert face.load is scenario_io.load_scenario
    assert face.validate is scenario_rules.validate_scenario
    # scenario_io still offers the rules it used to define, as the same objects
    assert scenario_io.validate_scenario is scenario_rules.validate_scenario
    assert scenario_io.validate_model is scenario_rules.validate_model


def test_the_face_defines_nothing():
    # a function or class whose home is placement.scenario would be a twin of the real one
    own = [
        n
        for n, v in vars(face).items()
        if getattr(v, "__module__", None) == face.__name__ and not n.startswith("__")
    ]
    assert own == []


def test_with_model_returns_a_validated_copy():
    sc = face.load("tiny-corridor")
    got = sc.with_model(eta=3, min_views=1)
    # validate_model turned the int into a float: the copy went through the rules
    assert type(got.model.eta) is float and got.model.eta == 3.0
    assert type(got) is face.Scenario and got is not sc
    assert sc.model.eta == face.load("tiny-corridor").model.eta  # the original is untouched
    assert got.blocked is sc.blocked and got.pairs == sc.pairs
    with pytest.raises(ScenarioError) as err:
        sc.with_model(eta=-1.0)
    assert err.value.key == "model.eta"
    with pytest.raises(ScenarioError) as err:
        sc.with_model(kind="headwind")  # dijkstra8 cannot solve headwind
    assert err.value.key == "model.backend"
    with pytest.raises(ScenarioError) as err:
        # a cross-field rule, not a model one: min_views above the cameras there can be
        sc.with_model(min_views=len(sc.cameras) + sc.placement.count + 1)
    assert err.value.key == "model.min_views"


def test_with_placement_returns_a_validated_copy():
    sc = face.load("tiny-corridor")
    got = sc.with_placement(count=3)
    assert got.placement.count == 3 and sc.placement.count == 2
    with pytest.raises(ScenarioError) as err:
        sc.with_placement(count=-1)
    assert err.value.key == "placement.count"
    with pytest.raises(ScenarioError) as err:
        sc.with_placement(mount="ceiling")
    assert err.value.key == "placement.mount"
    with pytest.raises(FrozenInstanceError):
        sc.placement.count = 5  # type: ignore[misc]


def test_validate_model_keeps_the_type_and_resolves_named_quality():
    m = scenario_rules.validate_model(face.Model(eta=2, quality="observe"))
    assert type(m) is face.Model
    assert type(m.eta) is float and m.eta == 2.0
    assert m.quality == face.QUALITY["observe"] == 62.5


_CHILD = """
import pickle, sys
sc = pickle.loads(sys.stdin.buffer.read())
out = sc.with_model(eta=4.0).with_placement(count=1)
sys.stdout.buffer.write(pickle.dumps((type(sc).__module__, int(sc.free.sum()), out)))
"""


def test_a_scenario_pickles_across_processes():
    # what the study executors do: the scenario goes to a fresh interpreter and back
    sc = face.load("tiny-corridor")
    r = subprocess.run(
        [sys.executable, "-c", _CHILD], input=pickle.dumps(sc), capture_output=True, check=True
    )
    module, n_free, back = pickle.loads(r.stdout)
    assert module == "placement.scenario_types"
    assert n_free == int(sc.free.sum()) == 90
    want = sc.with_model(eta=4.0).with_placement(count=1)
    assert type(back) is face.Scenario
    assert back.model == want.model and back.placement == want.placement
    assert back.pairs == want.pairs and back.grid == want.grid
    assert np.array_equal(back.blocked, want.blocked)
    assert np.array_equal(back.opaque, want.opaque)
