"""``cloc export``: a designed controller as C99, JSON and MATLAB, proven equal to simulation.

Thin: parses the options, calls :func:`cloc_cli.api.export.export`, saves the result, prints.
"""

from __future__ import annotations

from pathlib import Path

import typer

from ..errors import ParameterError
from ._common import CONFIGS, DEFAULT_OUT, handle_errors, print_table, warn
from ._kp import RESOLVE_KP_OPTION, echo_kp

DEFAULT_EXPERIMENT = CONFIGS / "experiments" / "spyder.yaml"
#: library arguments of :func:`~cloc_cli.api.export.export` whose option is not ``--<name>``
_OPTIONS = {"sample_rate_hz": "sample_rate", "formats": "format", "references": "reference"}


def export_cmd(
    specs: list[Path] = typer.Argument(None, help="Controller specs (default: the five paper "
                                       "controllers)."),
    plant: Path | None = typer.Option(None, "--plant", help="Plant spec (overrides the specs' "
                                      "own; runs the loop)."),
    resolve_kp: bool = RESOLVE_KP_OPTION,
    experiment: Path = typer.Option(DEFAULT_EXPERIMENT, "--experiment", help="Experiment spec "
                                    "(sample rate, discretisation, saturation, references)."),
    sample_rate: float | None = typer.Option(None, "--sample-rate", help="Sample rate (Hz); "
                                             "default: the experiment's."),
    discretisation: str | None = typer.Option(None, "--discretisation", help="tustin or zoh; "
                                              "default: the experiment's."),
    formats: list[str] = typer.Option(None, "--format", help="c, json or matlab (repeatable; "
                                      "default: all three)."),
    precision: str = typer.Option("double", "--precision", help="double or single."),
    coordinates: str = typer.Option("simulation", "--coordinates", help="simulation (the "
                                    "kernel's states: bit for bit) or cascade (the compiled "
                                    "blocks' states: better conditioned in single precision)."),
    verify: bool = typer.Option(False, "--verify", help="Compile the C with the system "
                                "compiler, drive it with recorded runs, compare sample by "
                                "sample."),
    references: list[str] = typer.Option(None, "--reference", help="Runs for the single-"
                                         "precision bound and --verify (repeatable; default: "
                                         "Table II's 1, 2, 3, steady)."),
    seed: int | None = typer.Option(None, "--seed", help="Sensor-noise seed of the runs "
                                    "(default: the experiment spec's)."),
    out: Path = typer.Option(DEFAULT_OUT, "--out", help="Output folder (writes DIR/export/)."),
) -> None:
    """Export controllers for a real-time target: C99 (+ header), JSON data, MATLAB function.

    \b
    Writes DIR/export/ (NAME: each spec's name, file-safe; ID: its C identifier):
      summary.csv, NAME/ID.c and NAME/ID.h, NAME/ID.json, NAME/ID.m,
      NAME/verify.csv (--verify), NAME/single_precision.csv (--precision single)
    """
    from ..api.export import export
    from ..io.artifacts import check_output_dir

    check_output_dir(out, "export")
    try:
        result = export(specs or None, plant=plant, experiment=experiment,
                        sample_rate_hz=sample_rate, discretisation=discretisation,
                        formats=formats or None, precision=precision, coordinates=coordinates,
                        verify=verify, references=references or None, seed=seed,
                        resolve_kp=resolve_kp)
        paths = result.save(out)
    except ParameterError as err:
        if err.parameter in _OPTIONS:
            raise ParameterError(_OPTIONS[err.parameter], err.detail) from None
        raise
    _print(result)
    typer.echo(f"wrote {len(paths)} files to {Path(out) / 'export'}")


def _print(result) -> None:
    single, verified = result.precision == "single", result.verify
    for c in result.controllers:
        if c.conditioning is not None:
            mine = c.conditioning.errors[result.coordinates]
            typer.echo(f"{c.controller.name}: single precision against the double-precision "
                       f"kernel over {len(c.runs)} runs "
                       f"({', '.join(r.reference for r in c.runs)}): "
                       f"max |du| = {mine.max_abs:.3g} ({mine.relative:.3g} of max |u_fb|), "
                       f"reset decisions differing: {mine.reset_mismatches}")
    for message in result.warnings:
        warn(message)
    cols = ["controller", "states", "mul+add per step", "extra on reset"]
    if verified:
        cols += ["code bytes", "data bytes", "samples (resets) equal"]
    if single:
        cols += ["single max |du|", "relative"]
    table = []
    for c in result.controllers:
        r = c.row
        line = [r["name"], r["n_states"], f"{r['multiplies']}+{r['additions']}",
                f"{r['reset_multiplies']}+{r['reset_additions']}"]
        if verified:
            line += [r["text_bytes"], r["rodata_bytes"],
                     f"{r['verified_samples']} ({r['verified_resets']})"]
        if single:
            line += [r.get("single_max_abs_error"), r.get("single_relative_error")]
        table.append(line)
    print_table(f"cloc export ({result.discretisation}, {result.sample_rate_hz:g} Hz, "
                f"{result.precision}, {result.coordinates} coordinates)", cols, table)
    echo_kp(result.kp_lines())
    for c in result.controllers:
        v = c.verification
        if v is not None:
            against = ("the simulation kernel" if v.checks and v.checks[0].against == "kernel"
                       else f"the library's {v.precision}-precision replay")
            typer.echo(f"verified {v.prefix}: {v.samples} samples ({v.resets} resets) equal to "
                       f"{against} bit for bit; {v.compiler} {' '.join(v.flags)}: no warnings")


def register(app: typer.Typer) -> None:
    app.command("export")(handle_errors(export_cmd))
