"""Where independent pieces of work run: in this process, a local process pool, or a Dask cluster.

The robustness study's chunks of rigs and the cross-validation's fits run on these. Each
executor maps a picklable function over a list of items and yields ``(i, outcome)`` as items
finish, in any order: the function's return value, or the exception that stopped it
(``WorkerLost`` when the process running it died). A dying worker costs only the items it
held: the local pool runs the items that were in flight when it broke one at a time in a fresh
pool, so the one that kills its worker is found and the others complete; Dask reschedules the
items of a lost worker itself and gives up (``KilledWorker``) on an item only after it has
killed several.

An item has its process to itself: no other item runs in that process while it runs (the
in-process executor runs them one after the other; a pool or a Dask worker runs one per
process, a Dask worker with several threads one at a time). So the function mapped may use
process-wide state, as ``warnings.catch_warnings`` does to gather the warnings of its item,
which would mix the records of items run in threads of one process and could leave the
process's warning filters changed.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import threading
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from lfjc_opt.checks import require_count
from lfjc_opt.errors import ExecutorError

__all__ = ["Executor", "InProcess", "ProcessPool", "DaskCluster"]

#: Seconds a Dask scheduler has to accept the connection and answer who it is.
SCHEDULER_TIMEOUT = 10.0
#: Why a process pool's workers cannot start, most often, and what to do.
_START_HELP = ("a script that uses the process pool (cross_validate, robustness, or a ProcessPool of its own) "
               "must run its work under `if __name__ == \"__main__\":`, since each worker imports the script; "
               "or use the in-process executor (lfjc_opt.parallel.executors.InProcess, --executor inprocess)")
#: Held while an item runs in this process (see the module docstring); reentrant, so an item may
#: map items of its own in this thread.
_ITEM_LOCK = threading.RLock()


class _Alone:
    """``fn`` run with the process to itself: under this process's item lock (picklable when
    ``fn`` is)."""

    def __init__(self, fn: Callable[[Any], Any]) -> None:
        self.fn = fn

    def __call__(self, item: Any) -> Any:
        with _ITEM_LOCK:
            return self.fn(item)


class WorkerLost(RuntimeError):
    """The process running an item died (killed, out of memory, a crash in compiled code)."""


def default_workers() -> int:
    """The number of cores this process may run on (at least 1)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


class Executor:
    """Interface: ``map_unordered(fn, items)`` yields ``(i, result or exception)``; `workers`
    is the number of items run at once, each in a process of its own while it runs (see the
    module docstring); a context manager keeps its processes between calls."""

    workers: int = 1

    def map_unordered(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        """Run ``fn(item)`` for every item of `items`; yield ``(index, result or exception)``.

        Parameters
        ----------
        fn : callable
            A function of one item (picklable, for the processes).
        items : sequence
            The items, each given to `fn` once.

        Yields
        ------
        (int, object)
            The index of an item in `items` and its result, or the exception it raised.

        Raises
        ------
        NotImplementedError
            Always: each executor gives its own.
        """
        raise NotImplementedError

    def close(self) -> None:
        """Release the processes (a later call starts new ones)."""

    def __enter__(self) -> "Executor":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class InProcess(Executor):
    """Runs every item here, one after the other (the reference; no pickling). Items mapped
    from several threads at once take turns, so each has the process to itself."""

    def map_unordered(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        """Run ``fn(item)`` for each of `items` in order; yield ``(index, result or exception)``.

        Parameters
        ----------
        fn : callable
            A function of one item (picklable, for the processes).
        items : sequence
            The items, each given to `fn` once.

        Yields
        ------
        (int, object)
            The index of an item in `items` and its result, or the exception it raised.
        """
        alone = _Alone(fn)
        for i, item in enumerate(items):
            try:
                yield i, alone(item)
            except Exception as exc:  # noqa: BLE001  (reported as the item's outcome)
                yield i, exc


class ProcessPool(Executor):
    """A local pool of `workers` processes (``concurrent.futures``), started from a fork server
    that has imported the module of the first function mapped once (workers start in
    milliseconds, without inheriting the caller's threads).

    Parameters
    ----------
    workers
        Processes; None = ``default_workers``.
    """

    def __init__(self, workers: int | None = None) -> None:
        self.workers = default_workers() if workers is None else require_count("workers", workers, 1, 1024,
                                                                                ExecutorError)
        self._pool: cf.ProcessPoolExecutor | None = None

    def _executor(self, fn: Callable[[Any], Any]) -> cf.ProcessPoolExecutor:
        if self._pool is None:
            methods = multiprocessing.get_all_start_methods()
            context = multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")
            if "forkserver" in methods:  # takes effect when this process starts its fork server
                context.set_forkserver_preload([fn.__module__])
            self._pool = cf.ProcessPoolExecutor(self.workers, mp_context=context)
            try:
                self._pool.submit(os.getpid).result()
            except (BrokenProcessPool, RuntimeError):  # in the parent / in a worker importing the script
                self._broken()
                raise ExecutorError(f"the process pool's workers cannot start: {_START_HELP}") from None
        return self._pool

    def close(self) -> None:
        """Shut the pool down (waiting for nothing: every item has been yielded)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def _broken(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None

    def map_unordered(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        """Run ``fn(item)`` for each of `items` in the pool; yield ``(index, result or exception)``.

        When a worker dies, the pool breaks: results already in are kept, the items that may
        have been running (the first ``workers + 1`` unfinished, in the order sent) are rerun
        one at a time in a fresh pool (the one that dies again is ``WorkerLost``), and the
        rest go back to the pool.

        Parameters
        ----------
        fn : callable
            A function of one item (picklable, for the processes).
        items : sequence
            The items, each given to `fn` once.

        Yields
        ------
        (int, object)
            The index of an item in `items` and its result, or the exception it raised.

        Raises
        ------
        ExecutorError
            When the pool's workers cannot start.
        """
        queue, suspects = list(range(len(items))), []
        while queue or suspects:
            if suspects:
                i = suspects.pop(0)
                future = self._executor(fn).submit(fn, items[i])
                try:
                    yield i, future.result()
                except BrokenProcessPool:
                    self._broken()
                    yield i, WorkerLost(f"the worker process running item {i} died")
                except Exception as exc:  # noqa: BLE001
                    yield i, exc
                continue
            futures = {self._executor(fn).submit(fn, items[i]): i for i in queue}
            done: set[int] = set()
            try:
                for future in cf.as_completed(futures):
                    i = futures[future]
                    try:
                        outcome = future.result()
                    except BrokenProcessPool:
                        raise
                    except Exception as exc:  # noqa: BLE001
                        outcome = exc
                    done.add(i)
                    yield i, outcome
                queue = []
            except BrokenProcessPool:
                for future, i in futures.items():
                    if i not in done and future.done() and future.exception() is None:
                        done.add(i)
                        yield i, future.result()
                self._broken()
                left = [i for i in queue if i not in done]
                suspects, queue = left[:self.workers + 1], left[self.workers + 1:]


def scheduler_address(address: str) -> str:
    """The Dask scheduler `address` as ``tcp://HOST:PORT`` (``HOST:PORT`` means tcp).

    Raises
    ------
    ExecutorError
        Another scheme (``http://``, ``inproc://``, …), no host, or a port that is not a number
        in 1 … 65535.
    """
    example = "e.g. tcp://10.0.0.5:8786"
    if not isinstance(address, str) or not address.strip():
        raise ExecutorError(f"the Dask scheduler address is empty; give tcp://HOST:PORT, {example}")
    scheme, sep, rest = address.strip().partition("://")
    if not sep:
        scheme, rest = "tcp", address.strip()
    if scheme != "tcp":
        raise ExecutorError(f"Dask scheduler address {address!r}: the scheme must be tcp:// (a scheduler's own "
                            f"address), not {scheme}://; {example}")
    host, colon, port = rest.rpartition(":")
    if not colon or not host or "/" in rest or not port.isdigit():
        raise ExecutorError(f"Dask scheduler address {address!r} is not tcp://HOST:PORT; {example}")
    if not 1 <= int(port) <= 65535:
        raise ExecutorError(f"Dask scheduler address {address!r}: port {port} is not a TCP port (1 … 65535)")
    return f"tcp://{host}:{int(port)}"


def _ask_scheduler(address: str, timeout: float) -> None:
    """Check that a Dask scheduler answers at `address` within `timeout` s (connection,
    handshake and an ``identity`` call, each bounded: a peer that accepts and stays silent,
    or answers in another protocol, is an error, not a hang or a huge allocation)."""
    import asyncio  # noqa: PLC0415

    from distributed.comm import connect  # noqa: PLC0415  (optional dependency)

    async def identity() -> Any:
        comm = await asyncio.wait_for(connect(address, timeout=timeout), timeout)
        try:
            await asyncio.wait_for(comm.write({"op": "identity"}), timeout)
            return await asyncio.wait_for(comm.read(), timeout)
        finally:
            comm.abort()

    with cf.ThreadPoolExecutor(1) as thread:   # its own event loop, even under a running one (Jupyter)
        try:
            reply = thread.submit(asyncio.run, identity()).result()
        except TimeoutError as exc:             # before OSError, of which it is a subclass
            raise ExecutorError(f"{address} accepted the connection but did not answer within {timeout:g} s: "
                                "is it a Dask scheduler's port (8786 by default), and is the scheduler running?") from exc
        except OSError as exc:
            raise ExecutorError(f"cannot reach the Dask scheduler {address}: {exc}") from exc
        except Exception as exc:  # noqa: BLE001  (any failure to read the answer: not Dask's protocol)
            raise ExecutorError(f"{address} answered, but not as a Dask scheduler ({type(exc).__name__}: "
                                f"{str(exc)[:80]}); is it the scheduler's port (8786 by default)?") from exc
    kind = reply.get("type") if isinstance(reply, dict) else None
    if kind != "Scheduler":
        raise ExecutorError(f"{address} is {'a Dask ' + str(kind) if kind else 'not a Dask scheduler'}, "
                            "not a scheduler: give the scheduler's address")


class DaskCluster(Executor):
    """A Dask ``distributed`` cluster: a new ``LocalCluster`` of `workers` single-threaded
    processes when `address` is None, else the scheduler at `address` (every worker there needs
    this toolkit installed). Needs the ``dask`` extra: ``pip install "lfjc-opt[dask]"``.

    Parameters
    ----------
    address
        Scheduler address, ``"tcp://HOST:PORT"`` (e.g. ``"tcp://10.0.0.5:8786"``); None starts a
        LocalCluster. It is checked here; the scheduler must answer within
        ``SCHEDULER_TIMEOUT`` s when the client starts (:class:`ExecutorError` otherwise).
    workers
        LocalCluster processes; None = ``default_workers`` (ignored with `address`).

    Raises
    ------
    ExecutorError
        Dask not installed, or an address that is not ``tcp://HOST:PORT``.
    """

    def __init__(self, address: str | None = None, workers: int | None = None) -> None:
        try:
            import distributed  # noqa: F401, PLC0415  (optional dependency)
        except ImportError as exc:
            raise ExecutorError('Dask is not installed: pip install "lfjc-opt[dask]" '
                                "(or choose the process pool)") from exc
        self.address = None if address is None else scheduler_address(address)
        self.workers = default_workers() if workers is None else require_count("workers", workers, 1, 1024,
                                                                                ExecutorError)
        self._client: Any = None
        self._cluster: Any = None

    def client(self) -> Any:
        """The ``distributed.Client`` (started on first use).

        Returns
        -------
        distributed.Client
            The client of the LocalCluster this executor starts, or of the scheduler at `address`.

        Raises
        ------
        ExecutorError
            When the scheduler cannot be reached.
        """
        if self._client is None:
            import logging  # noqa: PLC0415

            from distributed import Client, LocalCluster  # noqa: PLC0415

            try:
                if self.address is None:
                    self._cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                                 dashboard_address=None, silence_logs=logging.ERROR)
                    self._client = Client(self._cluster)
                else:
                    _ask_scheduler(self.address, SCHEDULER_TIMEOUT)
                    self._client = Client(self.address, timeout=f"{SCHEDULER_TIMEOUT:g}s")
                    self.workers = max(1, len(self._client.scheduler_info()["workers"]))  # one item per process
            except OSError as exc:
                self.close()
                raise ExecutorError(f"cannot reach the Dask scheduler {self.address!r}: {exc}") from exc
        return self._client

    def close(self) -> None:
        """Close the client, and the LocalCluster when this executor started it."""
        if self._client is not None:
            self._client.close()
        if self._cluster is not None:
            self._cluster.close()
        self._client = self._cluster = None

    def map_unordered(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        """Submit ``fn(item)`` for each of `items`; yield ``(index, result or exception)`` as they
        finish (an item whose workers kept dying comes back as Dask's ``KilledWorker``); a worker
        with several threads runs one item at a time.

        Parameters
        ----------
        fn : callable
            A function of one item (picklable, for the processes).
        items : sequence
            The items, each given to `fn` once.

        Yields
        ------
        (int, object)
            The index of an item in `items` and its result, or the exception it raised.

        Raises
        ------
        ExecutorError
            When the scheduler cannot be reached.
        """
        from distributed import as_completed  # noqa: PLC0415

        client = self.client()
        alone = _Alone(fn)
        futures = [client.submit(alone, item, pure=False) for item in items]
        index = {future.key: i for i, future in enumerate(futures)}
        for future in as_completed(futures):
            i = index[future.key]
            if future.status == "finished":
                yield i, future.result()
            elif future.status == "error":
                exc = future.exception()
                yield i, WorkerLost(str(exc)) if type(exc).__name__ == "KilledWorker" else exc
            else:  # cancelled or lost with the scheduler
                yield i, WorkerLost(f"the task of item {i} was {future.status} by the cluster")
            future.release()
