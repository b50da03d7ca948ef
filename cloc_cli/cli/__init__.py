"""The ``cloc`` command line: a thin client of the library.

This package is the only place that imports typer, prints, reads argv or sets exit codes.
Sub-command modules in this package (``bode.py``, ``tune.py``, ...) are discovered
automatically: each defines ``register(app)``. Library errors (:class:`ClocError`) become one
line on stderr and exit code 2.
"""

from __future__ import annotations

import importlib
import pkgutil

import matplotlib

matplotlib.use("Agg")  # the CLI only writes files; never needs a screen

import typer  # noqa: E402

app = typer.Typer(
    name="cloc",
    help="Design and evaluate reset-based and complex-order (CLOC) controllers.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


@app.callback()
def _root() -> None:
    """cloc: DF/HOSIDF analysis, tuning, stability and simulation of reset controllers."""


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
    app()
