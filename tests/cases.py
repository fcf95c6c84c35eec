"""Tiny scenarios with known optima (brute force over their candidate sets), built in code."""

from __future__ import annotations

import itertools
import math
import tomllib
from functools import cache

from placement.scenario_io import parse_scenario

__all__ = [
    "ROOM",
    "TWO_ROUTES",
    "WALLS",
    "brute_force",
    "brute_force_priced",
    "scenario",
]

# 6 x 6 room, a wall rising from the floor between start and target; the adversary must
# cross the top rows. 7 generated candidate cells (stride 2) x 4 headings = 28 candidates.
ROOM = """
name = "tiny-room"
description = "a wall between start and target; cross over the top"
[region]
xmin = 0.0
xmax = 6.0
ymin = 0.0
ymax = 6.0
cell = 1.0
[[obstacles]]
polygon = [[2, 0], [4, 0], [4, 4], [2, 4]]
[model]
kind = "exposure"
eta = 2.0
backend = "dijkstra8"
[[pairs]]
start = [0.5, 0.5]
target = [5.5, 0.5]
[camera_defaults]
aperture = 90.0
range = 3.0
price = 0.05
[placement]
count = 2
stride = 2
headings = 4
"""

# Two equal routes round a block; each candidate sees only one route, so no single camera
# changes the adversary's cost (greedy's blind spot) while a pair of domes does.
TWO_ROUTES = """
name = "two-routes"
description = "two symmetric routes; one camera alone gains nothing"
[region]
xmin = 0.0
xmax = 7.0
ymin = 0.0
ymax = 5.0
cell = 1.0
[[obstacles]]
polygon = [[1, 1], [6, 1], [6, 4], [1, 4]]
[model]
kind = "exposure"
eta = 2.0
backend = "dijkstra8"
[[pairs]]
start = [0.5, 2.5]
target = [6.5, 2.5]
[camera_defaults]
aperture = 360.0
range = 1.5
[placement]
count = 2
[[placement.candidates]]
x = 3.5
y = 4.5
heading = 0.0
[[placement.candidates]]
x = 3.5
y = 0.5
heading = 0.0
[[placement.candidates]]
x = 2.5
y = 4.5
heading = 0.0
aperture = 90.0
range = 1.0
[[placement.candidates]]
x = 4.5
y = 0.5
heading = 180.0
aperture = 90.0
range = 1.0
"""

# The room again, mounted on walls, for the continuous wall sampler.
WALLS = ROOM.replace("headings = 4\n", 'headings = 4\nmount = "walls"\n').replace(
    'name = "tiny-room"', 'name = "tiny-room-walls"'
)

_TEXTS = {"room": ROOM, "two-routes": TWO_ROUTES, "walls": WALLS}


@cache
def scenario(name: str):
    """A validated ``Scenario`` of one of the tiny cases (``room``, ``two-routes``, ``walls``)."""
    return parse_scenario(tomllib.loads(_TEXTS[name]), source=f"<tests.cases:{name}>")


def brute_force(evaluator, candidates, count: int) -> tuple[float, tuple]:
    """Best ``J`` and a maximising set over all ``count``-subsets of distinct candidates."""
    best, arg = -math.inf, ()
    for combo in itertools.combinations(candidates, count):
        j = evaluator.evaluate(combo).objective
        if j > best + 1e-12:
            best, arg = j, combo
    return best, arg


def brute_force_priced(
    evaluator, candidates, price: float, min_count: int, max_count: int
) -> tuple[float, tuple, dict]:
    """Best ``J - price * count`` over subset sizes ``min_count..max_count``.

    Returns ``(best score, a maximiser, {count: best J at that count})``.
    """
    best, arg, front = -math.inf, (), {}
    for k in range(min_count, max_count + 1):
        jk, ak = brute_force(evaluator, candidates, k)
        front[k] = jk
        if jk - price * k > best + 1e-12:
            best, arg = jk - price * k, ak
    return best, arg, front
