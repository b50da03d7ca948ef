"""The chunked grid sweep over ``gamma_i in -1:step:1``: plan, chunk evaluation, reduction; the
chunks run on the one resumable runner (:func:`cloc_cli.parallel.run_chunks`), engine and
checkpoint store handed in.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ..errors import ParameterError, SpecError
from ..parallel import DEFAULT_TIMEOUT_S, run_chunks
from .model import SlopeModel, evaluate
from .problem import DEFAULT_TOP, check_step, check_top

#: Combinations per chunk (fixed: the chunking never depends on the worker count).
CHUNK_SIZE = 1 << 15
#: Runs with more combinations than this need an explicit confirmation (``--yes``).
LARGE_RUN_COMBINATIONS = 50_000_000
#: The full landscape is kept (checkpointed and written to the npz) up to this many combinations.
LANDSCAPE_LIMIT = 20_000_000
#: Runs larger than this are refused even with ``--yes``: at about 1.6 M combinations per
#: second and core (bench_tune), 1e12 is about four days on two cores.
MAX_COMBINATIONS = 10**12
#: Grid values of one ``gamma_i`` (held in memory, 8 bytes each): a step of 2e-6.
MAX_GRID_VALUES = 10**6 + 1


# ----------------------------------------------------------------------------- grid sweep


def grid_count(step: float) -> int:
    """Number of values of ``-1 : step : 1`` (MATLAB range semantics), without building it."""
    step = check_step(step)
    return int(math.floor(2.0 / step + 1e-9)) + 1


def check_grid(n: int, step: float) -> int:
    """Size ``G^N`` of the grid of ``n`` reset factors at ``step``, checked before anything
    is allocated.

    Raises
    ------
    ParameterError
        Naming ``step`` when one axis has more than :data:`MAX_GRID_VALUES` values or the grid
        more than :data:`MAX_COMBINATIONS` combinations.
    """
    count = grid_count(step)
    total = count ** int(n)  # Python int: no overflow
    if count > MAX_GRID_VALUES or total > MAX_COMBINATIONS:
        raise ParameterError("step", f"expected a grid of at most {MAX_COMBINATIONS:.0e} "
                             f"combinations ({MAX_GRID_VALUES - 1:.0e} steps per axis); found "
                             f"{count:,}^{n} = {float(total):.3g} combinations at step "
                             f"{step:g}: use a larger step")
    return total


def grid_values(step: float) -> np.ndarray:
    """``-1 : step : 1`` (MATLAB range semantics), shape (G,)."""
    count = grid_count(step)
    if count > MAX_GRID_VALUES:
        check_grid(1, step)
    # rounded so that e.g. -1 + 45 * 0.02 is written as -0.1, not -0.09999999999999998
    return np.minimum(np.round(-1.0 + step * np.arange(count), 12), 1.0)


@dataclass(frozen=True)
class SweepPlan:
    """Chunking of the flattened grid ``values^N`` (row-major, ``gamma_1`` slowest)."""

    n: int
    values: np.ndarray
    chunk_size: int = CHUNK_SIZE

    def __post_init__(self) -> None:
        if int(self.values.size) ** self.n > MAX_COMBINATIONS:
            step = (2.0 / (self.values.size - 1)) if self.values.size > 1 else 2.0
            check_grid(self.n, step)

    @property
    def total(self) -> int:
        return int(self.values.size) ** self.n

    @property
    def n_chunks(self) -> int:
        return -(-self.total // self.chunk_size)

    def chunk_range(self, chunk: int) -> tuple[int, int]:
        start = chunk * self.chunk_size
        return start, min(self.total, start + self.chunk_size)

    def gammas(self, flat_index: np.ndarray) -> np.ndarray:
        """Combinations for flat indices, shape (S, N)."""
        g = self.values.size
        digits = np.empty((flat_index.size, self.n), dtype=np.int64)
        rest = np.asarray(flat_index, dtype=np.int64)
        for m in range(self.n - 1, -1, -1):
            digits[:, m] = rest % g
            rest = rest // g
        return self.values[digits]


@dataclass(frozen=True)
class ChunkResult:
    """Result of one chunk: its ``top`` best points and (optionally) its landscape."""

    chunk: int
    index: np.ndarray        # (k,) int64 flat indices
    objective: np.ndarray    # (k,) float64, finite
    gain_slope: np.ndarray   # (k,)
    phase_slope: np.ndarray  # (k,)
    landscape: np.ndarray | None  # (S,) float32, NaN where invalid


def run_chunk(model: SlopeModel, plan: SweepPlan, chunk: int, top: int, keep_landscape: bool
              ) -> ChunkResult:
    """Evaluate one chunk of the grid (pure function of its arguments)."""
    start, stop = plan.chunk_range(chunk)
    idx = np.arange(start, stop, dtype=np.int64)
    res = evaluate(model, plan.gammas(idx))
    order = np.lexsort((idx, res.objective))[:top]
    order = order[np.isfinite(res.objective[order])]
    land = None
    if keep_landscape:
        land = np.where(res.valid, res.objective, np.nan).astype(np.float32)
    return ChunkResult(chunk, idx[order], res.objective[order], res.gain_slope[order],
                       res.phase_slope[order], land)


def _chunk_task(model: SlopeModel, plan: SweepPlan, top: int, keep: bool, chunk: int
                ) -> ChunkResult:
    """:func:`run_chunk` in the argument order of :func:`cloc_cli.parallel.map_chunks`."""
    return run_chunk(model, plan, chunk, top, keep)


def checkpoint_key(model: SlopeModel, plan: SweepPlan, top: int, keep: bool) -> str:
    """Hash identifying a sweep (the model's fingerprint, grid, chunking, top, landscape
    flag)."""
    h = hashlib.sha256()
    scalars, arrays = model.fingerprint()
    h.update(json.dumps(dict(v=CHECKPOINT_VERSION, n=plan.n, chunk=plan.chunk_size, top=top,
                             keep=keep, step=[float(plan.values[1] - plan.values[0])
                                              if plan.values.size > 1 else 0.0],
                             model=scalars)).encode())
    for arr in (plan.values, *arrays):
        h.update(np.ascontiguousarray(arr).tobytes())
    return h.hexdigest()


ProgressFn = Callable[[int, int], None]
#: Version of what a chunk checkpoint holds (part of the checkpoint key).
CHECKPOINT_VERSION = 2


class CheckpointStore(Protocol):
    """What the sweep needs of a checkpoint store (:class:`cloc_cli.io.checkpoints.ChunkStore`).

    ``ranges(chunk) -> (start, stop)`` is the flat-index range a chunk covers: the store
    records it with the chunk and refuses a chunk whose range does not match on resume."""

    def open(self, key: str, n_chunks: int, ranges: Callable[[int], tuple[int, int]]
             ) -> dict[int, dict[str, np.ndarray]]: ...

    def save(self, chunk: int, arrays: dict[str, np.ndarray]) -> None: ...


_CHUNK_FIELDS = ("index", "objective", "gain_slope", "phase_slope")


def _chunk_arrays(res: ChunkResult) -> dict[str, np.ndarray]:
    arrays = {name: getattr(res, name) for name in _CHUNK_FIELDS}
    if res.landscape is not None:
        arrays["landscape"] = res.landscape
    return arrays


def _chunk_from_arrays(chunk: int, arrays: dict[str, np.ndarray], keep: bool,
                       span: tuple[int, int]) -> ChunkResult | None:
    """The chunk's result, or None if the arrays do not fit it (names, shapes, index range)."""
    if any(name not in arrays for name in _CHUNK_FIELDS) or (keep and "landscape" not in arrays):
        return None
    index = arrays["index"]
    k = index.shape
    if (index.ndim != 1 or index.dtype.kind != "i" or any(arrays[n].shape != k
                                                          for n in _CHUNK_FIELDS)
            or (k[0] and not (span[0] <= index.min() and index.max() < span[1]))):
        return None
    land = arrays.get("landscape") if keep else None
    if land is not None and land.shape != (span[1] - span[0],):
        return None
    return ChunkResult(chunk, *(arrays[name] for name in _CHUNK_FIELDS), land)


@dataclass(frozen=True)
class SweepResult:
    """Reduced result of a grid sweep.

    Attributes
    ----------
    values : ndarray, shape (G,)
        Grid of each ``gamma_i``.
    gammas, objective, gain_slope, phase_slope : ndarray
        The ``top`` best grid points, best first: shapes (K, N), (K,), (K,), (K,).
    landscape : ndarray of float32, shape (G,) * N, or None
        Objective on the whole grid (NaN where invalid); None above ``LANDSCAPE_LIMIT``.
    combinations, evaluations : int
        Grid size and DF evaluations (combinations x frequencies).
    resumed_chunks : int
        Chunks taken from checkpoints.
    """

    values: np.ndarray
    gammas: np.ndarray
    objective: np.ndarray
    gain_slope: np.ndarray
    phase_slope: np.ndarray
    landscape: np.ndarray | None
    combinations: int
    evaluations: int
    chunks: int
    resumed_chunks: int


def sweep(model: SlopeModel, step: float, top: int = DEFAULT_TOP, workers: int = 1,
          scheduler=None, checkpoints: CheckpointStore | None = None,
          progress: ProgressFn | None = None, chunk_size: int = CHUNK_SIZE,
          keep_landscape: bool | None = None,
          scheduler_timeout_s: float = DEFAULT_TIMEOUT_S) -> SweepResult:
    """Evaluate every combination of ``gamma_i`` in ``-1 : step : 1`` and keep the best.

    Parameters
    ----------
    model : SlopeModel
    step : float
        Grid step ``delta`` in (0, 2].
    top : int
        Number of best grid points kept.
    workers : int
        Local processes (1 = in this process). Ignored when ``scheduler`` is given.
    scheduler : str or distributed.Client, optional
        Address of a dask.distributed scheduler to run the chunks on (connected and closed
        here), or a client connected by the caller (e.g. by
        :func:`cloc_cli.parallel.connect_scheduler`; left open).
    checkpoints : CheckpointStore, optional
        Where finished chunks are kept (e.g. :class:`cloc_cli.io.checkpoints.ChunkStore`);
        chunks it holds for the same sweep are not recomputed.
    progress : callable, optional
        ``progress(done_chunks, total_chunks)`` after each chunk.
    keep_landscape : bool, optional
        Keep the whole objective landscape (default: if at most ``LANDSCAPE_LIMIT``
        combinations).
    scheduler_timeout_s : float
        Bound (s) of every wait on the scheduler: connecting, and how long its cluster may
        have no worker before the sweep stops (:class:`cloc_cli.parallel.SchedulerError`;
        finished chunks are in ``checkpoints``, so a rerun resumes).

    Returns
    -------
    SweepResult
        Identical for any ``workers``/``scheduler`` and across resumes.
    """
    values = grid_values(step)
    top = check_top(top)
    plan = SweepPlan(model.n, values, chunk_size)
    keep = plan.total <= LANDSCAPE_LIMIT if keep_landscape is None else bool(keep_landscape)

    def decode(chunk: int, arrays: dict) -> ChunkResult:
        res = _chunk_from_arrays(chunk, arrays, keep, plan.chunk_range(chunk))
        if res is None:
            raise ValueError("arrays do not fit the sweep")
        return res

    run = run_chunks(_chunk_task, (model, plan, top, keep), plan.n_chunks, store=checkpoints,
                     key=None if checkpoints is None else checkpoint_key(model, plan, top, keep),
                     encode=_chunk_arrays, decode=decode, ranges=plan.chunk_range,
                     workers=workers, scheduler=scheduler,
                     scheduler_timeout_s=scheduler_timeout_s, progress=progress,
                     warm_up=lambda: evaluate(model, np.zeros((1, model.n))))
    return _reduce(model, plan, top, keep, run.results, run.resumed)


def _reduce(model, plan, top, keep, parts, resumed) -> SweepResult:
    values = plan.values
    index = np.concatenate([p.index for p in parts])
    obj = np.concatenate([p.objective for p in parts])
    order = np.lexsort((index, obj))[:top]
    if order.size == 0:
        raise SpecError("expected at least one combination with a valid DF in the band; found "
                        "none")
    gs = np.concatenate([p.gain_slope for p in parts])[order]
    ps = np.concatenate([p.phase_slope for p in parts])[order]
    land = None
    if keep:
        land = np.concatenate([p.landscape for p in parts]).reshape((values.size,) * plan.n)
    return SweepResult(values=values, gammas=plan.gammas(index[order]), objective=obj[order],
                       gain_slope=gs, phase_slope=ps, landscape=land, combinations=plan.total,
                       evaluations=plan.total * model.points, chunks=plan.n_chunks,
                       resumed_chunks=resumed)
