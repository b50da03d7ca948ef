"""Measured FRF files (CSV) to :class:`~cloc_cli.model.plant.Plant`."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from ..errors import ParameterError, SpecError
from ..model.plant import OUTPUT_UNITS, Plant

#: Largest FRF file read (bytes): ~1 M rows of five full-precision columns.
MAX_FRF_BYTES = 128 * 2**20
#: Where a file has both forms, ``re + j im`` and ``10^(mag_db/20) e^(j phase_deg)`` must agree
#: to this relative tolerance (0.0087 dB / 0.057 deg: FRF exports round to 3-4 digits).
FRF_FORMS_RTOL = 1e-3


def _cell(text) -> str:
    text = repr(text)
    return text if len(text) <= 40 else text[:37] + "..."


def read_frf_csv(path: str | Path, name: str | None = None, output_unit: str = "m",
                 description: str = "", input_unit: str = "command",
                 unstable_poles: int | None = None) -> Plant:
    """Read a measured FRF from CSV.

    Columns: ``freq_hz`` and either ``re``, ``im`` or ``mag_db``, ``phase_deg`` (the values in
    ``output_unit`` per ``input_unit``). Frequencies must be positive, finite and strictly
    increasing. The phase is taken modulo 360 deg and put on the branch of the low-frequency
    asymptote (:func:`cloc_cli.model.phase.frf_phase_deg`), whatever branch the file uses.
    ``unstable_poles``: the plant's open-loop right-half-plane poles, if known (needed to judge
    closed-loop stability from the FRF by the Nyquist criterion). A file with both pairs of
    columns must have them agree to :data:`FRF_FORMS_RTOL` relative at every row (``re, im``
    are used); files are at most :data:`MAX_FRF_BYTES` and regular files.
    """
    path = Path(path)
    try:
        size = path.stat().st_size
    except OSError as err:
        raise SpecError(f"expected a readable CSV file; found {err.strerror or err}",
                        file=str(path)) from None
    if not path.is_file():  # a folder, FIFO or device: would fail, block or never end
        raise SpecError("expected a regular CSV file; found a folder or special file",
                        file=str(path))
    if size > MAX_FRF_BYTES:
        raise SpecError(f"expected an FRF file of at most {MAX_FRF_BYTES / 2**20:.0f} MiB; found "
                        f"{size / 2**20:.1f} MiB", file=str(path))
    try:
        with path.open(newline="", encoding="utf-8-sig") as fh:  # a BOM (Excel) is dropped
            rows = list(csv.DictReader(fh))
    except OSError as err:
        raise SpecError(f"expected a readable CSV file; found {err.strerror or err}",
                        file=str(path)) from None
    except UnicodeDecodeError as err:
        raise SpecError(f"expected a UTF-8 text CSV file; found a byte that is not UTF-8 (at "
                        f"byte {err.start})", file=str(path)) from None
    except csv.Error as err:
        raise SpecError(f"expected a CSV file; found {str(err)[:100]}", file=str(path)) from None
    if not rows:
        raise SpecError("expected a header and at least two rows; found none", file=str(path))
    cols = set(rows[0].keys())
    if "freq_hz" not in cols:
        raise SpecError(f"expected a freq_hz column; found columns {sorted(cols)}", file=str(path))
    cartesian, polar = {"re", "im"} <= cols, {"mag_db", "phase_deg"} <= cols
    if cartesian and polar:
        keys = ("re", "im", "mag_db", "phase_deg")
    elif cartesian:
        keys = ("re", "im")
    elif polar:
        keys = ("mag_db", "phase_deg")
    else:
        raise SpecError(f"expected columns re,im or mag_db,phase_deg; found "
                        f"{_cell(sorted(cols))}", file=str(path))
    data = np.empty((len(rows), 1 + len(keys)))
    for i, row in enumerate(rows):
        for j, key in enumerate(("freq_hz",) + keys):
            try:
                data[i, j] = float(row[key])
            except (TypeError, ValueError):
                raise SpecError(f"expected a number; found {_cell(row[key])}", file=str(path),
                                key_path=f"row {i + 2}, column {key}") from None
    f = data[:, 0]
    if len(rows) < 2 or not np.all(np.isfinite(data)) or np.any(f <= 0) or np.any(np.diff(f) <= 0):
        raise SpecError("expected >= 2 rows of finite values with positive, strictly increasing "
                        "freq_hz", file=str(path))
    if cartesian:
        values = data[:, 1] + 1j * data[:, 2]
        _check_values(values, None, "re/im", path, output_unit)
    if polar:
        k = 3 if cartesian else 1
        with np.errstate(over="ignore", under="ignore", invalid="ignore"):
            from_polar = 10 ** (data[:, k] / 20) * np.exp(1j * np.radians(data[:, k + 1]))
        _check_values(from_polar, data[:, k], "mag_db", path, output_unit)
        if not cartesian:
            values = from_polar
        else:
            with np.errstate(over="ignore", invalid="ignore"):
                off = np.abs(values - from_polar) > FRF_FORMS_RTOL * np.abs(from_polar)
            if off.any():
                i = int(np.argmax(off))
                raise SpecError(
                    f"expected re,im and mag_db,phase_deg to agree (to {FRF_FORMS_RTOL:g} "
                    f"relative); found re + j im = {values[i]:.6g} but mag_db, phase_deg = "
                    f"{data[i, 3]:.6g} dB, {data[i, 4]:.6g} deg = {from_polar[i]:.6g} "
                    f"({int(off.sum())} of {off.size} rows differ): keep one pair",
                    file=str(path), key_path=f"row {i + 2}")
    zero = np.flatnonzero(values == 0)
    if zero.size:
        raise SpecError("expected a non-zero response (its phase is undefined); found 0",
                        file=str(path), key_path=f"row {zero[0] + 2}")
    if output_unit not in OUTPUT_UNITS:
        raise SpecError(f"expected output_unit one of {sorted(OUTPUT_UNITS)}; found "
                        f"{output_unit!r}", file=str(path))
    try:
        return Plant(name=name or path.stem, frf_omega=2 * np.pi * f,
                     frf_values=values * OUTPUT_UNITS[output_unit], description=description,
                     source=str(path), input_unit=input_unit, output_unit=output_unit,
                     unstable_poles=unstable_poles)
    except ParameterError as err:  # a library check of the values: the file's problem here
        raise SpecError(err.detail, file=str(path)) from None


def _check_values(values: np.ndarray, mag_db, columns: str, path: Path, output_unit: str
                  ) -> None:
    """Refuse responses that are not finite and non-zero once in SI units (``mag_db`` 7000
    overflows, ``re`` 1e-320 underflows to 0 in metres), naming the row."""
    scale = OUTPUT_UNITS.get(output_unit, 1.0)
    with np.errstate(over="ignore", under="ignore", invalid="ignore"):
        si = values * scale
        mag = np.abs(si)
    bad = ~np.isfinite(si) | (mag == 0) | ~np.isfinite(np.log(np.where(mag > 0, mag, 1.0)))
    bad |= mag < np.finfo(float).tiny  # subnormal: no digits left for a phase or a product
    bad &= values != 0  # an exact zero has its own message below
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        found = (f"mag_db = {mag_db[i]:.6g}" if mag_db is not None
                 else f"re + j im = {values[i]:.6g}")
        raise SpecError(f"expected a finite, non-zero response whose magnitude in metres per "
                        f"input is between {np.finfo(float).tiny:.3g} and "
                        f"{np.finfo(float).max:.3g}; found {found} ({columns}; "
                        f"{int(bad.sum())} of {bad.size} rows)", file=str(path),
                        key_path=f"row {i + 2}")
