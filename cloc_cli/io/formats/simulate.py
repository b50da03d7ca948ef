"""Tables of ``cloc simulate`` and ``cloc table2``: time series, metrics, Table II beside the
paper, Kendall tau, command summaries (columns and rows; written by
:class:`cloc_cli.io.artifacts.ArtifactSet` through the command's result)."""

from __future__ import annotations

import numpy as np

from ...simulation.runs import (
    METRIC_COLUMNS,
    SATURATED_TIMESERIES_COLUMNS,
    TIMESERIES_COLUMNS,
    RunResult,
)
from ...simulation.table2 import TABLE2_COLUMNS, TABLE2_REFERENCES
from .kp import with_kp

#: command columns of ``table2_commands.csv``
COMMAND_COLUMNS = ("status", "peak_u", "rms_u", "saturated_fraction", "peak_slew_per_us")
#: columns of the table ``cloc simulate`` prints
SIMULATE_PRINT_COLUMNS = ("name", "reference", "status", "rms_error_nm", "max_error_nm",
                          "resets", "diverged_at_s", "peak_u", "saturated_fraction")
TABLE2_FILE_COLUMNS = with_kp(("controller",) + TABLE2_COLUMNS)
KENDALL_COLUMNS = ("column", "kendall_tau", "n_controllers", "note")


# -------------------------------------------------------------------------------- simulate


def timeseries_columns(run: RunResult) -> tuple[str, ...]:
    """Columns of a run's time series (``u_demand`` only when the experiment saturates)."""
    return SATURATED_TIMESERIES_COLUMNS if run.result.saturation is not None \
        else TIMESERIES_COLUMNS


def timeseries_rows(run: RunResult):
    """Time-series rows in :func:`timeseries_columns` order (SI units, reset 0/1)."""
    s = run.result
    cols = [s.t.tolist(), s.r.tolist(), s.y.tolist(), s.y_measured.tolist(),
            s.e.tolist(), s.u.tolist(), s.reset.astype(int).tolist()]
    if s.saturation is not None:
        cols.append(s.u_demand.tolist())
    return list(zip(*cols, strict=True))


def metrics_columns() -> tuple[str, ...]:
    """Columns of ``metrics.csv``: the run's figures, then the K_p columns."""
    return with_kp(METRIC_COLUMNS)


def metrics_rows(runs, kp: dict | None = None) -> list[dict]:
    """One ``metrics.csv`` row per run (display names); ``kp`` maps a run's file-safe name to
    its :func:`~cloc_cli.io.formats.kp.kp_cells`."""
    kp = kp or {}
    return [{**run.metrics.row(), **kp.get(run.name, {})} for run in runs]


def simulate_print_rows(runs) -> list[list]:
    """Rows of the table ``cloc simulate`` prints (:data:`SIMULATE_PRINT_COLUMNS`)."""
    rows = metrics_rows(runs)
    return [[row[k] for k in SIMULATE_PRINT_COLUMNS] for row in rows]


# -------------------------------------------------------------------------------- table2


def table2_rows(table, kp=None) -> list[dict]:
    """``table2.csv``: one row per controller, the seven Table II columns (nm), then its K_p
    (``kp``: one :func:`~cloc_cli.io.formats.kp.kp_cells` dict per controller, in order)."""
    kp = kp or [{}] * len(table.controllers)
    return [{"controller": label, **{c: float(table.simulated[i, j])
                                     for j, c in enumerate(TABLE2_COLUMNS)}, **kp[i]}
            for i, label in enumerate(table.controllers)]


def table2_vs_paper_columns() -> tuple[str, ...]:
    cols = ["controller"]
    for c in TABLE2_COLUMNS:
        cols += [c, f"paper_{c}"]
    return tuple(cols)


def table2_vs_paper_rows(table) -> list[dict]:
    """``table2_vs_paper.csv``: each column beside the paper's value."""
    rows = []
    for i, label in enumerate(table.controllers):
        row = {"controller": label}
        for j, c in enumerate(TABLE2_COLUMNS):
            row[c] = float(table.simulated[i, j])
            row[f"paper_{c}"] = float(table.paper[i, j])
        rows.append(row)
    return rows


def kendall_rows(table) -> list[dict]:
    """``kendall_tau.csv``: tau per column, the number of controllers it is taken over (by the
    rule of :mod:`cloc_cli.simulation.ranking`: every controller with a paper value, a diverged
    run ranked worst), how many of them diverged, and why tau is undefined where it is."""
    from ...simulation.ranking import compared

    rows = []
    for j, c in enumerate(TABLE2_COLUMNS):
        ok = compared(table.simulated[:, j], table.paper[:, j])
        diverged = int(np.sum(ok & ~np.isfinite(table.simulated[:, j])))
        note = "" if np.isfinite(table.kendall_tau[j]) else \
            "undefined (a column is constant or has < 2 finite values)"
        if diverged and not note:
            note = f"{diverged} diverged run(s) ranked worst"
        rows.append({"column": c, "kendall_tau": float(table.kendall_tau[j]),
                     "n_controllers": int(ok.sum()), "note": note})
    return rows


def all_runs(table) -> list[RunResult]:
    """Every run of a Table II, reference by reference."""
    return [r for runs in table.runs.values() for r in runs]


def command_rows(table) -> list[dict]:
    """``table2_commands.csv``: per controller and reference, the command figures."""
    out = []
    for r in all_runs(table):
        row = r.metrics.row()
        out.append({"controller": r.label, "reference": r.metrics.reference,
                    **{k: row[k] for k in COMMAND_COLUMNS}})
    return out


def table2_print_rows(table) -> list[list]:
    """Rows of the printed Table II (``diverged`` where a run diverged)."""
    def show(v):
        return "diverged" if not np.isfinite(v) else float(v)

    return [[lab] + [show(v) for v in table.simulated[i]]
            for i, lab in enumerate(table.controllers)]


def command_print_rows(table) -> list[list]:
    """Per controller and reference: status, peak demand and clipped share (printed)."""
    rows = []
    for i, lab in enumerate(table.controllers):
        row = [lab]
        for key in TABLE2_REFERENCES:
            m = table.runs[key][i].metrics
            peak = "-" if m.peak_u is None else f"{m.peak_u:.3g}"
            row.append(f"{m.status} {peak}" + (f" ({100 * m.saturated_fraction:.2g} %)"
                                               if m.saturated_fraction else ""))
        rows.append(row)
    return rows


def paper_print_rows(table) -> list[list]:
    return [[lab] + [float(v) for v in table.paper[i]]
            for i, lab in enumerate(table.controllers)]


# -------------------------------------------------------------------------------- references

#: value columns a reference CSV may have, with their factor to metres
REFERENCE_VALUE_COLUMNS = {"r_m": 1.0, "r_um": 1e-6, "r_nm": 1e-9}
#: largest reference CSV read (bytes): 5e7 rows of two numbers
MAX_REFERENCE_CSV_BYTES = 2 * 2**30


def read_reference_csv(path) -> tuple[np.ndarray, np.ndarray]:
    """Samples of a reference from a CSV file: a ``t_s`` column (s) and one value column
    ``r_m``, ``r_um`` or ``r_nm`` (a UTF-8 BOM is accepted).

    Returns
    -------
    t : ndarray, shape (m,) (s); r : ndarray, shape (m,) (m)
    """
    import csv as _csv
    from pathlib import Path

    from ...errors import SpecError

    path = Path(path)
    if not path.is_file():
        raise SpecError(f"expected an existing reference CSV file; found no {path}")
    if path.stat().st_size > MAX_REFERENCE_CSV_BYTES:
        raise SpecError(f"expected a reference CSV of at most {MAX_REFERENCE_CSV_BYTES:.3g} "
                        f"bytes; found {path.stat().st_size}", file=str(path))
    with path.open(newline="", encoding="utf-8-sig") as fh:
        reader = _csv.reader(fh)
        header = [h.strip() for h in next(reader, [])]
        values = [c for c in header if c in REFERENCE_VALUE_COLUMNS]
        if "t_s" not in header or len(values) != 1:
            raise SpecError(f"expected columns t_s and one of {list(REFERENCE_VALUE_COLUMNS)}; "
                            f"found {header}", file=str(path))
        it, ir = header.index("t_s"), header.index(values[0])
        t, r = [], []
        for n, row in enumerate(reader, start=2):
            if not row or all(not c.strip() for c in row):
                continue
            try:
                tv, rv = float(row[it]), float(row[ir])
            except (ValueError, IndexError):
                raise SpecError(f"expected numbers in columns t_s and {values[0]}; found "
                                f"{row!r}", file=str(path), key_path=f"row {n}") from None
            if not (np.isfinite(tv) and np.isfinite(rv)):
                raise SpecError(f"expected finite numbers; found {row!r}", file=str(path),
                                key_path=f"row {n}")
            t.append(tv)
            r.append(rv)
    return np.array(t), np.array(r) * REFERENCE_VALUE_COLUMNS[values[0]]
