"""Stage checks of a tuned CLOC controller: what the sampled stage it will run on (an
experiment: sample rate, command range, encoder) says about it, before any simulation.

Four checks (issue 20 item 1), each a number in ``summary.csv`` and a warning when it fails:

* **Non-reset poles above Nyquist**: a non-reset pole ``w~_p,m`` above ``f_s / 2`` cannot be
  realised by the sampled controller (Tustin folds it back; its high-frequency gain is what
  turns reset jumps into command spikes).
* **Base linear loop** (``A_rho = I``): unstable in continuous time (on the design plant) or
  sampled at the experiment's rate on its truth plant (spectral radius >= 1). A reset loop whose
  base linear loop is unstable relies on the resets for stability (no H_beta certificate).
* **DF validity margin** ``1 - max |gamma_i|`` below :data:`VALIDITY_THRESHOLD`: there the DF
  gain grows without bound and the first-harmonic model loses meaning.
* **Command jump at a reset**: in the periodic response to ``e = E sin(w_c t)`` the CLOC filter's
  output jumps at each reset by ``r_j |G_1(w_c)| E`` (:func:`cloc_cli.tuning.model.
  reset_jump_ratio`); the PI and low-pass that follow pass a step with gain 1 (their step
  responses settle at their DC-free gain within the low-pass time constant), so the command
  jumps by ``J E`` with ``J = K_p r_j |G_1(w_c)|`` (command per output unit of error). The error
  amplitude whose reset jump fills the range is ``E_full = u_max / J``; it is compared with
  :data:`ENCODER_COUNTS` encoder counts (the smallest error the loop sees; 1 um without an
  encoder): below it, every reset of an error the encoder can see saturates the command.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model.closedloop import close_loop
from .problem import TWO_PI, ClocProblem

#: DF validity margin below which a warning is given (``gamma_3 = -0.996`` gives 0.004).
VALIDITY_THRESHOLD = 0.05
#: Encoder counts of error whose reset jump must stay inside the command range.
ENCODER_COUNTS = 10
#: Checks run: Nyquist, base linear (continuous, sampled), DF validity, reset command jump.
CHECKS = 5
#: Reference error without an encoder (m).
NO_ENCODER_ERROR_M = 1e-6


@dataclass(frozen=True)
class StageChecks:
    """The four checks of a tuned controller on an experiment (SI inside; Hz in ``rows``).

    ``experiment_named`` is False when the default testbed stood in for an experiment the
    spec did not name (the warnings say so)."""

    experiment: str
    experiment_named: bool
    sample_rate_hz: float
    command_range: tuple[float, float] | None
    nonreset_hz: tuple[float, ...]
    nonreset_above_nyquist: int
    base_linear_stable: bool | None
    sampled_spectral_radius: float | None
    validity_margin: float
    jump_per_unit_error: float | None       # command per output unit
    error_filling_range: float | None       # output units
    error_floor: float                      # output units
    output_unit: str
    warnings: tuple[str, ...]
    failed: int = 0

    @property
    def nyquist_hz(self) -> float:
        return self.sample_rate_hz / 2

    def rows(self) -> list[tuple[str, object]]:
        lo, hi = self.command_range if self.command_range is not None else (None, None)
        return [
            ("stage_experiment", self.experiment),
            ("stage_experiment_named", int(self.experiment_named)),
            ("stage_sample_rate_hz", self.sample_rate_hz),
            ("stage_nyquist_hz", self.nyquist_hz),
            ("stage_command_min", lo), ("stage_command_max", hi),
            ("stage_nonreset_poles_above_nyquist", self.nonreset_above_nyquist),
            ("stage_base_linear_stable", None if self.base_linear_stable is None
             else int(self.base_linear_stable)),
            ("stage_sampled_base_linear_spectral_radius", self.sampled_spectral_radius),
            ("stage_validity_margin", self.validity_margin),
            ("stage_validity_threshold", VALIDITY_THRESHOLD),
            (f"stage_reset_jump_per_unit_error_per_{self.output_unit}", self.jump_per_unit_error),
            (f"stage_error_filling_range_{self.output_unit}", self.error_filling_range),
            (f"stage_error_floor_{self.output_unit}", self.error_floor),
        ]

    def describe(self) -> str:
        where = self.experiment if self.experiment_named else \
            f"{self.experiment} (the default testbed: the spec names no experiment)"
        return (f"stage checks on {where}: {self.failed} of {CHECKS} fail"
                if self.failed else f"stage checks on {where}: all {CHECKS} pass")


def stage_checks(problem: ClocProblem, a_rho, experiment, path=None, named: bool = True
                 ) -> StageChecks:
    """Run the four checks (module docstring) of ``problem``'s controller with ``a_rho`` on
    ``experiment`` (:class:`cloc_cli.simulation.experiment.Experiment`)."""
    from ..simulation.runs import analyse_loop
    from .model import validity_margin

    a_rho = np.asarray(a_rho, float)
    fs = 1.0 / experiment.sample_time
    label = experiment.name if path is None else f"{experiment.name} ({path})"
    sat = experiment.options.saturation
    warnings: list[str] = []
    if not named:
        warnings.append(f"the tuning spec names no experiment: the stage checks ran for the "
                        f"default testbed {label} ({fs:g} Hz, command range "
                        f"{_range(sat)}); name yours with experiment: in the spec")
    nyq = fs / 2
    above = [f for f in problem.nonreset_hz if f > nyq]
    if above:
        warnings.append(f"{len(above)} of {problem.n} non-reset poles lie above the "
                        f"{nyq:g} Hz Nyquist frequency of {experiment.name} ("
                        + ", ".join(f"{f:.6g}" for f in above) + " Hz): the sampled "
                        "controller cannot realise them; place them below (e.g. at f_h)")
    vm = float(validity_margin(a_rho[None])[0])
    if vm < VALIDITY_THRESHOLD:
        warnings.append(f"DF validity margin 1 - max|gamma_i| = {vm:.4g} is below "
                        f"{VALIDITY_THRESHOLD:g} (gamma = [{', '.join(f'{g:.4g}' for g in a_rho)}"
                        "]): the DF gain grows without bound as |gamma| -> 1")
    stable = radius = jump = e_full = None
    unit = "m"
    quantum = experiment.options.quantum
    floor = ENCODER_COUNTS * quantum if quantum > 0 else NO_ENCODER_ERROR_M
    if problem.loop is not None:
        lp = problem.loop
        plant = lp.plant
        unit = plant.output_unit or "m"
        scale = plant.output_scale
        ctrl = lp.controller(problem.cloc_block(a_rho))
        shape = ctrl.shape()
        kp = ctrl.gain(shape=shape)
        system = shape.scaled(kp)
        base = problem.cloc_block(np.ones(problem.n))
        base_sys = lp.controller(base).shape().scaled(kp)
        if plant.system is not None:
            stable = bool(close_loop(plant, base_sys).base_linear_stable)
        truth = experiment.truth if experiment.truth is not None else plant
        if truth.system is not None:
            radius = float(analyse_loop(truth, system, experiment).spectral_radius)
        if stable is False:
            warnings.append("the base linear loop (A_rho = I) is unstable on the design plant: "
                            "the loop relies on the resets for stability")
        if radius is not None and radius >= 1:
            warnings.append(f"the sampled base linear loop on {experiment.name} is unstable "
                            f"(spectral radius {radius:.6g} >= 1 at {fs:g} Hz)")
        ratio, jump = reset_command_jump(shape, kp, a_rho, lp.crossover_hz,
                                         problem.system(np.zeros(problem.n)))
        if sat is not None and jump > 0:
            u_max = min(abs(sat[0]), abs(sat[1]))
            e_full = u_max / jump
            if e_full < floor:
                warnings.append(
                    f"a reset jumps the command by {jump * scale:.4g} per {unit} of error "
                    f"amplitude at the {lp.crossover_hz:g} Hz crossover (filter output jump "
                    f"{ratio:.4g} x |G_1|, through the rest of the controller): an error of "
                    f"{e_full / scale:.4g} {unit} already "
                    f"fills the +-{u_max:g} range, below {ENCODER_COUNTS} encoder counts "
                    f"({floor / scale:.4g} {unit})")
        jump, e_full = jump * scale, None if e_full is None else e_full / scale
    return StageChecks(label, named, fs, sat, tuple(float(f) for f in problem.nonreset_hz),
                       len(above), stable, radius, vm, jump, e_full,
                       floor / (problem.loop.plant.output_scale if problem.loop else 1.0), unit,
                       tuple(warnings), len(warnings) - (0 if named else 1))


def reset_command_jump(shape, kp: float, a_rho, crossover_hz: float, filter_system
                       ) -> tuple[float, float]:
    """``(r_j, J)``: the CLOC filter's output jump at a reset relative to ``|G_1|``
    (:func:`~cloc_cli.tuning.model.reset_jump_ratio`) and the peak command ``J`` (per metre of
    error amplitude) that the reset-state jump ``Delta x_1`` of the periodic response to
    ``sin(w_c t)`` produces through the whole controller ``K_p C e^{A t} [Delta x_1; 0]``,
    peak over ``t`` in ``[0, 1/f_c]`` (200 log-spaced times from 10 ns)."""
    import scipy.linalg

    from .model import reset_g, reset_jump_ratio, reset_response

    w_c = TWO_PI * crossover_hz
    a = np.asarray(a_rho, float)[None]
    ratio = float(reset_jump_ratio(reset_response(filter_system, np.array([w_c])), a)[0, 0])
    resp = reset_response(shape, np.array([w_c]))
    g = reset_g(resp, a)[0, 0]
    dx1 = w_c * (resp.u[0] - g - resp.E[0] @ g)
    dx = np.zeros(shape.A.shape[0])
    dx[np.flatnonzero(shape.reset_mask)] = dx1
    times = np.concatenate([[0.0], np.logspace(-8, math.log10(1.0 / crossover_hz), 200)])
    peak = max(abs(float(shape.C @ (scipy.linalg.expm(shape.A * t) @ dx))) for t in times)
    return ratio, kp * peak


def _range(sat) -> str:
    return "unlimited" if sat is None else f"[{sat[0]:g}, {sat[1]:g}]"


def finite(v) -> float | None:
    v = float(v)
    return v if math.isfinite(v) else None
