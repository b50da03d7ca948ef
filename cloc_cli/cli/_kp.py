"""``--resolve-kp``: the one option, with the same meaning on every command that closes a loop
with a controller (bode, simulate, table2, campaign, stability, predict, export)."""

from __future__ import annotations

import typer

RESOLVE_KP_HELP = ("Re-solve kp: auto on the plant this command closes the loop with (--plant, "
                   "else the experiment's model where there is one); default: keep the K_p "
                   "solved on each spec's own plant (its design plant). The kp_source column "
                   "says which.")
RESOLVE_KP_OPTION = typer.Option(False, "--resolve-kp", help=RESOLVE_KP_HELP)


def echo_kp(lines) -> None:
    """Print one ``K_p of NAME: ...`` line per loop."""
    for line in lines:
        typer.echo(line)
