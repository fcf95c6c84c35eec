"""The in-code registry of solvers: stable names, capability flags, options with defaults."""

from __future__ import annotations

import dataclasses
import importlib
import math
from typing import Any

from placement.errors import PlacementInputError

from .base import Solver

__all__ = ["create", "describe", "get", "names", "register"]

_REGISTRY: dict[str, type[Solver]] = {}

# Modules whose import registers built-in solvers. Loaded on first lookup so that importing
# ``placement.solvers.registry`` stays cheap; the exact solvers of ``placement.solvers.exact`` are optional and only
# loaded when present; they load highspy and cvxpy only when they solve, keeping heavy back
# ends lazy (docs/architecture.md).
_BUILTIN_MODULES = (
    "placement.solvers.annealing",
    "placement.solvers.baselines",
    "placement.solvers.blackbox",
    "placement.solvers.transdimensional",
)
_OPTIONAL_MODULES = (
    "placement.solvers.exact.milp",
    "placement.solvers.exact.pathbb",
    "placement.solvers.exact.coverage",
    "placement.solvers.exact.polish",
)
_loaded = False


def _load_builtins() -> None:
    global _loaded
    if _loaded:
        return
    _loaded = True
    for mod in _BUILTIN_MODULES:
        importlib.import_module(mod)
    for mod in _OPTIONAL_MODULES:
        try:
            importlib.import_module(mod)
        except ModuleNotFoundError as exc:
            # Only swallow the module itself being absent, never a missing import inside it.
            if exc.name != mod:
                raise


def register(cls: type[Solver]) -> type[Solver]:
    """Class decorator: add a ``Solver`` subclass under ``cls.name``.

    Raises
    ------
    ValueError
        When the name is empty or already taken by another class.
    """
    if not (isinstance(cls, type) and issubclass(cls, Solver)):
        raise TypeError(f"register expects a Solver subclass, got {cls!r}")
    name = cls.name
    if not name:
        raise ValueError(f"{cls.__name__} has no name")
    if name in _REGISTRY and _REGISTRY[name] is not cls:
        raise ValueError(
            f"solver name {name!r} is already registered by {_REGISTRY[name].__qualname__}"
        )
    if not dataclasses.is_dataclass(cls.Options):
        raise TypeError(f"{cls.__name__}.Options must be a dataclass")
    _REGISTRY[name] = cls
    return cls


def get(name: str) -> type[Solver]:
    """The solver class registered under ``name``.

    Raises
    ------
    PlacementInputError
        Unknown name (the message lists the valid ones).
    """
    _load_builtins()
    try:
        return _REGISTRY[name]
    except KeyError:
        raise PlacementInputError(f"unknown solver {name!r}; valid: {', '.join(names())}") from None


def names() -> list[str]:
    """Registered solver names, sorted."""
    _load_builtins()
    return sorted(_REGISTRY)


def create(name: str, **options: Any) -> Solver:
    """Instantiate solver ``name`` with validated options (unknown options raise).

    Parameters
    ----------
    name
        A registered name (``names()``).
    **options
        Fields of the solver's ``Options`` dataclass; anything else raises.

    Returns
    -------
    Solver

    Raises
    ------
    PlacementInputError
        Unknown solver name, unknown option (the message lists the valid ones) or a bad
        option value.

    Examples
    --------
    >>> from placement.solvers import registry
    >>> sa = registry.create("sa", schedule="linear", move="resample")
    >>> sa.name, sa.options.schedule, sa.is_stochastic
    ('sa', 'linear', True)
    >>> registry.create("pathbb", time_limit=5).options.time_limit
    5
    >>> registry.create("sa", temperature=1.0)
    Traceback (most recent call last):
    ...
    placement.errors.PlacementInputError: unknown option(s) 'temperature' for solver 'sa'; ...
    """
    return get(name)(**options)


def _default(f: dataclasses.Field) -> Any:
    if f.default is not dataclasses.MISSING:
        v = f.default
    elif f.default_factory is not dataclasses.MISSING:
        v = f.default_factory()
    else:
        return None
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    return v


def describe() -> list[dict]:
    """One dict per solver for the CLI help: name, summary, capabilities, options.

    ``options`` maps each option name to ``{"default": ..., "type": "..."}``.
    """
    out = []
    for name in names():
        cls = _REGISTRY[name]
        doc = (cls.__doc__ or "").strip().splitlines()
        out.append(
            {
                "name": name,
                "summary": doc[0] if doc else "",
                "is_exact": cls.is_exact,
                "is_stochastic": cls.is_stochastic,
                "varies_count": cls.varies_count,
                "needs_candidates": cls.needs_candidates,
                "options": {
                    f.name: {"default": _default(f), "type": str(f.type)}
                    for f in dataclasses.fields(cls.Options)
                },
            }
        )
    return out
