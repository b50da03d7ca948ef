"""Reading a YAML spec file safely: size, depth and alias-expansion bounds before anything is
built, YAML 1.1 number forms refused, every problem a :class:`~cloc_cli.errors.SpecError` naming
the file (and key path). :mod:`cloc_cli.io.specs` validates what :func:`load_yaml` returns.
"""

from __future__ import annotations

import re
import reprlib
from pathlib import Path
from typing import Any

import yaml

from ..errors import SpecError

#: Bounds checked before anything is validated (a spec is a few kB; the largest shipped is 3 kB;
#: a 30-state reset_state_space block is about 20 kB).
MAX_SPEC_BYTES = 256 * 2**10
#: Deepest nesting of lists and mappings (the deepest valid spec nests 5 levels).
MAX_DEPTH = 32
#: Values (scalars, lists, mappings) once aliases (``&x`` / ``*x``) are expanded.
MAX_NODES = 100_000


class _Yaml11Number:
    """A plain scalar that only YAML 1.1 reads as a number (``0x10``, ``1:30``, ``1_000``,
    ``017``, ``0b11``, ``0o17``); kept as text and reported by :func:`_check_numbers`."""

    __slots__ = ("text", "value", "form")

    def __init__(self, text: str, value, form: str):
        self.text, self.value, self.form = text, value, form


def _yaml11_form(text: str) -> str | None:
    """Why ``text`` (a scalar that resolved to int/float) is a YAML 1.1-only number form."""
    body = text.lstrip("+-")
    if ":" in body:
        return "sexagesimal (base 60)"
    if "_" in body:
        return "digit separators"
    if body[:2].lower() in ("0x", "0b", "0o"):
        return {"0x": "hexadecimal", "0b": "binary", "0o": "octal"}[body[:2].lower()]
    if len(body) > 1 and body[0] == "0" and body.isdigit():
        return "octal (leading zero)"
    return None


class _SpecLoading:
    """What cloc's YAML loaders add to PyYAML's safe loaders: ``1.429e8`` (no dot / no sign in
    the exponent) reads as a float, duplicate keys are refused (plain YAML loaders silently
    keep the last one), and YAML 1.1-only number forms are kept as :class:`_Yaml11Number` to be
    refused with their key path."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if isinstance(key, _Yaml11Number):
                key = key.text
            try:
                duplicate = key in seen
                seen.add(key)
            except TypeError:  # an unhashable key (a list): pydantic reports it
                continue
            if duplicate:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {_short_text(key)}", key_node.start_mark)
        return super().construct_mapping(node, deep=deep)

    def _number(self, node, construct):
        value = construct(self, node)
        form = None if node.style else _yaml11_form(node.value)  # plain: None or ""
        return _Yaml11Number(node.value, value, form) if form else value

    def construct_yaml_float(self, node):
        return self._number(node, yaml.constructor.SafeConstructor.construct_yaml_float)

    def construct_yaml_int(self, node):
        text = node.value.replace("_", "")
        body = text.lstrip("+-")
        if body[:2].lower() == "0o":  # YAML 1.2's octal (1.1 reads it as text)
            value = int(body[2:], 8) * (-1 if text.startswith("-") else 1)
            return _Yaml11Number(node.value, value, "octal")
        return self._number(node, yaml.constructor.SafeConstructor.construct_yaml_int)


_FLOAT = re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?(?:[eE][-+]?[0-9]+)
                |[-+]?\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                |[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$""", re.X)


def _loader_class(base):
    cls = type(f"_Spec{base.__name__}", (_SpecLoading, base), {})
    cls.add_constructor("tag:yaml.org,2002:float", _SpecLoading.construct_yaml_float)
    cls.add_constructor("tag:yaml.org,2002:int", _SpecLoading.construct_yaml_int)
    cls.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT, list("-+0123456789."))
    cls.add_implicit_resolver("tag:yaml.org,2002:int", re.compile(r"^[-+]?0o[0-7_]+$"),
                              list("-+0"))
    return cls


_Loader = _loader_class(yaml.SafeLoader)
#: libyaml's parser when PyYAML was built with it (about 30x faster; same results).
_FastLoader = _loader_class(yaml.CSafeLoader) if getattr(yaml, "__with_libyaml__", False) \
    else _Loader


def _short_text(value: Any, limit: int = 60) -> str:
    text = reprlib.repr(value) if not isinstance(value, str) else repr(value)
    return text if len(text) <= limit else text[:limit - 4] + "...'"


def _check_events(text: str, file: str) -> None:
    """Bound the nesting depth while parsing (no tree is built yet)."""
    depth = 0
    for event in yaml.parse(text, Loader=_FastLoader):
        if isinstance(event, yaml.CollectionStartEvent):
            depth += 1
            if depth > MAX_DEPTH:
                line = event.start_mark.line + 1
                raise SpecError(f"expected lists and mappings nested at most {MAX_DEPTH} deep; "
                                f"found deeper nesting", file=file, key_path=f"line {line}")
        elif isinstance(event, yaml.CollectionEndEvent):
            depth -= 1


def _expanded(root) -> tuple[dict[int, int], dict[int, int]]:
    """Value count and depth of every node once aliases are expanded (memoised, so an alias
    bomb costs its size in nodes, not its expansion); a node reachable from itself is
    refused."""
    size: dict[int, int] = {}
    depth: dict[int, int] = {}
    active: set[int] = set()

    def visit(node) -> None:
        key = id(node)
        if key in size:
            return
        if key in active:
            raise RecursionError
        active.add(key)
        if isinstance(node, yaml.MappingNode):
            children = [n for pair in node.value for n in pair]
        elif isinstance(node, yaml.SequenceNode):
            children = list(node.value)
        else:
            children = []
        for child in children:
            visit(child)
        size[key] = 1 + sum(size[id(c)] for c in children)
        depth[key] = 1 + max((depth[id(c)] for c in children), default=0)
        active.discard(key)

    visit(root)
    return size, depth


def _where_largest(root, size: dict[int, int]) -> str | None:
    """Key path of the first value that alone is over :data:`MAX_NODES`."""
    path, node = "", root
    for _ in range(MAX_DEPTH):
        if isinstance(node, yaml.MappingNode):
            items = [(k.value if isinstance(k, yaml.ScalarNode) else "?", v)
                     for k, v in node.value]
            items = [(f"{path}.{k}" if path else str(k), v) for k, v in items]
        elif isinstance(node, yaml.SequenceNode):
            items = [(f"{path}[{i}]", v) for i, v in enumerate(node.value)]
        else:
            break
        big = [(p, v) for p, v in items if size[id(v)] > MAX_NODES]
        if not big:
            break
        path, node = big[0]
    return path or None


def load_yaml(path: str | Path) -> Any:
    """Read a YAML spec file, bounded before anything is validated.

    Bounds: at most :data:`MAX_SPEC_BYTES` bytes, lists and mappings nested at most
    :data:`MAX_DEPTH` deep, and at most :data:`MAX_NODES` values once aliases are expanded (no
    alias may contain itself). Numbers only YAML 1.1 reads (``0x10``, ``1:30``, ``1_000``,
    ``017``) are refused with their key path; ``1.429e8`` reads as a float.

    Raises
    ------
    SpecError
        For a missing, unreadable, over-large or malformed file, naming the file (and the key
        path or line).
    """
    path = Path(path)
    file = str(path)
    try:
        if path.is_dir():
            raise SpecError("expected a YAML file; found a folder", file=file)
        if path.exists() and not path.is_file():  # a FIFO or device would block or never end
            raise SpecError("expected a regular YAML file; found a special file", file=file)
        with path.open("rb") as fh:
            raw = fh.read(MAX_SPEC_BYTES + 1)
    except FileNotFoundError:
        raise SpecError("expected an existing file; found none", file=file) from None
    except OSError as err:
        raise SpecError(f"expected a readable text file; found {err.strerror or err}",
                        file=file) from None
    if len(raw) > MAX_SPEC_BYTES:
        try:
            found = f"{path.stat().st_size / 1e6:.1f} MB"
        except OSError:
            found = "more"
        raise SpecError(f"expected a spec file of at most {MAX_SPEC_BYTES // 1024} KiB; found "
                        f"{found}", file=file)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise SpecError(f"expected a UTF-8 text file; found a byte {raw[err.start]:#04x} that is "
                        f"not (at byte {err.start})", file=file) from None
    loader = None
    try:
        _check_events(text, file)
        loader = _FastLoader(text)
        node = loader.get_single_node()
        if node is None:
            data = None
        else:
            try:
                size, depth = _expanded(node)
            except RecursionError:
                raise SpecError("expected no alias (*name) inside the value it names; found a "
                                "recursive alias", file=file) from None
            if size[id(node)] > MAX_NODES:
                raise SpecError(f"expected at most {MAX_NODES:,} values once aliases (&name, "
                                f"*name) are expanded; found {size[id(node)]:,}", file=file,
                                key_path=_where_largest(node, size))
            if depth[id(node)] > MAX_DEPTH:
                raise SpecError(f"expected lists and mappings nested at most {MAX_DEPTH} deep "
                                "once aliases are expanded; found deeper nesting", file=file)
            data = loader.construct_document(node)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark else None
        problem = str(getattr(err, "problem", None) or err)
        raise SpecError(f"expected valid YAML; found {problem[:200]}", file=file,
                        key_path=where) from None
    finally:
        if loader is not None:
            loader.dispose()
    if not isinstance(data, dict):
        raise SpecError(f"expected a mapping at the top level; found {type(data).__name__}",
                        file=file)
    _check_numbers(data, file)
    return data


def _check_numbers(data: Any, file: str, path: str = "") -> None:
    """Refuse :class:`_Yaml11Number` values (and keys), naming their key path."""
    items = (data.items() if isinstance(data, dict)
             else enumerate(data) if isinstance(data, list) else ())
    for key, value in items:
        if isinstance(key, _Yaml11Number):
            value, key = key, key.text
        if isinstance(data, dict):
            here = f"{path}.{key}" if path else str(key)
        else:
            here = f"{path}[{key}]"
        if isinstance(value, _Yaml11Number):
            raise SpecError(f"expected a plain decimal number; found {value.text}, which YAML "
                            f"reads as {value.value!r} ({value.form}): write {value.value!r} if "
                            "that is meant, or quote it for text", file=file, key_path=here)
        if isinstance(value, dict | list):
            _check_numbers(value, file, here)
