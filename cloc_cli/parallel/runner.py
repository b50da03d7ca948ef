"""The one resumable chunk runner (tuning sweeps, campaigns): open the store, verify what it
holds, map the rest, save each chunk, report progress, gather in chunk order.

:func:`run_chunks` is the whole loop every chunked computation runs; the caller gives the pure
chunk function, how a result becomes arrays for the store (``encode``) and back (``decode``,
which is also the check that stored arrays fit this computation), and the store itself (handed
in: computation never touches files; :class:`cloc_cli.io.checkpoints.ChunkStore` is the one cloc
ships). Rules kept here, for every caller:

* **Connect first.** A scheduler address is connected (bounded by ``scheduler_timeout_s``)
  before the store is opened, so a bad address leaves no checkpoint behind; the same bound
  holds every later wait on the cluster (:func:`~cloc_cli.parallel.engines.map_chunks`).
* **Damaged chunks are said, not silently recomputed.** A stored chunk the store rejects
  (checksum, identity, range) or that ``decode`` refuses (names, shapes, dtypes) is recomputed
  and a sentence naming it is in :attr:`ChunkRun.warnings` (and issued as a
  :class:`~cloc_cli.errors.ClocWarning` unless ``warn=False``).
* **The result never depends on the engine**, the worker count or the resumes: chunks are
  gathered by number.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from ..arguments import check_time_limit, check_workers
from ..errors import ClocWarning, ParameterError
from .engines import (
    DEFAULT_TIMEOUT_S,
    PoolError,
    SchedulerError,
    close_client,
    connect_scheduler,
    map_chunks,
)

#: Longest wait (s) ``scheduler_timeout_s`` may ask for.
MAX_SCHEDULER_TIMEOUT_S = 3600.0

ProgressFn = Callable[[int, int], None]


class ChunkStoreLike(Protocol):
    """What the runner needs of a checkpoint store (:class:`cloc_cli.io.checkpoints.ChunkStore`).

    ``open`` returns the arrays of every stored chunk of the computation ``key`` that checks
    out (issuing a :class:`~cloc_cli.errors.ClocWarning` per chunk that does not); ``ranges``
    (``chunk -> (start, stop)``) is recorded with each chunk and checked on resume."""

    def open(self, key: str, n_chunks: int, ranges: Callable[[int], tuple[int, int]] | None
             = None) -> dict[int, dict[str, Any]]: ...

    def save(self, chunk: int, arrays: dict[str, Any]) -> None: ...


@dataclass(frozen=True)
class ChunkRun:
    """What :func:`run_chunks` gathered.

    Attributes
    ----------
    results : tuple
        One result per chunk, in chunk order (``results[c]`` is chunk ``c``'s).
    resumed : int
        Chunks taken from the store.
    warnings : tuple of str
        One sentence per stored chunk that was not used (recomputed instead).
    """

    results: tuple
    resumed: int
    warnings: tuple[str, ...] = ()


def check_scheduler_timeout(seconds, name: str = "scheduler_timeout_s") -> float:
    """``seconds`` as a float in (0, :data:`MAX_SCHEDULER_TIMEOUT_S`]."""
    value = check_time_limit(seconds, name)
    if value is None or value > MAX_SCHEDULER_TIMEOUT_S:
        raise ParameterError(name, f"expected seconds in (0, {MAX_SCHEDULER_TIMEOUT_S:g}]; "
                             f"found {seconds!r}")
    return value


def _open_store(store, key: str, n_chunks: int, ranges) -> tuple[dict, list[str]]:
    """The store's chunks, and the messages of the ones it rejected (caught, not shown)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        stored = store.open(key, n_chunks, ranges) if ranges is not None \
            else store.open(key, n_chunks)
    messages = []
    for w in caught:
        if issubclass(w.category, ClocWarning):
            messages.append(str(w.message))
        else:  # not ours to judge: shown as it would have been
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return stored, messages


def run_chunks(fn: Callable[..., Any], context: Sequence, n_chunks: int, *,
               store: ChunkStoreLike | None = None, key: str | None = None,
               encode: Callable[[Any], dict] | None = None,
               decode: Callable[[int, dict], Any] | None = None,
               ranges: Callable[[int], tuple[int, int]] | None = None,
               workers: int = 1, scheduler=None,
               scheduler_timeout_s: float = DEFAULT_TIMEOUT_S,
               progress: ProgressFn | None = None, warm_up: Callable[[], Any] | None = None,
               prepare: Callable[[list[int], Callable], Sequence] | None = None,
               warn: bool = True) -> ChunkRun:
    """Evaluate ``fn(*context, chunk)`` for ``chunk in range(n_chunks)``, resumably.

    Parameters
    ----------
    fn : callable
        A module-level (picklable) pure function of ``(*context, chunk)``.
    context : sequence
        Arguments shared by every chunk (shipped to each worker once).
    n_chunks : int
    store : ChunkStoreLike, optional
        Where finished chunks are kept; chunks it holds for ``key`` are not recomputed.
    key : str
        Identity of the computation (everything its results depend on); needed with ``store``.
    encode : callable
        ``encode(result) -> dict of str to ndarray`` for the store; needed with ``store``.
    decode : callable
        ``decode(chunk, arrays) -> result``; raises ``ValueError`` (its message says why) when
        the arrays do not fit this computation's chunk. Needed with ``store``.
    ranges : callable, optional
        ``ranges(chunk) -> (start, stop)``: the part of the work a chunk covers (recorded in
        and checked against every stored chunk).
    workers : int
        Local processes (1 = in this process); ignored with ``scheduler``.
    scheduler : str or distributed.Client, optional
        A dask scheduler address (connected and closed here) or a client connected by the
        caller (left open).
    scheduler_timeout_s : float
        Bound (s) of every wait on the scheduler: connecting, and how long its cluster may have
        no worker or the scheduler may not answer before the run stops with
        :class:`~cloc_cli.parallel.SchedulerError` (finished chunks are in ``store``).
    progress : callable, optional
        ``progress(done_chunks, n_chunks)``: once after the store is read, then per chunk.
    warm_up : callable, optional
        Called once in this process before a pool forks.
    prepare : callable, optional
        ``prepare(todo, mapper) -> extra context``: called once with the chunks still to
        compute (after the store is read, only if there are any); what it returns is appended
        to ``context``. ``mapper(fn, context, items)`` maps on the same engine (yielding
        ``(item, result)`` in completion order), so shared work (a campaign's designs) is done
        once, in parallel, before the chunks.
    warn : bool
        Also issue each of :attr:`ChunkRun.warnings` as a :class:`~cloc_cli.errors.ClocWarning`.

    Returns
    -------
    ChunkRun
        Identical results for any ``workers``/``scheduler`` and across resumes.

    Raises
    ------
    ParameterError
        Naming ``workers`` or ``scheduler_timeout_s`` (before any work).
    SchedulerError, PoolError
        From the engine; chunks saved before stay in ``store``.
    """
    workers = check_workers(workers)
    timeout_s = check_scheduler_timeout(scheduler_timeout_s)
    if isinstance(n_chunks, bool) or not isinstance(n_chunks, int) or n_chunks < 0:
        raise ParameterError("n_chunks", f"expected an integer >= 0; found {n_chunks!r}")
    if store is not None and (key is None or encode is None or decode is None):
        raise ParameterError("store", "expected key, encode and decode with a store; found "
                             "some missing")
    own = isinstance(scheduler, str)
    client = connect_scheduler(scheduler, timeout_s) if own else scheduler
    try:
        done: dict[int, Any] = {}
        messages: list[str] = []
        if store is not None:
            stored, messages = _open_store(store, key, n_chunks, ranges)
            where = getattr(store, "directory", None)
            for chunk in sorted(stored):
                if not (isinstance(chunk, int) and 0 <= chunk < n_chunks):
                    continue
                try:
                    done[chunk] = decode(chunk, stored[chunk])
                except (ValueError, KeyError, TypeError, AttributeError) as err:
                    place = f"checkpoint chunk {chunk}" + (f" in {where}" if where else "")
                    why = str(err) or type(err).__name__
                    messages.append(f"{place}: {why}; recomputing that chunk")
        if warn:
            for m in messages:
                warnings.warn(m, ClocWarning, stacklevel=2)
        resumed = len(done)
        if progress:
            progress(len(done), n_chunks)
        todo = [c for c in range(n_chunks) if c not in done]
        def mapper(fn2, context2, items):
            return map_chunks(fn2, tuple(context2), list(items), workers=workers,
                              client=client, timeout_s=timeout_s, with_chunk=True)

        try:
            if todo:
                extra = tuple(prepare(todo, mapper)) if prepare is not None else ()
                for chunk, result in map_chunks(fn, tuple(context) + extra, todo,
                                                workers=workers,
                                                client=client, warm_up=warm_up,
                                                timeout_s=timeout_s, with_chunk=True):
                    done[chunk] = result
                    if store is not None:
                        store.save(chunk, encode(result))
                    if progress:
                        progress(len(done), n_chunks)
        except (SchedulerError, PoolError) as err:
            if store is not None and done:
                where = getattr(store, "directory", "the checkpoint store")
                err.detail = (f"{err.detail}; {len(done)} finished chunks are kept in {where}: "
                              "a rerun resumes from them")
                err.args = (f"{err.parameter}: {err.detail}",)
            raise
    finally:
        if own:
            close_client(client, timeout_s)  # bounded: a lost scheduler must not hold the run
    return ChunkRun(tuple(done[c] for c in range(n_chunks)), resumed, tuple(messages))


def chunk_count(total: int, chunk_size: int) -> int:
    """Chunks of ``chunk_size`` covering ``total`` items (the last may be short)."""
    return -(-int(total) // int(chunk_size)) if total else 0


def chunk_span(chunk: int, chunk_size: int, total: int) -> tuple[int, int]:
    """``[start, stop)`` of ``chunk`` over ``total`` items."""
    start = int(chunk) * int(chunk_size)
    return start, min(int(total), start + int(chunk_size))


__all__ = ["ChunkRun", "ChunkStoreLike", "MAX_SCHEDULER_TIMEOUT_S", "check_scheduler_timeout",
           "chunk_count", "chunk_span", "run_chunks"]
