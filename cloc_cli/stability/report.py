"""Stability report and verdict of one loop (``cloc stability``)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import AnalysisError
from ..model.closedloop import ClosedLoop
from .continuous_map import VERDICT_CONTINUOUS_MAP, ContinuousCertificate, continuous_certificate
from .coordinates import _BISECTION_TOL, OrderedLoop, order_loop
from .evidence import SimulationEvidence, simulate_evidence
from .frequency import FrequencyCheck, frequency_check
from .hbeta import HbetaResult, hbeta_lmi
from .reset_interval import ResetIntervalResult, reset_interval_condition
from .sampled import VERDICT_SAMPLED, SampledLoop
from .sampled_verdict import SampledAnalysis, analyse_sampled

VERDICT_LINEAR = "certified stable (linear)"
VERDICT_HBETA = "certified stable (H_beta)"
VERDICT_SIM = "not certified; all simulations decay"
VERDICT_UNSTABLE = "unstable"
VERDICT_INCONCLUSIVE = "not certified; simulations inconclusive"

#: the one rule for what simulations say, continuous-time and sampled alike (printed by the CLI)
VERDICT_RULE = (
    "A simulation decays when its decay rate is positive and ||x|| drops by more than 1e3 over "
    "the run, and diverges when its rate is negative and ||x|| grows by more than 1e3. "
    "'all simulations decay': every run decays; 'unstable': some run diverges; otherwise "
    "'simulations inconclusive' (a longer --horizon or --sampled-horizon can decide). A "
    "verified certificate (H_beta, reset-map LMI) decides before the simulations, except that "
    "a diverging run is never certified.")


# ----------------------------------------------------------------------------------------------
# the report
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class StabilityReport:
    """Everything known about one loop, with the verdict.

    Attributes
    ----------
    name : str
    n_states, n_reset : int
    eigenvalues : ndarray of complex
        Base linear closed-loop eigenvalues (rad/s).
    base_margin : float
        ``-max Re eig(A_cl)`` (rad/s).
    hbeta : HbetaResult or None
        None for linear loops.
    frequency : FrequencyCheck or None
    agree : bool or None
        LMI and frequency check give the same H_beta verdict (feasible at ``sigma = 0`` or not);
        None for linear loops.
    margins_agree : bool or None
        Their margins also agree within the bisection tolerance (``2 tol omega0``).
    other : ResetIntervalResult or None
        Run when H_beta does not certify a reset loop and simulations give a reset-interval range.
    simulation : SimulationEvidence
    verdict : str
        The overall verdict (:func:`decide_verdict`).
    continuous_verdict : str
        The verdict of the continuous-time loop alone.
    sampled : SampledAnalysis or None
        The sampled loop (``cloc stability --sampled``), reported separately.
    continuous_map : ContinuousCertificate or None
        The reset-map LMI of the continuous-time loop (run when H_beta does not certify a
        reset loop and the simulations saw reset intervals).
    """

    name: str
    n_states: int
    n_reset: int
    eigenvalues: np.ndarray
    base_margin: float
    hbeta: HbetaResult | None
    frequency: FrequencyCheck | None
    agree: bool | None
    margins_agree: bool | None
    other: ResetIntervalResult | None
    simulation: SimulationEvidence
    verdict: str
    loop: OrderedLoop = field(repr=False, default=None)
    continuous_verdict: str = ""
    sampled: SampledAnalysis | None = None
    continuous_map: ContinuousCertificate | None = None

    @property
    def base_linear_stable(self) -> bool:
        return self.base_margin > 0

    def other_method(self) -> str:
        return self.other.method if self.other is not None else ""

    def other_method_result(self) -> str:
        if self.n_reset == 0:
            return "not needed (linear loop)"
        if self.hbeta is not None and self.hbeta.feasible:
            return "not needed (H_beta certified)"
        if self.other is None:
            return "not run (no reset intervals observed)"
        return self.other.describe()


def decide_verdict(n_reset: int, base_margin: float, hbeta: HbetaResult | None,
                   simulation: SimulationEvidence, sampled: SampledAnalysis | None = None,
                   continuous_map: ContinuousCertificate | None = None) -> str:
    """Verdict in plain words.

    * no reset states: eigenvalues decide ("certified stable (linear)" or "unstable");
    * a verified H_beta certificate: "certified stable (H_beta)";
    * some (continuous-time) simulation grows by more than 1e3 with a negative rate: "unstable";
    * a verified reset-map certificate of the continuous-time loop:
      "certified stable (continuous, reset-map LMI)";
    * a verified certificate of the sampled loop (``sampled``, which also never certifies a
      loop whose sampled simulations diverge): "certified stable (sampled, reset-map LMI)";
    * every simulation decays by more than 1e3 with a positive rate:
      "not certified; all simulations decay";
    * otherwise "not certified; simulations inconclusive".

    The reset-interval condition is conditional and never certifies on its own.
    """
    if n_reset == 0:
        return VERDICT_LINEAR if base_margin > 0 else VERDICT_UNSTABLE
    if hbeta is not None and hbeta.feasible:
        return VERDICT_HBETA
    if simulation.any_diverge:
        return VERDICT_UNSTABLE
    if continuous_map is not None and continuous_map.certified:
        return VERDICT_CONTINUOUS_MAP
    if sampled is not None and sampled.verdict == VERDICT_SAMPLED:
        return VERDICT_SAMPLED
    if simulation.all_decay:
        return VERDICT_SIM
    return VERDICT_INCONCLUSIVE


def analyse_stability(cl: ClosedLoop, name: str = "loop", seed: int = 0, samples: int = 128,
                      horizon: float | None = None, run_other: bool = True,
                      sampled: SampledLoop | None = None,
                      sampled_where: str = "", sampled_runs: int = 48,
                      sampled_check_runs: int | None = None,
                      sampled_samples: int | None = None,
                      time_limit_s: float | None = None, progress=None) -> StabilityReport:
    """All checks for one closed loop.

    Parameters
    ----------
    cl : ClosedLoop
    name : str
    seed : int
        Seed of the simulation evidence.
    samples : int
        Number of simulations (half random initial states, half disturbance pulses).
    horizon : float, optional
        Simulation length (s).
    run_other : bool
        Run the reset-interval condition and the continuous reset-map LMI when H_beta does not
        certify.
    sampled : SampledLoop, optional
        The same loop as ``cloc simulate`` runs it (:func:`cloc_cli.stability.sampled.
        sampled_loop`): also certify it (:func:`cloc_cli.stability.sampled.analyse_sampled`).
        Its plant may differ from ``cl``'s (the experiment's truth plant); the controller must
        be the same.
    sampled_where : str
        Words on the sampled loop's plant and limits for the report.
    sampled_runs, sampled_check_runs : int
        Simulations of the sampled loop (tail length, evidence) and runs along which its
        certificate's ``V`` is checked (default: the same runs).
    sampled_samples : int, optional
        Length of the sampled simulations (samples); default 40 longest intervals.
    time_limit_s : float, optional
        Wall-time budget of the sampled certificate's solves (s).
    progress : callable, optional
        ``progress(message)`` of the sampled certificate.
    """
    if samples < 2:
        raise AnalysisError(f"expected at least 2 simulation samples; found {samples}")
    loop = order_loop(cl)
    ev = cl.eigenvalues()
    base_margin = cl.stability_margin()
    n_init = samples // 2
    sim = simulate_evidence(cl, n_initial=n_init, n_pulses=samples - n_init, seed=seed,
                            horizon=horizon)
    hb = fc = other = cmap = None
    agree = margins_agree = None
    if loop.n_r > 0:
        hb = hbeta_lmi(loop)
        fc = frequency_check(loop)
        lmi_ok = hb.margin > 0
        freq_ok = fc.feasible is True
        agree = bool(lmi_ok == freq_ok)
        margins_agree = bool(abs(hb.margin - fc.margin)
                             <= 2 * _BISECTION_TOL * loop.omega0 * 1.01)
        lo, hi = sim.reset_interval_range
        if run_other and not hb.feasible and np.isfinite(lo) and np.isfinite(hi) and hi > lo > 0:
            other = reset_interval_condition(loop, (0.5 * lo, 1.5 * hi))
            if not sim.any_diverge:
                cmap = continuous_certificate(cl, hi, seed=seed)
    sampled_result = None
    if sampled is not None:
        if sampled.has_reset != bool(loop.n_r) or \
                sampled.n_controller != cl.n_states - cl.n_plant:
            raise AnalysisError("expected the sampled loop of the same controller; found "
                                f"{sampled.n_controller} controller states against "
                                f"{cl.n_states - cl.n_plant}")
        sampled_result = analyse_sampled(sampled, seed=seed, n_runs=sampled_runs,
                                         where=sampled_where, time_limit_s=time_limit_s,
                                         progress=progress, n_check_runs=sampled_check_runs,
                                         n_samples=sampled_samples)
    continuous = decide_verdict(loop.n_r, base_margin, hb, sim, continuous_map=cmap)
    verdict = decide_verdict(loop.n_r, base_margin, hb, sim, sampled_result, cmap)
    return StabilityReport(name=name, n_states=cl.n_states, n_reset=loop.n_r, eigenvalues=ev,
                           base_margin=base_margin, hbeta=hb, frequency=fc, agree=agree,
                           margins_agree=margins_agree, other=other, simulation=sim,
                           verdict=verdict, loop=loop, continuous_verdict=continuous,
                           sampled=sampled_result, continuous_map=cmap)
