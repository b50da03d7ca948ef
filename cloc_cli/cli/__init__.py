"""The ``cloc`` command line: a thin client of the library.

This package is the only place that imports typer, prints, reads argv or sets exit codes.
Sub-command modules in this package (``bode.py``, ``tune.py``, ...) are discovered
automatically: each defines ``register(app)``. Library errors (:class:`ClocError`) become one
line on stderr and exit code 2.

Conventions (tested in tests/cli/test_reliability_cli.py): ``-h``/``--help`` and ``--version``
everywhere; boolean options are flags; every command's help says which files it writes and
where; command modules import typer, ``._common`` and ``..errors`` at module level only and
everything heavy (numba kernels, cvxpy, dask, matplotlib, python-control, the library's
computation modules) inside the command, so ``cloc --help`` stays fast (bench/bench_cli.py).
"""

from __future__ import annotations

import importlib
import os
import pkgutil
import sys

if "matplotlib" in sys.modules:  # imported by the caller already: switch it
    sys.modules["matplotlib"].use("Agg")
else:  # the CLI only writes files; never needs a screen (read when matplotlib is imported)
    os.environ["MPLBACKEND"] = "Agg"

# one BLAS thread unless the user chose a count: a loop's matrices have 5-20 states, where
# OpenBLAS's per-core threads cost more than they give, and on a busy machine their spinning
# made `cloc bode` of the five paper loops 9.0 s wall, 7.5 s CPU instead of 1.7 s and 1.1 s
# (measured at load 4 on 2 cores); read by OpenBLAS when numpy is first imported, inherited by
# worker processes
if not any(os.environ.get(name) for name in ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS",
                                               "OMP_NUM_THREADS")):
    os.environ["OPENBLAS_NUM_THREADS"] = "1"

import typer  # noqa: E402

CONTEXT = {"help_option_names": ["-h", "--help"]}

app = typer.Typer(
    name="cloc",
    help="Design and evaluate reset-based and complex-order (CLOC) controllers.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # plain help: flags shown as flags (no "<bool>"), fast
    context_settings=CONTEXT,
)


def _version(value: bool) -> None:
    if value:  # the package root is imported (it is this package's parent); no upward import
        typer.echo(f"cloc {sys.modules[__name__.partition('.')[0]].__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                 help="Print the version and exit."),
) -> None:
    """cloc: DF/HOSIDF analysis, tuning, stability and simulation of reset controllers.

    Every command writes under --out DIR (default results/), in DIR/<command>/; its --help
    lists the files.
    """


def _register_commands() -> None:
    for mod in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if mod.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{mod.name}")
        register = getattr(module, "register", None)
        if register is not None:
            register(app)


_register_commands()


def main() -> None:
    """Console-script entry point."""
    app(prog_name="cloc")
