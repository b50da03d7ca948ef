"""``tune(...)``: everything ``cloc tune`` does, as one library call.

A CLOC tuning spec gives a :class:`TuneReport` (the ``A_rho`` sweep, refinement, family choice,
the stage checks of :mod:`cloc_cli.tuning.stage`); a spec with a ``design:`` section gives a
:class:`DesignReport` (the realisability-constrained design of
:mod:`cloc_cli.tuning.design`); a CgLp spec gives a :class:`CglpReport`. Each is a
:class:`cloc_cli.api.Result`: ``.save(out)`` writes ``OUT/tune/<name>/``, ``.plot()`` draws the
main figure, ``.rows()`` gives the main table.

Example
-------
>>> import cloc_cli
>>> report = cloc_cli.tune("configs/tuning/cloc_pi_1.yaml", step=0.05, workers=2)
>>> report.result.tuned_a_rho          # doctest: +SKIP
>>> report.save("results")             # doctest: +SKIP
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ..arguments import check_workers
from ..errors import ParameterError
from ._result import ArtifactMap, Result, csv, data, png, text

#: Default testbed of the stage checks when a tuning spec names no experiment.
DEFAULT_EXPERIMENT = Path(__file__).resolve().parents[2] / "configs" / "experiments" / \
    "spyder.yaml"


def _duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    if seconds < 2 * 86400:
        return f"{seconds / 3600:.1f} h"
    return f"{seconds / 86400:.1f} days"


# ----------------------------------------------------------------------------- results


@dataclass(repr=False)
class TuneReport(Result):
    """Result of :func:`tune` for a CLOC spec.

    Attributes
    ----------
    result : cloc_cli.tuning.run.TuneResult
        The computation's result (sweep, refinement, family, loops).
    stage : cloc_cli.tuning.stage.StageChecks or None
        What the sampled stage (experiment) says about the tuned controller.
    header : str
        Comment lines of ``tuned.yaml``.
    """

    command = "tune"
    result: object = None
    stage: object = None
    header: str = ""

    @property
    def name(self) -> str:
        return self.result.problem.name

    @property
    def main_table(self) -> str:  # files are under <name>/
        return f"{self.name}/best.csv"

    def artifacts(self) -> ArtifactMap:
        from ..io.formats import tune as fmt
        from ..plotting.tune import plot_df_vs_target, plot_landscape
        from ..tuning.run import df_comparison

        r, p = self.result, self.result.problem
        base = p.name
        m = ArtifactMap(f"tune {base}")
        m[f"{base}/best.csv"] = csv(fmt.best_columns(p.n, p.loop is not None), fmt.best_rows(r))
        m[f"{base}/summary.csv"] = csv(fmt.SUMMARY_COLUMNS,
                                       fmt.summary_rows(r, self.stage, self.warnings))
        if r.family is not None:
            m[f"{base}/family.csv"] = csv(fmt.family_columns(r), fmt.family_rows(r))
        m[f"{base}/landscape.npz"] = data(fmt.npz_bytes(fmt.landscape_arrays(r)))
        m[f"{base}/tuned.yaml"] = text(fmt.tuned_controller(p, r.tuned_a_rho, self.header))
        m[f"{base}/df_vs_target.png"] = png(lambda: plot_df_vs_target(
            df_comparison(r), title=f"{p.name}: tuned CLOC filter DF vs complex-order target"))
        m[f"{base}/landscape.png"] = png(lambda: plot_landscape(r))
        return m

    def plot(self, ax=None):
        from ..plotting.tune import plot_df_vs_target
        from ..tuning.run import df_comparison

        return plot_df_vs_target(df_comparison(self.result), axes=ax)

    def _repr_fields(self) -> str:
        g = ", ".join(f"{v:.4g}" for v in self.result.tuned_a_rho)
        return f"{self.name!r}, a_rho=[{g}], {len(self.warnings)} warnings"


@dataclass(repr=False)
class CglpReport(Result):
    """Result of :func:`tune` for a CgLp spec: ``design`` (CglpDesign) and every evaluated
    candidate (``design.candidates``)."""

    command = "tune"
    design: object = None
    problem: object = None
    header: str = ""

    @property
    def name(self) -> str:
        return self.problem.name

    @property
    def main_table(self) -> str:
        return f"{self.name}/cglp.csv"

    def artifacts(self) -> ArtifactMap:
        from ..io.formats import tune as fmt
        from ..plotting.tune import plot_cglp
        from ..tuning.cglp_design import cglp_curves

        base = self.name
        m = ArtifactMap(f"tune {base}")
        m[f"{base}/cglp.csv"] = csv(fmt.CGLP_COLUMNS, fmt.cglp_rows(self.design))
        m[f"{base}/tuned.yaml"] = text(fmt.cglp_controller(
            self.design, self.problem.description, self.header, self.problem.loop))
        m[f"{base}/cglp_df.png"] = png(lambda: plot_cglp(cglp_curves(self.design)))
        return m

    def plot(self, ax=None):
        from ..plotting.tune import plot_cglp
        from ..tuning.cglp_design import cglp_curves

        return plot_cglp(cglp_curves(self.design), ax=ax)

    def _repr_fields(self) -> str:
        d = self.design
        return f"{self.name!r}, gamma={d.gamma:.4g}, f_r={d.f_r_hz:.4g} Hz"


@dataclass(repr=False)
class DesignReport(Result):
    """Result of :func:`tune` for a spec with ``design:``: the front of candidates, the chosen
    complete controller (``tuned.yaml``) and the closed-loop simulations spent."""

    command = "tune"
    design: object = None
    tuned_yaml: str = ""

    @property
    def name(self) -> str:
        return self.design.problem.name

    @property
    def main_table(self) -> str:
        return f"{self.name}/front.csv"

    def artifacts(self) -> ArtifactMap:
        from ..io.formats import tune as fmt
        from ..plotting.tune import plot_front

        base = self.name
        m = ArtifactMap(f"tune {base}")
        m[f"{base}/front.csv"] = csv(fmt.FRONT_COLUMNS, fmt.front_rows(self.design))
        m[f"{base}/summary.csv"] = csv(fmt.SUMMARY_COLUMNS,
                                       fmt.design_summary_rows(self.design, self.warnings))
        m[f"{base}/tuned.yaml"] = text(self.tuned_yaml)
        m[f"{base}/front.png"] = png(lambda: plot_front(self.design))
        return m

    def plot(self, ax=None):
        from ..plotting.tune import plot_front

        return plot_front(self.design, axes=ax)

    def _repr_fields(self) -> str:
        d = self.design
        return (f"{self.name!r}, {len(d.candidates)} candidates, {d.simulations} closed-loop "
                f"simulations, realisable={d.chosen is not None and d.chosen.realisable}")


# ----------------------------------------------------------------------------- the function


def _load(spec):
    from ..io.specs import load_tuning_spec
    from ..tuning.problem import CglpProblem, ClocProblem

    if isinstance(spec, ClocProblem | CglpProblem):
        return spec, spec.name
    if isinstance(spec, str | os.PathLike):
        return load_tuning_spec(spec), str(spec)
    raise ParameterError("spec", f"expected a tuning spec path or a ClocProblem/CglpProblem; "
                         f"found {type(spec).__name__}")


def load_stage(problem, experiment=None):
    """The experiment the tuned controller will run on: ``experiment`` (an Experiment or a
    spec path), else the spec's ``experiment:``, else the default testbed. Returns
    ``(experiment, shown path or None, named)``: the path as the CSVs show it (str; relative
    to the working folder, the default relative to the project), ``named`` False for the
    default."""
    from ..io.specs import load_experiment

    if experiment is not None and not isinstance(experiment, str | os.PathLike):
        return experiment, None, True
    path = experiment if experiment is not None else getattr(problem, "experiment_path", None)
    named = path is not None
    if named:
        from ..io.artifacts import shown_path

        return load_experiment(Path(path)), shown_path(path), True
    # shown relative to the project (configs/experiments/...): the CSVs do not depend on where
    # the checkout is
    return (load_experiment(DEFAULT_EXPERIMENT),
            DEFAULT_EXPERIMENT.relative_to(DEFAULT_EXPERIMENT.parents[2]).as_posix(), False)


def tune(spec, *, step: float | None = None, points: int | None = None, top: int | None = None,
         workers: int | None = None, scheduler: str | None = None,
         scheduler_timeout_s: float = 10.0, yes: bool = False, experiment=None,
         stage_checks: bool = True, checkpoint_dir: str | Path | None = None,
         progress: Callable[[int, int], None] | None = None,
         log: Callable[[str], None] | None = None):
    """Tune a CLOC filter's ``A_rho`` (or design a CgLp, or run a realisability-constrained
    design), as ``cloc tune`` does.

    Parameters
    ----------
    spec : str, Path, ClocProblem or CglpProblem
        Tuning spec (YAML, ``kind: cloc`` or ``kind: cglp``) or a problem built in Python.
    step : float, optional
        Grid step of each ``gamma_i`` in ``-1:step:1``, in (0, 2] (``--step``; default: the
        spec's, else 0.05).
    points : int, optional
        Band frequencies of the slope objective (``--points``; default the spec's, else 21).
    top : int, optional
        Best points kept, refined and written (``--top``; default the spec's, else 5).
    workers : int, optional
        Local worker processes (``--workers``; default: all cores).
    scheduler : str, optional
        dask.distributed scheduler address (``--scheduler``).
    scheduler_timeout_s : float
        Seconds every wait on the scheduler may take (``--scheduler-timeout``).
    yes : bool
        Start a very large run (above ``LARGE_RUN_COMBINATIONS``) without refusing (``--yes``).
    experiment : str, Path or Experiment, optional
        The sampled stage of the checks (default: the spec's ``experiment:``, else the testbed
        ``configs/experiments/spyder.yaml``, said in the warnings).
    stage_checks : bool
        Run the stage checks (Nyquist, base linear loop, DF validity, command jump).
    checkpoint_dir : str or Path, optional
        Folder for finished chunks (an interrupted run resumes; cleared after success).
    progress : callable(done, total), optional
    log : callable(str), optional
        Receives one-line notes (the run's size before it starts, resumed chunks).

    Returns
    -------
    TuneReport, CglpReport or DesignReport
    """
    problem, shown = _load(spec)
    log = log or (lambda _msg: None)
    from ..tuning.problem import CglpProblem

    if isinstance(problem, CglpProblem):
        return _cglp(problem)
    if problem.design is not None:
        return _design(problem, workers, experiment, checkpoint_dir, progress, log)
    return _cloc(problem, shown, step, points, top, workers, scheduler, scheduler_timeout_s,
                 yes, experiment, stage_checks, checkpoint_dir, progress, log)


def _workers(workers) -> int:
    return os.cpu_count() or 1 if workers is None else check_workers(workers)


def _cloc(problem, shown, step, points, top, workers, scheduler, scheduler_timeout_s, yes,
          experiment, stage_checks, checkpoint_dir, progress, log) -> TuneReport:
    from ..io.checkpoints import ChunkStore
    from ..parallel import PoolError, SchedulerError, close_client, connect_scheduler
    from ..tuning.problem import check_points, check_step, check_top
    from ..tuning.run import estimate_run, tune_cloc

    step = check_step(problem.step if step is None else step, "step")
    points = check_points(problem.points if points is None else points, "points")
    top = check_top(problem.top if top is None else top, "top")
    workers = _workers(workers)
    stage = None
    if stage_checks:  # spec problems of the experiment before any work
        stage_exp = load_stage(problem, experiment)
    # the scheduler is asked first (bounded): a bad address is one line before any work
    client = connect_scheduler(scheduler, scheduler_timeout_s) if scheduler is not None else None
    try:
        est = estimate_run(problem, step, points, workers)
        size = (f"{est.combinations:,} combinations x {points} frequencies = "
                f"{est.evaluations:,} DF evaluations in {est.chunks:,} chunks, estimated "
                f"{_duration(est.seconds)} on {workers} worker(s)")
        if est.large and not yes:
            raise ParameterError("yes", f"this is a very large run: {size}; pass --yes "
                                 "(yes=True) to start it")
        log(f"cloc tune {problem.name}: {size}")
        store = ChunkStore(Path(checkpoint_dir)) if checkpoint_dir is not None else None
        try:
            result = tune_cloc(problem, step=step, points=points, top=top, workers=workers,
                               scheduler=client, checkpoints=store, progress=progress,
                               scheduler_timeout_s=scheduler_timeout_s)
        except (SchedulerError, PoolError) as err:
            ckpt = Path(checkpoint_dir) if checkpoint_dir is not None else None
            kept = len(list(ckpt.glob("chunk_*.npz"))) if ckpt is not None and ckpt.is_dir() \
                else 0
            if kept:
                err.detail = (f"{err.detail}; {kept} finished chunks are kept in {ckpt}: a "
                              "rerun resumes from them")
            raise err from None
    finally:
        if client is not None:
            close_client(client, scheduler_timeout_s)
    if result.sweep.resumed_chunks:
        log(f"resumed {result.sweep.resumed_chunks} of {result.sweep.chunks} chunks from "
            f"{checkpoint_dir}")
    warnings = list(result.warnings)
    if stage_checks:
        from ..tuning.stage import stage_checks as run_checks

        exp, path, named = stage_exp
        stage = run_checks(problem, result.tuned_a_rho, exp, path, named)
        warnings += list(stage.warnings)
    warnings += _edge_warnings(result)
    tuned = result.tuned
    header = (f"# Tuned by `cloc tune {shown}` (step {step:g}, {points} frequencies, top {top}).\n"
              f"# Objective: {problem.slope_objective(points).describe()}.\n"
              f"# a_rho = the {tuned.source} point ({result.choice}), objective J = "
              f"{tuned.objective:.6g} (see docs/tune.md).\n")
    report = TuneReport(result=result, stage=stage, header=header, warnings=warnings)
    if store is not None:
        store.clear()
    return report


def _edge_warnings(result) -> list[str]:
    """A tuned ``gamma_i`` on a bound of ``[-1, 1]`` (issue 19 item 8, CLOC grids)."""
    out = []
    for i, g in enumerate(result.tuned_a_rho):
        if abs(abs(g) - 1.0) < 1e-9:
            out.append(f"the tuned gamma_{i + 1} = {g:g} sits on a bound of the range [-1, 1]: "
                       "the optimum may lie outside it (at |gamma| = 1 the reset does nothing "
                       "or flips the state)")
    return out


def _cglp(problem) -> CglpReport:
    from ..tuning.cglp_design import design_cglp

    design = design_cglp(problem)
    warnings = list(design.warnings)
    if design.gamma < -0.9:
        warnings.insert(0, f"gamma = {design.gamma:.4g} is close to -1: the DF gain grows "
                        "without bound there")
    header = f"# Designed by `cloc tune` ({design.mode} mode, see docs/tune.md).\n"
    return CglpReport(design=design, problem=problem, header=header, warnings=warnings)


def _design(problem, workers, experiment, checkpoint_dir, progress, log) -> DesignReport:
    from ..io.formats.tune import designed_controller
    from ..io.specs import load_yaml
    from ..tuning.design import design_cloc

    exp, path, named = load_stage(problem, experiment)
    workers = _workers(workers)
    store = None
    if checkpoint_dir is not None:
        from ..io.checkpoints import ChunkStore

        store = ChunkStore(Path(checkpoint_dir))
    result = design_cloc(problem, exp, workers=workers, checkpoints=store, progress=progress,
                         log=log, experiment_named=named,
                         experiment_file=None if path is None else str(path))
    controller_data = None
    if problem.controller_path is not None:
        controller_data = load_yaml(problem.controller_path)
    text_ = designed_controller(result, controller_data)
    if store is not None:
        store.clear()
    return DesignReport(design=result, tuned_yaml=text_, warnings=list(result.warnings))
