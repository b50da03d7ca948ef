"""Tuning problems: :class:`ClocProblem` / :class:`CglpProblem` (Hz at this boundary), the loop a
filter is tuned in, the loop constraints and the checks of the run arguments (``step``, ``points``,
``top``). Specs are validated into problems by :mod:`cloc_cli.tuning.validate` (``cloc_problem``,
``cglp_problem`` are re-exported here)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ParameterError, SpecError
from ..model.blocks import CLOC
from ..model.controller import Controller
from ..model.crone import target_slopes
from ..model.plant import Plant
from ..model.system import ResetSystem
from .objective import (
    DEFAULT_CRITERION,
    DEFAULT_HOW,
    DEFAULT_WHERE,
    DEFAULT_WINDOW_DECADES,
    Objective,
)
from .schemas import (  # noqa: F401 (re-exported)
    CglpTuneSpec,
    ClocTuneSpec,
    ConstraintsSpec,
    DesignSpec,
    LoopSpec,
    ObjectiveSpec,
    TuneSpec,
)

TWO_PI = 2 * math.pi
DEFAULT_STEP = 0.05
DEFAULT_POINTS = 21
DEFAULT_TOP = 5
DEFAULT_NONRESET_FACTOR = 10.0


@dataclass(frozen=True)
class LoopConstraints:
    """Constraints on the DF loop (``None`` = not imposed).

    Attributes
    ----------
    phase_margin_deg : float
        DF phase margin at the crossover at least this.
    gain_margin_db : float
        Gain *increase* margin at least this (dB > 0).
    lower_gain_margin_db : float
        A conditionally stable loop must tolerate a gain *reduction* of at least this (dB > 0).
    third_harmonic_max_db : float
        ``20 log10 |L_3 / L_1|`` at most this over ``third_harmonic_range_hz`` (default: at
        the crossover only).
    """

    phase_margin_deg: float | None = None
    gain_margin_db: float | None = None
    lower_gain_margin_db: float | None = None
    third_harmonic_max_db: float | None = None
    third_harmonic_range_hz: tuple[float, float] | None = None

    @property
    def any(self) -> bool:
        return any(v is not None for v in (self.phase_margin_deg, self.gain_margin_db,
                                           self.lower_gain_margin_db,
                                           self.third_harmonic_max_db))

    @property
    def margins_needed(self) -> bool:
        return self.gain_margin_db is not None or self.lower_gain_margin_db is not None

    def describe(self) -> str:
        parts = []
        if self.phase_margin_deg is not None:
            parts.append(f"PM >= {self.phase_margin_deg:g} deg")
        if self.gain_margin_db is not None:
            parts.append(f"GM >= {self.gain_margin_db:g} dB")
        if self.lower_gain_margin_db is not None:
            parts.append(f"gain-reduction margin >= {self.lower_gain_margin_db:g} dB")
        if self.third_harmonic_max_db is not None:
            rng = self.third_harmonic_range_hz
            at = "at crossover" if rng is None else f"over [{rng[0]:g}, {rng[1]:g}] Hz"
            parts.append(f"|L3/L1| <= {self.third_harmonic_max_db:g} dB {at}")
        return ", ".join(parts) or "none"


@dataclass(frozen=True)
class TuneLoop:
    """The loop a filter is tuned in (Hz at this boundary).

    Attributes
    ----------
    plant : Plant
    plant_path : Path or None
        Its spec file (absolute), written into ``tuned.yaml``.
    crossover_hz : float
        ``K_p`` is re-solved for a DF crossover here at every candidate.
    blocks : list
        The controller's blocks (block specs); ``blocks[index]`` is the tuned element (the CLOC
        filter, or the CgLp), replaced by each candidate.
    index : int
    """

    plant: Plant
    plant_path: Path | None
    crossover_hz: float
    blocks: list
    index: int = 0

    def controller(self, element, name: str = "tuned") -> Controller:
        """The whole controller with ``element`` (a block spec) in place (``kp: auto``)."""
        blocks = list(self.blocks)
        blocks[self.index] = element
        return Controller(name=name, blocks=blocks, kp="auto", crossover_hz=self.crossover_hz,
                          plant=self.plant)


#: ``(plant spec path, plant)`` of a loop, as read by :func:`cloc_cli.io.specs.load_tuning_spec`.
PlantInput = tuple[Path, Plant]


@dataclass(frozen=True)
class ClocProblem:
    """A validated CLOC tuning problem (Hz at this boundary).

    Attributes
    ----------
    name : str
        Output folder name (``DIR/tune/<name>/``).
    alpha, beta : float
        Target order ``alpha + j beta``; ``beta ln 10 > 0``.
    band_hz : tuple of float
        ``(f_l, f_h)`` over which the slopes are matched.
    poles_hz, zeros_hz, nonreset_hz : ndarray, shape (N,)
        Reset-lag poles (in series order), linear zeros and non-reset poles.
    reference_a_rho : ndarray, shape (N,) or None
        ``a_rho`` of the referenced controller's block (e.g. Table I), for comparison.
    controller_path : Path or None
        Controller spec whose block is tuned; ``block`` is its index.
    objective : Objective or None
        Where and how the slopes are judged (None: :meth:`slope_objective`'s default).
    criterion : str
        Second criterion within the solution family (:data:`CRITERIA`).
    loop : TuneLoop or None
        The loop the filter is tuned in (plant, crossover, the whole controller).
    constraints : LoopConstraints
    loop_note : str
        Why a referenced controller's loop is not used (empty otherwise).
    experiment_path : Path or None
        The experiment spec the tuning spec names (absolute; None: the default testbed).
    design : DesignSpec or None
        The realisability-constrained design asked for (:mod:`cloc_cli.tuning.design`).
    """

    name: str
    description: str
    alpha: float
    beta: float
    band_hz: tuple[float, float]
    poles_hz: np.ndarray
    zeros_hz: np.ndarray
    nonreset_hz: np.ndarray
    source: str | None = None
    reference_a_rho: np.ndarray | None = None
    controller_path: Path | None = None
    block: int | None = None
    crone: dict | None = None
    slope_band_hz: tuple[float, float] | None = None
    step: float = DEFAULT_STEP
    points: int = DEFAULT_POINTS
    top: int = DEFAULT_TOP
    objective: Objective | None = None
    criterion: str = DEFAULT_CRITERION
    loop: TuneLoop | None = None
    constraints: LoopConstraints = field(default_factory=LoopConstraints)
    loop_note: str = ""
    experiment_path: Path | None = None
    design: DesignSpec | None = None

    @property
    def n(self) -> int:
        return int(self.poles_hz.size)

    @property
    def objective_band_hz(self) -> tuple[float, float]:
        """Band of ``where: band`` objectives (``slope_band_hz`` or the band)."""
        return self.slope_band_hz if self.slope_band_hz is not None else self.band_hz

    @property
    def centre_hz(self) -> float:
        """Centre of the slope objective (crossover, else band centre)."""
        return self.slope_objective().centre_hz

    def slope_objective(self, points: int | None = None) -> Objective:
        """The objective (default: least squares over 1/3 decade around the band centre; a
        spec with a loop centres it on the crossover), with ``points`` frequencies if given."""
        obj = self.objective
        if obj is None:
            f_l, f_h = self.band_hz
            obj = Objective(DEFAULT_WHERE, DEFAULT_HOW, math.sqrt(f_l * f_h),
                            self.objective_band_hz, DEFAULT_WINDOW_DECADES, self.points,
                            None, "band centre")
        if points is not None and points != obj.points:
            obj = dataclasses.replace(obj, points=points)
        return obj

    @property
    def target_slopes(self) -> tuple[float, float]:
        """``(20 alpha dB/dec, beta ln10 in deg/dec)``."""
        g, p = target_slopes(self.alpha, self.beta)
        return float(g), float(p)

    def cloc_block(self, a_rho) -> CLOC:
        """The CLOC block spec with explicit lists and the given ``a_rho``."""
        return CLOC(type="cloc", poles_hz=[float(v) for v in self.poles_hz],
                    zeros_hz=[float(v) for v in self.zeros_hz],
                    nonreset_poles_hz=[float(v) for v in self.nonreset_hz],
                    a_rho=[float(v) for v in a_rho], alpha=self.alpha, beta=self.beta,
                    band_hz=[float(self.band_hz[0]), float(self.band_hz[1])])

    def system(self, a_rho) -> ResetSystem:
        """The compiled CLOC filter (the core model) with reset factors ``a_rho``."""
        return self.cloc_block(a_rho).compile()


@dataclass(frozen=True)
class CglpProblem:
    """A validated CgLp design problem (see :func:`design_cglp`)."""

    name: str
    description: str
    spec: CglpTuneSpec
    source: str | None = None
    loop: TuneLoop | None = None
    constraints: LoopConstraints = field(default_factory=LoopConstraints)
    f_r_range_hz: tuple[float, float] | None = None

    @property
    def mode(self) -> str:
        s = self.spec
        if self.f_r_range_hz is not None:
            return "loop"
        if s.f_ralpha_hz is not None:
            return "corner"
        if s.gamma is not None:
            return "gamma"
        return "phase_lead"


def _bad(message: str, file: str | None, key: str):
    """A spec value (``file`` given) is a :class:`SpecError`, an argument a ParameterError."""
    if file is None:
        raise ParameterError(key, message)
    raise SpecError(message, file=file, key_path=key)


def check_step(step, key_path: str = "step", file: str | None = None) -> float:
    """Validate the grid step ``delta`` in (0, 2]."""
    if not isinstance(step, int | float) or not math.isfinite(step) or not 0 < step <= 2:
        _bad(f"expected a grid step delta in (0, 2]; found {step!r}", file, key_path)
    return float(step)


def check_points(points, key_path: str = "points", file: str | None = None) -> int:
    """Validate the number of band frequencies ``M >= 3``."""
    if isinstance(points, bool) or not isinstance(points, int) or points < 3:
        _bad(f"expected an integer number of band frequencies >= 3; found {points!r}", file,
             key_path)
    return points


def check_top(top, key_path: str = "top", file: str | None = None) -> int:
    if isinstance(top, bool) or not isinstance(top, int) or top < 1:
        _bad(f"expected an integer >= 1; found {top!r}", file, key_path)
    return top



def __getattr__(name: str):
    """``cloc_problem`` / ``cglp_problem`` / ``loop_range_issue`` live in
    :mod:`cloc_cli.tuning.validate` (imported on first use: it imports this module)."""
    if name in ("cloc_problem", "cglp_problem", "loop_range_issue"):
        from . import validate

        return getattr(validate, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
