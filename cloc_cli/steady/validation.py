"""Validation of the steady-state predictions (``cloc predict --validate``).

:func:`validate_steady_state` sets the exact and HOSISF paths against the independent exact
simulation (:func:`cloc_cli.steady.simulated.simulate_steady_state`, on the one exact simulator of
:mod:`cloc_cli.simulation.exact`) and against the
sampled-data loop of ``cloc simulate`` (:mod:`cloc_cli.simulation`) at given sample rates,
without quantisation, noise or feedforward, run to steady state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import AnalysisError, ParameterError
from ..model.closedloop import close_loop
from ..model.df import check_frequencies
from ..model.plant import as_plant
from ..model.system import ResetSystem, from_linear
from ..parallel import map_chunks
from .prediction import SteadyStatePrediction, predict_steady_state

#: HOSISF targets of the validation (issue #12), where the loop resets twice per period
HOSISF_S1_TARGET = 0.05
HOSISF_PEAK_TARGET = 0.10
#: exact path against the exact simulation
EXACT_TARGET = 1e-6


def hz(omega: float) -> float:
    """Frequency (Hz) of ``omega`` to 12 significant digits: the ``--freq`` values come back as
    given (``2 pi 125 / (2 pi)`` is 124.99999999999999 in floating point)."""
    return float(f"{omega / (2 * np.pi):.12g}")


@dataclass(frozen=True)
class SampledSteadyState:
    """Steady state of the sampled-data loop of ``cloc simulate`` (per unit input).

    Attributes
    ----------
    sample_rate_hz : float
    e1 : complex
        First error harmonic (sine convention).
    peak_error, rms_error : float
    resets_per_period : float
    difference : float
        Relative change of ``|e1|`` between the last two windows (the run's own settling).
    """

    sample_rate_hz: float
    e1: complex
    peak_error: float
    rms_error: float
    resets_per_period: float
    difference: float


def sampled_steady_state(controller: ResetSystem, plant, omega: float, sample_rate_hz: float,
                         input: str = "reference", settle_s: float = 0.3,
                         min_periods: int = 20, method: str = "tustin") -> SampledSteadyState:
    """The ``cloc simulate`` loop (Tustin controller, exact ZOH plant, reset on a sampled sign
    change) driven by ``sin(omega t)``, without quantisation, noise or feedforward, to steady
    state; harmonics over a whole number of periods (exact DFT when one fits a whole number of
    samples, least squares on harmonics 1..25 otherwise).

    Parameters
    ----------
    controller : ResetSystem
    plant : Plant (model)
    omega : float
        Input angular frequency (rad/s).
    sample_rate_hz : float
    input : {"reference", "disturbance"}
        A disturbance enters as the feedforward command (added to the plant input).
    settle_s : float
        Run at least this long (s) before the measurement windows.
    min_periods : int
        ... and at least this many input periods.
    method : {"tustin", "zoh"}
        Controller discretisation.
    """
    from ..simulation.discrete import discretise_loop
    from ..simulation.loop import LoopOptions, simulate

    plant = as_plant(plant)
    if not (np.isfinite(sample_rate_hz) and sample_rate_hz > 0):
        raise ParameterError("sample_rate_hz", f"expected a positive rate; found "
                             f"{sample_rate_hz!r}")
    fs = float(sample_rate_hz)
    f = float(omega) / (2 * np.pi)
    ratio = fs / f
    q = next((q for q in range(1, 51) if abs(q * ratio - round(q * ratio)) < 1e-6 * q * ratio),
             None)
    window_periods = q if q is not None else max(10, int(np.ceil(2000 / ratio)))
    while window_periods * ratio < 200:
        window_periods *= 2
    n_window = int(round(window_periods * ratio))
    n_settle = int(np.ceil(max(settle_s, min_periods / f) * fs))
    n_total = n_settle + 2 * n_window
    if n_total > 2e8:
        raise ParameterError("sample_rate_hz", f"expected a run below 2e8 samples; found "
                             f"{n_total:.3g} at {fs:.6g} Hz for {f:.6g} Hz")
    loop = discretise_loop(plant, from_linear(controller), 1.0 / fs, 0, method)
    t = np.arange(n_total) / fs
    s = np.sin(omega * t)
    r, u_ff = (s, None) if input == "reference" else (np.zeros(n_total), s)
    res = simulate(loop, r, u_ff, None, LoopOptions(quantum=0.0, max_error=1e9,
                                                    max_command=1e300, max_state=1e300))
    if res.diverged:
        raise AnalysisError(f"the sampled loop diverged at {fs:.6g} Hz for {f:.6g} Hz input")

    def harmonic(sl):
        e = res.e[sl]
        tt = t[sl]
        if q is not None:
            return 2j * np.mean(e * np.exp(-1j * omega * tt))
        basis = [np.ones_like(tt)]
        for n in range(1, 26):
            basis += [np.sin(n * omega * tt), np.cos(n * omega * tt)]
        coef = np.linalg.lstsq(np.column_stack(basis), e, rcond=None)[0]
        return coef[1] + 1j * coef[2]

    last = slice(n_settle + n_window, n_total)
    e1 = complex(harmonic(last))
    e1_prev = complex(harmonic(slice(n_settle, n_settle + n_window)))
    e = res.e[last]
    return SampledSteadyState(fs, e1, float(np.max(np.abs(e))), float(np.sqrt(np.mean(e**2))),
                              float(np.sum(res.reset[last])) / window_periods,
                              abs(abs(e1) / abs(e1_prev) - 1) if e1_prev != 0 else 0.0)


#: Columns of ``validation.csv`` before the per-rate ones (:func:`validation_columns`).
BASE_VALIDATION_COLUMNS = ("controller", "freq_hz", "method", "resets_per_period", "quantity",
                           "predicted", "simulated", "rel_error", "target", "within_target",
                           "period_multiple")
#: The validation's sampled-loop rates (Hz) by default: the paper's 10 kHz and 1 MHz.
DEFAULT_SAMPLE_RATES = (1e4, 1e6)


def validation_columns(sample_rates=DEFAULT_SAMPLE_RATES) -> tuple[str, ...]:
    """Columns of ``validation.csv`` for the sampled loops at ``sample_rates`` (Hz), named by
    :func:`~cloc_cli.simulation.ideal.rate_label` (``1e4`` -> ``simulate_10khz``,
    ``rel_error_10khz``; 8 kHz -> ``simulate_8khz``)."""
    from ..simulation.ideal import rate_label

    labels = [rate_label(fs) for fs in sample_rates]
    return (BASE_VALIDATION_COLUMNS + tuple(f"simulate_{k}" for k in labels)
            + tuple(f"rel_error_{k}" for k in labels))


@dataclass(frozen=True)
class Validation:
    """Predictions against the exact simulation (and the sampled loop) of one loop.

    Attributes
    ----------
    name : str
    rows : list of dict
        One per (frequency, method, quantity), keys :func:`validation_columns` of
        ``sampled``'s rates.
    simulations : list
        The :class:`~.closed_loop_sim.SteadyStateSimulation` per frequency (None where the
        simulation diverged or found no steady state within its bounds: no rows there).
    sampled : dict of float to list of SampledSteadyState
        Per sample rate, per frequency (None where the sampled loop diverged).
    """

    name: str
    rows: list
    simulations: list
    sampled: dict

    @property
    def sample_rates(self) -> tuple[float, ...]:
        """Rates (Hz) of the sampled loops run beside, in the order given."""
        return tuple(self.sampled)

    def worst(self, method: str, quantity: str, two_resets_only: bool = False) -> float:
        vals = [r["rel_error"] for r in self.rows if r["method"] == method and
                r["quantity"] == quantity and r["rel_error"] is not None and
                (not two_resets_only or (r["resets_per_period"] == 2 and
                                         r["period_multiple"] == 1))]
        return max(vals) if vals else float("nan")

    def within_targets(self, method: str) -> bool | None:
        """Every row of ``method`` with a target meets it (None: no such row)."""
        flags = [r["within_target"] for r in self.rows if r["method"] == method and
                 r["within_target"] is not None]
        return all(flags) if flags else None


def validate_steady_state(name: str, controller: ResetSystem, plant, omega,
                          prediction: SteadyStatePrediction | None = None,
                          sample_rates=DEFAULT_SAMPLE_RATES, input: str = "reference",
                          progress=None, workers: int = 1, harmonics=(1,)) -> Validation:
    """Set the exact and HOSISF paths against the independent exact simulation.

    Parameters
    ----------
    name : str
        Loop name for the rows.
    controller, plant
        As for :func:`predict_steady_state` (model plant).
    omega : array_like, shape (K,)
        Validation frequencies (rad/s).
    prediction : SteadyStatePrediction, optional
        Computed on ``omega`` with harmonics including 1 (computed here when omitted).
    sample_rates : sequence of float
        Rates (Hz) of the ``cloc simulate`` loop run beside (empty: none).
    progress : callable, optional
        Called after each frequency.
    workers : int
        Local processes (frequencies are independent).
    harmonics : sequence of int
        Error harmonics compared (1 is always included); ``prediction`` must hold them.

    Returns
    -------
    Validation
        Every number a row of ``predict/<name>.csv`` holds on the exact path, as quantities
        (:data:`QUANTITIES`): ``e1_mag`` (``|E_1|``), ``peak_error``, ``rms_error`` (relative
        errors), ``e1_phase_deg`` (its error is ``|E_1 - E_1^sim| / |E_1^sim|``, magnitude and
        phase at once), ``e<n>_mag`` for the other harmonics (error ``|E_n - E_n^sim| /
        |E_1^sim|``: relative to the fundamental, since ``E_n`` of a linear loop is exactly 0),
        ``peak_command`` (relative) and ``resets_per_period`` (absolute, target 0); targets:
        exact ``1e-6`` on every quantity but the resets (equal); HOSISF 5 % (``e1_mag``) and
        10 % (``peak_error``) where the loop resets twice per period. Not validated here:
        ``max_multiplier`` (no simulated counterpart; written to the digits its own accuracy
        estimate allows, ``max_multiplier_accuracy``) and the base linear loop's columns.
    """
    plant = as_plant(plant)
    controller = from_linear(controller)
    omega = check_frequencies(omega)
    harmonics = tuple(dict.fromkeys((1,) + tuple(int(n) for n in harmonics)))
    if prediction is None:
        prediction = predict_steady_state(controller, plant, omega, harmonics, "exact", input)
    loop = close_loop(plant, controller)
    from ..simulation.ideal import rate_label

    rates = tuple(float(fs) for fs in sample_rates)
    labels = {fs: rate_label(fs) for fs in rates}  # checks each rate, names its columns
    if len(set(labels.values())) != len(rates):
        raise ParameterError("sample_rates", f"expected distinct sample rates; found "
                             f"{list(sample_rates)!r}")
    results: dict = {}
    context = (loop, controller, plant, omega, input, rates, harmonics)
    warm = (lambda: _warm_up_kernel(controller, plant, rates[0])) if rates else None
    for i, sim, samp in map_chunks(_validation_chunk, context, range(omega.size), workers,
                                   warm_up=warm):
        results[i] = (sim, samp)
        if progress is not None:
            progress()
    rows, sims = [], []
    sampled: dict = {fs: [] for fs in rates}
    for i, w in enumerate(omega):
        sim, samp = results[i]
        sims.append(sim)
        for fs in rates:
            sampled[fs].append(samp[fs])
        if sim is None:  # the simulation could not reach a steady state: no row to compare
            continue
        o = prediction.orbits[i] if prediction.orbits else None
        rows += _rows(name, w, sim, samp, o, prediction, i, harmonics, labels)
    return Validation(name, rows, sims, sampled)


def _warm_up_kernel(controller, plant, rate: float) -> None:
    """Compile (or load) the sampled loop's numba kernel once, before a process pool forks."""
    from ..simulation.discrete import discretise_loop
    from ..simulation.loop import simulate

    simulate(discretise_loop(plant, controller, 1.0 / rate), np.zeros(4))


def _validation_chunk(loop, controller, plant, omega, input, rates, harmonics, i):
    from .simulated import simulate_steady_state

    w = omega[i]
    try:
        sim = simulate_steady_state(loop, w, harmonics, input)
    except AnalysisError:
        sim = None  # diverged, or no steady state within the simulator's bounds
    samp = {}
    for fs in rates:
        try:
            samp[fs] = sampled_steady_state(controller, plant, w, fs, input)
        except AnalysisError:
            samp[fs] = None
    return i, sim, samp



def _values(E, harmonics, peak, rms, peak_u, resets):
    """The compared quantities of one path: ``{quantity: (value, complex or None)}``."""
    out = {"e1_mag": (abs(E[1]), None), "peak_error": (peak, None), "rms_error": (rms, None),
           "e1_phase_deg": (float(np.degrees(np.angle(E[1]))) if np.isfinite(E[1]) else np.nan,
                            E[1])}
    for n in harmonics:
        if n != 1:
            out[f"e{n}_mag"] = (abs(E[n]), E[n])
    out["peak_command"] = (peak_u, None)
    if resets is not None:
        out["resets_per_period"] = (resets, None)
    return out


def _error(qty, pred, true, scale) -> float | None:
    """The ``rel_error`` of one quantity (see :func:`validate_steady_state`)."""
    (p, zp), (t, zt) = pred, true
    if not (np.isfinite(p) and np.isfinite(t)):
        return None
    if qty == "resets_per_period":
        return abs(p - t)
    if qty == "e1_phase_deg" or (qty.startswith("e") and zp is not None):
        return float(abs(zp - zt) / scale) if scale else None
    return abs(p / t - 1) if t else None


def _rows(name, w, sim, samp, o, prediction, i, harmonics, labels) -> list[dict]:
    """Rows of one frequency: each path's quantities against the exact simulation (and the
    sampled loops, ``labels``: rate (Hz) -> column label)."""
    E_sim = {n: sim.harmonic(n) for n in harmonics}
    truth = _values(E_sim, harmonics, sim.peak_error, sim.rms_error, sim.peak_command,
                    sim.resets_per_period)
    scale = abs(E_sim[1])
    two = sim.resets_per_period == 2 and sim.period_multiple == 1
    hs = prediction.hosisf
    paths = []
    if o is not None and o.converged:
        E = {n: o.harmonic(n) for n in harmonics}
        paths.append(("exact", _values(E, harmonics, o.peak_error, o.rms_error,
                                       o.peak_command, o.resets_per_period),
                       {q: (0.0 if q == "resets_per_period" else EXACT_TARGET)
                        for q in truth}))
    if hs.df_valid[i]:
        E = {n: (hs.error[i, (n - 1) // 2] if n % 2 == 1 and n <= hs.harmonics.max() else 0j)
             for n in harmonics}
        paths.append(("hosisf", _values(E, harmonics, hs.peak_error[i], hs.rms_error[i],
                                        hs.peak_command[i], None),
                      {"e1_mag": HOSISF_S1_TARGET, "peak_error": HOSISF_PEAK_TARGET}
                      if two else {}))
    rows = []
    for method, values, targets in paths:
        for qty, pred in values.items():
            rel = _error(qty, pred, truth[qty], scale)
            target = targets.get(qty)
            row = {"controller": name, "freq_hz": hz(w), "method": method,
                   "resets_per_period": sim.resets_per_period, "quantity": qty,
                   "predicted": pred[0], "simulated": truth[qty][0], "rel_error": rel,
                   "target": target,
                   "within_target": None if target is None or rel is None else
                   bool(rel <= target),
                   "period_multiple": sim.period_multiple}
            for fs, key in labels.items():
                s = samp.get(fs)
                val = None
                if s is not None:
                    val = {"e1_mag": abs(s.e1), "peak_error": s.peak_error,
                           "rms_error": s.rms_error,
                           "resets_per_period": s.resets_per_period}.get(qty)
                true = truth[qty][0]
                row[f"simulate_{key}"] = val
                row[f"rel_error_{key}"] = None if val is None or not true else \
                    abs(val / true - 1)
            rows.append(row)
    return rows
