"""Near-front radius of the ordered upwind method, shared by the solver and the path tracer."""

from __future__ import annotations

import math

__all__ = ["oum_radius"]


def oum_radius(max_drift: float, speed: float) -> float:
    """Near-front radius of the OUM in cells: ``Gamma * h_max / h`` with ``h_max = sqrt(2) h``.

    ``Gamma = (V + max|W|) / (V - max|W|)`` is the anisotropy ratio of the wind metric: the
    ratio of the fastest to the slowest front speed. The longest edge of the 8-neighbour
    triangulation of cell centres is the diagonal, hence ``h_max = sqrt(2) h``.
    """
    gamma = (speed + max_drift) / (speed - max_drift)
    return gamma * math.sqrt(2.0)
