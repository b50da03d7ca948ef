"""Issue 18: no module of cloc_cli over 600 lines, every cli/ module under 200 (a module that
grows past them is split by concern, as model/df -> expm, _df_plan and steady/newton ->
_newton_kernels were)."""

from __future__ import annotations

from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[2] / "cloc_cli"
MAX_LINES = 600
MAX_CLI_LINES = 200


def _lines(path: Path) -> int:
    return len(path.read_text(encoding="utf-8").splitlines())


def test_no_module_over_600_lines():
    sizes = {p.relative_to(PACKAGE).as_posix(): _lines(p) for p in PACKAGE.rglob("*.py")}
    assert len(sizes) > 50  # the package was found
    assert {k: v for k, v in sizes.items() if v > MAX_LINES} == {}


def test_every_cli_module_under_200_lines():
    sizes = {p.name: _lines(p) for p in (PACKAGE / "cli").glob("*.py")}
    assert sizes
    assert {k: v for k, v in sizes.items() if v >= MAX_CLI_LINES} == {}
