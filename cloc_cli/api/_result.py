"""The one protocol of every command's result (python-control's ``*_response`` pattern).

Every library command (:func:`cloc_cli.bode`, :func:`cloc_cli.tune`, ...) returns one
:class:`Result`. A result

* holds the computation's own result objects (attributes named per command),
* lists what the command writes: :meth:`artifacts` maps each relative file name under
  ``OUT/<command>/`` to an :class:`Artifact` (a CSV :class:`Table`, a figure builder, text or
  bytes); names are distinct by construction (:meth:`files` refuses a collision before anything
  is written),
* exports tables: :meth:`tables`, :meth:`rows` (list of dicts), :meth:`to_pandas`,
* draws: :meth:`plot` (``ax=None``; the command's main figure, built by :mod:`cloc_cli.plotting`),
  :meth:`figures` (every figure, by PNG name, built on demand),
* saves: :meth:`save` writes every artifact staged and atomically (nothing on failure), through
  :class:`cloc_cli.io.artifacts.ArtifactSet`; nothing is written until it is called,
* has a one-line ``repr``.

Subclasses implement :meth:`artifacts` and :meth:`plot`; everything else is shared.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

from ..errors import ParameterError


@dataclass(frozen=True)
class Table:
    """A CSV table: column names and rows (mappings keyed by column, or sequences in order)."""

    columns: tuple[str, ...]
    rows: tuple[Mapping | Sequence, ...] = ()

    def __post_init__(self):
        object.__setattr__(self, "columns", tuple(self.columns))
        object.__setattr__(self, "rows", tuple(self.rows))

    def records(self) -> list[dict]:
        """Rows as dicts keyed by column (missing keys are ``None``)."""
        out = []
        for row in self.rows:
            if isinstance(row, Mapping):
                out.append({c: row.get(c) for c in self.columns})
            else:
                out.append(dict(zip(self.columns, row, strict=True)))
        return out

    def __repr__(self) -> str:
        return f"Table({len(self.columns)} columns, {len(self.rows)} rows)"


@dataclass(frozen=True)
class Artifact:
    """One file a command writes.

    ``kind`` is ``"csv"`` (``payload``: :class:`Table`), ``"png"`` (``payload``: a callable
    returning a matplotlib Figure, called only when saving or asked for), ``"text"`` (str) or
    ``"bytes"``.
    """

    kind: str
    payload: Any
    dpi: int = 120

    def __post_init__(self):
        if self.kind not in ("csv", "png", "text", "bytes"):
            raise ValueError(f"unknown artifact kind {self.kind!r}")


def csv(columns: Sequence[str], rows) -> Artifact:
    """A CSV artifact."""
    return Artifact("csv", Table(tuple(columns), tuple(rows)))


def png(build: Callable[[], Any], dpi: int = 120) -> Artifact:
    """A figure artifact, built by ``build()`` only when needed."""
    return Artifact("png", build, dpi)


def text(value: str) -> Artifact:
    return Artifact("text", value)


def data(value: bytes) -> Artifact:
    return Artifact("bytes", value)


class ArtifactMap(dict):
    """``dict`` of relative path -> :class:`Artifact` that refuses a second entry for a path
    (also differing only in case): the check that keeps one spec's files from replacing
    another's (a controller named ``summary`` next to ``summary.csv``)."""

    def __init__(self, owner: str = "result"):
        super().__init__()
        self._folded: dict[str, str] = {}
        self.owner = owner

    def __setitem__(self, key: str, value: Artifact) -> None:
        folded = str(key).casefold()
        if folded in self._folded:
            raise ParameterError(
                "name", f"expected distinct file names for every output of {self.owner}; found "
                f"{key!r} twice (as {self._folded[folded]!r}): rename the spec (its `name:`) "
                "so that it does not equal another output's name")
        self._folded[folded] = str(key)
        super().__setitem__(key, value)


@dataclass(repr=False)
class Result(ABC):
    """Base class of every command's result (see the module docstring)."""

    #: Sub-folder under the output folder (``OUT/<command>/``).
    command: ClassVar[str] = "result"
    #: Name of the table :meth:`rows` returns by default.
    main_table: ClassVar[str | None] = None
    #: Warnings (one sentence each) the computation raised; the CLI prints them.
    warnings: list[str] = field(default_factory=list, kw_only=True)

    # -- each command's result defines these ------------------------------------------------
    @abstractmethod
    def artifacts(self) -> ArtifactMap:
        """Every file the command writes, by path relative to ``OUT/<command>/``."""

    @abstractmethod
    def plot(self, ax=None):
        """The command's main figure (on ``ax`` when given); returns the Figure."""

    # -- shared -----------------------------------------------------------------------------
    def files(self) -> list[str]:
        """Relative paths :meth:`save` writes (distinct: a collision raises ParameterError)."""
        return list(self.artifacts())

    def tables(self) -> dict[str, Table]:
        """Every CSV table, by file name."""
        return {k: a.payload for k, a in self.artifacts().items() if a.kind == "csv"}

    def rows(self, table: str | None = None) -> list[dict]:
        """Rows of ``table`` (default: the main one) as dicts keyed by column."""
        tables = self.tables()
        name = table or self.main_table or next(iter(tables), None)
        if name not in tables:
            raise ParameterError("table", f"expected one of {sorted(tables)}; found {name!r}")
        return tables[name].records()

    def to_pandas(self, table: str | None = None):
        """The table as a ``pandas.DataFrame`` (needs pandas, which cloc does not require)."""
        import pandas as pd

        name = table or self.main_table or next(iter(self.tables()), None)
        return pd.DataFrame(self.rows(name), columns=list(self.tables()[name].columns))

    def figures(self) -> dict[str, Any]:
        """Every figure the command writes, built now, by PNG name."""
        return {k: a.payload() for k, a in self.artifacts().items() if a.kind == "png"}

    def save(self, out: str | Path = "results", *, figures: bool = True) -> list[Path]:
        """Write every artifact under ``out/<command>/``, staged: all files or none.

        Returns the paths written. ``figures=False`` skips the PNGs.
        """
        from ..io.artifacts import ArtifactSet, check_output_dir

        check_output_dir(out, self.command)
        items = self.artifacts()
        with ArtifactSet(out, self.command) as art:
            for relpath, a in items.items():
                if a.kind == "csv":
                    art.write_csv(relpath, a.payload.columns, a.payload.rows)
                elif a.kind == "png":
                    if figures:
                        art.write_png(relpath, a.payload(), dpi=a.dpi)
                elif a.kind == "text":
                    art.write_text(relpath, a.payload)
                else:
                    art.write_bytes(relpath, a.payload)
        return list(art.written)

    def _repr_fields(self) -> str:
        return ""

    def __repr__(self) -> str:
        extra = self._repr_fields()
        return f"{type(self).__name__}({extra})" if extra else f"{type(self).__name__}()"
