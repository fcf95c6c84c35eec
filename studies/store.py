"""The append-only run log ``runs.jsonl``: one JSON object per finished run, fsynced as written."""

from __future__ import annotations

import json
import os
import warnings
from pathlib import Path

from placement.errors import KeyedInputError
from placement.io import atomic_write, json_ready, read_bytes_limited
from placement.solvers.result import RECORD_SCHEMA, pareto_list, record_problem

__all__ = [
    "RENAMED_FIELDS",
    "ROW_SCHEMA",
    "STATUSES",
    "STUDY_FIELDS",
    "RunLog",
    "StoreError",
    "StoreInputError",
    "json_ready",
    "read_rows",
    "row_problem",
    "upgrade_log",
    "upgrade_row",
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


# row field: (allowed types, required). None is allowed for every optional field. A row is
# the run record of ``placement.solvers.result.run_record`` (the same fields as
# ``placement optimise --json``, with the same types) and the study's fields below.
STUDY_FIELDS: dict[str, tuple[tuple[type, ...], bool]] = {
    "key": ((str,), True),
    "study": ((str,), False),
    "sweep": ((dict,), True),
    "label": ((str,), True),
    "params": ((dict,), False),
    "backend": ((str,), False),
    "run_time_s": (_NUMBER, False),
    "J0": (_NUMBER, False),
    "J1": (_NUMBER, False),
    "model": ((dict,), False),
    "grid": ((dict,), False),
    "history": ((dict,), False),
    "traceback": ((str,), False),
}
"""The fields a study adds around the run record (docs/study-format.md)."""

# the order the runner writes a row in; an old row upgraded in place has the same order
_ROW_ORDER = (
    "key",
    "study",
    "scenario",
    "sweep",
    "solver",
    "label",
    "params",
    "seed",
    "budget",
    "backend",
    "status",
    "message",
    "error",
    "objective",
    "gain",
    "score",
    "bound",
    "gap",
    "evaluations",
    "wall_s",
    "run_time_s",
    "count",
    "J0",
    "J1",
    "model",
    "grid",
    "layout",
    "history",
    "pareto",
    "traceback",
)
ROW_SCHEMA: dict[str, tuple[tuple[type, ...], bool]] = {
    name: RECORD_SCHEMA[name] if name in RECORD_SCHEMA else STUDY_FIELDS[name]
    for name in _ROW_ORDER
}
"""The fields of a run row and their JSON types: ``RECORD_SCHEMA`` plus ``STUDY_FIELDS``.

The shared fields (``placement.solvers.result.RECORD_SCHEMA``) are exactly those of
``placement optimise --json``; ``count`` is the number of cameras placed, ``model.count``
the number the point asked for (docs/study-format.md). The order is the runner's.
"""

RENAMED_FIELDS = {"wall_time_s": "wall_s", "n_cameras": "count"}
"""Old row field -> current name: rows logged before the run record was shared with the
command line (docs/study-format.md, "Log format and versions")."""


def upgrade_row(row):
    """A row in the current format: old field names renamed, an old ``pareto`` converted.

    Old rows (format 1) spelled ``wall_time_s`` and ``n_cameras`` and held ``pareto`` as
    ``{"count": J}``; they become ``wall_s``, ``count`` (each in its old place) and the
    record's ``[{count, objective}]``. Current rows and anything that is not a dict come back
    unchanged (the same object); an upgraded row is a new dict, the argument is not touched.
    When a row somehow holds both an old and a new name, the new one is kept.
    """
    if not isinstance(row, dict):
        return row
    old_pareto = isinstance(row.get("pareto"), dict)
    if not old_pareto and not any(k in row for k in RENAMED_FIELDS):
        return row
    out = {}
    for k, v in row.items():
        new = RENAMED_FIELDS.get(k)
        if new is None:
            if k not in out:
                out[k] = v
        elif new not in row:
            out[new] = v
    if old_pareto:
        try:
            out["pareto"] = pareto_list(row["pareto"])
        except (TypeError, ValueError):
            out["pareto"] = row["pareto"]  # not a front: row_problem names it
    return out


def row_problem(row) -> str | None:
    """Why ``row`` is not a run record (``None`` when it is one).

    Checks the fields of :data:`ROW_SCHEMA`: the required ones present, every known one of
    its type (or ``null`` when optional), the status one of :data:`STATUSES`, a seed in
    ``[0, 2**63)``, and the history two lists of equal length. Unknown extra fields pass.
    Old rows are checked as :func:`upgrade_row` makes them (the readers upgrade first).
    """
    problem = record_problem(row, ROW_SCHEMA)
    if problem is not None:
        return problem
    if not row["key"]:
        return "field 'key' is empty"
    if row["status"] not in STATUSES:
        return f"field 'status' is {row['status']!r}, not one of {', '.join(STATUSES)}"
    seed = row.get("seed")
    if seed is not None and not 0 <= seed <= _MAX_SEED:
        return f"field 'seed' {seed} is outside [0, 2**63)"
    for name in ("budget", "evaluations", "count"):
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
    for p in row.get("pareto") or ():
        if not (
            isinstance(p, dict)
            and isinstance(p.get("count"), int)
            and not isinstance(p.get("count"), bool)
            and (p.get("objective") is None or isinstance(p.get("objective"), _NUMBER))
        ):
            return "field 'pareto' is not a list of {count, objective}"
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
                # old rows are read in the current format; the file itself is not rewritten
                row = upgrade_row(row)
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


def upgrade_log(path, *, wait: float = 0.0) -> int:
    """Rewrite a log on disk in the current format; the number of lines changed.

    Only lines holding an old row (:func:`upgrade_row` changes them) are rewritten, as
    ``RunLog.append`` writes a line; every other line (current rows, lines that are not run
    records, a torn last line) stays byte for byte, so nothing is lost and ``RunLog.open``
    still sets bad lines aside. The new file is written whole and renamed into place under
    the folder's lock. Readers never call this: a log is rewritten only when asked
    (``placement report DIR --upgrade-log``; docs/study-format.md, "Log format and versions").

    Parameters
    ----------
    path
        A ``runs.jsonl`` (or ``runs.previous.jsonl``); a missing file changes nothing.
    wait
        Seconds to wait for the folder's lock.
    """
    path = Path(path)
    if not path.exists():
        return 0
    lock = _acquire(path.with_name(LOCK_FILE), wait, path)
    try:
        data = read_bytes_limited(path, max_bytes=2**40, what="run log", error=StoreInputError)
        out: list[bytes] = []
        changed = 0
        pos = 0
        while pos < len(data):
            end = data.find(b"\n", pos)
            if end < 0:  # torn: RunLog.open cuts it away
                out.append(data[pos:])
                break
            line = data[pos : end + 1]
            pos = end + 1
            try:
                row = json.loads(line)
            except (json.JSONDecodeError, UnicodeDecodeError, RecursionError):
                out.append(line)
                continue
            new = upgrade_row(row)
            if new is row:
                out.append(line)
                continue
            text = json.dumps(json_ready(new), allow_nan=False, separators=(",", ":"))
            out.append(text.encode("utf-8") + b"\n")
            changed += 1
        if changed:
            atomic_write(path, b"".join(out))
        return changed
    finally:
        if fcntl is not None:
            fcntl.flock(lock.fileno(), fcntl.LOCK_UN)
        lock.close()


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
