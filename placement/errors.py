"""Exception types: bad input is a ``PlacementInputError`` (exit status 2 at the CLI)."""

from __future__ import annotations

__all__ = ["KeyedInputError", "PlacementInputError", "ScenarioError", "UnreachableError"]


class PlacementInputError(ValueError):
    """Bad input from the user: a broken file, an impossible request.

    The command line turns it into a message on stderr and exit status 2.
    """


class KeyedInputError(PlacementInputError):
    """Bad input in a file, located by the file and the dotted key that is wrong.

    Parameters
    ----------
    message
        What is wrong.
    file
        The file (``None`` for in-memory input).
    key
        The dotted key that is wrong, e.g. ``"obstacles[2].polygon"``.
    """

    def __init__(self, message: str, *, file: str | None = None, key: str | None = None):
        self.file = file
        self.key = key
        self.reason = message
        where = []
        if file:
            where.append(str(file))
        if key:
            where.append(f"key '{key}'")
        prefix = ": ".join(where)
        super().__init__(f"{prefix}: {message}" if prefix else message)


class ScenarioError(KeyedInputError):
    """A scenario file (or an in-memory scenario) is invalid."""


class UnreachableError(PlacementInputError):
    """A pair's target cannot be reached from its start (or they share a cell)."""
