"""Chunked computation on this process, a local process pool, or a dask.distributed cluster
(layer 1.5).

* :mod:`.engines`: :func:`map_chunks` (inline / pool / dask), scheduler connection with bounded
  waits, workers that die with their parent (see its docstring for the reliability rules).
* :mod:`.runner`: :func:`run_chunks`, the one resumable chunk runner (open the checkpoint store,
  verify, map, save, progress, gather) used by tuning sweeps and campaigns.
"""

from .engines import (
    DEFAULT_TIMEOUT_S,
    MAX_RESUBMITS,
    WATCHDOG_INTERVAL_S,
    PoolError,
    SchedulerError,
    check_address,
    close_client,
    connect_scheduler,
    map_chunks,
)
from .runner import (
    MAX_SCHEDULER_TIMEOUT_S,
    ChunkRun,
    ChunkStoreLike,
    check_scheduler_timeout,
    chunk_count,
    chunk_span,
    run_chunks,
)

__all__ = ["DEFAULT_TIMEOUT_S", "MAX_RESUBMITS", "MAX_SCHEDULER_TIMEOUT_S", "WATCHDOG_INTERVAL_S",
           "ChunkRun", "ChunkStoreLike", "PoolError", "SchedulerError", "check_address",
           "check_scheduler_timeout", "chunk_count", "chunk_span", "close_client",
           "connect_scheduler", "map_chunks", "run_chunks"]
