"""``cloc campaign`` as a library function: :func:`campaign` returns a :class:`CampaignResult`.

>>> import cloc_cli
>>> res = cloc_cli.campaign("configs/campaigns/table2_robustness.yaml", samples=2,
...                         workers=1)                                       # doctest: +SKIP
>>> res.rows("kendall_tau.csv")                                              # doctest: +SKIP
>>> res.save("results")       # results/campaign/table2-robustness/*.csv, *.png  # doctest: +SKIP

Any controller list and any experiment can be given (``controllers=``, ``experiment=``): they
replace the spec's, keeping its perturbations and variant grids; each controller is compared
with the paper's Table II row its name is or starts with (``"CLOC-PI 1 designed"`` with
``"CLOC-PI 1"``), Kendall tau per column by the one rule of
:mod:`cloc_cli.simulation.ranking`.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..arguments import check_seed, check_workers
from ..errors import ParameterError
from ..parallel import DEFAULT_TIMEOUT_S, check_scheduler_timeout
from ._result import ArtifactMap, Result, csv, png

#: Largest number of plant samples (the spec's bound too).
MAX_SAMPLES = 100000
_CONFIGS = Path(__file__).resolve().parents[2] / "configs"
#: The paper's five controllers (the default when neither the spec nor the caller lists any).
PAPER_SPECS = tuple(_CONFIGS / "controllers" / f"{n}.yaml"
                    for n in ("pid", "cglp_pid", "cglp_pi", "cloc_pi_1", "cloc_pi_2"))


@dataclass(repr=False)
class CampaignResult(Result):
    """What ``cloc campaign`` computes and writes.

    Attributes
    ----------
    campaign : cloc_cli.simulation.campaign.Campaign
        The campaign run (controllers, plant samples, experiment).
    runs : cloc_cli.simulation.campaign.CampaignRuns
        Every task's metrics: ``runs.runs`` (n_controllers, n_samples, 4, fields),
        ``runs.status``, ``runs.design``, ``runs.table2()`` (n_controllers, n_samples, 7) nm.
    stats : cloc_cli.simulation.campaign.RankStatistics
        ``p_first``, ``mean_rank`` (n_ranked, 7), ``tau`` (n_samples, 7) against the paper.
    limit : float or None
        The actuator limit (command units) the variants' "never clipped" is judged against.
    checkpoints : ChunkStore or None
        The store that served the run; :meth:`save` clears it after writing.
    """

    command = "campaign"

    campaign: Any = None
    runs: Any = None
    stats: Any = None
    limit: float | None = None
    checkpoints: Any = field(default=None, compare=False)

    @property
    def name(self) -> str:
        return self.campaign.name

    @property
    def main_table(self) -> str:  # type: ignore[override]
        return f"{self.name}/kendall_tau.csv"

    @property
    def resumed_chunks(self) -> int:
        return self.runs.resumed_chunks

    def _table(self, table: str | None) -> str | None:
        return f"{self.name}/{table}" if table is not None and "/" not in table else table

    def rows(self, table: str | None = None) -> list[dict]:
        """Rows of ``table`` (``"kendall_tau.csv"`` or ``"<name>/kendall_tau.csv"``; default
        the Kendall tau table)."""
        return super().rows(self._table(table))

    def to_pandas(self, table: str | None = None):
        """``table`` (as in :meth:`rows`) as a ``pandas.DataFrame``."""
        return super().to_pandas(self._table(table))

    def kp_rows(self) -> list[dict]:
        """Per controller (campaign order): ``kp_unit`` and ``kp_source`` of the K_p it was
        designed with on the experiment's model (``kp`` itself is a design figure)."""
        out, exp = [], self.campaign.experiment
        for e in self.campaign.controllers:
            # the plant the campaign designs on (simulation.campaign.evaluate)
            model = exp.model if exp.model is not None else e.controller.plant
            out.append({"kp_unit": model.controller_unit if model is not None else "",
                        "kp_source": e.controller.kp_source(model)})
        return out

    def kp_lines(self) -> list[str]:
        """One printed line per listed (ranked) controller: its K_p and where it came from."""
        from ..io.formats.kp import kp_lines

        ranked = {e.label for e in self.campaign.controllers if e.ranked}
        return kp_lines((r["controller"], r) for r in self.rows("variants.csv")
                        if r["controller"] in ranked and r["kp"] is not None)

    def artifacts(self) -> ArtifactMap:
        from ..io.formats import campaign as fmt
        from ..io.formats.kp import add_kp, with_kp

        r, stats, base = self.runs, self.stats, self.name
        out = ArtifactMap(f"cloc campaign {base}")
        out[f"{base}/samples.csv"] = csv(fmt.SAMPLE_COLUMNS, fmt.sample_rows(r))
        out[f"{base}/metrics.csv"] = csv(fmt.METRIC_COLUMNS, fmt.metrics_rows(r))
        out[f"{base}/table2.csv"] = csv(fmt.TABLE2_ROW_COLUMNS, fmt.table2_rows(r))
        out[f"{base}/ranks.csv"] = csv(fmt.RANK_COLUMNS, fmt.rank_rows(r, stats))
        out[f"{base}/kendall_tau.csv"] = csv(fmt.TAU_COLUMNS, fmt.tau_rows(stats))
        out[f"{base}/variants.csv"] = csv(with_kp(fmt.VARIANT_COLUMNS), add_kp(
            fmt.variant_rows(r, self.limit), self.kp_rows()))
        out[f"{base}/vs_paper.csv"] = csv(fmt.VS_PAPER_COLUMNS, fmt.vs_paper_rows(r, stats))
        out[f"{base}/kendall_tau_nominal.csv"] = csv(fmt.NOMINAL_TAU_COLUMNS,
                                                     fmt.nominal_tau_rows(r, stats))
        out[f"{base}/distributions.png"] = png(self._distributions)
        out[f"{base}/ranks.png"] = png(self._ranks)
        return out

    def _distributions(self, axes=None):
        from ..plotting.campaign import plot_distributions

        c = self.campaign
        return plot_distributions(self.runs, axes=axes, title=(
            f"Campaign {c.name}: Table II over {len(c.samples)} plant samples "
            f"({c.experiment.name})"))

    def _ranks(self, axes=None):
        from ..plotting.campaign import plot_ranks

        return plot_ranks(self.stats, axes=axes, title=f"Campaign {self.name}: rank "
                          "statistics against the paper's Table II")

    def plot(self, ax=None):
        """Kendall tau against the paper per Table II column over the plant samples (on
        ``ax`` when given); the full figures are :meth:`figures`."""
        from ..plotting.campaign import plot_tau

        return plot_tau(self.stats, ax=ax)

    def save(self, out: str | Path = "results", *, figures: bool = True) -> list[Path]:
        """Write every artifact under ``out/campaign/<name>/`` (staged: all or none), then
        remove the checkpoint chunks that served this run."""
        paths = super().save(out, figures=figures)
        if self.checkpoints is not None:
            self.checkpoints.clear()
        return paths

    def _repr_fields(self) -> str:
        c = self.campaign
        return (f"{c.name!r}, {len(c.controllers)} controllers x {len(c.samples)} samples, "
                f"{self.runs.resumed_chunks} chunks resumed")


def _check_samples(samples) -> int | None:
    if samples is None:
        return None
    if isinstance(samples, bool) or not isinstance(samples, int) \
            or not 1 <= samples <= MAX_SAMPLES:
        raise ParameterError("samples", f"expected an integer from 1 to {MAX_SAMPLES}; found "
                             f"{samples!r}")
    return int(samples)


def check_arguments(*, workers=None, samples=None, seed=None,
                    scheduler_timeout_s=DEFAULT_TIMEOUT_S) -> dict:
    """The run arguments of :func:`campaign`, checked (before any spec is read): ``workers``
    (None: all cores), ``samples``, ``seed``, ``scheduler_timeout_s``.

    Raises
    ------
    ParameterError
        Naming the first argument that is out of its range.
    """
    return {"workers": check_workers(os.cpu_count() or 1 if workers is None else workers),
            "samples": _check_samples(samples),
            "seed": None if seed is None else check_seed(seed),
            "scheduler_timeout_s": check_scheduler_timeout(scheduler_timeout_s)}


def _experiment(experiment):
    from ..io.specs import load_experiment

    if isinstance(experiment, str | os.PathLike):
        return load_experiment(Path(experiment))
    if not hasattr(experiment, "references"):
        raise ParameterError("experiment", f"expected an experiment spec path or Experiment; "
                             f"found {type(experiment).__name__}")
    return experiment


def _controllers(controllers, experiment, resolve_kp: bool = False) -> list:
    from ..io.loops import load_loops

    if isinstance(controllers, str | os.PathLike) or not isinstance(controllers, Sequence):
        raise ParameterError("controllers", "expected a list of controller spec paths or "
                             f"Controller objects; found {type(controllers).__name__}")
    return [c for _, c, _ in load_loops(controllers, experiment.model, resolve_kp=resolve_kp,
                                        argument="controllers")]


def load(spec=None, *, controllers=None, experiment=None, samples: int | None = None,
         seed: int | None = None, resolve_kp: bool = False):
    """The :class:`~cloc_cli.simulation.campaign.Campaign` :func:`campaign` runs (arguments as
    there), without running it."""
    import dataclasses

    from ..io.specs import load_campaign
    from ..simulation.campaign import Campaign, CampaignFile, build_campaign, with_resolve_kp_line

    samples = _check_samples(samples)
    seed = None if seed is None else check_seed(seed)
    if spec is None and (experiment is None or controllers is None):
        raise ParameterError("spec", "expected a campaign spec, or an experiment and "
                             "controllers; found neither")
    if isinstance(spec, Campaign):
        camp = spec
    elif spec is not None:
        camp = load_campaign(Path(spec), default_controllers=PAPER_SPECS, samples=samples,
                             resolve_kp=resolve_kp)
        samples = None  # applied by the loader (as the CLI always did)
    else:
        camp = None
    # a built campaign re-solves its controllers' kp: auto here (a spec file's: when loaded)
    rebuild = resolve_kp and isinstance(spec, Campaign)
    if camp is not None and samples is None and seed is None and controllers is None \
            and experiment is None and not rebuild:
        return camp
    exp = _experiment(experiment) if experiment is not None else camp.experiment
    file = camp.spec if camp is not None and camp.spec is not None else CampaignFile(
        experiment=str(getattr(exp, "source", "") or exp.name), samples=1)
    updates = {k: v for k, v in (("samples", samples), ("seed", seed)) if v is not None}
    file = file.model_copy(update=updates)
    if controllers is not None:
        ctrls = _controllers(controllers, exp, resolve_kp)
    else:
        ctrls = [e.controller for e in camp.controllers if e.ranked]
    bases = list(camp.bases) if camp is not None else []
    if rebuild:
        ctrls, bases = ([dataclasses.replace(c, resolve_kp=True) for c in cs]
                        for cs in (ctrls, bases))
    if camp is None:
        file = file.model_copy(update={"variants": []})
    text = (camp.spec_text if camp is not None else "") + "".join(
        f"\n# {k} overridden: {v}\n" for k, v in updates.items())
    if controllers is not None:
        text += "\n# controllers overridden: " + ", ".join(c.name for c in ctrls) + "\n"
    if experiment is not None:
        text += f"\n# experiment overridden: {exp.name}\n"
    if resolve_kp:  # part of the checkpoint key
        text = with_resolve_kp_line(text)
    name = camp.name if camp is not None else "campaign"
    return build_campaign(file, name, exp, ctrls, bases, spec_text=text)


def campaign(spec=None, *, controllers: Sequence | None = None, experiment=None,
             samples: int | None = None, seed: int | None = None, workers: int | None = None,
             scheduler=None, scheduler_timeout_s: float = DEFAULT_TIMEOUT_S,
             checkpoint_dir: str | Path | None = None,
             progress: Callable[[int, int], None] | None = None,
             log: Callable[[str], None] | None = None,
             resolve_kp: bool = False) -> CampaignResult:
    """Table II over a family of plants and controllers; rank statistics against the paper.

    Parameters
    ----------
    spec : path or Campaign, optional
        Campaign spec (``SPEC``; see configs/campaigns/) or a built campaign. Without it,
        ``experiment`` and ``controllers`` make a campaign of the nominal plant.
    controllers : sequence of (path or Controller), optional
        Replace the spec's listed controllers (``--controller``); its variant grids stay.
    experiment : path or Experiment, optional
        Replace the spec's experiment (``--experiment``), e.g. the disturbance testbed.
    resolve_kp : bool
        Re-solve ``kp: auto`` on the experiment's model (``--resolve-kp``); by default each
        controller keeps the K_p solved on its spec's own plant (variants.csv: ``kp``,
        ``kp_unit``, ``kp_source``).
    samples : int, optional
        Plant samples (``--samples``, 1 to 100000; default: the spec's); sample 0 is the
        unperturbed plant.
    seed : int, optional
        Seed of the plant draws (``--seed``; default: the spec's).
    workers : int, optional
        Local worker processes (``--workers``; default: all cores).
    scheduler : str or distributed.Client, optional
        dask.distributed scheduler address (``--scheduler``): runs the chunks there.
    scheduler_timeout_s : float
        Bound (s) of every wait on the scheduler (``--scheduler-timeout``).
    checkpoint_dir : path, optional
        Keep finished chunks there (the CLI: ``OUT/campaign/NAME/checkpoint/``); a rerun
        resumes from them; :meth:`CampaignResult.save` removes them.
    progress : callable(done, total), optional
        Called after the store is read and after every chunk.
    log : callable(str), optional
        Receives the one-line description of the work before it starts.

    Returns
    -------
    CampaignResult
        ``.save(out)`` writes ``OUT/campaign/NAME/``: samples.csv, metrics.csv, table2.csv,
        ranks.csv, kendall_tau.csv, variants.csv, vs_paper.csv (each controller's paper and
        nominal values and ranks per column), kendall_tau_nominal.csv (tau per column on the
        nominal plant, as ``cloc table2``), distributions.png, ranks.png.
    """
    from ..simulation.campaign import run_campaign

    args = check_arguments(workers=workers, samples=samples, seed=seed,
                           scheduler_timeout_s=scheduler_timeout_s)
    workers, timeout = args["workers"], args["scheduler_timeout_s"]
    camp = load(spec, controllers=controllers, experiment=experiment, samples=samples,
                seed=seed, resolve_kp=resolve_kp)
    if log is not None:
        log(f"cloc campaign {camp.name}: {len(camp.controllers)} controllers x "
            f"{len(camp.samples)} plant samples = {camp.n_tasks} Table II evaluations in "
            f"{camp.n_chunks} chunks on {workers if scheduler is None else 'dask'} worker(s)")
    store = None
    if checkpoint_dir is not None:
        from ..io.checkpoints import ChunkStore

        store = ChunkStore(Path(checkpoint_dir))
    runs = run_campaign(camp, workers=workers, scheduler=scheduler, checkpoints=store,
                        progress=progress, scheduler_timeout_s=timeout, warn=False)
    sat = camp.experiment.options.saturation
    limit = None if sat is None else max(abs(sat[0]), abs(sat[1]))
    return CampaignResult(campaign=camp, runs=runs, stats=runs.rank_statistics(), limit=limit,
                          checkpoints=store, warnings=list(runs.warnings))


__all__ = ["CampaignResult", "PAPER_SPECS", "campaign", "check_arguments", "load"]
