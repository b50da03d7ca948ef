"""The package's layering rules (ARCHITECTURE.md), checked on the source itself.

Every ``import`` in ``cloc_cli`` (module level and inside functions) is resolved to the
subpackage it names; a module may import its own layer or a lower one, never a higher one.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[2] / "cloc_cli"

#: Layer of each top-level unit (ARCHITECTURE.md "Rules"). Computation units are ordered
#: within layer 2 (a unit imports only units of a lower number), so no two subpackages can import
#: each other, counting imports inside functions: the subpackage graph is acyclic by construction
#: (and checked as a graph below).
LAYER = {
    "errors": 0, "schema": 0, "arguments": 0.5,
    "model": 1, "parallel": 1.5,
    "analysis": 2.0, "simulation": 2.1, "steady": 2.2, "stability": 2.3, "tuning": 2.4,
    "io": 3, "plotting": 3,
    "api": 4,
    "cli": 5, "__init__": 6, "__main__": 6,
}
#: Imports that break the order (module, target unit): none since the closed-loop steady state
#: left analysis/ for steady/.
KNOWN_VIOLATIONS: set = set()
COMPUTATION = {"arguments", "model", "analysis", "tuning", "simulation", "steady", "stability",
               "parallel", "schema", "errors"}
#: Third-party modules that only the outer layers may import.
OUTER_ONLY = {"yaml": {"io"}, "typer": {"cli"}, "rich": {"cli"},
              "matplotlib": {"plotting", "io", "cli"}}


def _unit(module: str) -> str:
    """Top-level unit of a dotted module name inside the package (``io.specs`` -> ``io``)."""
    return module.split(".")[0]


def _modules():
    for path in sorted(PKG.rglob("*.py")):
        rel = path.relative_to(PKG).with_suffix("")
        yield ".".join(rel.parts), path


def _imports(name: str, path: Path):
    """(target unit or external top-level name, is_internal, line) of every import."""
    tree = ast.parse(path.read_text())
    package = name.split(".")[:-1] if not path.name == "__init__.py" else name.split(".")[:-1]
    if path.name == "__init__.py":
        package = name.split(".")[:-1]
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
                if not target:  # "from . import x" at the top level
                    for alias in node.names:
                        yield alias.name, True, node.lineno
                    continue
                if node.module is None and len(base) == 1:
                    yield base[0], True, node.lineno
                    continue
                yield target, True, node.lineno
            elif node.module and node.module.startswith("cloc_cli"):
                yield node.module.removeprefix("cloc_cli").lstrip(".") or "__init__", True, \
                    node.lineno
            elif node.module:
                yield node.module, False, node.lineno
        elif isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, alias.name.startswith("cloc_cli"), node.lineno


MODULES = list(_modules())


def test_every_unit_has_a_layer():
    units = {_unit(name) for name, _ in MODULES}
    assert units <= set(LAYER), units - set(LAYER)


@pytest.mark.parametrize("name,path", MODULES, ids=[m for m, _ in MODULES])
def test_no_upward_import(name, path):
    own = _unit(name)
    for target, internal, line in _imports(name, path):
        if internal:
            unit = _unit(target)
            if (name, unit) in KNOWN_VIOLATIONS:
                continue
            same = unit == own
            assert same or LAYER[unit] < LAYER[own] or (
                LAYER[unit] == LAYER[own] and unit in ("errors", "schema")), (
                f"{name} (layer {LAYER[own]}) imports {target} (layer {LAYER[unit]}) at "
                f"line {line}")
        else:
            top = target.split(".")[0]
            if top in OUTER_ONLY:
                assert own in OUTER_ONLY[top], f"{name} imports {target} at line {line}"


def _unit_graph(skip_known: bool = True) -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {}
    for name, path in MODULES:
        own = _unit(name)
        for target, internal, _ in _imports(name, path):
            unit = _unit(target)
            if internal and unit != own and not (skip_known and (name, unit) in KNOWN_VIOLATIONS):
                graph.setdefault(own, set()).add(unit)
    return graph


def _find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(u):
        state[u] = 1
        stack.append(u)
        for v in sorted(graph.get(u, ())):
            if state.get(v) == 1:
                return stack[stack.index(v):] + [v]
            if v not in state:
                found = visit(v)
                if found:
                    return found
        state[u] = 2
        stack.pop()
        return None

    for u in sorted(graph):
        if u not in state:
            found = visit(u)
            if found:
                return found
    return None


def test_no_import_cycle_between_subpackages():
    """Counting imports inside functions, no two units import each other (directly or not)."""
    assert _find_cycle(_unit_graph()) is None, _find_cycle(_unit_graph())


def test_cycle_finder_sees_a_cycle():
    assert _find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _find_cycle({"a": {"b"}, "b": set()}) is None


def test_plotting_and_io_do_not_import_each_other():
    for name, path in MODULES:
        own = _unit(name)
        for target, internal, line in _imports(name, path):
            if internal and own in ("io", "plotting"):
                other = {"io": "plotting", "plotting": "io"}[own]
                assert _unit(target) != other, f"{name} imports {target} at line {line}"


@pytest.mark.parametrize("name,path", [(n, p) for n, p in MODULES if _unit(n) in COMPUTATION],
                         ids=[n for n, _ in MODULES if _unit(n) in COMPUTATION])
def test_computation_never_prints_or_writes_files(name, path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            fn = node.func
            if isinstance(fn, ast.Name):
                bad = fn.id in {"print", "open", "exit", "input"}
                called = fn.id
            elif isinstance(fn, ast.Attribute):
                bad = fn.attr in {"write_text", "write_bytes", "savefig", "mkdir", "unlink",
                                  "rmtree", "to_csv"}
                called = fn.attr
            else:
                continue
            assert not bad, f"{name} calls {called}() at line {node.lineno}"


def test_checker_sees_a_violation(tmp_path):
    """The import resolver is not vacuous: a model module importing io is caught."""
    bad = tmp_path / "bad.py"
    bad.write_text("from ..io.specs import load_yaml\n")
    (target, internal, _), = list(_imports("model.bad", bad))
    assert internal and _unit(target) == "io" and LAYER["io"] > LAYER["model"]
