"""``cloc predict``: the closed-loop steady state of reset loops for sinusoidal inputs (exact
periodic orbit and HOSISF), its validation, and predictions for the Table II scans.

Thin: options -> :func:`cloc_cli.api.predict.predict` -> ``result.save(out)`` and a table."""

from __future__ import annotations

import os
from contextlib import contextmanager
from pathlib import Path

import typer

from ._common import DEFAULT_OUT, handle_errors, print_table, progress_bar, warn
from ._kp import RESOLVE_KP_OPTION, echo_kp

_EXPERIMENT = Path(__file__).resolve().parents[2] / "configs" / "experiments" / "spyder.yaml"


@contextmanager
def _progress():
    """A rich progress bar as the library's ``progress(stage, total)`` callback, shown from the
    first stage on (a refused option prints its one line only)."""
    bars = []

    def start(name: str, total: int):
        if not bars:
            bars.append(progress_bar())
            bars[0].start()
        task = bars[0].add_task(name, total=total)
        return lambda: bars[0].advance(task)

    try:
        yield start
    finally:
        if bars:
            bars[0].stop()


def predict(
    specs: list[Path] = typer.Argument(None, help="Controller specs (default: the five paper "
                                       "controllers)."),
    plant: Path | None = typer.Option(None, "--plant", help="Plant spec (overrides the specs' "
                                      "own)."),
    resolve_kp: bool = RESOLVE_KP_OPTION,
    freq: list[float] = typer.Option(None, "--freq", help="Input frequency (Hz); repeatable. "
                                     "Replaces the grid."),
    fmin: float = typer.Option(1.0, "--fmin", help="Grid start (Hz)."),
    fmax: float = typer.Option(2000.0, "--fmax", help="Grid end (Hz)."),
    points: int = typer.Option(50, "--points", help="Grid points (log spaced)."),
    harmonics: str = typer.Option("1,3,5", "--harmonics", help="Error harmonics reported, "
                                  "e.g. 1,3,5."),
    method: str = typer.Option("auto", "--method", help="auto (exact where it converges, "
                               "HOSISF elsewhere), exact or hosisf."),
    input: str = typer.Option("reference", "--input", help="Where the sinusoid enters: "
                              "reference or disturbance (plant input)."),
    max_harmonic: int = typer.Option(99, "--max-harmonic", help="Highest odd harmonic of the "
                                     "HOSISF reconstruction (pseudo-sensitivity, RMS)."),
    validate: bool = typer.Option(False, "--validate", help="Also compare both paths with an "
                                  "exact simulation to steady state and with the sampled loop "
                                  "of cloc simulate (--sample-rate, 1 MHz); writes "
                                  "validation.csv."),
    validate_freq: list[float] = typer.Option(None, "--validate-freq", help="Validation "
                                              "frequency (Hz), repeatable (default: 16 from "
                                              "1 Hz to 1 kHz)."),
    references: bool = typer.Option(False, "--references", help="Also estimate the error on "
                                    "the experiment's scans repeated (exact periodic orbit of "
                                    "their Fourier series, HOSISF superposition, base linear) "
                                    "beside the sampled loop and cloc table2; writes "
                                    "references.csv and ordering.csv."),
    experiment: Path = typer.Option(_EXPERIMENT, "--experiment",
                                    help="Experiment spec of --references (scans, "
                                    "feedforward) and of the default --sample-rate."),
    sample_rate: float | None = typer.Option(None, "--sample-rate", help="Sample rate (Hz) of "
                                             "the sampled loop of --validate and --references, "
                                             "run beside 1 MHz (default: the experiment's)."),
    workers: int = typer.Option(os.cpu_count() or 1, "--workers", help="Local processes "
                                "(frequencies are independent; results do not depend on the "
                                "count)."),
    out: Path = typer.Option(DEFAULT_OUT, "--out", help="Output folder."),
) -> None:
    """Closed-loop steady state per unit sinusoidal input: error harmonics, peak and RMS error,
    peak command, resets per period, period-k responses, Floquet multipliers.

    \b
    Writes DIR/predict/ (NAME: each spec's name, file-safe):
      NAME.csv, resets_NAME.csv, summary.csv and PNGs;
      with --validate also validation.csv and validation.png;
      with --references also references.csv and ordering.csv
    """
    from ..api.predict import predict as run
    from ..io.artifacts import check_output_dir

    check_output_dir(out, "predict")
    with _progress() as progress:
        result = run(list(specs) if specs else None, plant, freq=freq or None, fmin_hz=fmin,
                     fmax_hz=fmax, points=points, harmonics=harmonics, method=method,
                     input=input, max_harmonic=max_harmonic, validate=validate,
                     validate_freq=validate_freq or None, references=references,
                     experiment=experiment, sample_rate_hz=sample_rate, workers=workers,
                     progress=progress, resolve_kp=resolve_kp)
    for message in result.warnings:
        warn(message)
    paths = result.save(out)
    cols = {"name": "loop", "max_resets_per_period": "max resets/period",
            "two_resets_above_hz": "2 resets above [Hz]", "subharmonic_freqs_hz": "period-k",
            "hosisf_s1_max_rel_error": "HOSISF |S1| worst", "max_multiplier": "max |mu|"}
    if result.validations:
        cols["validation_exact_e1_max_rel_error"] = "exact vs sim |e1|"
        cols["validation_exact_peak_max_rel_error"] = "exact vs sim peak"
    print_table("cloc predict (columns of summary.csv)", list(cols.values()),
                [[s.get(k) for k in cols] for s in result.summary_rows()])
    echo_kp(result.kp_lines())
    typer.echo(f"wrote {len(paths)} files to {Path(out) / 'predict'}")


def register(app: typer.Typer) -> None:
    app.command("predict")(handle_errors(predict))
