"""The one loader of a command's controllers and their plants (specs or objects)."""

from __future__ import annotations

from pathlib import Path

from ..errors import ParameterError, SpecError


def load_loops(specs, plant=None, *, need_plant: bool = False, resolve_kp: bool = False,
               argument: str = "specs"):
    """Controllers and their plants for a command: the one loader of every command.

    Parameters
    ----------
    specs : path, Controller, or sequence of (path or Controller)
        Controller spec files or :class:`~cloc_cli.model.controller.Controller` objects.
    plant : path, Plant or python-control system, optional
        Overrides each controller's own plant (``--plant``).
    need_plant : bool
        A controller left without a plant is a :class:`SpecError` naming its file.
    resolve_kp : bool
        Re-solve ``kp: auto`` on the plant of each loop (``--resolve-kp``), for spec files and
        Controller objects alike; by default a controller keeps the K_p solved on its design
        plant (its spec's own plant).
    argument : str
        The library argument ``specs`` came in as (named by a :class:`ParameterError`).

    Returns
    -------
    list of (file_name, Controller, Plant or None)
        ``file_name`` is the spec name made file-safe; names must be distinct.
    """
    import dataclasses
    import os

    from .artifacts import safe_name
    from .specs import load_controller, load_plant

    if isinstance(specs, str | os.PathLike) or hasattr(specs, "compile"):
        specs = [specs]
    if isinstance(plant, str | Path):
        plant = load_plant(plant)
    if plant is not None:  # model (scipy) only now: a bad spec is refused before it
        from ..model.plant import as_plant

        plant = as_plant(plant)
    controllers = []
    for c in specs:
        if isinstance(c, str | os.PathLike):
            c = load_controller(c, plant=plant, resolve_kp=resolve_kp)
        elif not hasattr(c, "compile"):
            # not an isinstance(Controller): that would import scipy before the specs are read
            raise ParameterError(argument, "expected controller spec paths or Controller "
                                 f"objects; found {type(c).__name__}")
        elif resolve_kp and not c.resolve_kp:
            c = dataclasses.replace(c, resolve_kp=True)
        controllers.append(c)
    if not controllers:
        raise ParameterError(argument, "expected at least one controller; found none")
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
