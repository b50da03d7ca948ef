"""The K_p columns of every command's main table: the gain a loop used and where it came from.

Every command that closes a loop with a controller (bode, simulate, table2, campaign, stability,
predict, export) writes ``kp`` (command per the output unit of the loop's plant, as ``cloc bode``
and the controller specs give it), ``kp_unit`` (e.g. ``A/nm``) and ``kp_source`` (the sentence
of :attr:`cloc_cli.model.controller.KpChoice.source`: a numeric ``kp`` of the spec, or the plant
and crossover ``kp: auto`` was solved on: the design plant, or the loop's plant with
``resolve_kp``).
"""

from __future__ import annotations

KP_COLUMNS = ("kp", "kp_unit", "kp_source")

__all__ = ["KP_COLUMNS", "add_kp", "kp_cells", "kp_lines", "with_kp"]


def kp_cells(choice, plant=None) -> dict:
    """The :data:`KP_COLUMNS` cells of a loop.

    Parameters
    ----------
    choice : KpChoice
        From :meth:`cloc_cli.model.controller.Controller.kp_choice` for this loop.
    plant : Plant, optional
        The loop's plant: ``kp`` is given per its output unit (``choice.value`` is per metre).
        Without it, per the unit of the plant the gain came from (``choice.per_unit``).
    """
    if plant is None:
        return {"kp": choice.per_unit, "kp_unit": choice.unit, "kp_source": choice.source}
    return {"kp": choice.value * plant.output_scale, "kp_unit": plant.controller_unit,
            "kp_source": choice.source}


def with_kp(columns) -> tuple:
    """``columns`` followed by those of :data:`KP_COLUMNS` they do not already hold."""
    columns = tuple(columns)
    return columns + tuple(c for c in KP_COLUMNS if c not in columns)


def kp_lines(named_cells) -> list[str]:
    """One printed line per loop: ``K_p of NAME: 1.23e-05 A/nm (kp: auto at ... )``.

    ``named_cells``: iterable of (display name, :func:`kp_cells` dict).
    """
    out = []
    for name, cells in named_cells:
        unit = f" {cells['kp_unit']}" if cells.get("kp_unit") else ""
        out.append(f"K_p of {name}: {cells['kp']:.6g}{unit} ({cells['kp_source']})")
    return out


def add_kp(rows, cells) -> list[dict]:
    """``rows`` (dicts, one per loop) each followed by its loop's :func:`kp_cells` (``cells``:
    one dict per row, in order; shorter or None: the remaining rows get none)."""
    cells = list(cells or [])
    return [{**row, **(cells[i] if i < len(cells) else {})} for i, row in enumerate(rows)]
