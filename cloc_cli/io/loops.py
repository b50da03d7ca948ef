"""The one loader of a command's controllers and their plants (specs or objects)."""

from __future__ import annotations

from pathlib import Path

from ..errors import SpecError


def load_loops(specs, plant=None, *, need_plant: bool = False, resolve_kp: bool = False):
    """Controllers and their plants for a command: the one loader of every command.

    Parameters
    ----------
    specs : sequence of (path or Controller)
        Controller spec files or :class:`~cloc_cli.model.controller.Controller` objects.
    plant : path, Plant or python-control system, optional
        Overrides each controller's own plant (``--plant``).
    need_plant : bool
        A controller left without a plant is a :class:`SpecError` naming its file.
    resolve_kp : bool
        Re-solve ``kp: auto`` on ``plant`` (``--resolve-kp``); by default a controller keeps the
        K_p solved on its design plant.

    Returns
    -------
    list of (file_name, Controller, Plant or None)
        ``file_name`` is the spec name made file-safe; names must be distinct.
    """
    from ..model.plant import as_plant
    from .artifacts import safe_name
    from .specs import load_controller, load_plant

    if isinstance(plant, str | Path):
        plant = load_plant(plant)
    plant = as_plant(plant) if plant is not None else None
    controllers = [c if hasattr(c, "compile") else
                   load_controller(c, plant=plant, resolve_kp=resolve_kp) for c in specs]
    names = [safe_name(c.name) for c in controllers]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise SpecError(f"expected distinct spec names; found {dupes} more than once",
                        key_path="name")
    out = []
    for c, name in zip(controllers, names, strict=True):
        the_plant = plant or c.plant
        if need_plant and the_plant is None:
            raise SpecError("expected a plant (give --plant or 'plant:' in the spec); found none",
                            file=getattr(c, "source", None), key_path="plant")
        out.append((name, c, the_plant))
    return out
