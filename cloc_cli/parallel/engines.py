"""Engines: chunked map over this process, a local process pool, or a dask.distributed cluster.

Tuning sweeps and campaigns split their work into numbered chunks and evaluate each with a pure
function ``fn(*context, chunk)``. :func:`map_chunks` runs that function on the chosen engine and
yields the results as they finish (in completion order; callers reduce them by chunk number, so
the result never depends on the engine or the worker count). The ``context`` is shipped to every
worker once (pool initializer, dask scatter), not with every chunk.

Reliability rules kept here, for every caller:

* **Workers die with their parent.** Pool workers ask the kernel for ``SIGKILL`` when their
  parent dies (``prctl(PR_SET_PDEATHSIG)`` on Linux) and also run a watchdog thread that exits
  the worker as soon as ``os.getppid()`` changes (portable fallback; polls every
  :data:`WATCHDOG_INTERVAL_S`). Workers ignore ``SIGINT``: Ctrl-C reaches the parent, which
  cancels what has not started and returns.
* **Every wait on a cluster is bounded.** :func:`connect_scheduler` checks the address form,
  then asks the service who it is (dask's ``identity`` message) within ``timeout_s`` before a
  ``Client`` is made, so an HTTP server, a dashboard port or a closed port is one
  :class:`SchedulerError`, never a hang or a ``Client.__del__`` traceback.
* **A pool worker killed from outside** (e.g. out of memory) stops the map with one
  :class:`PoolError`; chunks yielded before it stay valid.
* **Losing workers.** Chunks whose worker died are resubmitted (up to :data:`MAX_RESUBMITS`
  times each, re-scattering the context if it was lost with them). With no worker left for
  ``timeout_s`` the map stops with one :class:`SchedulerError`; chunks already yielded are the
  caller's to keep (the sweep has checkpointed them), so a rerun resumes.
"""

from __future__ import annotations

import os
import re
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from typing import Any

from ..errors import ClocError, ParameterError

_WORKER: dict = {}
#: Default bound (s) of every wait on a dask scheduler: connecting, answering, and the time
#: the cluster may have no worker before a map gives up.
DEFAULT_TIMEOUT_S = 10.0
#: Poll interval (s) of the pool workers' parent watchdog.
WATCHDOG_INTERVAL_S = 0.5
#: Poll interval (s) of the dask futures' states.
_POLL_S = 0.05
#: How many times one chunk is resubmitted after losing its worker.
MAX_RESUBMITS = 3
_PR_SET_PDEATHSIG = 1
_SCHEMES = ("tcp", "tls", "inproc", "ws", "wss", "ucx")


class SchedulerError(ParameterError, ConnectionError):
    """A dask scheduler cannot be reached or used, or its cluster lost every worker.

    A :class:`~cloc_cli.errors.ParameterError` of ``scheduler`` (the CLI names its
    ``--scheduler`` option), or of ``parameter`` when given."""

    def __init__(self, message: str, parameter: str = "scheduler"):
        super().__init__(parameter, message)


class PoolError(ParameterError, RuntimeError):
    """A local worker process died (killed from outside, e.g. by the out-of-memory killer).

    A :class:`~cloc_cli.errors.ParameterError` of ``workers``; chunks yielded before it stay
    valid."""

    def __init__(self, message: str):
        super().__init__("workers", message)


# ----------------------------------------------------------------------------- local pool


def _die_with_parent(parent_pid: int) -> None:
    """Make this (worker) process exit when ``parent_pid`` is no longer its parent."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):  # no libc prctl: the watchdog alone
            pass
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        os._exit(1)

    def watchdog() -> None:
        while True:
            time.sleep(WATCHDOG_INTERVAL_S)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watchdog, name="cloc-parent-watchdog", daemon=True).start()


def _pool_init(fn, context, parent_pid: int) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _die_with_parent(parent_pid)
    _WORKER.update(fn=fn, context=context)


def _pool_call(chunk: int):
    return _WORKER["fn"](*_WORKER["context"], chunk)


def _iter_inline(fn, context, chunks, with_chunk: bool = False) -> Iterator:
    for chunk in chunks:
        result = fn(*context, chunk)
        yield (chunk, result) if with_chunk else result


def _iter_pool(fn, context, chunks, workers: int, with_chunk: bool = False) -> Iterator:
    import concurrent.futures as cf
    import multiprocessing as mp

    ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
    ex = cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_pool_init,
                                initargs=(fn, context, os.getpid()))
    done = 0
    try:
        futures = {ex.submit(_pool_call, c): c for c in chunks}
        for fut in cf.as_completed(futures):
            try:
                result = fut.result()
            except cf.process.BrokenProcessPool:
                raise PoolError(f"a worker process died (killed from outside: out of memory?) "
                                f"after {done} of {len(chunks)} chunks (fewer workers need less "
                                "memory)") from None
            done += 1
            yield (futures[fut], result) if with_chunk else result
    except BaseException:
        ex.shutdown(wait=True, cancel_futures=True)  # running chunks finish (one chunk each)
        raise
    ex.shutdown(wait=True)


# ----------------------------------------------------------------------------- dask


def check_address(address: str) -> str:
    """The scheduler address in dask's ``scheme://host:port`` form (``host:port`` means tcp).

    Raises
    ------
    SchedulerError
        For anything else (empty, no port, a port outside 1-65535, an ``http://`` URL).
    """
    text = str(address).strip()
    shown = _shown(address)
    scheme, sep, rest = text.rpartition("://")
    if not sep:
        scheme, rest = "tcp", text
    if scheme not in _SCHEMES:
        raise SchedulerError(f"expected a dask scheduler address such as "
                             f"tcp://host:8786; found {shown} (scheme {scheme!r}; dask speaks "
                             f"{', '.join(_SCHEMES)}; a dashboard http:// URL is not the "
                             "scheduler)")
    if scheme == "inproc":
        return text
    m = re.fullmatch(r"(\[[0-9A-Fa-f:.]+\]|[^\[\]:/\s]+):([0-9]{1,5})", rest)
    if m is None or not 0 < int(m.group(2)) < 65536:
        raise SchedulerError(f"expected a dask scheduler address such as "
                             f"tcp://host:8786 (host and a port in 1-65535); found {shown}")
    return f"{scheme}://{rest}"


def _shown(address) -> str:
    text = repr(str(address))
    return text if len(text) <= 80 else text[:77] + "...'"


def _probe(address: str, timeout_s: float) -> dict:
    """Ask the service at ``address`` for dask's ``identity`` within ``timeout_s`` (run in a
    thread of its own, so it works from inside a running event loop too)."""
    import asyncio

    from distributed.comm import connect

    async def ask():
        comm = await connect(address, timeout=timeout_s)
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    box: dict = {}

    def run() -> None:
        try:
            box["reply"] = asyncio.run(asyncio.wait_for(ask(), timeout_s))
        except BaseException as err:  # noqa: BLE001 - reported by the caller
            box["error"] = err

    thread = threading.Thread(target=run, name="cloc-scheduler-probe", daemon=True)
    thread.start()
    thread.join(timeout_s + 2.0)
    if thread.is_alive():
        raise TimeoutError(f"no answer within {timeout_s:g} s")
    if "error" in box:
        raise box["error"]
    return box["reply"]


def connect_scheduler(address: str, timeout_s: float = DEFAULT_TIMEOUT_S):
    """A dask.distributed ``Client`` for ``address``.

    The address form is checked first, then the service is asked who it is (bounded by
    ``timeout_s``); only a dask scheduler that answers gets a ``Client``.

    Raises
    ------
    SchedulerError
        When the address is malformed or no dask scheduler answers there within
        ``timeout_s`` (raised before any work or checkpoint is started).
    """
    if not (isinstance(timeout_s, int | float) and 0 < timeout_s <= 3600):
        raise SchedulerError(f"expected seconds in (0, 3600]; found {timeout_s!r}",
                             "scheduler_timeout_s")
    address = check_address(address)
    shown = _shown(address)
    try:
        reply = _probe(address, timeout_s)
    except (OSError, TimeoutError, ValueError, TypeError) as err:
        why = str(err) or type(err).__name__
        raise SchedulerError(f"expected a dask scheduler answering at {shown} "
                             f"within {timeout_s:g} s; found none ({why[:200]})") from None
    except Exception as err:  # noqa: BLE001 - garbage from a service that is not dask
        raise SchedulerError(f"expected a dask scheduler at {shown}; found a "
                             f"service that does not speak dask ({type(err).__name__})"
                             ) from None
    if not (isinstance(reply, dict) and reply.get("type") == "Scheduler"):
        kind = reply.get("type") if isinstance(reply, dict) else type(reply).__name__
        raise SchedulerError(f"expected a dask scheduler at {shown}; found "
                             f"{str(kind)[:40]!r} (a worker or another dask service?)")
    from distributed import Client

    try:
        return Client(address, set_as_default=False, timeout=f"{timeout_s}s")
    except (OSError, TimeoutError, ValueError) as err:
        raise SchedulerError(f"expected a dask scheduler answering at {shown}; "
                             f"found {str(err)[:200]}") from None


def close_client(client, timeout_s: float = DEFAULT_TIMEOUT_S) -> None:
    """Close a dask ``Client`` within ``timeout_s``; a scheduler that is gone by now is not an
    error (the work is done or already reported)."""
    _bounded(lambda: client.close(timeout=timeout_s), timeout_s + 1.0)


def _n_workers(client, timeout_s: float) -> int | None:
    """Workers the scheduler knows now (None if it does not answer within ``timeout_s``)."""
    try:
        info = client.sync(client.scheduler.identity, callback_timeout=timeout_s)
    except Exception:  # noqa: BLE001 - an unreachable scheduler counts as no answer
        return None
    workers = info.get("workers") if isinstance(info, dict) else None
    return len(workers) if workers is not None else None


_ENVIRONMENT_HINT = ("the scheduler or its workers cannot import cloc_cli: install cloc in "
                     "their environment")


def _environment_error(err: BaseException) -> bool:
    return isinstance(err, ImportError) or "No module named" in str(err)


def _iter_dask(fn, context, chunks, client, timeout_s: float = DEFAULT_TIMEOUT_S,
               with_chunk: bool = False) -> Iterator:
    from concurrent.futures import CancelledError

    address = _shown(client.scheduler.address)
    chunks = list(chunks)
    total, finished = len(chunks), 0
    resubmits = dict.fromkeys(chunks, 0)
    futures: dict = {}  # future -> chunk
    scattered: list = []
    poll = min(1.0, timeout_s / 4)

    def lost(message: str) -> SchedulerError:
        return SchedulerError(f"{message} at {address}; {finished} of {total} "
                              "chunks finished before that")

    def wait_for_workers() -> None:
        t_end = time.monotonic() + timeout_s
        while True:
            n = _n_workers(client, poll + 1.0)
            if n:
                return
            if time.monotonic() >= t_end:
                raise lost(f"no dask worker left for {timeout_s:g} s" if n == 0 else
                           f"the scheduler did not answer for {timeout_s:g} s")
            time.sleep(poll)

    def submit(todo) -> None:
        nonlocal scattered
        if not scattered or any(f.status != "finished" for f in scattered):
            scattered = [client.scatter(item, broadcast=True, timeout=timeout_s)
                         for item in context]
        for c in todo:
            futures[client.submit(fn, *scattered, c, pure=False)] = c

    try:
        submit(chunks)
        last_check = time.monotonic()
        while futures:
            # futures are polled (no blocking wait: distributed.wait needs a default client)
            done = [f for f in futures if f.status in ("finished", "error", "cancelled")]
            if not done:
                time.sleep(_POLL_S)
                if time.monotonic() - last_check > poll:
                    last_check = time.monotonic()
                    if not _n_workers(client, poll + 1.0):
                        wait_for_workers()
                continue
            retry = []
            for fut in done:
                chunk = futures.pop(fut)
                if fut.status == "finished":
                    try:
                        result = fut.result(timeout=timeout_s)
                    except (CancelledError, OSError, TimeoutError):
                        retry.append(chunk)  # finished, but its result went with its worker
                        continue
                    finished += 1
                    yield (chunk, result) if with_chunk else result
                    continue
                if fut.status == "error":
                    err = fut.exception(timeout=timeout_s)
                    if type(err).__name__ != "KilledWorker":
                        raise err  # the chunk function's own error
                retry.append(chunk)  # cancelled or lost with its worker: run it again
            if retry:
                for chunk in retry:
                    resubmits[chunk] += 1
                    if resubmits[chunk] > MAX_RESUBMITS:
                        raise lost(f"chunk {chunk} lost its worker {resubmits[chunk]} times")
                wait_for_workers()
                submit(retry)
    except ClocError:
        raise
    except Exception as err:
        if _environment_error(err):
            raise SchedulerError(f"{_ENVIRONMENT_HINT} ({str(err)[:120]})"
                                 ) from None
        if isinstance(err, OSError | TimeoutError | CancelledError):
            raise lost(f"the cluster failed ({type(err).__name__}: {str(err)[:120]})"
                       ) from None
        raise
    finally:
        if futures:
            _bounded(lambda: client.cancel(list(futures)), timeout_s)


def _bounded(call: Callable[[], Any], timeout_s: float) -> None:
    """Run ``call`` (best effort, e.g. cancelling on the way out) for at most ``timeout_s``:
    a scheduler that no longer answers must not hold the caller."""
    def run() -> None:
        try:
            call()
        except Exception:  # noqa: BLE001 - nothing to do about it on the way out
            pass

    thread = threading.Thread(target=run, name="cloc-dask-cleanup", daemon=True)
    thread.start()
    thread.join(timeout_s)


def map_chunks(fn: Callable[..., Any], context: tuple, chunks: Iterable[int], workers: int = 1,
               client=None, warm_up: Callable[[], Any] | None = None,
               timeout_s: float = DEFAULT_TIMEOUT_S, with_chunk: bool = False) -> Iterator:
    """Evaluate ``fn(*context, chunk)`` for every chunk; yield results as they complete.

    Parameters
    ----------
    fn : callable
        A module-level (picklable) pure function.
    context : tuple
        Arguments shared by every chunk, shipped to each worker once.
    chunks : iterable of int
    workers : int
        Local processes; 1 runs in this process. Ignored when ``client`` is given.
    client : distributed.Client, optional
        Run on this dask cluster instead (see :func:`connect_scheduler`).
    warm_up : callable, optional
        Called once in this process before forking a pool (e.g. to compile numba kernels once).
    timeout_s : float
        With ``client``: how long (s) the cluster may have no worker, or the scheduler may not
        answer, before the map stops with :class:`SchedulerError`.
    with_chunk : bool
        Yield ``(chunk, result)`` pairs instead of bare results.

    Raises
    ------
    SchedulerError
        When the cluster lost every worker (or its scheduler) for ``timeout_s``, or cannot
        import the chunk function. Results yielded before stay valid.
    """
    chunks = list(chunks)
    if client is not None:
        return _iter_dask(fn, context, chunks, client, timeout_s, with_chunk)
    if workers > 1 and len(chunks) > 1:
        if warm_up is not None:
            warm_up()
        return _iter_pool(fn, context, chunks, min(workers, len(chunks)), with_chunk)
    return _iter_inline(fn, context, chunks, with_chunk)
