"""YAML specs: the only place that reads YAML.

Loads controller, plant, tuning and experiment specs into library objects. This is the spec
boundary: every user-supplied value is validated (unknown keys, types, ranges) and any problem
becomes a :class:`~cloc_cli.errors.SpecError` naming the file, the key path, what was expected
and what was found. Frequencies are in Hz here and converted to rad/s by the objects built.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field

from ..errors import SpecError
from ..model.blocks import Block
from ..schema import Finite, PositiveFloat, StrictModel, validate
from .artifacts import safe_name
from .yaml_file import MAX_DEPTH, MAX_NODES, MAX_SPEC_BYTES, load_yaml  # noqa: F401 (re-exported)

# The simulation, tuning and plant modules (scipy, numba, the testbed) are imported by the
# loader that needs them, after the spec's YAML is read: a spec with a bad value is refused
# before those imports (issue 23).


def load_tuning_spec(path: str | Path):
    """Load and validate a tuning spec (``kind: cloc`` or ``kind: cglp``).

    Raises
    ------
    SpecError
        On any invalid value, naming the file and key (``expected ...; found ...``).
    """
    from ..tuning.problem import CglpTuneSpec, TuneSpec, cglp_problem, cloc_problem

    path = Path(path)
    file = str(path)
    data = load_yaml(path)
    _expect_kind(data, "tuning", file)
    spec = validate(TuneSpec, data, file) if "kind" in data else None
    if spec is None:
        raise SpecError("expected this key (cloc or cglp); found it missing", file=file,
                        key_path="kind")
    name = safe_name(spec.name or path.stem, "tune")
    if isinstance(spec, CglpTuneSpec):
        plant = None if spec.loop is None else _loop_plant(path, spec.loop.plant, "loop.plant")
        return cglp_problem(spec, name, file, plant)
    controller, crossover, plant = None, None, None
    if spec.controller is not None:
        ctrl_path = (path.parent / spec.controller).resolve()
        if not ctrl_path.exists():
            raise SpecError(f"expected an existing controller spec; found no {ctrl_path}",
                            file=file, key_path="controller")
        ctrl = validate(ControllerFile, load_yaml(ctrl_path), str(ctrl_path))
        controller = (ctrl_path, ctrl.controller.blocks)
        crossover = ctrl.controller.crossover_hz
        if ctrl.plant is not None and crossover is not None:  # the loop the filter is tuned in
            plant = _loop_plant(ctrl_path, ctrl.plant, "plant")
    elif spec.loop is not None:
        plant = _loop_plant(path, spec.loop.plant, "loop.plant")
    return cloc_problem(spec, name, path, controller, crossover, plant)


def _loop_plant(spec_path: Path, plant: str, key_path: str):
    """``(absolute path, plant)`` of a plant file named in ``spec_path`` at ``key_path``."""
    plant_path = (spec_path.parent / plant).resolve()
    if not plant_path.exists():
        raise SpecError(f"expected an existing plant file; found no {plant_path}",
                        file=str(spec_path), key_path=key_path)
    return plant_path, load_plant(plant_path)


def load_experiment(path: str | Path):
    """Load an experiment spec and the references file it names."""
    from ..simulation.experiment import ExperimentFile, ReferencesFile, experiment_from_spec

    path = Path(path)
    data = load_yaml(path)
    _expect_kind(data, "experiment", str(path))
    spec = validate(ExperimentFile, data, str(path))
    ref_path = path.parent / spec.references
    if not ref_path.exists():
        raise SpecError(f"expected an existing references file; found no {ref_path}",
                        file=str(path), key_path="references")
    refs = validate(ReferencesFile, load_yaml(ref_path), str(ref_path)).references
    plants = {}
    for key in ("truth", "model"):
        rel = getattr(spec.plant, key)
        if rel is not None:
            plant_path = path.parent / rel
            if not plant_path.exists():
                raise SpecError(f"expected an existing plant file; found no {plant_path}",
                                file=str(path), key_path=f"plant.{key}")
            plants[key] = load_plant(plant_path)
    return experiment_from_spec(spec, refs, name=path.stem, file=str(path),
                                references_file=str(ref_path), **plants)


def load_campaign(path: str | Path, default_controllers=(), samples: int | None = None,
                  resolve_kp: bool = False):
    """Load a campaign spec, its experiment and its controllers (``default_controllers`` when
    the spec lists none); ``samples`` overrides the spec's sample count; ``resolve_kp``
    re-solves ``kp: auto`` on the experiment's model (see :func:`load_controller`)."""
    from ..simulation.campaign import CampaignFile, build_campaign, with_resolve_kp_line

    path = Path(path)
    file = str(path)
    data = load_yaml(path)
    _expect_kind(data, "campaign", file)
    spec = validate(CampaignFile, data, file)
    text = path.read_text()
    if samples is not None:
        spec = spec.model_copy(update={"samples": int(samples)})
        text += f"\n# samples overridden: {int(samples)}\n"
    if resolve_kp:  # part of the checkpoint key: other gains, other results
        text = with_resolve_kp_line(text)

    def resolve(rel: str, key: str) -> Path:
        p = path.parent / rel
        if not p.exists():
            raise SpecError(f"expected an existing file; found no {p}", file=file, key_path=key)
        return p

    experiment = load_experiment(resolve(spec.experiment, "experiment"))
    ctrl_paths = ([resolve(c, f"controllers[{i}]") for i, c in enumerate(spec.controllers)]
                  if spec.controllers is not None else [Path(p) for p in default_controllers])
    if not ctrl_paths:
        raise SpecError("expected at least one controller; found none", file=file,
                        key_path="controllers")
    model = experiment.model
    controllers = [load_controller(p, plant=model, resolve_kp=resolve_kp) for p in ctrl_paths]
    bases = [load_controller(resolve(g.controller, f"variants[{i}].controller"), plant=model,
                             resolve_kp=resolve_kp) for i, g in enumerate(spec.variants)]
    try:
        name = safe_name(spec.name or path.stem, "campaign")
        if not name.strip("."):  # "." / ".." would put the outputs (and the checkpoint that is
            name = "campaign"    # removed afterwards) outside DIR/campaign/NAME
        return build_campaign(spec, name, experiment, controllers, bases, spec_text=text)
    except SpecError as err:
        raise err.located(file=file) from None


#: What each kind of spec is and which command takes it (for a spec given to the wrong one).
SPEC_KINDS = {
    "controller": "a controller spec (controller: blocks); cloc bode, cloc simulate and cloc "
                  "stability take it",
    "plant": "a plant spec (plant: type ...); give it with --plant",
    "tuning": "a tuning spec (kind: cloc or cglp); run it with cloc tune",
    "experiment": "an experiment spec (sample_rate_hz, references); give it with --experiment "
                  "to cloc simulate or cloc table2",
    "campaign": "a campaign spec (experiment, perturbations, variants); run it with cloc "
                "campaign",
    "references": "a references file (references: ...); an experiment spec names it in its "
                  "references: key",
}


#: the ``kind:`` values of tuning specs (tuning/schemas: ``ClocTuneSpec``, ``CglpTuneSpec``)
TUNING_KINDS = ("cloc", "cglp")


def spec_kind(data: Any) -> str | None:
    """Which kind of spec ``data`` (a loaded YAML mapping) looks like: ``"controller"``,
    ``"plant"``, ``"tuning"``, ``"experiment"``, ``"campaign"``, ``"references"`` or None.

    Told by keys only the kind has (an experiment also has a ``plant:`` mapping, a controller
    a ``plant:`` file name)."""
    if not isinstance(data, dict):
        return None
    if "kind" in data:  # a tuning spec names its kind; any other `kind:` is a key no spec has
        return "tuning" if data["kind"] in TUNING_KINDS else None
    if "controller" in data:
        return "controller"
    if "perturbations" in data or "variants" in data or (
            isinstance(data.get("experiment"), str) and "controllers" in data):
        return "campaign"
    if isinstance(data.get("references"), str) or "sample_rate_hz" in data:
        return "experiment"
    if isinstance(data.get("references"), dict):
        return "references"
    if isinstance(data.get("plant"), dict):
        return "plant"
    return None


def _expect_kind(data: Any, wanted: str, file: str) -> None:
    """Refuse a spec of another kind than ``wanted``, saying what it is and where it goes."""
    kind = spec_kind(data)
    if kind is not None and kind != wanted:
        article = "an" if wanted[0] in "aeiou" else "a"
        raise SpecError(f"expected {article} {wanted} spec; found {SPEC_KINDS[kind]}", file=file)


class ControllerSection(StrictModel):
    kp: Finite | Literal["auto"] = 1.0
    crossover_hz: PositiveFloat | None = None
    blocks: list[Block] = Field(min_length=1)


class ControllerFile(StrictModel):
    name: str | None = None
    description: str = ""
    plant: str | None = Field(default=None, description="Plant spec file, relative to this file")
    controller: ControllerSection


class TFPlantSection(StrictModel):
    type: Literal["transfer_function"]
    num: list[Finite] = Field(min_length=1)
    den: list[Finite] = Field(min_length=1)
    output_unit: Literal["m", "mm", "um", "nm"] = "m"
    input_unit: str = "command"


class FRFPlantSection(StrictModel):
    type: Literal["frf"]
    file: str
    output_unit: Literal["m", "mm", "um", "nm"] = "m"
    input_unit: str = "command"
    unstable_poles: int | None = Field(default=None, ge=0, description=(
        "Open-loop right-half-plane poles of the plant; lets cloc judge base linear stability "
        "from the FRF by the Nyquist criterion"))


#: ``plant.type`` values whose sections live here: a plant spec of these types is validated
#: (and refused) before the simulation testbed (scipy.optimize) is imported (issue 23).
_LIGHT_PLANT_TYPES = ("transfer_function", "frf")


@functools.cache
def plant_file_model(light: bool = False):
    """The plant spec schema (built on first use: its ``two_mass`` section lives in the
    simulation testbed, imported only when a plant spec is read).

    ``light``: the schema without the ``two_mass`` section, for a spec whose ``plant.type`` is
    one of :data:`_LIGHT_PLANT_TYPES` (the discriminated union validates such a spec against
    that section alone, so the two schemas accept the same specs with the same messages)."""
    if light:
        section = Annotated[TFPlantSection | FRFPlantSection, Field(discriminator="type")]
    else:
        from ..simulation.testbed import TwoMassPlantSection

        section = Annotated[TFPlantSection | FRFPlantSection | TwoMassPlantSection,
                            Field(discriminator="type")]

    class PlantFile(StrictModel):
        name: str | None = None
        description: str = ""
        plant: section

    return PlantFile


def _plant_type(data) -> object:
    section = data.get("plant") if isinstance(data, dict) else None
    return section.get("type") if isinstance(section, dict) else None


def __getattr__(name: str):
    if name == "PlantFile":  # the schema's old module-level name
        return plant_file_model()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _plant_spec(path: Path):
    """A plant spec file read and validated (nothing built)."""
    data = load_yaml(path)
    _expect_kind(data, "plant", str(path))
    light = _plant_type(data) in _LIGHT_PLANT_TYPES
    return validate(plant_file_model(light), data, str(path))


def _controller_spec(path: Path):
    """A controller spec file read and validated, and the path of its own plant spec (the
    design plant; read also with ``resolve_kp``, for the unit of a numeric ``kp``);
    nothing built."""
    data = load_yaml(path)
    _expect_kind(data, "controller", str(path))
    spec = validate(ControllerFile, data, str(path))
    plant_path = None
    if spec.plant is not None:
        plant_path = path.parent / spec.plant
        if not plant_path.exists():
            raise SpecError(f"expected an existing plant file; found no {plant_path}",
                            file=str(path), key_path="plant")
    return spec, plant_path


def check_specs(specs, plant=None, resolve_kp: bool = False) -> None:
    """Read and validate the controller specs among ``specs`` (paths; other items are
    skipped) and the plant specs they name, and ``plant`` when it is a path: the checks
    :func:`load_plant` and :func:`load_controller` make first, in their order, without
    building anything, so a command refuses a bad spec before numpy, scipy or the
    computation modules are needed (issue 23). ``resolve_kp`` changes nothing here: the
    design plant is read either way (it gives the unit of a numeric ``kp``).

    Raises
    ------
    SpecError
        The first problem, exactly as loading would report it.
    """
    import os

    if isinstance(plant, str | os.PathLike):
        _plant_spec(Path(plant))
    if isinstance(specs, str | os.PathLike):
        specs = [specs]
    for s in specs:
        if isinstance(s, str | os.PathLike):
            _, plant_path = _controller_spec(Path(s))
            if plant_path is not None:
                _plant_spec(plant_path)


def load_plant(path: str | Path):
    """Load a plant spec (``plant: {type: transfer_function | frf | two_mass, ...}``)."""
    path = Path(path)
    spec = _plant_spec(path)
    from ..model.plant import plant_from_tf
    from .frf import read_frf_csv

    name = spec.name or path.stem
    p = spec.plant
    if p.type == "two_mass":
        from ..simulation.testbed import two_mass_plant

        try:
            return two_mass_plant(p, name, spec.description, str(path))
        except SpecError as err:
            raise err.located(file=str(path)) from None
    if p.type == "frf":
        csv_path = (path.parent / p.file) if not Path(p.file).is_absolute() else Path(p.file)
        try:
            plant = read_frf_csv(csv_path, name=name, output_unit=p.output_unit,
                                 description=spec.description, input_unit=p.input_unit,
                                 unstable_poles=p.unstable_poles)
        except SpecError as err:
            raise SpecError(f"{err}", file=str(path), key_path="plant.file") from None
        return plant
    try:
        return plant_from_tf(p.num, p.den, name=name, output_unit=p.output_unit,
                             description=spec.description, source=str(path),
                             input_unit=p.input_unit)
    except SpecError as err:
        raise err.located(file=str(path), prefix="plant.num/den") from None


def load_controller(path: str | Path, plant=None, resolve_kp: bool = False):
    """Load a controller spec.

    Parameters
    ----------
    path : path
    plant : Plant, optional
        The plant of the loop (``--plant``); overrides the spec's own ``plant:`` as the loop's
        plant. The spec's own plant stays the controller's design plant: ``kp: auto`` is
        solved on it and a numeric ``kp`` is read per its output unit (see
        :meth:`cloc_cli.model.controller.Controller.kp_choice`).
    resolve_kp : bool
        Re-solve ``kp: auto`` on ``plant`` instead (``--resolve-kp``); a numeric ``kp`` is
        still read per the output unit of the spec's own plant.
    """
    path = Path(path)
    spec, plant_path = _controller_spec(path)
    from ..model.controller import Controller  # scipy: after the spec is known to be valid

    own_plant = None if plant_path is None else load_plant(plant_path)
    section = spec.controller
    ctrl = Controller(name=spec.name or path.stem, blocks=list(section.blocks), kp=section.kp,
                      crossover_hz=section.crossover_hz, plant=plant or own_plant,
                      description=spec.description, source=str(path), design_plant=own_plant,
                      resolve_kp=resolve_kp)
    ctrl.compile()  # surface compile-time errors (shapes, a_rho length, kp) at load time
    return ctrl
