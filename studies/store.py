"""The append-only run log ``runs.jsonl``: one JSON object per finished run, fsynced as written."""

from __future__ import annotations

import json
import os
import warnings
from pathlib import Path

from placement.io import atomic_write, json_ready

__all__ = ["RunLog", "StoreError", "json_ready", "read_rows"]

try:  # POSIX only: keeps two studies from interleaving lines in one log
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None


class StoreError(RuntimeError):
    """The log cannot be used (e.g. another study is appending to it)."""


def _scan(data: bytes, path) -> tuple[list[dict], int]:
    """Parse complete lines; return the rows and the byte length of the good prefix."""
    rows: list[dict] = []
    good = 0
    pos = 0
    n = len(data)
    lineno = 0
    while pos < n:
        end = data.find(b"\n", pos)
        lineno += 1
        if end < 0:  # no newline: the writer died mid-line; the run is redone
            break
        line = data[pos:end]
        try:
            row = json.loads(line) if line.strip() else None
        except (json.JSONDecodeError, UnicodeDecodeError):
            row = False
        if row is False or (row is not None and not (isinstance(row, dict) and "key" in row)):
            if data.find(b"\n", end + 1) < 0 and not data[end + 1 :].strip():
                break  # a garbled last line is torn too: cut it away
            warnings.warn(
                f"{path}: line {lineno} is not a run record; ignored", RuntimeWarning, stacklevel=3
            )
        elif row is not None:
            rows.append(row)
        pos = end + 1
        good = pos
    return rows, good


def read_rows(path) -> list[dict]:
    """Every complete row of a log, in file order (a torn last line is skipped, not cut)."""
    path = Path(path)
    if not path.exists():
        return []
    rows, _ = _scan(path.read_bytes(), path)
    return rows


class RunLog:
    """An append-only JSON-lines log, opened for one study at a time.

    Parameters
    ----------
    path
        The ``runs.jsonl`` file (created with its folder when missing).

    Notes
    -----
    ``open`` reads what is there, cuts a torn last line away (so the next append starts on
    a fresh line) and takes an exclusive lock; ``append`` writes one line, flushes and
    fsyncs it, so a run counts as finished exactly when its line is whole on disk. Later
    lines win over earlier ones with the same key (a retried error replaces the error).
    """

    def __init__(self, path):
        self.path = Path(path)
        self._fh = None
        self.rows: dict[str, dict] = {}
        self.n_torn_bytes = 0

    def open(self, *, fresh: bool = False) -> RunLog:
        """Open (and lock) the log; with ``fresh`` start empty, keeping the old log beside it.

        The old rows go to ``runs.previous.jsonl`` (written whole, then renamed into place)
        before the log is emptied, so a fresh start loses nothing.
        """
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fh = open(self.path, "a+b")  # noqa: SIM115 - kept open for the study's lifetime
        if fcntl is not None:
            try:
                fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                fh.close()
                raise StoreError(
                    f"{self.path}: another study is writing to this log; wait or use another --out"
                ) from None
        fh.seek(0)
        data = fh.read()
        if fresh and data:
            previous = self.path.with_name(self.path.stem + ".previous" + self.path.suffix)
            atomic_write(previous, data)
            fh.truncate(0)
            fh.flush()
            os.fsync(fh.fileno())
            data = b""
        rows, good = _scan(data, self.path)
        if good < len(data):
            self.n_torn_bytes = len(data) - good
            fh.truncate(good)
            fh.flush()
            os.fsync(fh.fileno())
        fh.seek(0, os.SEEK_END)
        self.rows = {}
        for r in rows:
            self.rows[r["key"]] = r
        self._fh = fh
        return self

    def append(self, row: dict) -> None:
        """Write one row as one line, then flush and fsync it."""
        if self._fh is None:
            raise StoreError("the log is not open")
        line = json.dumps(json_ready(row), sort_keys=False, allow_nan=False, separators=(",", ":"))
        self._fh.write(line.encode("utf-8") + b"\n")
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self.rows[row["key"]] = row

    def close(self) -> None:
        if self._fh is not None:
            try:
                if fcntl is not None:
                    fcntl.flock(self._fh.fileno(), fcntl.LOCK_UN)
            finally:
                self._fh.close()
                self._fh = None

    def __enter__(self) -> RunLog:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def keys(self) -> set[str]:
        return set(self.rows)
