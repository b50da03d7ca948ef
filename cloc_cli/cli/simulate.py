"""``cloc simulate``: the sampled-data loop of the paper's Section V on one reference (a thin
client of :func:`cloc_cli.api.simulate.simulate`)."""

from __future__ import annotations

import functools
from pathlib import Path

import typer

from ._common import CONFIGS, DEFAULT_OUT, handle_errors, print_table, warn
from ._interrupt import check_interrupt, interrupt_guard
from ._kp import RESOLVE_KP_OPTION, echo_kp

DEFAULT_EXPERIMENT = CONFIGS / "experiments" / "spyder.yaml"
SEED_OPTION = typer.Option(None, "--seed", help="Sensor-noise seed (default: the experiment "
                           "spec's).")
EXPERIMENT_OPTION = typer.Option(DEFAULT_EXPERIMENT, "--experiment",
                                 help="Experiment spec (sampling, sensor, feedforward).")
PLANT_HELP = "Design model (overrides the experiment's plant.model and the specs' own)."


def guarded(func):
    """Run ``func`` with Ctrl-C never lost and one BLAS thread (the kernels' own rounding)."""
    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        from ..simulation._blas import single_blas_thread

        with interrupt_guard(), single_blas_thread():
            return func(*args, **kwargs)

    return wrapper


def save_and_report(result, out: Path) -> list[Path]:
    """Print the result's warnings, save it (all files or none) and say how many were written."""
    for w in result.warnings:
        warn(w)
    check_interrupt()
    paths = result.save(out)
    check_interrupt()
    return paths


def simulate_cmd(
    specs: list[Path] = typer.Argument(None, help="Controller specs (default: the five paper "
                                       "controllers)."),
    reference: str = typer.Option(..., "--reference", help="Reference: a key of the "
                                  "references file the experiment names (the shipped "
                                  "configs/references.yaml: 1, 2, 3, step, steady, sine), or "
                                  "a CSV of samples (columns t_s and r_m, r_um or r_nm)."),
    duration: float | None = typer.Option(None, "--duration", help="Run length (s); default "
                                          "from the experiment spec / trajectory."),
    seed: int | None = SEED_OPTION,
    experiment: Path = EXPERIMENT_OPTION,
    plant: Path | None = typer.Option(None, "--plant", help=PLANT_HELP),
    resolve_kp: bool = RESOLVE_KP_OPTION,
    out: Path = typer.Option(DEFAULT_OUT, "--out", help="Output folder (writes "
                             "DIR/simulate/REFERENCE/)."),
) -> None:
    """Closed-loop simulation at the sampling rate: time series, metrics and figures.

    \b
    Writes DIR/simulate/REFERENCE/ (NAME: each spec's name, file-safe):
      NAME.csv (time series; not for a diverged run), metrics.csv, tracking.png,
      step_responses.png (step references)
    """
    from ..api.simulate import simulate
    from ..io.artifacts import check_output_dir
    from ..io.formats.simulate import SIMULATE_PRINT_COLUMNS, simulate_print_rows

    check_output_dir(out, "simulate")
    result = simulate(specs or None, reference=reference, duration=duration, seed=seed,
                      experiment=experiment, plant=plant, resolve_kp=resolve_kp)
    paths = save_and_report(result, out)
    print_table(result.title(), SIMULATE_PRINT_COLUMNS, simulate_print_rows(result.runs))
    echo_kp(result.kp_lines())
    typer.echo(f"wrote {len(paths)} files to {Path(out) / 'simulate' / result.folder}")


def register(app: typer.Typer) -> None:
    app.command("simulate")(handle_errors(guarded(simulate_cmd)))
