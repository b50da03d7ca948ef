"""DF/HOSIDF Bode data of controllers and open loops: what ``cloc bode`` computes.

:func:`bode_data` evaluates one controller (and its open loop when a plant is given) and returns a
:class:`BodeData`; :mod:`cloc_cli.io.formats.bode` turns it into ``cloc bode``'s CSV rows and
:func:`cloc_cli.api.bode.bode` does the whole command.

Units: the data objects are SI and rad/s like the rest of the library; the rows and the summary
are reports, in Hz and in the plant's units (a controller around a plant from V to um is
reported in V/um, and so is ``K_p``). Phases are on the branch of the low-frequency asymptote
(:mod:`cloc_cli.model.phase`), the reset part's branch taken from a fixed grid
(:func:`branch_grid`) so they do not depend on the frequencies asked for.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..errors import AnalysisError
from ..model.blocks import CLOC
from ..model.closedloop import close_loop
from ..model.controller import Controller
from ..model.crone import complex_order_response
from ..model.df import HarmonicResponse, check_frequencies, describing_function
from ..model.grid import log_grid as default_grid
from ..model.plant import Plant, as_plant
from ..model.system import ResetSystem
from .loop import (
    LoopSummary,
    NyquistCheck,
    base_linear_nyquist,
    loop_summary,
    plant_times,
    summary_grid,
)


@dataclass(frozen=True)
class BodeData:
    """Everything ``cloc bode`` reports for one controller.

    Attributes
    ----------
    name : str
    kp : float
        Output gain applied, SI (input units per metre); reported per the plant's output unit
        in :attr:`summary`.
    system : ResetSystem
        The compiled controller.
    controller : HarmonicResponse
        DF/HOSIDF of the controller on the requested frequencies (SI).
    open_loop : HarmonicResponse or None
        ``G_n(w) P(j n w)`` when a plant is given.
    summary : LoopSummary
        From the dense internal grid (:func:`cloc_cli.analysis.loop.summary_grid`).
    base_linear_margin : float or None
        ``-max Re eig`` of the base linear closed loop (rad/s); None without a plant model.
    plant : Plant or None
    phase_reference : HarmonicResponse
        The controller's DF/HOSIDF on :func:`branch_grid`; the reset part of every reported
        phase takes its branch from it. Evaluated on the search path (values within about
        1e-12 relative of the exact ones for a defective reset block, the same otherwise;
        ``phase_reference.exact()`` gives the exact ones).
    nyquist : NyquistCheck or None
        Base linear stability of a loop with a measured FRF plant (Nyquist criterion).
    kp_source : str
        Where ``kp`` came from (:attr:`cloc_cli.model.controller.KpChoice.source`).
    """

    name: str
    kp: float
    system: ResetSystem
    controller: HarmonicResponse
    open_loop: HarmonicResponse | None
    summary: LoopSummary
    base_linear_margin: float | None
    plant: Plant | None
    phase_reference: HarmonicResponse
    nyquist: NyquistCheck | None = None
    kp_source: str = ""

    @property
    def plant_name(self) -> str | None:
        return None if self.plant is None else self.plant.name

    @property
    def base_linear_stable(self) -> bool | None:
        if self.base_linear_margin is not None:
            return self.base_linear_margin > 0
        return None if self.nyquist is None else self.nyquist.stable

    @property
    def base_linear_check(self) -> str:
        """How :attr:`base_linear_stable` was decided, or why it is empty."""
        if self.plant is None:
            return "no plant"
        if self.base_linear_margin is not None:
            return "eigenvalues"
        return self.nyquist.reason

    @property
    def controller_reported(self) -> HarmonicResponse:
        """The controller's DF/HOSIDF in the plant's units (e.g. V/um), as reported."""
        if self.plant is None:
            return self.controller
        return self.controller.scaled(self.plant.output_scale, self.plant.controller_unit)


#: Density of the grid the reset part of a phase takes its branch from (points per decade).
BRANCH_POINTS_PER_DECADE = 200


def branch_grid(omega=None) -> np.ndarray:
    """The grid the reset part of every reported phase takes its branch from (rad/s): 0.1 Hz to
    20 kHz (the summary grid's span), extended to cover ``omega``, 200 points per decade. The
    reset part ``arg(G_n / G_bls)`` is smooth (the fast parts of a phase are in the exact base
    linear term), so this density is ample."""
    f_lo, f_hi = 0.1, 2.0e4
    if omega is not None:
        omega = check_frequencies(omega)
        f_lo, f_hi = min(f_lo, omega.min() / (2 * np.pi)), max(f_hi, omega.max() / (2 * np.pi))
    decades = np.log10(f_hi / f_lo)
    n = int(np.ceil(decades * BRANCH_POINTS_PER_DECADE)) + 1
    return 2 * np.pi * np.logspace(np.log10(f_lo), np.log10(f_hi), n)


def _dense_harmonics(harmonics) -> tuple[int, ...]:
    return tuple(sorted(set(int(h) for h in np.atleast_1d(harmonics)) | {1, 3}))


def bode_data(controller: Controller, omega, harmonics=(1, 3, 5), plant: Plant | None = None,
              resolve_kp: bool | None = None) -> BodeData:
    """DF/HOSIDF of ``controller`` (and of its open loop with ``plant`` or its own plant).

    Parameters
    ----------
    controller : Controller
    omega : array_like, shape (K,)
        Evaluation frequencies (rad/s).
    harmonics : sequence of int, shape (H,)
    plant : Plant or python-control system, optional
        The open loop's plant (default the controller's own).
    resolve_kp : bool, optional
        Re-solve ``kp="auto"`` on ``plant`` instead of keeping the K_p of the controller's
        design plant (default :attr:`Controller.resolve_kp`).
    """
    omega = check_frequencies(omega)
    plant = as_plant(plant) or controller.plant
    shape = controller.shape()
    choice = controller.kp_choice(plant, shape, resolve_kp)
    kp = choice.value
    system = shape.scaled(kp)
    # the branch reference serves only its phase's whole turns: on the search path (cheaper
    # for a defective reset block), checked against every branch it gives (df.on_branch_of)
    reference = describing_function(system, branch_grid(omega), _dense_harmonics(harmonics),
                                    search=True)
    ctrl, ol = _responses(system, plant, omega, harmonics, reference)
    summary = loop_summary(controller.name, system, plant, kp)
    margin = nyquist = None
    if plant is not None and plant.is_model:
        margin = close_loop(plant, system).stability_margin()
    elif plant is not None:
        nyquist = base_linear_nyquist(system, plant)
    return BodeData(controller.name, kp, system, ctrl, ol, summary, margin, plant, reference,
                    nyquist, choice.source)


def _responses(system: ResetSystem, plant: Plant | None, omega, harmonics,
               reference: HarmonicResponse):
    """Controller DF/HOSIDF on ``omega`` (phase on ``reference``'s branch) and, with a plant,
    the open loop from the same DF."""
    ctrl = describing_function(system, omega, harmonics).on_branch_of(reference)
    return ctrl, (None if plant is None else plant_times(ctrl, plant))


def with_responses(data: BodeData, omega, harmonics) -> BodeData:
    """The same controller's data on other frequencies/harmonics (summary and phase branch kept:
    they do not depend on them); used for the figures' grid."""
    ctrl, ol = _responses(data.system, data.plant, check_frequencies(omega), harmonics,
                          data.phase_reference)
    return dataclasses.replace(data, controller=ctrl, open_loop=ol)


def outside_frf_count(data: BodeData) -> int:
    """Open-loop values left empty because a measured FRF does not reach ``n f``."""
    if data.open_loop is None or data.plant is None or data.plant.is_model:
        return 0
    vals = data.open_loop.values
    return int(np.sum(~np.isfinite(vals) & data.open_loop.valid[:, None]))


def cloc_blocks(controller: Controller) -> list[CLOC]:
    """The CLOC blocks of a controller whose target order (``alpha``, ``beta``) is known."""
    return [b for b in controller.blocks
            if isinstance(b, CLOC) and b.alpha is not None and b.beta is not None]


@dataclass(frozen=True)
class ComplexOrderComparison:
    """A CLOC filter's DF beside the ideal ``(j w)^(alpha + j beta)`` (Fig. 1/4).

    The ideal response fixes slopes, not levels (its phase depends on the frequency unit), so
    ``target`` is aligned to the filter's DF in gain and phase at the band's geometric centre.
    """

    name: str
    alpha: float
    beta: float
    band_hz: tuple[float, float]
    filter: HarmonicResponse
    target: np.ndarray
    centre_hz: float = float("nan")
    target_phase_deg: np.ndarray | None = None


def complex_order_comparison(block: CLOC, omega, name: str = "CLOC") -> ComplexOrderComparison:
    """Compare one CLOC block's DF with its ideal complex-order target on ``omega`` (rad/s)."""
    omega = check_frequencies(omega)
    band = block.band()
    if band is None:
        poles, zeros = block.poles_zeros_hz()
        band = (float(min(poles.min(), zeros.min())), float(max(poles.max(), zeros.max())))
    centre = 2 * np.pi * np.sqrt(band[0] * band[1])
    system = block.compile()
    resp = describing_function(system, omega, harmonics=(1,))
    at = describing_function(system, [centre], harmonics=(1,)).on_branch_of(resp)
    at_centre = at.values[0, 0]
    if not np.isfinite(at_centre):
        raise AnalysisError(f"{name}: DF undefined at the band centre")
    ideal = complex_order_response(omega, block.alpha, block.beta)
    ideal_centre = complex_order_response(np.array([centre]), block.alpha, block.beta)[0]
    target = ideal * (at_centre / ideal_centre)
    # the target's phase alpha 90 + beta ln(w) (deg, continuous), through the filter's at centre
    ideal_phase = np.degrees(block.alpha * np.pi / 2 + block.beta * np.log(omega))
    ideal_phase_centre = np.degrees(block.alpha * np.pi / 2 + block.beta * np.log(centre))
    target_phase = ideal_phase + (at.phase_deg[0, 0] - ideal_phase_centre)
    return ComplexOrderComparison(name, block.alpha, block.beta, band, resp, target,
                                  centre / (2 * np.pi), target_phase)


__all__ = ["BodeData", "bode_data", "with_responses", "summary_grid", "default_grid",
           "branch_grid", "complex_order_comparison", "ComplexOrderComparison", "cloc_blocks",
           "outside_frf_count"]
