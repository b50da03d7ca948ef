"""Evaluating a campaign: designs on the model, Table II per task, chunks on the one runner.

A run has two phases on the same engine: every controller the remaining chunks need is
compiled once (its gain solved on the model), then the chunks run with the compiled systems
shipped to every worker; a controller's design figures (its loop summary, the costly part) are
computed in the chunk of its nominal task, so they run in parallel with the Table II runs.
Every task's Table II runs go through :func:`cloc_cli.simulation.table2.table2` (sample 0 is
exactly ``cloc table2``); chunks are mapped by :func:`cloc_cli.parallel.run_chunks` (pool or
dask, checkpointed, resumable; ``scheduler_timeout_s`` bounds every wait; a damaged stored
chunk is recomputed with a warning). A design or a run whose numbers are not finite (a variant
with a corner at 1e-300 Hz, a perturbation that makes the sampled plant overflow) is one
:class:`SpecError` naming the spec key, never a ``LinAlgError`` from a pool worker.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ...errors import ClocError, SpecError
from ..table2 import TABLE2_COLUMNS, TABLE2_REFERENCES, TABLE2_SOURCES, table2, table2_references
from .build import DESIGN_FIELDS, RUN_FIELDS, STATUS_CODES, Campaign

_DESIGNED: dict = {}
_REFS: dict = {}


def _numeric_failure(err: BaseException) -> bool:
    """A numerical breakdown (overflow to inf/NaN inside numpy/scipy), not a cloc error."""
    if isinstance(err, ClocError):
        return False
    if isinstance(err, np.linalg.LinAlgError | ArithmeticError):
        return True
    return isinstance(err, ValueError) and ("inf" in str(err) or "NaN" in str(err))


def _finite_system(system) -> bool:
    return all(np.all(np.isfinite(np.asarray(getattr(system, k), dtype=float)))
               for k in ("A", "B", "C", "D"))


def _fail(entry, err: BaseException) -> SpecError:
    return SpecError(f"expected a finite design of controller {entry.label!r} on the model; "
                     f"found non-finite values ({str(err)[:120]})",
                     file=entry.controller.source, key_path=entry.key_path)


def _model(campaign: Campaign, entry):
    return campaign.experiment.model if campaign.experiment.model is not None \
        else entry.controller.plant


def _compiled(campaign: Campaign, c: int):
    """``(system, model, kp)``: controller ``c`` compiled with its gain on the design model
    (cached per process; cheap next to the Table II runs)."""
    key = (campaign.key or id(campaign), c)
    if key not in _DESIGNED:
        entry = campaign.controllers[c]
        model = _model(campaign, entry)
        try:
            with np.errstate(all="ignore"):
                shape = entry.controller.shape()
                kp = entry.controller.gain(model, shape)
                system = shape.scaled(kp)
                if not (np.isfinite(kp) and _finite_system(system)):
                    raise FloatingPointError(f"kp {kp:g}" if not np.isfinite(kp) else
                                             "its state-space matrices")
        except Exception as err:
            if not _numeric_failure(err):
                raise
            raise _fail(entry, err) from None
        if len(_DESIGNED) > 4096:
            _DESIGNED.clear()
        _DESIGNED[key] = (system, model, kp)
    return _DESIGNED[key]


def _design_figures(campaign: Campaign, c: int) -> np.ndarray:
    """The design figures (:data:`DESIGN_FIELDS`; NaN where undefined) of controller ``c`` on
    the model: its loop summary (the costly part of a design: computed once, in the chunk that
    holds the controller's nominal task, so that designs run in parallel with the runs)."""
    from ...analysis.loop import loop_summary
    from ...model.closedloop import close_loop

    system, model, kp = _compiled(campaign, c)
    entry = campaign.controllers[c]
    try:
        with np.errstate(all="ignore"):
            summ = loop_summary(entry.label, system, model, kp)
            stable = close_loop(model, system).base_linear_stable
    except Exception as err:
        if not _numeric_failure(err):
            raise
        raise _fail(entry, err) from None
    design = np.array([getattr(summ, f) if f != "base_linear_stable" else float(stable)
                       for f in DESIGN_FIELDS], dtype=float)
    return np.where([v is None for v in design], np.nan, design).astype(float)


def _references(campaign: Campaign):
    key = campaign.key or id(campaign)
    if key not in _REFS:
        _REFS.clear()
        _REFS[key] = (table2_references(campaign.experiment), {})
    return _REFS[key]


def clear_caches() -> None:
    """Forget the designs and references cached in this process (benchmarks, tests)."""
    _DESIGNED.clear()
    _REFS.clear()


def evaluate_task(campaign: Campaign, t: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Table II of task ``t``: ``(runs (4, len(RUN_FIELDS)), status (4,), design)``; the design
    figures only in the controller's nominal task (sample 0; NaN in the others)."""
    from dataclasses import replace

    from .samples import sample_plant

    c, s = campaign.task(t)
    system, model, _ = _compiled(campaign, c)
    design = _design_figures(campaign, c) if s == 0 else np.full(len(DESIGN_FIELDS), np.nan)
    sample = campaign.samples[s]
    exp = campaign.experiment
    truth = sample_plant(exp.truth, sample)
    exp_s = exp if sample.delay_samples == exp.delay else replace(exp,
                                                                  delay=sample.delay_samples)
    refs, ff = _references(campaign)
    entry = campaign.controllers[c]
    try:
        result = table2([(entry.label, entry.label, system, model)], exp_s, sample.noise_seed,
                        truth=truth, model=model, references=refs, feedforward=ff)
    except Exception as err:
        if not _numeric_failure(err):
            raise
        raise SpecError(f"expected finite runs; controller {entry.label!r} on plant sample "
                        f"{s} gives non-finite values ({str(err)[:120]})",
                        key_path="perturbations" if s else entry.key_path) from None
    runs = np.full((len(TABLE2_REFERENCES), len(RUN_FIELDS)), np.nan)
    status = np.zeros(len(TABLE2_REFERENCES), dtype=np.int8)
    for i, key in enumerate(TABLE2_REFERENCES):
        m = result.runs[key][0].metrics
        row = m.row()
        for j, f in enumerate(RUN_FIELDS):
            v = row[f]
            runs[i, j] = np.nan if v is None else float(v)
        status[i] = STATUS_CODES.index(m.status)
    return runs, status, design


def compile_one(campaign: Campaign, c: int):
    """``(system, model, kp)`` of controller ``c`` (a module-level function for the
    compile phase of :func:`run_campaign`)."""
    from .._blas import single_blas_thread

    with single_blas_thread():
        return _compiled(campaign, c)


#: up to this many controllers are compiled in this process before the pool forks (cheap:
#: about 15 ms each); more (variant grids) are compiled on the engine, in parallel
SERIAL_COMPILE_LIMIT = 64


def _compile_phase(campaign: Campaign, todo: list[int], mapper) -> tuple[dict]:
    """Compile every controller the chunks ``todo`` need, once each; the compiled systems go
    to every worker with the chunks (the design figures are computed in the chunks)."""
    needed = sorted({campaign.task(t)[0] for chunk in todo
                     for t in range(*campaign.chunk_range(chunk))})
    if len(needed) <= SERIAL_COMPILE_LIMIT:
        return ({c: compile_one(campaign, c) for c in needed},)
    return (dict(mapper(compile_one, (campaign,), needed)),)


def campaign_chunk(campaign: Campaign, compiled: dict, chunk: int) -> dict:
    """Evaluate one chunk (a module-level function for :func:`cloc_cli.parallel.run_chunks`):
    arrays ``runs``, ``status``, ``design`` and ``tasks`` (the task indices). ``compiled``
    maps controller index to its ``(system, model, kp)`` (from the compile phase)."""
    from .._blas import single_blas_thread

    base = campaign.key or id(campaign)
    for c, d in compiled.items():
        _DESIGNED.setdefault((base, c), d)
    lo, hi = campaign.chunk_range(chunk)
    with single_blas_thread():
        parts = [evaluate_task(campaign, t) for t in range(lo, hi)]
    return {"runs": np.stack([p[0] for p in parts]),
            "status": np.stack([p[1] for p in parts]),
            "design": np.stack([p[2] for p in parts]),
            "tasks": np.arange(lo, hi, dtype=np.int64)}


def _decoder(campaign: Campaign) -> Callable[[int, dict], dict]:
    def decode(chunk: int, arrays: dict) -> dict:
        """The stored arrays when they fit ``chunk`` (names, task range, shapes, dtypes)."""
        lo, hi = campaign.chunk_range(chunk)
        n = hi - lo
        shapes = {"runs": (n, len(TABLE2_REFERENCES), len(RUN_FIELDS)),
                  "status": (n, len(TABLE2_REFERENCES)), "design": (n, len(DESIGN_FIELDS)),
                  "tasks": (n,)}
        for name, shape in shapes.items():
            if name not in arrays:
                raise ValueError(f"no {name!r} array")
            if arrays[name].shape != shape:
                raise ValueError(f"{name} of shape {arrays[name].shape}, not {shape}")
        if not np.array_equal(arrays["tasks"], np.arange(lo, hi)):
            raise ValueError(f"holds other tasks than {lo}..{hi - 1}")
        if arrays["status"].dtype.kind not in "iu" or arrays["runs"].dtype.kind != "f":
            raise ValueError("arrays of the wrong type")
        return {k: arrays[k] for k in shapes}
    return decode


@dataclass(frozen=True)
class CampaignRuns:
    """All tasks of a campaign (the computation's result; :class:`cloc_cli.api.campaign.
    CampaignResult` wraps it with the rank statistics and the files).

    Attributes
    ----------
    campaign : Campaign
    runs : ndarray, shape (n_controllers, n_samples, 4, len(RUN_FIELDS))
        Per-run metrics (:data:`RUN_FIELDS`), references in :data:`TABLE2_REFERENCES` order.
    status : ndarray of int8, shape (n_controllers, n_samples, 4)
        Index into :data:`STATUS_CODES`.
    design : ndarray, shape (n_controllers, len(DESIGN_FIELDS))
        Design figures on the model (:data:`DESIGN_FIELDS`; NaN where undefined).
    resumed_chunks : int
    warnings : tuple of str
        Stored chunks that were not used (recomputed), one sentence each.
    """

    campaign: Campaign
    runs: np.ndarray
    status: np.ndarray
    design: np.ndarray
    resumed_chunks: int = 0
    warnings: tuple[str, ...] = ()

    def table2(self) -> np.ndarray:
        """Table II values, shape (n_controllers, n_samples, 7) (nm; NaN where diverged)."""
        out = np.full(self.runs.shape[:2] + (len(TABLE2_COLUMNS),), np.nan)
        col = {"rms": RUN_FIELDS.index("rms_error_nm"), "max": RUN_FIELDS.index("max_error_nm")}
        ref_index = {k: i for i, k in enumerate(TABLE2_REFERENCES)}
        for j, name in enumerate(TABLE2_COLUMNS):
            key, metric = TABLE2_SOURCES[name]
            out[:, :, j] = self.runs[:, :, ref_index[key], col[metric]]
        return out

    @property
    def ranked(self) -> np.ndarray:
        """Indices of the ranked controllers."""
        return np.array([i for i, e in enumerate(self.campaign.controllers) if e.ranked],
                        dtype=int)

    def rank_statistics(self):
        """:func:`cloc_cli.simulation.campaign.ranks.rank_statistics` of these runs."""
        from .ranks import rank_statistics

        return rank_statistics(self)


ProgressFn = Callable[[int, int], None]


def run_campaign(campaign: Campaign, workers: int = 1, scheduler=None, checkpoints=None,
                 progress: ProgressFn | None = None, scheduler_timeout_s: float | None = None,
                 warn: bool = True) -> CampaignRuns:
    """Evaluate every task of ``campaign``.

    Parameters
    ----------
    campaign : Campaign
    workers : int
        Local processes (1 = in this process). Ignored when ``scheduler`` is given.
    scheduler : str or distributed.Client, optional
        Address of a dask.distributed scheduler (connected and closed here), or a client.
    checkpoints : store, optional
        A :class:`cloc_cli.io.checkpoints.ChunkStore`-like store; chunks it holds for the same
        campaign are not recomputed (a damaged one is recomputed, with a warning).
    progress : callable, optional
        ``progress(done_chunks, total_chunks)``.
    scheduler_timeout_s : float, optional
        Bound (s) of every wait on the scheduler (default
        :data:`cloc_cli.parallel.DEFAULT_TIMEOUT_S`).
    warn : bool
        Also issue the damaged-chunk sentences as :class:`~cloc_cli.errors.ClocWarning`
        (they are in :attr:`CampaignRuns.warnings` either way).

    Returns
    -------
    CampaignRuns
        Identical for any ``workers``/``scheduler`` and across resumes.
    """
    from ...parallel import DEFAULT_TIMEOUT_S, run_chunks

    timeout = DEFAULT_TIMEOUT_S if scheduler_timeout_s is None else scheduler_timeout_s
    run = run_chunks(campaign_chunk, (campaign,), campaign.n_chunks, store=checkpoints,
                     key=None if checkpoints is None else (campaign.key or _key(campaign)),
                     encode=dict, decode=_decoder(campaign), ranges=campaign.chunk_range,
                     workers=workers, scheduler=scheduler, scheduler_timeout_s=timeout,
                     progress=progress, warm_up=lambda: _prepare(campaign),
                     prepare=lambda todo, mapper: _compile_phase(campaign, todo, mapper),
                     warn=warn)
    n_c, n_s = len(campaign.controllers), len(campaign.samples)
    runs = np.concatenate([r["runs"] for r in run.results])
    status = np.concatenate([r["status"] for r in run.results])
    design_rows = np.concatenate([r["design"] for r in run.results])
    runs = runs.reshape(n_c, n_s, *runs.shape[1:])
    status = status.reshape(n_c, n_s, status.shape[1])
    design = design_rows.reshape(n_c, n_s, -1)[:, 0, :]
    return CampaignRuns(campaign, runs, status, design, run.resumed, run.warnings)


def _key(campaign: Campaign) -> str:
    from .build import checkpoint_key

    return checkpoint_key(campaign)


def _prepare(campaign: Campaign) -> None:
    """Before forking the chunks' pool: load the kernel, sample the references and compute the
    feedforward of every design model (the workers inherit all three instead of each
    computing the feedforward again: 40 ms of each worker's first chunk on the paper
    campaign; the designs come from the design phase)."""
    from .._blas import single_blas_thread
    from ..runs import cached_feedforward

    warm_up()
    with single_blas_thread():
        refs, ff = _references(campaign)
        for entry in campaign.controllers:
            for k in TABLE2_REFERENCES:
                try:
                    cached_feedforward(ff, _model(campaign, entry), campaign.experiment, refs, k)
                except Exception:  # noqa: BLE001 - left to the task, which reports it as before
                    pass


def warm_up() -> None:
    """Compile / load the numba kernel once before forking a pool."""
    from ..discrete import DiscreteLoop
    from ..loop import LoopOptions, simulate

    z = np.zeros
    loop = DiscreteLoop(1e-4, z((1, 1)), z(1), z(1), z((1, 1)), z(1), z(1), 0.0, 0, z((1, 1)),
                        z(1), False)
    simulate(loop, z(4), options=LoopOptions())
