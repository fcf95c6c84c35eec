"""Where runs execute: in-process, local worker processes, or a Dask cluster (loaded lazily)."""

from __future__ import annotations

import collections
import concurrent.futures as cf
import math
import multiprocessing
import os
import signal
import threading
from abc import ABC, abstractmethod
from collections.abc import Callable, Hashable, Iterable, Iterator
from typing import Any

from placement.errors import PlacementInputError
from placement.studies.warm import warm

__all__ = [
    "EXECUTORS",
    "DaskExecutor",
    "Executor",
    "LocalExecutor",
    "SerialExecutor",
    "make_executor",
    "prestart",
]

SCHEDULER_TIMEOUT = 5.0
"""Seconds to wait for a ``--scheduler`` to answer (``PLACEMENT_SCHEDULER_TIMEOUT`` overrides)."""


def _scheduler_timeout() -> float:

    text = os.environ.get("PLACEMENT_SCHEDULER_TIMEOUT")
    if text is None or not text.strip():
        return SCHEDULER_TIMEOUT
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (value > 0 and math.isfinite(value)):
        raise PlacementInputError(
            f"environment variable PLACEMENT_SCHEDULER_TIMEOUT={text!r} must be a positive "
            "number of seconds"
        )
    return value

EXECUTORS = ("local", "dask", "serial")


class Executor(ABC):
    """Runs one function over many items and yields ``(item, result)`` as each finishes.

    The function must catch its own errors (the study's ``execute_run`` turns them into
    rows); an exception escaping here means the machinery failed, and it propagates.
    Subclasses are context managers; ``abort`` drops queued work and stops the workers.
    """

    workers: int

    @abstractmethod
    def map_unordered(
        self,
        fn: Callable[[Any], Any],
        items: Iterable[Any],
        *,
        group: Callable[[Any], Hashable] | None = None,
        held: int = 1,
    ) -> Iterator[tuple]:
        """Yield ``(item, fn(item))`` in completion order.

        ``group(item)`` names the items that share state a worker builds once and keeps
        (a study's sweep point, whose problem a worker builds on its first run of it), and
        ``held`` is how many groups' state a worker keeps. An executor may use them to send
        such items to the same worker; they change no result.
        """

    def abort(self) -> None:
        """Stop as soon as possible: cancel queued items, stop workers (Ctrl-C)."""
        self.close()

    def close(self) -> None:  # noqa: B027 - nothing to release by default
        """Release the workers after normal completion."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


class SerialExecutor(Executor):
    """Everything in the calling process, one item at a time (debugging, tiny studies)."""

    workers = 1

    def map_unordered(self, fn, items, *, group=None, held=1):
        for item in items:
            yield item, fn(item)


def _worker_init() -> None:
    # Only the parent handles Ctrl-C: it stops submitting and ends the workers itself, so a
    # half-finished run never sends back a row; workers must not die in the middle of a pickle.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # One BLAS / OpenMP thread per worker: the workers already share the cores. With NumPy's
    # OpenBLAS free to start a thread per core in every worker, the small matrix products of
    # the annealing polish had the threads of two workers spinning against each other on two
    # cores: a paper-20 `sa` run took 30 s in a two-worker study against 6 s alone (the same
    # run, the same result; docs/architecture.md, placement.studies.executors).
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1)


PRELOAD = "placement.studies._forkserver_preload"


def _context(*, warm: bool = True):
    methods = multiprocessing.get_all_start_methods()
    # forkserver starts workers from a clean server (no inherited threads or locks, unlike
    # fork) and faster than spawn; results do not depend on the method either way
    if "forkserver" not in methods:
        return multiprocessing.get_context("spawn")
    ctx = multiprocessing.get_context("forkserver")
    if warm:
        # the server imports and loads every compiled kernel once (studies.warm), so each
        # worker forked from it starts warm instead of paying ~2 s of imports and numba cache
        # loads itself; a server already running keeps its preload (it is one per process,
        # shared by every pool, so later studies in this process start warm for free)
        ctx.set_forkserver_preload(["__main__", PRELOAD])
    return ctx


def prestart(*, warm: bool = True) -> None:
    """Start the local executor's fork server now, so that it warms while the caller goes on.

    The server is one per process, shared by every pool made later. Its start-up (imports
    and every compiled kernel, ``placement.studies.warm``: about 1.2 s) otherwise begins
    when the first pool forks its first worker, after the caller has read its study; the
    ``placement study`` command calls this first, so the two overlap. Only an
    optimisation: without it the first pool starts the server.
    """
    ctx = _context(warm=warm)
    if ctx.get_start_method() == "forkserver":
        from multiprocessing import forkserver

        forkserver.ensure_running()


class _AffinityQueue:
    """The items not yet handed out, grouped by key, handed to workers with affinity.

    A worker is given, in this order of preference: more items of the newest group it
    holds (the last ``held`` groups it took items of, newest first), the first group in
    the items' order that no worker has started, or else the group with the most items
    left (the tail of a study, where an idle worker is worse than a second build of a
    group's state). With every item its own group this is first come, first served.
    """

    def __init__(self, items: Iterable[Any], group, workers: int, held: int):
        self._groups: dict[Hashable, collections.deque] = {}
        for item in items:
            key = group(item)
            queue = self._groups.get(key)
            if queue is None:
                queue = self._groups[key] = collections.deque()
            queue.append(item)
        self._fresh = collections.deque(self._groups)  # groups no worker has started
        self._held = [collections.deque(maxlen=max(1, held)) for _ in range(workers)]
        self._left = sum(len(q) for q in self._groups.values())

    def __len__(self) -> int:
        return self._left

    def take(self, worker: int) -> Any:
        """The next item for ``worker`` (``IndexError`` when none is left)."""
        if not self._left:
            raise IndexError("no item left")
        held = self._held[worker]
        key = next((k for k in reversed(held) if k in self._groups), None)
        if key is None:
            while self._fresh and self._fresh[0] not in self._groups:
                self._fresh.popleft()  # started and emptied since
            if self._fresh:
                key = self._fresh.popleft()
            else:  # every group is started: share the largest one left
                key = max(self._groups, key=lambda k: len(self._groups[k]))
        queue = self._groups[key]
        item = queue.popleft()
        if not queue:
            del self._groups[key]
        if key in held:
            held.remove(key)
        held.append(key)
        self._left -= 1
        return item


class LocalExecutor(Executor):
    """Local worker processes, one ``concurrent.futures.ProcessPoolExecutor`` of one each.

    Parameters
    ----------
    workers
        Number of processes; ``None`` means ``os.cpu_count()``.
    window
        Items in flight per worker: makes Ctrl-C and cancellation cheap and leaves the
        items not yet sent free to go to whichever worker asks first, at no cost to
        throughput (a queued item is always ready).
    warm
        Start workers from a fork server that has already imported and loaded every compiled
        kernel (``placement.studies.warm``); ``False`` lets each worker do it on its first run.

    Notes
    -----
    The workers live as long as the executor: one set per study, persistent, so each keeps
    its imports, kernels and per-point problems (``placement.studies.runner``) for all its
    runs. Each worker is a pool of its own so that the parent chooses which worker runs
    which item: given ``group``, a worker gets more runs of the points it has built
    (``_AffinityQueue``). With one shared pool the runs of a point went to whichever worker
    was free, and every worker built every point's problem: with two workers the smoke
    study built 8 problems where it builds 5 now, six office and concourse points 12 where
    7 (a build is about 0.1 s there, more on site-sized plans; docs/architecture.md).
    """

    def __init__(self, workers: int | None = None, *, window: int = 2, warm: bool = True):
        if workers is None:
            workers = os.cpu_count() or 1
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        self.workers = int(workers)
        self.window = max(1, int(window))
        self.warm = bool(warm)
        self._pools: list[cf.ProcessPoolExecutor] | None = None

    def _ensure(self) -> list[cf.ProcessPoolExecutor]:
        if self._pools is None:
            ctx = _context(warm=self.warm)
            self._pools = [
                cf.ProcessPoolExecutor(max_workers=1, mp_context=ctx, initializer=_worker_init)
                for _ in range(self.workers)
            ]
        return self._pools

    def map_unordered(self, fn, items, *, group=None, held=1):
        pools = self._ensure()
        if group is None:
            group = id  # every item its own group: first come, first served
        queue = _AffinityQueue(items, group, self.workers, held)
        pending: dict[cf.Future, tuple[int, Any]] = {}
        loads = [0] * self.workers

        def fill(worker: int) -> None:
            while loads[worker] < self.window and len(queue):
                item = queue.take(worker)
                pending[pools[worker].submit(fn, item)] = (worker, item)
                loads[worker] += 1

        for worker in range(self.workers):
            fill(worker)
        while pending:
            done, _ = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
            for fut in done:
                worker, item = pending.pop(fut)
                loads[worker] -= 1
                yield item, fut.result()
                fill(worker)

    def close(self) -> None:
        pools, self._pools = self._pools, None
        for pool in pools or ():
            pool.shutdown(wait=True)

    def abort(self) -> None:
        pools, self._pools = self._pools, None
        if not pools:
            return
        # a running item cannot be cancelled: end its process (its run is redone next time).
        # The processes go first, and the pools are shut down from a daemon thread: a Ctrl-C
        # that landed while the main thread held one of a pool's locks (inside submit, say)
        # must not leave the interrupted study waiting on that lock for ever.
        procs = [p for pool in pools for p in getattr(pool, "_processes", {}).values()]
        for p in procs:
            if p.is_alive():
                p.terminate()
        for p in procs:
            p.join(timeout=5)

        def shut() -> None:
            for pool in pools:
                pool.shutdown(wait=False, cancel_futures=True)

        closer = threading.Thread(target=shut, daemon=True)
        closer.start()
        closer.join(timeout=5)


def _warm_quietly() -> None:

    warm()


class DaskExecutor(Executor):
    """Dask distributed: a scheduler at ``scheduler``, else a ``LocalCluster`` on loopback.

    Parameters
    ----------
    scheduler
        Address such as ``"tcp://10.0.0.5:8786"``; ``None`` starts a local cluster of worker
        processes bound to 127.0.0.1 (no dashboard), closed again by ``close``.
    workers
        Worker processes of the local cluster (``None``: ``os.cpu_count()``); ignored with a
        scheduler address.
    window
        Items in flight per worker thread (see ``LocalExecutor``).

    Notes
    -----
    Workers of a remote cluster must have this package installed and see the scenario
    files under the same absolute paths as the machine that runs the study.
    """

    def __init__(
        self, scheduler: str | None = None, *, workers: int | None = None, window: int = 2
    ):
        try:
            import distributed  # noqa: F401 - fail early with a clear message
        except ImportError as e:  # pragma: no cover - optional dependency
            raise RuntimeError(
                "the dask executor needs dask[distributed]: pip install 'placement[dask]'"
            ) from e
        self.scheduler = scheduler
        self.window = max(1, int(window))
        self._cluster = None
        self._client = None
        self._futures: dict = {}
        self.workers = int(workers or os.cpu_count() or 1)

    def _ensure(self):
        if self._client is not None:
            return self._client
        from distributed import Client, LocalCluster

        if self.scheduler:
            # an address nobody answers is bad input: say so after a short wait, not 30 s
            timeout = _scheduler_timeout()
            try:
                self._client = Client(self.scheduler, timeout=timeout)
            except Exception as e:  # noqa: BLE001 - OSError, TimeoutError, ValueError...

                raise PlacementInputError(
                    f"--scheduler {self.scheduler}: cannot connect within {timeout:g} s "
                    f"({type(e).__name__}: {e})"
                ) from None
        else:
            self._cluster = LocalCluster(
                n_workers=self.workers,
                threads_per_worker=1,  # one run per process: the evaluator is not thread-safe
                processes=True,
                host="127.0.0.1",
                dashboard_address=None,
                worker_dashboard_address=None,
            )
            self._client = Client(self._cluster)
        try:
            # load imports and compiled kernels on every worker at once, before the first run
            # (as the local executor's fork server does); only an optimisation
            self._client.run(_warm_quietly)
        except Exception:  # noqa: BLE001 - a worker that cannot warm still runs (and reports)
            pass
        info = self._client.scheduler_info()
        threads = sum(w.get("nthreads", 1) for w in info.get("workers", {}).values())
        self.workers = max(1, threads)
        return self._client

    def map_unordered(self, fn, items, *, group=None, held=1):
        # ``group`` and ``held`` are not used: Dask's scheduler places tasks itself
        from distributed import as_completed

        client = self._ensure()
        it = iter(items)
        pending = self._futures
        ac = as_completed([])

        def submit_one() -> bool:
            try:
                item = next(it)
            except StopIteration:
                return False
            key = item.get("key") if isinstance(item, dict) else None
            # pure=False: the scheduler must not merge two submissions of one key across
            # reruns; a unique, readable task name still comes from the run key
            fut = client.submit(fn, item, pure=False, key=f"run-{key}" if key else None)
            pending[fut.key] = (fut, item)
            ac.add(fut)
            return True

        for _ in range(self.workers * self.window):
            if not submit_one():
                break
        for fut in ac:
            _fut, item = pending.pop(fut.key)
            result = fut.result()
            fut.release()
            yield item, result
            submit_one()

    def close(self) -> None:
        client, cluster = self._client, self._cluster
        self._client = self._cluster = None
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()

    def abort(self) -> None:
        client = self._client
        futures = [f for f, _item in self._futures.values()]
        self._futures = {}
        if client is not None and futures:
            try:
                client.cancel(futures)
            except Exception:  # noqa: BLE001 - best effort on the way out
                pass
        self.close()


def make_executor(
    kind: str = "local", *, workers: int | None = None, scheduler: str | None = None
) -> Executor:
    """Build an executor by name: ``"local"``, ``"dask"`` (also implied by ``scheduler``), ``"serial"``."""
    if scheduler:
        kind = "dask"
    if kind == "local":
        return LocalExecutor(workers)
    if kind == "dask":
        return DaskExecutor(scheduler, workers=workers)
    if kind == "serial":
        return SerialExecutor()
    raise ValueError(f"unknown executor {kind!r}; choose from {', '.join(EXECUTORS)}")
