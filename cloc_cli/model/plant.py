"""Plants: a transfer-function model or a measured FRF.

Positions are SI inside cloc: a plant whose output is specified in um is scaled by 1e-6 to
metres at the spec boundary (``output_unit``), so controller gains are in input units per metre
inside. The plant keeps the spec's ``input_unit``/``output_unit`` so results can be reported back
in them (:attr:`Plant.output_scale`, :attr:`Plant.controller_unit`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import AnalysisError, ParameterError
from .phase import (
    asymptote_phase_deg,
    frf_asymptote_deg,
    frf_phase_deg,
    integrators,
    linear_phase_deg,
    low_frequency_slope_integrators,
)
from .system import ResetSystem, from_linear, is_control, linear_from_tf

OUTPUT_UNITS = {"m": 1.0, "mm": 1e-3, "um": 1e-6, "nm": 1e-9}

_CONSTRUCTORS = ("Plant(name, system) takes a ResetSystem or a python-control TransferFunction, "
                 "StateSpace or FrequencyResponseData; other constructors: plant_from_tf(num, "
                 "den, output_unit=...), plant_from_linear(sys), read_frf_csv(path)")


@dataclass(frozen=True, repr=False)
class Plant:
    """A SISO plant.

    Attributes
    ----------
    name : str
    system : ResetSystem or None
        Linear state-space model (SI output), ``None`` for a measured FRF. A python-control
        ``TransferFunction``/``StateSpace`` is converted (its output taken as SI); a
        ``FrequencyResponseData`` becomes a measured FRF.
    frf_omega, frf_values : ndarray, shape (K,) or None
        Measured FRF (rad/s, complex, SI output) for FRF plants.
    description, source : str
    input_unit, output_unit : str
        The spec's units (``output_unit`` one of ``m, mm, um, nm``): only for reporting; the
        values above are SI.
    unstable_poles : int or None
        Open-loop poles in the right half plane; computed for a model, given by the spec for an
        FRF (``None``: not known, so base linear stability cannot be judged from the FRF).
    """

    name: str
    system: ResetSystem | None = None
    frf_omega: np.ndarray | None = None
    frf_values: np.ndarray | None = None
    description: str = ""
    source: str | None = field(default=None, compare=False)
    input_unit: str = "command"
    output_unit: str = "m"
    unstable_poles: int | None = None

    def __post_init__(self):
        sys = self.system
        if is_control(sys, "FrequencyResponseData"):
            if self.frf_omega is not None:
                raise ParameterError("system", "expected a FrequencyResponseData or frf_omega/"
                                     "frf_values, not both")
            if sys.ninputs != 1 or sys.noutputs != 1:
                raise ParameterError("system", f"expected a SISO FRD; found {sys.ninputs} "
                                     f"inputs, {sys.noutputs} outputs")
            object.__setattr__(self, "frf_omega", np.asarray(sys.omega, dtype=float))
            data = sys.frdata if hasattr(sys, "frdata") else sys.fresp  # python-control >= 0.10.1
            object.__setattr__(self, "frf_values", np.asarray(data, complex).reshape(-1))
            object.__setattr__(self, "system", None)
        elif is_control(sys, "TransferFunction", "StateSpace"):
            object.__setattr__(self, "system", from_linear(sys, self.name))
        elif sys is not None and not isinstance(sys, ResetSystem):
            raise ParameterError("system", f"expected a model; found {type(sys).__name__}. "
                                 + _CONSTRUCTORS)
        if self.output_unit not in OUTPUT_UNITS:
            raise ParameterError("output_unit", f"expected one of {sorted(OUTPUT_UNITS)}; found "
                                 f"{self.output_unit!r}")
        if self.system is None:
            if self.frf_omega is None or self.frf_values is None:
                raise ParameterError("system", "expected a model or a measured FRF; found "
                                     "neither. " + _CONSTRUCTORS)
            w = np.asarray(self.frf_omega, dtype=float).reshape(-1)
            v = np.asarray(self.frf_values, dtype=complex).reshape(-1)
            if (w.size != v.size or w.size < 2 or not np.all(np.isfinite(w))
                    or not np.all(np.isfinite(v)) or np.any(v == 0) or np.any(w <= 0)
                    or np.any(np.diff(w) <= 0)):
                raise ParameterError("frf_omega", "expected >= 2 points at positive, strictly "
                                     "increasing frequencies with finite non-zero values")
            object.__setattr__(self, "frf_omega", w)
            object.__setattr__(self, "frf_values", v)
            # the measured phase on its branch (REFERENCE: model/phase.py), interpolated later
            object.__setattr__(self, "_frf_phase_deg", frf_phase_deg(w, v))
        elif self.unstable_poles is None:
            n_rhp = int(np.sum(np.linalg.eigvals(self.system.A).real > 0)) \
                if self.system.n_states else 0
            object.__setattr__(self, "unstable_poles", n_rhp)

    def __repr__(self) -> str:
        lo, hi = self.omega_range
        if self.is_model:
            what = f"model, {self.system.n_states} states"
        else:
            what = (f"measured FRF, {self.frf_omega.size} points {lo / 2 / np.pi:.4g}-"
                    f"{hi / 2 / np.pi:.4g} Hz")
        return f"Plant({self.name!r}, {what}, {self.unit})"

    @property
    def is_model(self) -> bool:
        return self.system is not None

    @property
    def output_scale(self) -> float:
        """Metres per ``output_unit`` (1e-6 for um)."""
        return OUTPUT_UNITS[self.output_unit]

    @property
    def unit(self) -> str:
        """Unit of the plant's response in the spec's terms, e.g. ``um/V``."""
        return f"{self.output_unit}/{self.input_unit}"

    @property
    def controller_unit(self) -> str:
        """Unit of a controller (and ``K_p``) around this plant, e.g. ``V/um``."""
        return f"{self.input_unit}/{self.output_unit}"

    @property
    def omega_range(self) -> tuple[float, float]:
        """Frequency range (rad/s) where the plant is known."""
        if self.frf_omega is None:
            return 0.0, np.inf
        return float(self.frf_omega[0]), float(self.frf_omega[-1])

    @property
    def integrators(self) -> int:
        """Poles at the origin (minus zeros there): exact for a model; for an FRF read from the
        magnitude slope at its lowest frequencies (-20 dB/dec per integrator)."""
        if self.system is not None:
            return integrators(self.system)
        return low_frequency_slope_integrators(self.frf_omega, self.frf_values)

    @property
    def asymptote_phase_deg(self) -> float:
        """Phase (deg) of the low-frequency asymptote ``K s^-k``: ``-90 k`` (-180 more for
        ``K < 0``); for an FRF read from its lowest measured points
        (:func:`cloc_cli.model.phase.frf_asymptote_deg`)."""
        if self.system is not None:
            return asymptote_phase_deg(self.system)
        return frf_asymptote_deg(self.frf_omega, self.frf_values)

    def linear(self):
        """The model as a python-control ``StateSpace`` (raises for FRF-only plants)."""
        if self.system is None:
            raise AnalysisError(f"plant {self.name!r} is a measured FRF; this needs a model")
        return self.system.base_linear()

    def _outside(self, omega: np.ndarray) -> np.ndarray:
        lo, hi = self.omega_range
        return (omega < lo * (1 - 1e-12)) | (omega > hi * (1 + 1e-12))

    def _check_inside(self, omega: np.ndarray, outside: str) -> np.ndarray:
        out_of_range = self._outside(omega)
        if outside != "nan" and np.any(out_of_range):
            lo, hi = self.omega_range
            raise AnalysisError(
                f"plant {self.name!r}: measured FRF covers {lo / 2 / np.pi:.6g}.."
                f"{hi / 2 / np.pi:.6g} Hz; asked for {omega.min() / 2 / np.pi:.6g}.."
                f"{omega.max() / 2 / np.pi:.6g} Hz (no extrapolation)")
        return out_of_range

    def frequency_response(self, omega, outside: str = "raise") -> np.ndarray:
        """Complex response (SI) at ``omega`` (rad/s), shape like ``omega``.

        FRF plants interpolate magnitude (log) and phase (on its branch) linearly in log
        frequency and never extrapolate: outside the measured range they raise
        (``outside="raise"``) or give NaN (``outside="nan"``).
        """
        omega = np.asarray(omega, dtype=float)
        if self.system is not None:
            return self.system.frequency_response(omega)
        bad = self._check_inside(omega, outside)
        logw = np.log(self.frf_omega)
        x = np.log(np.where(bad, self.frf_omega[0], omega))
        logmag = np.interp(x, logw, np.log(np.abs(self.frf_values)))
        phase = np.interp(x, logw, np.radians(self._frf_phase_deg))
        return np.where(bad, np.nan + 1j * np.nan, np.exp(logmag + 1j * phase))

    def phase_deg(self, omega, outside: str = "raise") -> np.ndarray:
        """Phase (deg) at ``omega`` (rad/s) on the branch of the low-frequency asymptote
        (:mod:`cloc_cli.model.phase`), shape like ``omega``; NaN outside a measured FRF with
        ``outside="nan"``."""
        omega = np.asarray(omega, dtype=float)
        if self.system is not None:
            return linear_phase_deg(self.system, omega)
        bad = self._check_inside(omega, outside)
        x = np.log(np.where(bad, self.frf_omega[0], omega))
        phase = np.interp(x, np.log(self.frf_omega), self._frf_phase_deg)
        return np.where(bad, np.nan, phase)


def as_plant(obj) -> Plant | None:
    """Accept a :class:`Plant` or a python-control ``TransferFunction``/``StateSpace`` (output
    taken as SI) or ``FrequencyResponseData`` (a measured FRF) wherever a plant is expected;
    ``None`` passes through."""
    if obj is None or isinstance(obj, Plant):
        return obj
    if is_control(obj, "FrequencyResponseData"):
        return Plant(name="plant", system=obj)
    return plant_from_linear(obj)


def plant_from_linear(sys, name: str = "plant", output_scale: float = 1.0) -> Plant:
    """Plant from a python-control ``TransferFunction``/``StateSpace`` (output already SI unless
    ``output_scale`` is given)."""
    if not (isinstance(sys, ResetSystem) or is_control(sys, "TransferFunction", "StateSpace")):
        raise ParameterError("plant", f"expected a Plant or a python-control system; found "
                             f"{type(sys).__name__}. " + _CONSTRUCTORS)
    rs = from_linear(sys, name)
    return Plant(name=name, system=rs.scaled(output_scale))


def plant_from_tf(num, den, name: str = "plant", output_unit: str = "m",
                  description: str = "", source: str | None = None,
                  input_unit: str = "command") -> Plant:
    """Plant ``num(s)/den(s)`` (s in rad/s) from ``input_unit`` to ``output_unit``."""
    if output_unit not in OUTPUT_UNITS:
        raise ParameterError("output_unit", f"expected one of {sorted(OUTPUT_UNITS)}; found "
                             f"{output_unit!r}")
    rs = linear_from_tf(num, den, name).scaled(OUTPUT_UNITS[output_unit])
    return Plant(name=name, system=rs, description=description, source=source,
                 input_unit=input_unit, output_unit=output_unit)
