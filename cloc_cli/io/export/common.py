"""Shared pieces of the export generators: identifiers, number literals, provenance."""

from __future__ import annotations

import importlib.metadata
import re
from dataclasses import dataclass, field

import numpy as np

from ...errors import AnalysisError, ParameterError, SpecError

PRECISIONS = ("double", "single")
#: longest identifier prefix (MATLAB names are at most 63 characters, ``<prefix>_step``; note
#: that C99 only guarantees 31 significant characters of an external name)
MAX_PREFIX = 40


def identifier(name: str) -> str:
    """A C and MATLAB identifier prefix from a controller name.

    ``"CLOC-PI 1"`` -> ``"cloc_pi_1"``; a name starting with a digit gets ``c_`` in front.

    Raises
    ------
    SpecError
        When the prefix would be longer than :data:`MAX_PREFIX` characters.
    """
    ident = re.sub(r"[^a-z0-9]+", "_", name.lower()).strip("_") or "controller"
    if ident[0].isdigit():
        ident = "c_" + ident
    if len(ident) > MAX_PREFIX:
        raise SpecError(f"expected a controller name giving an identifier of at most "
                        f"{MAX_PREFIX} characters; found {ident!r} ({len(ident)}) from "
                        f"{name!r}", key_path="name")
    return ident


def check_precision(precision: str) -> str:
    if precision not in PRECISIONS:
        raise ParameterError("precision", f"expected one of {PRECISIONS}; found "
                             f"{precision!r}")
    return precision


FLOAT32_MAX = float(np.finfo(np.float32).max)


def real_value(value: float, precision: str) -> float:
    """The coefficient as the code stores it: the double, or its float32 rounding.

    Raises
    ------
    AnalysisError
        A value beyond the float32 range in single precision.
    """
    value = float(value)
    if precision != "single":
        return value
    if abs(value) > FLOAT32_MAX:
        raise AnalysisError(f"expected coefficients within the single-precision range "
                            f"(|x| <= {FLOAT32_MAX:.4g}); found {value!r} (use --precision "
                            "double)")
    return float(np.float32(value))


def literal(value: float, precision: str) -> str:
    """Decimal literal that reads back exactly (``repr`` of the stored value).

    Single precision writes the exact decimal of the float32 value (a double ``repr``), which
    every correctly rounding reader maps back to that float32, with no double rounding.
    """
    text = repr(real_value(value, precision))
    if "e" not in text and "." not in text:  # repr of a float always has one, but be sure
        text += ".0"
    return text


#: unit of the error ``e`` every exported step takes: metres, the library's SI unit, so the
#: coefficients are the simulation's bit for bit whatever the plant spec's ``output_unit``
ERROR_UNIT = "m"


def no_trigraphs(text: str) -> str:
    """``text`` with every ``??`` broken up (``? ?``): no C trigraph (``??/`` = ``\\``) left."""
    while "??" in text:
        text = text.replace("??", "? ?")
    return text


def one_line(text: str) -> str:
    """Text safe inside a one-line comment of C (no ``*/``), MATLAB (no newline) or JSON."""
    text = re.sub(r"[\x00-\x1f\x7f]+", " ", str(text))
    return text.replace("*/", "* /").replace("/*", "/ *")


def cloc_version() -> str:
    """The installed cloc version (``"unknown"`` when run from a source tree not installed)."""
    try:
        return importlib.metadata.version("cloc-cli")
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


@dataclass(frozen=True)
class Provenance:
    """Where an exported controller came from (written into every artifact).

    Attributes
    ----------
    name : str
        The controller spec's ``name``.
    spec : str or None
        Controller spec file.
    plant : str or None
        Plant name (the one ``kp: auto`` was solved against and the runs used).
    experiment : str or None
        Experiment spec file (sample rate, discretisation, saturation).
    version : str
        cloc version (default: the installed one).
    output_unit : str
        The plant's output unit (its spec's ``output_unit``): K_p is reported per this unit.
    output_scale : float
        Metres per ``output_unit`` (1e-9 for nm).
    input_unit : str or None
        The plant's input (command) unit.
    kp_source : str or None
        Where K_p came from (:attr:`cloc_cli.model.controller.KpChoice.source`: the spec's
        number, or the plant ``kp: auto`` was solved on).
    """

    name: str
    spec: str | None = None
    plant: str | None = None
    experiment: str | None = None
    version: str = field(default_factory=cloc_version)
    output_unit: str = "m"
    output_scale: float = 1.0
    input_unit: str | None = None
    kp_source: str | None = None

    @property
    def command_unit(self) -> str:
        """The command's unit in a sentence (``"A"``, or ``"command units"``)."""
        return "command units" if self.input_unit in (None, "command") else self.input_unit

    @property
    def kp_unit(self) -> str:
        """K_p's unit, command per plant output unit (``"A/nm"``)."""
        return f"{self.input_unit or 'command'}/{self.output_unit}"

    def kp_per_output_unit(self, ctrl) -> float | None:
        """K_p in command per the plant's output unit (what the specs and ``cloc bode`` use)."""
        return None if ctrl.kp is None else ctrl.kp * self.output_scale

    def units_line(self) -> str:
        """The first line of every generated file after its title: what ``e`` and ``u`` are."""
        scale = ("" if self.output_unit == ERROR_UNIT else
                 f"; the plant's output unit is {self.output_unit}: e [m] = "
                 f"{self.output_scale!r} * e [{self.output_unit}]")
        return (f"units: input e = r - y in {ERROR_UNIT} (metres){scale}; output u in "
                f"{self.command_unit}")

    def lines(self, ctrl, precision: str) -> list[str]:
        """Human-readable provenance lines for a :class:`DiscreteController`."""
        sat = ctrl.saturation
        ops = ctrl.operation_count()
        kp = self.kp_per_output_unit(ctrl)
        unit = f"{self.command_unit} per {self.output_unit}"
        kp_line = ("K_p: (not recorded)" if kp is None else
                   f"K_p: {kp!r} {unit} (the spec's unit; applied in C and D"
                   + (f", which take e in m: {ctrl.kp!r} per m)" if self.output_unit != "m"
                      else ")"))
        aw = ctrl.anti_windup
        if aw == "clamping":
            windup = (f"anti-windup: clamping of the integrator states "
                      f"{[int(i) for i in ctrl.aw_index]} while the command is clipped")
        elif aw == "back_calculation":
            windup = (f"anti-windup: back-calculation of the integrator states "
                      f"{[int(i) for i in ctrl.aw_index]} (tracking time "
                      f"{ctrl.tracking_time!r} s) while the command is clipped")
        else:
            windup = "anti-windup: none"
        return [
            one_line(self.units_line()),
            f"controller: {one_line(self.name)}",
            f"spec: {one_line(self.spec or '(built in Python)')}",
            f"plant: {one_line(self.plant or '(none)')}",
            f"experiment: {one_line(self.experiment or '(none)')}",
            kp_line,
        ] + ([f"K_p source: {one_line(self.kp_source)}"] if self.kp_source else []) + [
            f"sample rate: {ctrl.sample_rate_hz!r} Hz (sample time {ctrl.sample_time!r} s)",
            f"discretisation: {ctrl.discretisation}; coordinates: {ctrl.coordinates}"
            + (" (bit for bit the simulation kernel's)" if ctrl.coordinates == "simulation"
               else " (the compiled system's block cascade)"),
            f"precision: {precision}",
            f"states: {ctrl.n_states}; reset states: {int(np.sum(ctrl.continuous.reset_mask))}"
            f"; stored coefficients: {ctrl.coefficients()}",
            "reset: when e == 0 or e * e_prev < 0 (e_prev = 0 at rest), before the output: "
            "x <- R x + r_e e" + ("; not after a clipped command (blocks_reset)"
                                  if ctrl.blocks_reset else "")
            if ctrl.has_reset else "reset: none (no reset states)",
            "saturation: " + (f"u = u_fb + u_ff clipped to [{sat[0]!r}, {sat[1]!r}]" if sat
                              else "none") + "; " + windup,
            "non-finite e (NaN or inf): the sample is held (state, e_prev and the last command "
            "kept, no reset) and counted as a fault",
            f"operations per step: {ops.multiplies} mul, {ops.additions} add, "
            f"{ops.comparisons} compare (+{ops.reset_multiplies} mul, {ops.reset_additions} add "
            "on a reset)",
            f"generated by cloc {self.version} (cloc export)",
        ]
