"""``cloc campaign``: Table II over seeded plant perturbations and controller variant grids."""

from __future__ import annotations

import functools
from pathlib import Path

import typer

from ._common import DEFAULT_OUT, handle_errors, print_table, progress_bar, warn
from ._interrupt import check_interrupt, interrupt_guard
from ._kp import RESOLVE_KP_OPTION, echo_kp


def campaign(
    spec: Path = typer.Argument(..., help="Campaign spec (YAML; see configs/campaigns/)."),
    controller: list[Path] = typer.Option(None, "--controller", help="Controller spec "
                                          "replacing the spec's list (repeat for several); a "
                                          "name starting with a paper row's is ranked "
                                          "against it."),
    experiment: Path | None = typer.Option(None, "--experiment", help="Experiment spec "
                                           "replacing the campaign's (e.g. a disturbance "
                                           "testbed)."),
    resolve_kp: bool = RESOLVE_KP_OPTION,
    samples: int | None = typer.Option(None, "--samples", help="Plant samples (default: the "
                                       "spec's); sample 0 is the unperturbed testbed."),
    seed: int | None = typer.Option(None, "--seed", help="Seed of the plant draws (default: "
                                    "the spec's)."),
    workers: int | None = typer.Option(None, "--workers", help="Local worker processes "
                                       "(default: all cores)."),
    scheduler: str | None = typer.Option(None, "--scheduler", help="dask.distributed scheduler "
                                         "address; runs the chunks there instead."),
    scheduler_timeout: float = typer.Option(10.0, "--scheduler-timeout", help="Bound (s) of "
                                            "every wait on the scheduler."),
    out: Path = typer.Option(DEFAULT_OUT, "--out", help="Output folder (writes "
                             "DIR/campaign/NAME/)."),
) -> None:
    """Run Table II over a family of plants and controllers; rank statistics and figures.

    Writes DIR/campaign/NAME/: samples.csv, metrics.csv (per sample, controller, reference),
    table2.csv, ranks.csv, kendall_tau.csv, variants.csv, vs_paper.csv,
    kendall_tau_nominal.csv, distributions.png, ranks.png.
    Finished chunks are checkpointed in DIR/campaign/NAME/checkpoint/ (removed after the
    artifacts are written): an interrupted campaign resumes to byte-identical artifacts.
    """
    from ..api.campaign import campaign as run
    from ..api.campaign import check_arguments, load
    from ..io.artifacts import check_output_dir
    from ..simulation.table2 import TABLE2_COLUMNS

    check_output_dir(out, "campaign")
    check_arguments(workers=workers, samples=samples, seed=seed,
                    scheduler_timeout_s=scheduler_timeout)
    camp = load(spec, controllers=controller or None, experiment=experiment, samples=samples,
                seed=seed, resolve_kp=resolve_kp)
    folder = Path(out) / "campaign" / camp.name
    with progress_bar() as bar:
        task = bar.add_task("chunks", total=None)

        def progress(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

        def log(message: str) -> None:
            typer.echo(message, err=True)

        result = run(camp, workers=workers, scheduler=scheduler,
                     scheduler_timeout_s=scheduler_timeout, checkpoint_dir=folder / "checkpoint",
                     progress=progress, log=log)
    for w in result.warnings:
        warn(w)
    if result.resumed_chunks:
        typer.echo(f"resumed {result.resumed_chunks} of {camp.n_chunks} chunks from "
                   f"{folder / 'checkpoint'}", err=True)
    check_interrupt()
    paths = result.save(out)

    stats = result.stats
    print_table(f"cloc campaign {camp.name}: probability of ranking first", ("controller",)
                + TABLE2_COLUMNS, [[lab] + [float(stats.p_first[i, j])
                                            for j in range(len(TABLE2_COLUMNS))]
                                   for i, lab in enumerate(stats.controllers)])
    taus = result.rows("kendall_tau.csv")
    print_table("Kendall tau against the paper over the samples", tuple(taus[0]),
                [list(r.values()) for r in taus])
    cols = ("controller", "phase_margin_deg", "phase_slope_deg_per_dec", "converged_fraction",
            "never_clipped_fraction", "realisable", "worst_peak_u")
    print_table("controllers: design on the model, behaviour on the samples", cols,
                [[r[c] for c in cols] for r in result.rows("variants.csv")])
    echo_kp(result.kp_lines())
    typer.echo(f"wrote {len(paths)} files to {folder}")


def _guarded(func):
    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        with interrupt_guard():
            return func(*args, **kwargs)

    return wrapper


def register(app: typer.Typer) -> None:
    app.command("campaign")(handle_errors(_guarded(campaign)))
