"""Plants: a transfer-function model or a measured FRF.

Positions are SI inside cloc: a plant whose output is specified in um is scaled by 1e-6 to
metres at the spec boundary (``output_unit``), so controller gains are in command units per metre.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import control
import numpy as np

from .errors import AnalysisError, SpecError
from .system import ResetSystem, from_linear, linear_from_tf

OUTPUT_UNITS = {"m": 1.0, "mm": 1e-3, "um": 1e-6, "nm": 1e-9}


@dataclass(frozen=True)
class Plant:
    """A SISO plant.

    Attributes
    ----------
    name : str
    system : ResetSystem or None
        Linear state-space model (SI output), ``None`` for a measured FRF.
    frf_omega, frf_values : ndarray, shape (K,) or None
        Measured FRF (rad/s, complex, SI output) for FRF plants.
    """

    name: str
    system: ResetSystem | None = None
    frf_omega: np.ndarray | None = None
    frf_values: np.ndarray | None = None
    description: str = ""
    source: str | None = field(default=None, compare=False)

    @property
    def is_model(self) -> bool:
        return self.system is not None

    @property
    def omega_range(self) -> tuple[float, float]:
        """Frequency range (rad/s) where the plant is known."""
        if self.frf_omega is None:
            return 0.0, np.inf
        return float(self.frf_omega[0]), float(self.frf_omega[-1])

    def linear(self) -> control.StateSpace:
        """The model as a python-control ``StateSpace`` (raises for FRF-only plants)."""
        if self.system is None:
            raise AnalysisError(f"plant {self.name!r} is a measured FRF; this needs a model")
        return self.system.base_linear()

    def frequency_response(self, omega, outside: str = "raise") -> np.ndarray:
        """Complex response at ``omega`` (rad/s), shape like ``omega``.

        FRF plants interpolate magnitude (log) and unwrapped phase linearly in log frequency and
        never extrapolate: outside the measured range they raise (``outside="raise"``) or give NaN
        (``outside="nan"``).
        """
        omega = np.asarray(omega, dtype=float)
        if self.system is not None:
            return self.system.frequency_response(omega)
        lo, hi = self.omega_range
        out_of_range = (omega < lo * (1 - 1e-12)) | (omega > hi * (1 + 1e-12))
        if outside == "nan" and np.any(out_of_range):
            res = np.full(omega.shape, np.nan + 1j * np.nan)
            res[~out_of_range] = self.frequency_response(omega[~out_of_range])
            return res
        if np.any(out_of_range):
            raise AnalysisError(
                f"plant {self.name!r}: measured FRF covers {lo / 2 / np.pi:.6g}.."
                f"{hi / 2 / np.pi:.6g} Hz; asked for {omega.min() / 2 / np.pi:.6g}.."
                f"{omega.max() / 2 / np.pi:.6g} Hz (no extrapolation)")
        logw = np.log(self.frf_omega)
        logmag = np.interp(np.log(omega), logw, np.log(np.abs(self.frf_values)))
        phase = np.interp(np.log(omega), logw, np.unwrap(np.angle(self.frf_values)))
        return np.exp(logmag + 1j * phase)


def as_plant(obj) -> Plant | None:
    """Accept a :class:`Plant` or a python-control ``TransferFunction``/``StateSpace`` (output
    taken as SI) wherever a plant is expected; ``None`` passes through."""
    if obj is None or isinstance(obj, Plant):
        return obj
    return plant_from_linear(obj)


def plant_from_linear(sys, name: str = "plant", output_scale: float = 1.0) -> Plant:
    """Plant from a python-control ``TransferFunction``/``StateSpace`` (output already SI unless
    ``output_scale`` is given)."""
    rs = from_linear(sys, name)
    return Plant(name=name, system=rs.scaled(output_scale))


def plant_from_tf(num, den, name: str = "plant", output_unit: str = "m",
                  description: str = "", source: str | None = None) -> Plant:
    """Plant ``num(s)/den(s)`` (s in rad/s) whose output is in ``output_unit``."""
    rs = linear_from_tf(num, den, name).scaled(OUTPUT_UNITS[output_unit])
    return Plant(name=name, system=rs, description=description, source=source)


def read_frf_csv(path: str | Path, name: str | None = None, output_unit: str = "m",
                 description: str = "") -> Plant:
    """Read a measured FRF from CSV.

    Columns: ``freq_hz`` and either ``re``, ``im`` or ``mag_db``, ``phase_deg``. Frequencies must
    be positive, finite and strictly increasing.
    """
    path = Path(path)
    try:
        with path.open(newline="") as fh:
            rows = list(csv.DictReader(fh))
    except OSError as err:
        raise SpecError(f"expected a readable CSV file; found {err.strerror or err}",
                        file=str(path)) from None
    except (UnicodeDecodeError, csv.Error) as err:
        raise SpecError(f"expected a UTF-8 text CSV file; found {err}", file=str(path)) from None
    if not rows:
        raise SpecError("expected a header and at least two rows; found none", file=str(path))
    cols = set(rows[0].keys())
    if "freq_hz" not in cols:
        raise SpecError(f"expected a freq_hz column; found columns {sorted(cols)}", file=str(path))
    if {"re", "im"} <= cols:
        keys = ("re", "im")
    elif {"mag_db", "phase_deg"} <= cols:
        keys = ("mag_db", "phase_deg")
    else:
        raise SpecError(f"expected columns re,im or mag_db,phase_deg; found {sorted(cols)}",
                        file=str(path))
    data = np.empty((len(rows), 3))
    for i, row in enumerate(rows):
        for j, key in enumerate(("freq_hz",) + keys):
            try:
                data[i, j] = float(row[key])
            except (TypeError, ValueError):
                raise SpecError(f"expected a number; found {row[key]!r}", file=str(path),
                                key_path=f"row {i + 2}, column {key}") from None
    f = data[:, 0]
    if len(rows) < 2 or not np.all(np.isfinite(data)) or np.any(f <= 0) or np.any(np.diff(f) <= 0):
        raise SpecError("expected >= 2 rows of finite values with positive, strictly increasing "
                        "freq_hz", file=str(path))
    if keys == ("re", "im"):
        values = data[:, 1] + 1j * data[:, 2]
    else:
        values = 10 ** (data[:, 1] / 20) * np.exp(1j * np.radians(data[:, 2]))
    return Plant(name=name or path.stem, frf_omega=2 * np.pi * f,
                 frf_values=values * OUTPUT_UNITS[output_unit], description=description,
                 source=str(path))
