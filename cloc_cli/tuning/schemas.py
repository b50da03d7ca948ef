"""Tuning-spec schemas (Hz, as the YAML gives them): the objective, constraints, loop and the
CLOC / CgLp tuning specs. Validated into problems by :mod:`cloc_cli.tuning.problem`."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from ..model.blocks import Block
from ..schema import Finite, PositiveFloat, StrictModel
from ..simulation.campaign import PerturbationsSpec
from .objective import (
    CRITERIA,
    DEFAULT_WHERE,
    HOW,
    WHERE,
)


class ObjectiveSpec(StrictModel):
    """Where and how the slopes are judged (:mod:`cloc_cli.tuning.objective`)."""

    where: Literal[WHERE] = DEFAULT_WHERE  # type: ignore[valid-type]
    how: Literal[HOW] | None = None  # type: ignore[valid-type]
    centre_hz: PositiveFloat | None = None
    width_decades: PositiveFloat | None = None
    weights: list[Annotated[list[Finite], Field(min_length=2, max_length=2)]] | None = Field(
        default=None, description="Breakpoints [f_hz, weight], linear in log10 f")


class ConstraintsSpec(StrictModel):
    """Constraints on the DF loop (:class:`LoopConstraints`)."""

    phase_margin_deg: Finite | None = None
    gain_margin_db: PositiveFloat | None = None
    lower_gain_margin_db: PositiveFloat | None = None
    third_harmonic_max_db: Finite | None = None
    third_harmonic_range_hz: Annotated[list[PositiveFloat], Field(min_length=2,
                                                                  max_length=2)] | None = None


class LoopSpec(StrictModel):
    """The loop around a filter tuned from its target: plant, crossover and the blocks that
    follow the filter (the filter is first, fed by the error)."""

    plant: str = Field(description="Plant spec file, relative to the tuning spec")
    crossover_hz: PositiveFloat
    blocks: list[Block] = Field(default_factory=list)


Range = Annotated[list[PositiveFloat], Field(min_length=2, max_length=2)]


class DesignVariablesSpec(StrictModel):
    """Ranges of the structural decision variables of a realisability-constrained design
    (``[low, high]``; a variable left out keeps the filter's value). ``A_rho`` is always free."""

    centre_hz: Range | None = Field(default=None, description="CRONE band centre sqrt(f_l f_h)")
    decades: Range | None = Field(default=None, description="CRONE band width log10(f_h / f_l)")
    nonreset_factor: Range | None = Field(default=None, description="Non-reset poles as a "
                                          "multiple of f_h")
    lowpass_hz: Range | None = Field(default=None, description="Corner of the loop's lowpass1")


class DesignConstraintsSpec(StrictModel):
    """Constraints of a design (DF and closed loop)."""

    phase_margin_deg: Finite = 30.0
    gain_margin_db: PositiveFloat | None = None
    lower_gain_margin_db: PositiveFloat | None = None
    phase_slope_deg_per_dec: Finite | None = Field(default=None, description="DF phase slope "
                                                   "at crossover at least this (the target)")
    validity_margin: Annotated[float, Field(ge=0, lt=1, allow_inf_nan=False)] = 0.05
    clip_fraction: Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)] = 0.0
    base_linear_stable: bool = False


class DesignSpec(StrictModel):
    """A realisability-constrained CLOC design (docs/tune.md, "Designing for the stage")."""

    variables: DesignVariablesSpec = Field(default_factory=DesignVariablesSpec)
    constraints: DesignConstraintsSpec = Field(default_factory=DesignConstraintsSpec)
    objective: Literal["phase_slope", "low_frequency_gain", "table2_rms"] = "phase_slope"
    low_frequency_hz: PositiveFloat = 10.0
    structures: Annotated[int, Field(ge=1, le=4096)] = 48
    a_rho_step: Annotated[float, Field(gt=0, le=1, allow_inf_nan=False)] = 0.1
    candidates: Annotated[int, Field(ge=1, le=256)] = 12
    plants: Annotated[int, Field(ge=1, le=1025)] = 17
    seed: Annotated[int, Field(ge=0)] = 0
    perturbations: PerturbationsSpec | None = None


class ClocTuneSpec(StrictModel):
    """Tuning spec of a CLOC filter (``kind: cloc``); see docs/tune.md."""

    kind: Literal["cloc"]
    name: str | None = None
    description: str = ""
    controller: str | None = Field(default=None, description="Controller spec whose CLOC block "
                                   "is tuned (relative to this file)")
    block: int | None = Field(default=None, description="Index of the CLOC block in it")
    alpha: Finite | None = None
    beta: Finite | None = None
    n: int | None = None
    band_hz: list[Finite] | None = None
    centre_hz: Finite | None = None
    decades: Finite | None = None
    poles_hz: list[PositiveFloat] | None = None
    zeros_hz: list[PositiveFloat] | None = None
    nonreset_poles_hz: list[PositiveFloat] | None = None
    nonreset_factor: PositiveFloat | None = None
    slope_band_hz: list[Finite] | None = Field(default=None, description="Sub-band the "
                                               "objective is evaluated on (default: the band)")
    step: Finite | None = None
    points: int | None = None
    top: int | None = None
    objective: ObjectiveSpec | None = None
    choose: Literal[CRITERIA] | None = None  # type: ignore[valid-type]
    loop: LoopSpec | None = None
    constraints: ConstraintsSpec | None = None
    experiment: str | None = Field(default=None, description="Experiment spec the design will "
                                   "run on (relative to this file; default: the testbed "
                                   "configs/experiments/spyder.yaml)")
    design: DesignSpec | None = None


class CglpTuneSpec(StrictModel):
    """Design spec of a CgLp (``kind: cglp``); exactly one of ``f_ralpha_hz``, ``gamma`` or
    ``phase_lead_deg`` (with ``at_hz``)."""

    kind: Literal["cglp"]
    name: str | None = None
    description: str = ""
    order: Literal[1, 2]
    f_r_hz: PositiveFloat | None = None
    f_r_range_hz: Annotated[list[PositiveFloat], Field(min_length=2, max_length=2)] | None = None
    loop: LoopSpec | None = None
    constraints: ConstraintsSpec | None = None
    f_ralpha_hz: PositiveFloat | None = None
    gamma: Annotated[float, Field(gt=-1, le=1, allow_inf_nan=False)] | None = None
    phase_lead_deg: Finite | None = None
    at_hz: PositiveFloat | None = None
    f_f_hz: PositiveFloat | None = None
    crossover_hz: PositiveFloat | None = None
    damping: PositiveFloat = 1.0


TuneSpec = Annotated[ClocTuneSpec | CglpTuneSpec, Field(discriminator="kind")]
