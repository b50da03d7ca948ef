"""``cloc table2``: the paper's Table II on the testbed, beside the published values (a thin
client of :func:`cloc_cli.api.table2.table2`)."""

from __future__ import annotations

from pathlib import Path

import typer

from ._common import DEFAULT_OUT, handle_errors, print_table
from ._kp import RESOLVE_KP_OPTION, echo_kp
from .simulate import EXPERIMENT_OPTION, PLANT_HELP, SEED_OPTION, guarded, save_and_report


def table2_cmd(
    specs: list[Path] = typer.Argument(None, help="Controller specs (default: the five paper "
                                       "controllers); a name starting with a paper row's "
                                       "(e.g. 'CLOC-PI 1 ...') is compared with that row."),
    experiment: Path = EXPERIMENT_OPTION,
    seed: int | None = SEED_OPTION,
    plant: Path | None = typer.Option(None, "--plant", help=PLANT_HELP),
    resolve_kp: bool = RESOLVE_KP_OPTION,
    out: Path = typer.Option(DEFAULT_OUT, "--out", help="Output folder (writes DIR/table2/)."),
) -> None:
    """Table II: controllers on references 1, 2, 3 and steady state, beside the paper's.

    Writes DIR/table2/: table2.csv, table2_vs_paper.csv, kendall_tau.csv, metrics.csv,
    table2_commands.csv, table2.png.
    """
    from ..api.table2 import table2
    from ..io.artifacts import check_output_dir

    check_output_dir(out, "table2")
    result = table2(specs or None, experiment=experiment, seed=seed, plant=plant,
                    resolve_kp=resolve_kp)
    paths = save_and_report(result, out)
    for title, columns, rows in result.printed_tables():
        print_table(title, columns, rows)
    echo_kp(result.kp_lines())
    typer.echo(f"wrote {len(paths)} files to {Path(out) / 'table2'}")


def register(app: typer.Typer) -> None:
    app.command("table2")(handle_errors(guarded(table2_cmd)))
