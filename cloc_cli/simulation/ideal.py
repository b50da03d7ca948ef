"""The ideal sampled loop: ``cloc simulate``'s loop without encoder, noise or actuator limits.

The one harness for the places that need the sampled loop as a reference solution rather than
as a testbed run (the periodic-reference rows of ``cloc predict --references``, the sampled-loop
validation of the steady-state predictions): Tustin (or ZOH) controller, exact ZOH plant, the
sampled reset law, optional filtered-inverse feedforward, and one divergence rule
(:data:`IDEAL_OPTIONS`).
"""

from __future__ import annotations

import numpy as np

from ..arguments import check_sample_rate
from ..errors import AnalysisError
from ..model.plant import Plant
from ..model.system import ResetSystem
from .discrete import discretise_loop
from .divergence import divergence_options
from .feedforward import filtered_feedforward
from .loop import LoopOptions, SimulationResult, simulate

#: Highest sample rate of an ideal run (Hz): the 1 MHz validation runs with room to spare.
MAX_IDEAL_RATE_HZ = 1e8

#: The ideal loop's options: no quantisation, no saturation; its divergence bounds are set per
#: run, scale-free (:func:`~cloc_cli.simulation.divergence.divergence_options` with
#: :data:`IDEAL_FACTORS`), never from a unit-dependent number.
IDEAL_OPTIONS = LoopOptions(quantum=0.0, max_error=float("inf"), max_command=float("inf"),
                            max_state=float("inf"))
#: error, command and state factors of an ideal run (loose: a reference solution must only
#: stop when the loop really runs away)
IDEAL_FACTORS = {"error_factor": 1e6, "command_factor": 1e6, "state_factor": 1e6}


def simulate_ideal(plant: Plant, controller: ResetSystem, r, sample_rate_hz: float, *,
                   u_ff=None, feedforward_poles_hz=None, method: str = "tustin",
                   delay: float = 0, what: str = "the sampled loop") -> SimulationResult:
    """Run the ideal sampled loop on reference ``r`` (and/or an input ``u_ff`` at the command).

    Parameters
    ----------
    plant : Plant
        Model plant (SI output).
    controller : ResetSystem
        Compiled controller.
    r : array_like, shape (K,)
        Reference at the samples ``k / sample_rate_hz`` (m).
    sample_rate_hz : float
        Loop rate (Hz), checked by :func:`cloc_cli.arguments.check_sample_rate`.
    u_ff : array_like, shape (K,), optional
        Signal added to the command (a disturbance or a precomputed feedforward).
    feedforward_poles_hz : sequence of float, optional
        Add the filtered-inverse feedforward of ``plant`` with these poles
        (:func:`~cloc_cli.simulation.feedforward.filtered_feedforward`) to ``u_ff``.
    method : {"tustin", "zoh"}
        Controller discretisation.
    delay : float
        Command delay (samples).
    what : str
        What the run is, for the divergence message.

    Returns
    -------
    SimulationResult

    Raises
    ------
    AnalysisError
        When the run diverges (the message says when).
    """
    fs = check_sample_rate(sample_rate_hz, maximum=MAX_IDEAL_RATE_HZ)
    r = np.asarray(r, dtype=float)
    extra = None if u_ff is None else np.asarray(u_ff, dtype=float)
    if feedforward_poles_hz is not None:
        ff = filtered_feedforward(plant, feedforward_poles_hz, r, 1.0 / fs)
        extra = ff if extra is None else extra + ff
    loop = discretise_loop(plant, controller, 1.0 / fs, delay, method)
    options = divergence_options(IDEAL_OPTIONS, loop, r, extra, 0.0, **IDEAL_FACTORS)
    res = simulate(loop, r, extra, None, options)
    if res.diverged:
        raise AnalysisError(f"{what} diverged at t = {res.diverged_at:.6g} s ({fs:.6g} Hz): "
                            f"the {res.diverged_by} bound {res.diverged_bound:.4g} was exceeded "
                            f"({res.diverged_value:.4g})")
    return res


def rate_label(rate_hz: float) -> str:
    """Column-name form of a sample rate: ``1e4`` -> ``"10khz"``, ``1e6`` -> ``"1mhz"``,
    ``8000`` -> ``"8khz"``, ``1234.5`` -> ``"1p2345khz"`` (a decimal point as ``p``; for
    ``simulate_<rate>_rms_nm``-style columns built from the ``sample_rates`` argument instead of
    a hard-coded list)."""
    fs = check_sample_rate(rate_hz, maximum=float("inf"))
    for scale, unit in ((1e9, "ghz"), (1e6, "mhz"), (1e3, "khz")):
        if fs >= scale:
            return f"{fs / scale:.12g}{unit}".replace(".", "p")
    return f"{fs:.12g}hz".replace(".", "p")
