"""The append-only run log ``runs.jsonl``: one JSON object per finished run, fsynced as written."""

from __future__ import annotations

import json
import os
import warnings
from pathlib import Path

from placement.errors import KeyedInputError
from placement.io import atomic_write, json_ready, read_bytes_limited

__all__ = [
    "ROW_SCHEMA",
    "STATUSES",
    "RunLog",
    "StoreError",
    "StoreInputError",
    "json_ready",
    "read_rows",
    "row_problem",
]

try:  # POSIX only: keeps two studies from interleaving lines in one log
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None


class StoreError(RuntimeError):
    """The log cannot be used (e.g. another study is appending to it)."""


class StoreInputError(KeyedInputError):
    """The log or a file beside it cannot be read (a directory, a device, unreadable)."""


class LogWriteError(StoreError):
    """A row could not be appended (e.g. the disk is full); the row is kept in ``row``."""

    def __init__(self, message: str, *, row: dict):
        super().__init__(message)
        self.row = row


def _acquire(path: Path, wait: float, log: Path):
    """Take the folder's lock file ``path`` (exclusive), waiting up to ``wait`` seconds."""
    import time

    fh = open(path, "a+b")  # noqa: SIM115 - held until close
    if fcntl is None:  # pragma: no cover - Windows: no locking
        return fh
    deadline = time.monotonic() + max(0.0, wait)
    while True:
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            return fh
        except OSError:
            if time.monotonic() >= deadline:
                fh.close()
                raise StoreError(
                    f"{log}: another study is writing to this log; wait or use another --out"
                ) from None
            time.sleep(0.05)


STATUSES = ("optimal", "feasible", "time_limit", "infeasible", "error")
"""Values of a row's ``status`` (``placement.solvers.base.Status``)."""

LOCK_FILE = "runs.lock"
"""Beside the log: the folder's lock, held by a study from start to end of its report."""
REJECTED_FILE = "runs.rejected.jsonl"
"""Beside the log: lines set aside because they are not run records, with their reasons."""

_MAX_SEED = 2**63 - 1
_NUMBER = (int, float)
# row field: (allowed types, required). None is allowed for every optional field.
ROW_SCHEMA: dict[str, tuple[tuple[type, ...], bool]] = {
    "key": ((str,), True),
    "status": ((str,), True),
    "solver": ((str,), True),
    "label": ((str,), True),
    "scenario": ((str,), True),
    "sweep": ((dict,), True),
    "study": ((str,), False),
    "params": ((dict,), False),
    "seed": ((int,), False),
    "budget": ((int,), False),
    "backend": ((str,), False),
    "message": ((str,), False),
    "error": ((str,), False),
    "objective": (_NUMBER, False),
    "gain": (_NUMBER, False),
    "score": (_NUMBER, False),
    "bound": (_NUMBER, False),
    "gap": (_NUMBER, False),
    "evaluations": ((int,), False),
    "wall_time_s": (_NUMBER, False),
    "run_time_s": (_NUMBER, False),
    "n_cameras": ((int,), False),
    "J0": (_NUMBER, False),
    "J1": (_NUMBER, False),
    "model": ((dict,), False),
    "grid": ((dict,), False),
    "layout": ((list,), False),
    "history": ((dict,), False),
    "pareto": ((dict,), False),
    "traceback": ((str,), False),
}
"""The fields of a run record (``placement.studies.runner`` writes every one) and their JSON types."""


def row_problem(row) -> str | None:
    """Why ``row`` is not a run record (``None`` when it is one).

    Checks the fields of :data:`ROW_SCHEMA`: the required ones present, every known one of
    its type (or ``null`` when optional), the status one of :data:`STATUSES`, a seed in
    ``[0, 2**63)``, and the history two lists of equal length. Unknown extra fields pass.
    """
    if not isinstance(row, dict):
        return "not a JSON object"
    for name, (types, required) in ROW_SCHEMA.items():
        if name not in row:
            if required:
                return f"field {name!r} is missing"
            continue
        v = row[name]
        if v is None and not required:
            continue
        if isinstance(v, bool) or not isinstance(v, types):
            return f"field {name!r} has the wrong type ({type(v).__name__})"
    if not row["key"]:
        return "field 'key' is empty"
    if row["status"] not in STATUSES:
        return f"field 'status' is {row['status']!r}, not one of {', '.join(STATUSES)}"
    seed = row.get("seed")
    if seed is not None and not 0 <= seed <= _MAX_SEED:
        return f"field 'seed' {seed} is outside [0, 2**63)"
    for name in ("budget", "evaluations", "n_cameras"):
        v = row.get(name)
        if v is not None and not 0 <= v <= _MAX_SEED:
            return f"field {name!r} {v} is outside [0, 2**63)"
    hist = row.get("history")
    if hist is not None:
        ev, best = hist.get("evaluation"), hist.get("best")
        if not (isinstance(ev, list) and isinstance(best, list) and len(ev) == len(best)):
            return "field 'history' is not two lists of equal length"
        if not all(isinstance(e, int) and not isinstance(e, bool) for e in ev):
            return "field 'history.evaluation' holds a non-integer"
        if not all(b is None or (isinstance(b, _NUMBER) and not isinstance(b, bool)) for b in best):
            return "field 'history.best' holds a non-number"
    return None


def _scan(data: bytes, path, *, warn: bool = True):
    """Parse complete lines.

    Returns
    -------
    rows : list of dict
        The run records, in file order.
    kept : list of bytes
        Their lines (with the newline), for rewriting the log without the bad ones.
    bad : list of (int, str, bytes)
        Line number, reason and text of every complete line that is not a run record.
    good : int
        Byte length of the prefix of whole lines (a torn last line follows it).
    """
    rows: list[dict] = []
    kept: list[bytes] = []
    bad: list[tuple[int, str, bytes]] = []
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
        problem = None
        row = None
        if line.strip():
            try:
                row = json.loads(line)
            except (json.JSONDecodeError, UnicodeDecodeError, RecursionError):
                problem = "not valid JSON"
            else:
                problem = row_problem(row)
        if problem is not None:
            if data.find(b"\n", end + 1) < 0 and not data[end + 1 :].strip():
                break  # a garbled last line is torn too: cut it away
            if warn:
                warnings.warn(
                    f"{path}: line {lineno} is not a run record ({problem}); set aside, "
                    "its run will be redone",
                    RuntimeWarning,
                    stacklevel=3,
                )
            bad.append((lineno, problem, data[pos : end + 1]))
        elif row is not None:
            rows.append(row)
            kept.append(data[pos : end + 1])
        pos = end + 1
        good = pos
    return rows, kept, bad, good


def read_rows(path) -> list[dict]:
    """Every complete, valid row of a log, in file order (a torn last line is skipped).

    Lines that are not run records are skipped with a ``RuntimeWarning`` naming the line.
    """
    path = Path(path)
    if not path.exists():
        return []

    data = read_bytes_limited(path, max_bytes=2**40, what="run log", error=StoreInputError)
    rows, _kept, _bad, _good = _scan(data, path)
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
        self.n_rejected = 0
        self._lock = None

    def open(self, *, fresh: bool = False, wait: float = 0.0) -> RunLog:
        """Open (and lock) the log; with ``fresh`` start empty, keeping the old log beside it.

        The old rows go to ``runs.previous.jsonl`` (written whole, then renamed into place)
        before the log is emptied, so a fresh start loses nothing. Lines that are not run
        records are set aside into ``runs.rejected.jsonl`` with their line numbers and
        reasons, and the log is rewritten without them, so their runs are redone.

        Parameters
        ----------
        fresh
            Start an empty log.
        wait
            Seconds to wait for the folder's lock (0: fail at once when it is held).
        """
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._lock = _acquire(self.path.with_name(LOCK_FILE), wait, self.path)
        except OSError as exc:
            raise StoreInputError(
                f"cannot lock the study folder: {exc.strerror or exc}", file=str(self.path.parent)
            ) from None
        try:
            self._open_locked(fresh)
        except OSError as exc:
            self._release()
            raise StoreInputError(
                f"cannot open the run log: {exc.strerror or exc}", file=str(self.path)
            ) from None
        except BaseException:
            self._release()
            raise
        return self

    def _open_locked(self, fresh: bool) -> None:
        fh = open(self.path, "a+b")  # noqa: SIM115 - kept open for the study's lifetime
        fh.seek(0)
        data = fh.read()
        if fresh and data:
            previous = self.path.with_name(self.path.stem + ".previous" + self.path.suffix)
            atomic_write(previous, data)
            fh.truncate(0)
            fh.flush()
            os.fsync(fh.fileno())
            data = b""
        rows, kept, bad, good = _scan(data, self.path)
        self.n_rejected = len(bad)
        if bad:
            # keep the bad lines (nothing is ever thrown away), then rewrite the log whole
            rejected = self.path.with_name(REJECTED_FILE)
            with open(rejected, "ab") as out:
                for lineno, reason, text in bad:
                    txt = text.decode("utf-8", "replace")
                    note = {"line": lineno, "reason": reason, "text": txt}
                    out.write(json.dumps(note).encode("utf-8") + b"\n")
                out.flush()
                os.fsync(out.fileno())
            fh.close()
            atomic_write(self.path, b"".join(kept))
            self.n_torn_bytes = len(data) - good
            fh = open(self.path, "a+b")  # noqa: SIM115
        elif good < len(data):
            self.n_torn_bytes = len(data) - good
            fh.truncate(good)
            fh.flush()
            os.fsync(fh.fileno())
        fh.seek(0, os.SEEK_END)
        self.rows = {}
        for r in rows:
            self.rows[r["key"]] = r
        self._fh = fh

    def append(self, row: dict) -> None:
        """Write one row as one line, then flush and fsync it."""
        if self._fh is None:
            raise StoreError("the log is not open")
        line = json.dumps(json_ready(row), sort_keys=False, allow_nan=False, separators=(",", ":"))
        start = self._fh.tell()
        try:
            self._fh.write(line.encode("utf-8") + b"\n")
            self._fh.flush()
            os.fsync(self._fh.fileno())
        except OSError as exc:
            # e.g. a full disk: cut what part of the line got out, name the file, and leave
            # the row to the caller (it is not lost: ``LogWriteError.row``)
            try:
                self._fh.truncate(start)
            except OSError:
                pass
            raise LogWriteError(
                f"cannot append to {self.path}: {exc.strerror or exc}", row=row
            ) from exc
        self.rows[row["key"]] = row

    def close(self) -> None:
        try:
            if self._fh is not None:
                self._fh.close()
                self._fh = None
        finally:
            self._release()

    def _release(self) -> None:
        lock, self._lock = self._lock, None
        if lock is not None:
            try:
                if fcntl is not None:
                    fcntl.flock(lock.fileno(), fcntl.LOCK_UN)
            finally:
                lock.close()

    def __enter__(self) -> RunLog:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def keys(self) -> set[str]:
        return set(self.rows)
