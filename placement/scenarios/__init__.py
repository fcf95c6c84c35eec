"""Built-in scenarios: TOML files shipped with the package, loadable by name.

``placement.scenario.load("office")`` (or ``placement.scenario_io.load_scenario``) loads one;
this module only lists and locates them, so it imports nothing heavy.
"""

from __future__ import annotations

import tomllib
from functools import cache
from importlib import resources
from pathlib import Path

from ..errors import ScenarioError
from ..grid import Grid

__all__ = ["builtin_names", "builtin_path", "describe"]


def _folder() -> Path:
    # The package is a plain directory (installed or editable), so the traversable is a Path.
    return Path(str(resources.files(__name__)))


@cache
def builtin_names() -> tuple[str, ...]:
    """Names of the built-in scenarios, sorted (file stems of ``placement/scenarios/*.toml``)."""
    return tuple(sorted(p.stem for p in _folder().glob("*.toml")))


def builtin_path(name: str) -> Path:
    """Path of the TOML file of a built-in scenario.

    Raises
    ------
    placement.errors.ScenarioError
        ``name`` is not a built-in; the message lists the ones that are.
    """
    if name not in builtin_names():
        raise ScenarioError(
            f"no built-in scenario named {name!r}; built-ins: {', '.join(builtin_names())}",
            file=str(name),
        )
    return _folder() / f"{name}.toml"


def describe() -> list[dict]:
    """One dict per built-in: ``name, nx, ny, cell, n_pairs, description``.

    Read from the files' ``[region]`` and ``[[pairs]]`` without a full load (no rasterising,
    no validation), so listing is instant.
    """
    out = []
    for name in builtin_names():
        with open(builtin_path(name), "rb") as fh:
            data = tomllib.load(fh)
        r = data["region"]
        grid = Grid.from_extent(r["xmin"], r["xmax"], r["ymin"], r["ymax"], r["cell"])
        out.append(
            {
                "name": name,
                "nx": grid.nx,
                "ny": grid.ny,
                "cell": grid.cell,
                "n_pairs": len(data.get("pairs", [])),
                "description": data.get("description", ""),
            }
        )
    return out
