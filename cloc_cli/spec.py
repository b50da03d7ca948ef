"""YAML specs: loading, validation and conversion to library objects.

This is the spec boundary: every user-supplied value is validated here (unknown keys, types,
ranges) and any problem becomes a :class:`SpecError` naming the file, the key path, what was
expected and what was found.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError

from .blocks import Block, Finite, PositiveFloat
from .controller import Controller
from .errors import SpecError
from .plant import OUTPUT_UNITS, Plant, plant_from_tf, read_frf_csv


class _Loader(yaml.SafeLoader):
    """SafeLoader that also reads ``1.429e8`` (no dot / no sign in the exponent) as a float and
    refuses duplicate keys (plain YAML loaders silently keep the last one)."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key!r}", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?(?:[eE][-+]?[0-9]+)
                |[-+]?\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                |[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$""", re.X),
    list("-+0123456789."),
)


def load_yaml(path: str | Path) -> Any:
    """Read a YAML file; missing, unreadable or malformed files raise :class:`SpecError`."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise SpecError("expected an existing file; found none", file=str(path)) from None
    except (OSError, UnicodeDecodeError) as err:
        raise SpecError(f"expected a readable text file; found {err}", file=str(path)) from None
    try:
        data = yaml.load(text, Loader=_Loader)  # noqa: S506 - SafeLoader subclass
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark else None
        raise SpecError(f"expected valid YAML; found {getattr(err, 'problem', err)}",
                        file=str(path), key_path=where) from None
    if not isinstance(data, dict):
        raise SpecError(f"expected a mapping at the top level; found {type(data).__name__}",
                        file=str(path))
    return data


_MISSING = object()


def _key_path(loc: tuple, data: Any) -> str:
    """Dotted key path of a pydantic error location, following the user's own data.

    Parts of ``loc`` that are not keys of the data (discriminator tags, validator names such as
    ``function-after[...]``) are pydantic's, not the user's, and are dropped; the last part is
    kept even when absent (a missing key).
    """
    out = ""
    cur = data
    for i, part in enumerate(loc):
        last = i == len(loc) - 1
        if isinstance(part, int):
            if isinstance(cur, list) and 0 <= part < len(cur):
                out += f"[{part}]"
                cur = cur[part]
                continue
            if last:
                out += f"[{part}]"
            continue
        if isinstance(cur, dict) and part in cur:
            cur = cur[part]
        elif not last:
            continue  # inserted by pydantic
        else:
            cur = _MISSING
        out += f".{part}" if out else str(part)
    return out


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _translate(err: ValidationError, file: str | None, data: Any) -> SpecError:
    first = err.errors(include_url=False)[0]
    kind, msg, loc = first["type"], first["msg"], tuple(first["loc"])
    found = first.get("input")
    ctx = first.get("ctx", {}) or {}

    def where(extra: tuple = ()) -> str:
        return _key_path(loc + extra, data)

    if kind == "extra_forbidden":
        return SpecError(f"unknown key {loc[-1]!r}", file=file, key_path=where())
    if kind == "missing":
        return SpecError("expected this key; found it missing", file=file, key_path=where())
    if kind in ("union_tag_invalid", "union_tag_not_found"):
        tag = str(ctx.get("discriminator", "'type'")).strip("'")
        tags = ctx.get("expected_tags", "")
        value = found.get(tag) if isinstance(found, dict) else found
        return SpecError(f"expected {tag} one of {tags}; found {_short(value)}", file=file,
                         key_path=where((tag,)))
    if kind == "value_error":
        text = msg.removeprefix("Value error, ")
        return SpecError(text, file=file, key_path=where())
    if kind == "too_short":
        return SpecError(f"expected at least {ctx.get('min_length')} item(s); found "
                         f"{ctx.get('actual_length')}", file=file, key_path=where())
    if kind == "too_long":
        return SpecError(f"expected at most {ctx.get('max_length')} item(s); found "
                         f"{ctx.get('actual_length')}", file=file, key_path=where())
    text = re.sub(r"^Input should (be|have) ", "", msg)
    return SpecError(f"expected {text}; found {_short(found)}", file=file, key_path=where())


class StrictModel(BaseModel):
    """Base of every spec section: unknown keys and loose types are errors."""

    model_config = ConfigDict(extra="forbid", strict=True)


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




class PlantFile(StrictModel):
    name: str | None = None
    description: str = ""
    plant: Annotated[TFPlantSection | FRFPlantSection, Field(discriminator="type")]


def validate(model, data, file):
    """Validate ``data`` against a pydantic model (or any type, e.g. a discriminated union);
    errors become a :class:`SpecError` naming ``file`` and the user's key path."""
    try:
        if isinstance(model, type) and issubclass(model, BaseModel):
            return model.model_validate(data)
        return TypeAdapter(model).validate_python(data, strict=True)
    except ValidationError as err:
        raise _translate(err, file, data) from None


def load_plant(path: str | Path) -> Plant:
    """Load a plant spec (``plant: {type: transfer_function | frf, ...}``)."""
    path = Path(path)
    spec = validate(PlantFile, load_yaml(path), str(path))
    name = spec.name or path.stem
    p = spec.plant
    if p.type == "frf":
        csv_path = (path.parent / p.file) if not Path(p.file).is_absolute() else Path(p.file)
        try:
            plant = read_frf_csv(csv_path, name=name, output_unit=p.output_unit,
                                 description=spec.description)
        except SpecError as err:
            raise SpecError(f"{err}", file=str(path), key_path="plant.file") from None
        return plant
    try:
        return plant_from_tf(p.num, p.den, name=name, output_unit=p.output_unit,
                             description=spec.description, source=str(path))
    except SpecError as err:
        raise err.located(file=str(path), prefix="plant.num/den") from None


def load_controller(path: str | Path, plant: Plant | None = None) -> Controller:
    """Load a controller spec; ``plant`` overrides the spec's own ``plant:`` entry."""
    path = Path(path)
    spec = validate(ControllerFile, load_yaml(path), str(path))
    own_plant = plant
    if own_plant is None and spec.plant is not None:
        plant_path = path.parent / spec.plant
        if not plant_path.exists():
            raise SpecError(f"expected an existing plant file; found no {plant_path}",
                            file=str(path), key_path="plant")
        own_plant = load_plant(plant_path)
    section = spec.controller
    ctrl = Controller(name=spec.name or path.stem, blocks=list(section.blocks), kp=section.kp,
                      crossover_hz=section.crossover_hz, plant=own_plant,
                      description=spec.description, source=str(path))
    ctrl.compile()  # surface compile-time errors (shapes, a_rho length, kp) at load time
    return ctrl


__all__ = ["load_yaml", "load_plant", "load_controller", "validate", "StrictModel",
           "OUTPUT_UNITS"]
