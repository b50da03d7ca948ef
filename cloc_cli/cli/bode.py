"""``cloc bode``: DF/HOSIDF Bode data, loop summary and figures (:func:`cloc_cli.api.bode.bode`)."""

from __future__ import annotations

from pathlib import Path

import typer

from ._common import DEFAULT_OUT, handle_errors, print_table, warn
from ._kp import echo_kp


def parse_harmonics(text: str) -> tuple[int, ...]:
    """``"1,3,5"`` -> ``(1, 3, 5)``: :func:`cloc_cli.api.bode.parse_harmonics` (kept here for
    the commands that import it from the CLI)."""
    from ..api.bode import parse_harmonics as parse

    return parse(text)


def bode(
    specs: list[Path] = typer.Argument(..., help="Controller spec files (YAML)."),
    plant: Path | None = typer.Option(None, "--plant",
                                      help="Plant spec (the loops' plant; overrides the specs' "
                                      "own for the open loops)."),
    harmonics: str = typer.Option("1,3,5", "--harmonics", help="Harmonic orders, e.g. 1,3,5."),
    freq: list[float] = typer.Option(None, "--freq", help="Evaluate exactly at this frequency "
                                     "(Hz); repeatable. Replaces the grid in the CSVs."),
    fmin: float = typer.Option(1.0, "--fmin", help="Grid start (Hz)."),
    fmax: float = typer.Option(1.0e4, "--fmax", help="Grid end (Hz)."),
    points: int = typer.Option(600, "--points", help="Grid points (log spaced)."),
    resolve_kp: bool = typer.Option(False, "--resolve-kp", help="Re-solve kp: auto on --plant "
                                    "(default: keep the K_p solved on the spec's own plant)."),
    no_figures: bool = typer.Option(False, "--no-figures", help="Write the CSVs only."),
    out: Path = typer.Option(DEFAULT_OUT, "--out", help="Output folder (writes DIR/bode/)."),
) -> None:
    """DF/HOSIDF of controllers (and open loops with a plant): CSVs, summary and figures.

    \b
    Writes DIR/bode/ (NAME: each spec's name, file-safe):
      NAME.csv, summary.csv, NAME.png (DF and HOSIDF), plant_PLANT.png,
      open_loop.png (with a plant; margins marked), third_harmonic.png (with a plant
      and a reset controller), complex_order_NAME.png (for CLOC blocks)
    """
    from ..io.artifacts import check_output_dir
    from ..io.specs import check_specs

    check_output_dir(out, "bode")  # before computing anything
    check_specs(specs, plant, resolve_kp)  # a bad spec is refused before numpy/scipy imports
    from ..api.bode import bode as run

    result = run(specs, plant=plant, harmonics=harmonics, freq_hz=freq or None, fmin_hz=fmin,
                 fmax_hz=fmax, points=points, resolve_kp=resolve_kp)
    from ..io.formats.bode import summary_row, summary_table  # after the specs are validated
    paths = result.save(out, figures=not no_figures)
    for w in result.warnings:
        warn(w)
    rows = [summary_row(d) for d in result.data]
    columns, table = summary_table(rows)
    print_table("cloc bode: DF loop summary (columns of summary.csv)", columns, table)
    echo_kp(result.kp_lines())
    typer.echo(f"wrote {len(paths)} files to {Path(out) / 'bode'}")


def register(app: typer.Typer) -> None:
    app.command("bode")(handle_errors(bode))
