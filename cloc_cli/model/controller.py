"""A controller: a chain of blocks and a gain, compiled to one :class:`ResetSystem`.

Blocks are listed in signal order starting from the error ``e``. The compiled system resets at
the zero crossings of ``e`` (its own input), the reset condition of every controller in the paper.
Everything downstream (DF/HOSIDF, tuning, stability, simulation) consumes :meth:`compile`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import AnalysisError, SpecError
from .blocks import CompileContext
from .df import describing_function
from .plant import Plant, as_plant
from .system import ResetSystem, from_linear, is_control, series


def first_harmonic_df(system: ResetSystem, omega: float) -> complex:
    """First-harmonic DF of ``system`` at one frequency ``omega`` (rad/s)."""
    return complex(describing_function(system, [omega]).values[0, 0])


def kp_for_crossover(shape: ResetSystem, plant: Plant, omega_c: float) -> float:
    """``K_p`` that puts the DF open loop of ``K_p * shape`` at 0 dB at ``omega_c`` (rad/s).

    Exact: the reset instants do not depend on the output gain, so the DF scales with ``K_p``.
    """
    plant = as_plant(plant)
    plant_value = complex(plant.frequency_response(np.array([omega_c]))[0])
    value = first_harmonic_df(shape, omega_c) * plant_value
    if not np.isfinite(value) or value == 0:
        raise AnalysisError(f"cannot solve K_p at {omega_c / 2 / np.pi:.6g} Hz: the unit-gain open "
                            f"loop there is {value}")
    return float(1.0 / abs(value))



@dataclass(frozen=True)
class KpChoice:
    """The ``K_p`` a controller uses in a loop and where it came from.

    Attributes
    ----------
    value : float
        SI: command per metre (the number that multiplies the compiled system).
    per_unit : float
        The same gain per the output unit of :attr:`unit_plant` (command per ``output_unit``,
        e.g. command/um): the one unit cloc reports K_p in.
    unit : str
        ``input_unit/output_unit`` of :attr:`unit_plant` (``""`` without a plant).
    source : str
        One sentence: ``"spec"`` numbers, or the plant and crossover ``kp: auto`` was solved on.
    solved_on : str or None
        Name of the plant ``kp: auto`` was solved on (None for a numeric ``kp``).
    """

    value: float
    per_unit: float
    unit: str
    source: str
    solved_on: str | None = None


@dataclass(repr=False)
class Controller:
    """A reset controller ``K_p * block_1 * block_2 * ...``.

    Parameters
    ----------
    name : str
    blocks : list
        Block specs from :mod:`cloc_cli.model.blocks`, :class:`ResetSystem` objects, or
        python-control
        ``TransferFunction``/``StateSpace`` objects (linear, not reset).
    kp : float or "auto"
        Output gain in command per the plant's output unit (see :meth:`gain`). ``"auto"`` solves
        it so the DF open loop with :attr:`design_plant` crosses 0 dB at ``crossover_hz``.
    crossover_hz : float, optional
        Target crossover (Hz); also the default for blocks' ``10 w_c`` roll-offs.
    plant : Plant, optional
        The default plant of the loop (open loops, simulations).
    design_plant : Plant, optional
        The plant the controller was designed on: ``kp="auto"`` is solved on it and a numeric
        ``kp`` is read per its output unit, whatever plant the loop is then closed with, unless
        ``resolve_kp`` (default: ``plant``).
    resolve_kp : bool
        Re-solve ``kp="auto"`` on the plant of each loop instead of keeping the design plant's.
    """

    name: str
    blocks: list
    kp: float | str = 1.0
    crossover_hz: float | None = None
    plant: Plant | None = None
    description: str = ""
    source: str | None = field(default=None, compare=False)
    design_plant: Plant | None = None
    resolve_kp: bool = False

    def __post_init__(self):
        self.plant = as_plant(self.plant)
        self.design_plant = as_plant(self.design_plant) or self.plant
        if isinstance(self.kp, str) and self.kp != "auto":
            raise SpecError(f"expected a number or 'auto'; found {self.kp!r}", key_path="kp")
        if not self.blocks:
            raise SpecError("expected at least one block; found none", key_path="blocks")

    def __repr__(self) -> str:
        names = [getattr(b, "type", type(b).__name__) for b in self.blocks]
        kp = self.kp if isinstance(self.kp, str) else f"{self.kp:.6g}"
        parts = [repr(self.name), f"blocks [{', '.join(names)}]", f"kp={kp}"]
        if self.crossover_hz is not None:
            parts.append(f"crossover_hz={self.crossover_hz:g}")
        if self.plant is not None:
            parts.append(f"plant={self.plant.name!r}")
        if self.design_plant is not None and self.design_plant is not self.plant:
            parts.append(f"design_plant={self.design_plant.name!r}")
        return f"Controller({', '.join(parts)})"

    @property
    def crossover(self) -> float | None:
        """Target crossover (rad/s)."""
        return None if self.crossover_hz is None else 2 * math.pi * self.crossover_hz

    def shape(self) -> ResetSystem:
        """The compiled chain with unit gain (``K_p = 1``)."""
        ctx = CompileContext(crossover=self.crossover)
        parts = []
        for i, block in enumerate(self.blocks):
            try:
                if isinstance(block, ResetSystem) or is_control(block, "TransferFunction",
                                                                 "StateSpace"):
                    parts.append(from_linear(block, f"block{i}"))
                else:
                    parts.append(block.compile(ctx))
            except SpecError as err:
                raise err.located(file=self.source, prefix=f"controller.blocks[{i}]") from None
        return series(*parts)

    def kp_choice(self, plant: Plant | None = None, shape: ResetSystem | None = None,
                  resolve: bool | None = None) -> KpChoice:
        """The ``K_p`` this controller uses in a loop with ``plant`` (default its own), and
        where it came from.

        * numeric ``kp``: read per the output unit of :attr:`design_plant` (the plant of the
          spec it was written for; the loop's plant when there is none), command per output
          unit: the unit ``cloc bode`` reports K_p in, so a printed K_p copied into a spec
          gives the same loop. Without any plant it is taken as it is.
        * ``kp: auto``: solved so the DF open loop with :attr:`design_plant` crosses 0 dB at
          ``crossover_hz``, kept whatever plant the loop is closed with; re-solved on the
          loop's ``plant`` when ``resolve`` (default :attr:`resolve_kp`) or when the controller
          has no design plant.

        ``shape`` passes an already compiled :meth:`shape`.
        """
        kind, on, source = self._kp_basis(plant, resolve)
        if kind == "numeric":
            scale = on.output_scale if on is not None else 1.0
            unit = on.controller_unit if on is not None else ""
            return KpChoice(float(self.kp) / scale, float(self.kp), unit, source)
        value = kp_for_crossover(self.shape() if shape is None else shape, on, self.crossover)
        return KpChoice(value, value * on.output_scale, on.controller_unit, source, on.name)

    def kp_source(self, plant: Plant | None = None, resolve: bool | None = None) -> str:
        """:attr:`KpChoice.source` of :meth:`kp_choice` (same arguments), without solving
        anything (cheap: for tables of many controllers)."""
        return self._kp_basis(plant, resolve)[2]

    def _kp_basis(self, plant, resolve):
        """``(kind, plant, sentence)``: ``"numeric"`` and the plant whose output unit the
        spec's number is read per (None: taken as it is), or ``"auto"`` and the plant it is
        solved on; the sentence is :attr:`KpChoice.source`."""
        loop_plant = as_plant(plant) or self.plant
        resolve = self.resolve_kp if resolve is None else bool(resolve)
        design = self.design_plant
        if self.kp != "auto":
            unit_plant = design or loop_plant
            unit = unit_plant.controller_unit if unit_plant is not None else ""
            how = f"numeric kp in the spec ({unit})" if unit else "numeric kp in the spec"
            return "numeric", unit_plant, how
        on, why = design, ("the loop's plant" if design is loop_plant
                           else "the plant it was designed on")
        if design is None:
            on, why = loop_plant, "the loop's plant"
        elif resolve and loop_plant is not None:
            on, why = loop_plant, "the loop's plant, re-solved (resolve_kp)"
        if on is None or self.crossover is None:
            raise SpecError("expected crossover_hz and a plant for kp: auto (give --plant or "
                            "'plant:' in the spec); found "
                            + ("no plant" if on is None else "no crossover_hz"),
                            file=self.source, key_path="controller.kp")
        return "auto", on, f"kp: auto at {self.crossover_hz:g} Hz on plant {on.name!r} ({why})"

    def gain(self, plant: Plant | None = None, shape: ResetSystem | None = None,
             resolve: bool | None = None) -> float:
        """``K_p`` in SI (command per metre) in a loop with ``plant``: see :meth:`kp_choice`."""
        return self.kp_choice(plant, shape, resolve).value

    def compile(self, plant: Plant | None = None) -> ResetSystem:
        """The one model of this controller: ``(A, B, C, D, A_R)`` with ``K_p`` applied."""
        return self.compile_with_kp(plant)[0]

    def compile_with_kp(self, plant: Plant | None = None, resolve: bool | None = None
                        ) -> tuple[ResetSystem, KpChoice]:
        """:meth:`compile` and the :class:`KpChoice` it applied (one solve of ``kp: auto``).

        Parameters
        ----------
        plant : Plant, optional
            The loop's plant (default :attr:`plant`).
        resolve : bool, optional
            As in :meth:`kp_choice` (default :attr:`resolve_kp`).

        Returns
        -------
        system : ResetSystem
            The compiled chain times ``choice.value``.
        choice : KpChoice
        """
        shape = self.shape()
        choice = self.kp_choice(plant, shape, resolve)
        return shape.scaled(choice.value), choice

    def base_linear(self, plant: Plant | None = None):
        """Base linear controller (reset ignored) as a python-control ``StateSpace``."""
        return self.compile(plant).base_linear()
