"""Shared CLI helpers: error translation, warnings, tables and progress bars."""

from __future__ import annotations

import functools
import sys
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path

import typer

from ..errors import ClocError, ClocWarning, ParameterError, one_line

# rich is imported where a table or a progress bar is drawn (print_table, progress_bar), not
# at start-up: a bad spec is refused before it (issue 23)

DEFAULT_OUT = Path("results")

# the repository's configs/ (the package is installed in editable mode by `make`); falls back to
# ./configs when the package runs from elsewhere
CONFIGS = Path(__file__).resolve().parents[2] / "configs"
if not CONFIGS.is_dir():
    CONFIGS = Path("configs")
PAPER_SPECS = tuple(CONFIGS / "controllers" / f"{n}.yaml"
                    for n in ("pid", "cglp_pid", "cglp_pi", "cloc_pi_1", "cloc_pi_2"))


def load_specs(specs, plant_path=None, need_plant: bool = False, resolve_kp: bool = False):
    """Load controller specs (and an optional overriding plant spec) for a command.

    A ``kp: auto`` controller keeps the K_p solved on the plant of its own spec (its design
    plant) when ``--plant`` closes the loop with another plant, unless ``resolve_kp``
    (``--resolve-kp``) re-solves it on that plant; every command passes its flag here.

    Returns
    -------
    controllers : list of (file_name, Controller, Plant or None)
        ``file_name`` is the spec name made file-safe; names must be distinct. The plant is the
        ``--plant`` one or the spec's own; with ``need_plant`` a missing plant is an error.
    """
    from ..io.loops import load_loops

    return load_loops(specs, plant_path, need_plant=need_plant, resolve_kp=resolve_kp)


#: Library argument names whose CLI option is not ``--<name>`` (see :func:`cli_flag`).
_FLAGS = {"fmin_hz": "--fmin", "fmax_hz": "--fmax", "name": "spec name", "freq_hz": "--freq",
          "scheduler_timeout_s": "--scheduler-timeout", "controllers": "--controller",
          "spec": "SPEC", "sample_rate_hz": "--sample-rate", "formats": "--format",
          "references": "--reference", "time_limit_s": "--time-limit", "horizon_s": "--horizon",
          "sampled_check_runs": "--check-runs", "sampled_horizon_s": "--sampled-horizon"}


def cli_flag(parameter: str) -> str:
    """The CLI option for a library argument name (``fmin_hz/fmax_hz`` -> ``--fmin/--fmax``)."""
    return "/".join(_FLAGS.get(p, "--" + p.replace("_", "-")) for p in parameter.split("/"))


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    if issubclass(category, ClocWarning):
        warn(str(message))
    else:
        _default_showwarning(message, category, filename, lineno, file, line)


_default_showwarning = warnings.showwarning


def handle_errors(func: Callable) -> Callable:
    """Turn library errors into ``error: <message>`` on stderr and exit code 2, and library
    warnings (:class:`~cloc_cli.errors.ClocWarning`) into ``warning: <message>`` lines."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("always", ClocWarning)
                warnings.showwarning = _show_warning
                return func(*args, **kwargs)
        except ParameterError as err:
            typer.echo(f"error: {cli_flag(err.parameter)}: {err.detail}", err=True)
            raise typer.Exit(code=2) from None
        except ClocError as err:
            typer.echo(f"error: {one_line(str(err), 2000)}", err=True)
            raise typer.Exit(code=2) from None

    return wrapper


def warn(message: str) -> None:
    """One-line warning on stderr."""
    typer.echo(f"warning: {one_line(message, 2000)}", err=True)


def fmt(value, digits: int = 6) -> str:
    """Table cell text: floats to ``digits`` significant digits, ``-`` for missing values."""
    if value is None or (isinstance(value, float) and value != value):
        return "-"
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return str(value)


#: Width of a table printed to a pipe or file (a terminal's own width is used on a terminal).
PIPE_WIDTH = 120
#: Widest column (characters): longer cells (sentences) fold onto several lines.
MAX_CELL_WIDTH = 36


def _column_groups(widths: Sequence[int], width: int) -> list[list[int]]:
    """Columns ``1..`` split into groups that fit in ``width`` characters beside column 0
    (repeated in every group); a rich table of cells ``w`` wide is ``1 + sum(w + 3)`` wide."""
    groups: list[list[int]] = [[]]
    used = 1 + widths[0] + 3
    for i in range(1, len(widths)):
        need = widths[i] + 3
        if groups[-1] and used + need > width:
            groups.append([])
            used = 1 + widths[0] + 3
        groups[-1].append(i)
        used += need
    return groups


def print_table(title: str, columns: Sequence[str], rows: Sequence[Sequence],
                width: int | None = None) -> None:
    """Print a table to stdout, readable at any width: when the columns do not fit in
    ``width`` (default: the terminal's, :data:`PIPE_WIDTH` for a pipe), they are printed as
    several tables, each repeating the first column, instead of squeezing every column
    (the CSV keeps them all)."""
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    if width is None:
        console = Console()
        width = console.width if console.is_terminal else max(PIPE_WIDTH, console.width or 0)
    cells = [[escape(fmt(v)) for v in row] for row in rows]
    heads = [escape(c) for c in columns]
    widths = [min(MAX_CELL_WIDTH, max([len(h)] + [len(r[i]) for r in cells]))
              for i, h in enumerate(heads)]
    groups = _column_groups(widths, width) if len(heads) > 1 else [[]]
    out = Console(width=width, file=sys.stdout)
    for g, group in enumerate(groups):
        cols = [0, *group]
        table = Table(title=escape(title) if g == 0 else "(continued)",
                      show_lines=False)
        for i in cols:
            table.add_column(heads[i], overflow="fold", min_width=min(widths[i], width // 2),
                             max_width=MAX_CELL_WIDTH)
        for row in cells:
            table.add_row(*[row[i] for i in cols])
        out.print(table)


def progress_bar():
    """A rich progress bar (``rich.progress.Progress``) showing done/total, rate and time
    left (on stderr)."""
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        ProgressColumn,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )
    from rich.text import Text

    class RateColumn(ProgressColumn):
        """Items per second."""

        def render(self, task) -> Text:
            speed = task.finished_speed or task.speed
            return Text("  -- /s" if speed is None else f"{speed:7.2f}/s")

    return Progress(
        TextColumn("[progress.description]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        RateColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=Console(stderr=True),
        transient=False,
    )
