"""Ground-floor file handling for every layer: bounded reads, atomic writes, strict JSON, limits.

Everything here depends only on the standard library and :mod:`placement.errors`, so the
scenario loader, the solvers and the study runner can all share one copy.

Limits
------
Inputs the validator accepts must fit in memory and time. Each bound below has a default a
user can raise (or lower) with an environment variable ``PLACEMENT_MAX_<NAME>``, e.g.
``PLACEMENT_MAX_CELLS=100000000 placement evaluate big.toml``. An invalid value of such a
variable is bad input (exit 2). See :data:`LIMITS` for the names and defaults.
"""

from __future__ import annotations

import json
import math
import os
import stat
import tempfile
from collections.abc import Callable
from enum import Enum
from pathlib import Path
from typing import Any

from .errors import KeyedInputError, PlacementInputError

__all__ = [
    "LIMITS",
    "LimitError",
    "OutputPathError",
    "atomic_write",
    "check_limit",
    "check_input_file",
    "check_memory",
    "check_output_dir",
    "check_output_file",
    "dumps_strict",
    "json_ready",
    "limit",
    "read_bytes_limited",
]

LIMITS: dict[str, tuple[float, str]] = {
    "cells": (25_000_000, "grid cells of a scenario (nx * ny)"),
    "vertices": (100_000, "obstacle polygon vertices of a scenario, all polygons together"),
    "pairs": (10_000, "[[pairs]] of a scenario"),
    "cameras": (100_000, "installed cameras plus explicit candidates of a scenario"),
    "headings": (3_600, "[placement] headings"),
    "candidates": (1_000_000, "generated candidates: stride-kept cells times headings"),
    "seeds": (100_000, "seeds of a study (a count, or the length of a list)"),
    "budget": (10_000_000, "objective evaluations of one run (each keeps a history row)"),
    "workers": (1_024, "worker processes of a study (--workers)"),
    "runs": (1_000_000, "runs of a study after expansion"),
    "sweep_values": (10_000, "values of one study sweep axis or solver option axis"),
    "file_bytes": (64 * 2**20, "bytes of a scenario or study file"),
    "image_bytes": (256 * 2**20, "bytes of a floor plan image file"),
    "memory_bytes": (4 * 2**30, "bytes one large array allocation may take (an estimate)"),
    "wind_cap": (0.95, "model.wind_cap (a fraction; OUM memory grows like 1/(1 - cap)^2)"),
}
"""``name: (default, meaning)``; raise one with ``PLACEMENT_MAX_<NAME>`` (upper case)."""


class LimitError(KeyedInputError):
    """An input is within the rules but beyond a resource limit (raise the limit to allow it)."""


class OutputPathError(PlacementInputError):
    """An output path cannot be written (a directory, under a file, read-only, disk full)."""


# ---------------------------------------------------------------------- limits
def limit(name: str) -> float:
    """The current value of limit ``name``: ``PLACEMENT_MAX_<NAME>`` if set, else the default.

    Raises
    ------
    PlacementInputError
        The environment variable is not a positive number.
    """
    default, _meaning = LIMITS[name]
    var = "PLACEMENT_MAX_" + name.upper()
    text = os.environ.get(var)
    if text is None or not text.strip():
        return default
    try:
        value = float(text) if name == "wind_cap" else int(text.strip().replace("_", ""))
    except ValueError:
        kind = "a number" if name == "wind_cap" else "an integer"
        raise PlacementInputError(f"environment variable {var}={text!r} must be {kind}") from None
    if name == "wind_cap":
        if not 0.0 <= value < 1.0:
            raise PlacementInputError(f"environment variable {var}={text!r} must lie in [0, 1)")
    elif value < 1:
        raise PlacementInputError(f"environment variable {var}={text!r} must be >= 1")
    return value


def _num(x) -> str:
    """A count as digits (``25000000``), anything else as ``%g``."""
    if isinstance(x, int) or (isinstance(x, float) and x.is_integer() and abs(x) < 1e15):
        return str(int(x))
    return f"{x:g}"


def _limit_hint(name: str) -> str:
    return f"raise the limit with the environment variable PLACEMENT_MAX_{name.upper()}"


def check_limit(value, name: str, *, what: str, file=None, key=None) -> None:
    """Raise :class:`LimitError` when ``value`` exceeds limit ``name``."""
    cap = limit(name)
    if value > cap:
        raise LimitError(
            f"{what} {_num(value)} exceeds the limit of {_num(cap)} ({_limit_hint(name)})",
            file=file,
            key=key,
        )


def check_memory(nbytes: float, *, what: str, file=None, key=None) -> None:
    """Refuse an allocation whose estimated size exceeds the ``memory_bytes`` limit.

    Parameters
    ----------
    nbytes
        Estimated bytes (may be ``inf`` when the estimate overflows).
    what
        What would be allocated, for the message.
    """
    cap = limit("memory_bytes")
    if not nbytes <= cap:
        size = f"{nbytes / 2**30:.3g} GiB" if math.isfinite(nbytes) else "an unbounded amount"
        raise LimitError(
            f"{what} would need about {size} of memory, beyond the limit of "
            f"{cap / 2**30:.3g} GiB ({_limit_hint('memory_bytes')})",
            file=file,
            key=key,
        )


# ---------------------------------------------------------------------- reading
def check_input_file(
    path, *, max_bytes: int, what: str = "file", key=None, file=None, error=None
) -> Path:
    """Check, without reading it, that ``path`` is a regular file of at most ``max_bytes``.

    For readers that open the file themselves (e.g. a DXF library); the parameters and the
    errors are those of :func:`read_bytes_limited`.
    """
    error = error or KeyedInputError
    path = Path(path)
    if key is None:
        file, shown = str(path), what
    else:
        shown = f"{what} {str(path)!r}"

    def fail(msg):
        return error(msg, file=file, key=key)

    _check_regular(path, max_bytes, fail, shown)
    return path


def _check_regular(path: Path, max_bytes: int, fail, shown: str) -> None:
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise fail(f"cannot read the {shown}: it does not exist") from None
    except NotADirectoryError:
        raise fail(f"cannot read the {shown}: a folder in its path is a file") from None
    except OSError as exc:
        raise fail(f"cannot read the {shown}: {exc.strerror or exc}") from None
    if stat.S_ISDIR(st.st_mode):
        raise fail(f"{shown} is a directory, not a file")
    if not stat.S_ISREG(st.st_mode):
        raise fail(f"{shown} is not a regular file (a device, FIFO or socket)")
    if st.st_size > max_bytes:
        raise fail(
            f"{shown} has {st.st_size} bytes, beyond the limit of {int(max_bytes)} bytes"
        )


def read_bytes_limited(
    path, *, max_bytes: int, what: str = "file", key=None, file=None, error=None
) -> bytes:
    """The bytes of a regular file of at most ``max_bytes`` bytes.

    Directories, devices, FIFOs and files that are too large are refused before anything is
    read, and a file that grows past the limit while being read is refused too.

    Parameters
    ----------
    path
        The file.
    max_bytes
        The largest accepted size.
    what
        Names the file in messages (``"scenario file"``).
    key
        Dotted key for the error (e.g. ``"floorplan.image"``) when the path came from a key
        of another file; ``None`` when ``path`` is the input file itself.
    file
        With ``key``: the file that holds the key (default: ``path``).
    error
        The :class:`KeyedInputError` subclass to raise (default ``KeyedInputError``).

    Raises
    ------
    KeyedInputError
        Naming the file and, when given, the key.
    """
    path = check_input_file(path, max_bytes=max_bytes, what=what, key=key, file=file, error=error)
    error = error or KeyedInputError
    file, shown = (str(path), what) if key is None else (file, f"{what} {str(path)!r}")

    def fail(msg):
        return error(msg, file=file, key=key)

    try:
        with open(path, "rb") as fh:
            # in chunks: read(n) would reserve n bytes at once, whatever the file's size
            chunks, total = [], 0
            while total <= max_bytes:
                chunk = fh.read(min(1 << 20, int(max_bytes) + 1 - total))
                if not chunk:
                    break
                chunks.append(chunk)
                total += len(chunk)
            data = b"".join(chunks)
    except OSError as exc:
        raise fail(f"cannot read the {shown}: {exc.strerror or exc}") from None
    if len(data) > max_bytes:
        raise fail(f"{shown} grew beyond the limit of {int(max_bytes)} bytes while being read")
    return data


# ---------------------------------------------------------------------- writing
def check_output_file(path, *, option: str) -> Path:
    """Check, before any work, that ``path`` can be written as a file; return it.

    The parent folder may be missing (it is created on writing) but nothing in the path may
    be a file, the path itself must not be a directory, and the nearest existing folder must
    be writable.

    Raises
    ------
    OutputPathError
        Naming ``option`` and the path.
    """
    path = Path(path)
    if path.is_dir():
        raise OutputPathError(f"{option} {path}: is a directory; give a file name")
    if path.exists() and not path.is_file():
        # never rename a file over a device such as /dev/full or /dev/null
        raise OutputPathError(f"{option} {path}: is not a regular file (a device or FIFO)")
    _check_writable_dir(path.parent, option=option, shown=path)
    if path.exists() and not os.access(path, os.W_OK):
        raise OutputPathError(f"{option} {path}: the file is read-only")
    return path


def check_output_dir(path, *, option: str) -> Path:
    """Check, before any work, that ``path`` is or can become a writable folder; return it."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputPathError(f"{option} {path}: is a file, not a folder")
    _check_writable_dir(path, option=option, shown=path)
    return path


def _check_writable_dir(folder: Path, *, option: str, shown: Path) -> None:
    p = folder if str(folder) else Path(".")
    while not p.exists():
        if p.is_symlink():
            raise OutputPathError(f"{option} {shown}: {p} is a dangling link")
        parent = p.parent
        if parent == p:
            break
        p = parent
    if not p.is_dir():
        raise OutputPathError(
            f"{option} {shown}: {p} is a file, so nothing can be written under it"
        )
    # try it: permissions, read-only mounts and quotas all show up as a failed create
    try:
        fd, probe = tempfile.mkstemp(prefix=".placement-probe.", dir=p)
    except OSError as exc:
        raise OutputPathError(
            f"{option} {shown}: the folder {p} is not writable ({exc.strerror or exc})"
        ) from None
    os.close(fd)
    os.unlink(probe)


def atomic_write(
    path, data: bytes | str | Callable[[Any], None], *, mode: int | None = None
) -> Path:
    """Write a file so that a reader sees either the old file or the whole new one.

    The data goes to a uniquely named temporary file in the same folder (so two writers of
    one path never share a temporary file), is flushed and fsynced, and is renamed over
    ``path``. On any failure the temporary file is removed and the old file stays.

    Parameters
    ----------
    path
        Destination; its folder is created when missing.
    data
        ``bytes``, ``str`` (written as UTF-8), or a callable that writes to the binary file
        object it is given (e.g. ``lambda fh: df.to_csv(fh, index=False)``).
    mode
        Permission bits; default what an ordinary ``open`` would give (``0o666 & ~umask``).

    Returns
    -------
    pathlib.Path

    Raises
    ------
    OutputPathError
        The file cannot be written (no space, read-only, ...): the message names the path.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise OutputPathError(f"cannot write {path}: {exc.strerror or exc}") from exc
    try:
        with os.fdopen(fd, "wb") as fh:
            if callable(data):
                data(fh)
            else:
                fh.write(data.encode("utf-8") if isinstance(data, str) else data)
            fh.flush()
            os.fsync(fh.fileno())
        if mode is None:
            umask = os.umask(0)
            os.umask(umask)
            mode = 0o666 & ~umask
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        if isinstance(exc, OSError):
            raise OutputPathError(f"cannot write {path}: {exc.strerror or exc}") from exc
        raise
    return path


# ---------------------------------------------------------------------- JSON
def json_ready(obj: Any) -> Any:
    """A copy that strict JSON can hold: plain numbers, lists, string keys, no NaN or inf.

    numpy scalars and arrays, tuples, enums, cameras (anything with ``to_dict``) and pandas
    frames (as ``{column: values}``) are converted; non-finite floats become ``None``; other
    objects become their ``str``. numpy and pandas are not imported here.
    """
    if obj is None or isinstance(obj, bool | str):
        return obj
    if isinstance(obj, int):
        return int(obj)
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, Enum):
        return json_ready(obj.value)
    if isinstance(obj, dict):
        return {str(k): json_ready(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_ready(v) for v in obj]
    if hasattr(obj, "columns") and hasattr(obj, "to_dict"):  # pandas DataFrame
        return {str(c): json_ready(obj[c].tolist()) for c in obj.columns}
    if hasattr(obj, "to_dict") and not hasattr(obj, "dtype"):  # Camera and friends
        return json_ready(obj.to_dict())
    if hasattr(obj, "tolist"):  # numpy arrays and scalars
        return json_ready(obj.tolist())
    if hasattr(obj, "item"):
        return json_ready(obj.item())
    return str(obj)


def dumps_strict(obj: Any, **kwargs) -> str:
    """``json.dumps`` of ``json_ready(obj)`` with NaN refused (the output is standard JSON)."""
    return json.dumps(json_ready(obj), allow_nan=False, **kwargs)
