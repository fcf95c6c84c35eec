"""The scenario of one run: a study's scenario source, loaded once, with its sweep point applied."""

from __future__ import annotations

import functools

from placement.scenario import load

from .spec import MODEL_AXES, RunSpec

__all__ = ["apply_sweep", "base_scenario"]


@functools.lru_cache(maxsize=16)
def base_scenario(source: str):
    """The scenario a study names (a built-in name or a TOML path), loaded once per process.

    Loading is deterministic and the ``Scenario`` is frozen, so a worker's runs share it.
    """
    return load(source)


def apply_sweep(scenario, run: RunSpec):
    """``scenario`` with ``run``'s sweep point applied: its model axes, backend and count.

    The model axes of the sweep (``MODEL_AXES``) and the run's ``backend`` (unless the sweep
    sets one) go to ``Scenario.with_model``; a ``count`` axis to ``Scenario.with_placement``.
    ``run`` needs only ``sweep`` and ``backend``.
    """
    model = {k: v for k, v in run.sweep.items() if k in MODEL_AXES}
    if run.backend is not None and "backend" not in model:
        model["backend"] = run.backend
    if model:
        scenario = scenario.with_model(**model)
    if "count" in run.sweep:
        scenario = scenario.with_placement(count=int(run.sweep["count"]))
    return scenario
