"""Closed-loop error of a reset loop for a periodic reference (the Table II scans repeated).

Superposition does not hold for a reset loop (the reset instants depend on the whole error), so
the error for a reference ``r = mean + sum_k a_k sin(k w0 t + phi_k)`` is not the sum of the
single-sine responses. Three estimates are given side by side:

* ``exact``: the periodic steady state of the loop driven by the truncated Fourier series of
  the reference itself (:func:`.orbit.periodic_orbit` with a :class:`FourierInput`: the
  series' generator is part of the exact flow, the reset instants are unknowns). The only
  approximations are the truncation of the series (orders chosen so that the kept harmonics
  carry all but ``1e-6`` of the base linear loop's error energy, at most ``max_orders``) and the
  steady state itself (the reference repeated forever).
* ``hosisf``: superposition of the HOSISF responses of every harmonic (what the literature's
  frequency-domain tools allow): ``e = sum_k a_k sum_n |S_n(k w0)| sin(n (k w0 t + phi_k) +
  arg S_n(k w0))``.
* ``linear``: the base linear loop (reset ignored), exact superposition.

With feedforward ``F`` (the experiment's filtered plant inverse), the loop sees the effective
reference ``(1 - G F) r``: its harmonics are those of ``r`` times ``1 - G(jk w0) F(jk w0)``.
:func:`simulate_periodic_reference` runs the sampled-data loop of ``cloc simulate`` (no
quantisation, no noise) on the true trajectory repeated, to measure the estimates' errors.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import AnalysisError, ParameterError
from ..model.closedloop import close_loop
from ..model.plant import as_plant
from ..model.system import ResetSystem, from_linear
from .flow import FourierInput
from .hosisf import hosisf
from .orbit import PeriodicOrbit, periodic_orbit


@dataclass(frozen=True)
class PeriodicReference:
    """A periodic reference and its Fourier series.

    Attributes
    ----------
    name : str
    period : float
        Period (s).
    series : FourierInput
        All orders ``1..max_orders`` of ``r`` (m), base frequency ``2 pi / period``.
    trajectory : object
        Evaluates ``r`` (``.evaluate(t)[0]``) over whole cycles, for the sampled loop.
    cycle_samples : int
        Samples per period used for the series.
    """

    name: str
    period: float
    series: FourierInput
    trajectory: object
    cycle_samples: int

    @property
    def omega(self) -> float:
        return 2 * np.pi / self.period


def scan_reference_cycle(name: str, spec, cycles: int = 4, samples: int = 2**16,
                         max_orders: int = 400) -> PeriodicReference:
    """One back-and-forth cycle of a scan spec (0 -> distance, dwell, back, dwell), periodic.

    Parameters
    ----------
    name : str
    spec : ScanSpec
        From an experiment's references (``distance_um``, ``scan_time_ms``, ``shape``,
        ``dwell_ms``); the lead-in is dropped (the cycle starts at rest at 0).
    cycles : int
        Cycles of the trajectory kept for the sampled loop.
    samples : int
        Samples per period for the FFT.
    max_orders : int
        Orders of the stored series.
    """
    from ..simulation.trajectory import scan_reference, solve_bounds

    distance = spec.distance_um * 1e-6
    bounds = solve_bounds(distance, spec.scan_time_ms * 1e-3, spec.shape)
    traj = scan_reference(distance, bounds, cycles, 0.0, spec.dwell_ms * 1e-3)
    period = traj.duration / cycles
    t = period * np.arange(samples) / samples
    r = traj.evaluate(t)[0]
    X = np.fft.rfft(r) / samples
    orders = np.arange(1, min(max_orders, samples // 2 - 1) + 1)
    # r = X_0 + sum 2 |X_k| cos(k w0 t + arg X_k) = X_0 + sum 2 |X_k| sin(k w0 t + arg X_k + pi/2)
    series = FourierInput(orders, 2 * np.abs(X[orders]), np.angle(X[orders]) + np.pi / 2,
                          float(X[0].real))
    return PeriodicReference(name, period, series, traj, samples)


@dataclass(frozen=True)
class ReferencePrediction:
    """Estimates of the error of one loop on one periodic reference (m).

    Attributes
    ----------
    name, reference : str
    feedforward : bool
    orders : int
        Fourier orders kept for the exact estimate.
    captured : float
        Fraction of the base linear loop's error energy those orders carry.
    exact : PeriodicOrbit
        Steady state for the truncated series (``rms_error``, ``peak_error`` in m).
    hosisf_rms, hosisf_peak : float
        HOSISF superposition.
    linear_rms, linear_peak : float
        Base linear loop.
    """

    name: str
    reference: str
    feedforward: bool
    orders: int
    captured: float
    exact: PeriodicOrbit
    hosisf_rms: float
    hosisf_peak: float
    linear_rms: float
    linear_peak: float


def _effective_series(series: FourierInput, factor: np.ndarray, keep: int) -> FourierInput:
    c = series.amplitude[:keep] * np.exp(1j * series.phase[:keep]) * factor[:keep]
    return FourierInput(series.orders[:keep], np.abs(c), np.angle(c), 0.0)


def _peak_rms(coef: np.ndarray, orders: np.ndarray, samples: int = 2**14):
    """Peak and RMS of ``sum Im(coef_k e^{j k theta})`` over a period (grid, orders < N/2)."""
    spec = np.zeros(samples // 2 + 1, dtype=complex)
    np.add.at(spec, orders, -1j * coef * (samples / 2))
    sig = np.fft.irfft(spec, n=samples)
    return float(np.max(np.abs(sig))), float(np.sqrt(np.mean(sig**2)))


def predict_reference(name: str, controller: ResetSystem, plant, ref: PeriodicReference,
                      feedforward=None, max_orders: int = 40, energy: float = 1e-6,
                      max_harmonic: int = 15) -> ReferencePrediction:
    """Error estimates of ``plant`` + ``controller`` on the periodic reference ``ref``.

    Parameters
    ----------
    name : str
    controller : ResetSystem
    plant : Plant (model)
    ref : PeriodicReference
    feedforward : python-control system, optional
        ``F(s)`` from reference to command; the loop then sees ``(1 - G F) r``.
    max_orders : int
        At most this many Fourier orders in the exact estimate.
    energy : float
        Orders are kept until the rest carries less than this fraction of the base linear
        loop's error energy.
    max_harmonic : int
        Highest HOSISF harmonic per reference order in the superposition.
    """
    plant = as_plant(plant)
    controller = from_linear(controller)
    if plant is None or not plant.is_model:
        raise ParameterError("plant", "expected a model plant for a reference prediction")
    s = ref.series
    w0 = ref.omega
    w = s.orders * w0
    factor = np.ones(s.orders.size, dtype=complex)
    if feedforward is not None:
        F = np.asarray(feedforward(1j * w)).reshape(-1)
        factor = 1.0 - plant.frequency_response(w) * F
    eff = s.amplitude * factor
    S_lin = 1.0 / (1.0 + plant.frequency_response(w) * controller.frequency_response(w))
    weight = np.abs(eff * S_lin) ** 2
    cum = np.cumsum(weight) / max(np.sum(weight), 1e-300)
    keep = int(min(max_orders, np.searchsorted(cum, 1 - energy) + 1, s.orders.size))
    series = _effective_series(s, factor, keep)
    loop = close_loop(plant, controller)
    orbit = periodic_orbit(loop, w0, (1,), "reference", series=series)
    if orbit.status == "no-convergence":
        raise AnalysisError(f"{name}: no periodic steady state found on reference {ref.name}")
    # HOSISF superposition: order k, harmonic n lands on order n k
    hs = hosisf(controller, plant, w[:keep], "reference", max_harmonic)
    c_in = series.amplitude * np.exp(1j * series.phase)  # Im(c e^{j k theta})
    coef, orders = [], []
    for i in range(keep):
        rot = np.exp(1j * hs.harmonics * np.angle(c_in[i]))
        coef.append(np.abs(c_in[i]) * hs.error[i] * rot)
        orders.append(hs.harmonics * series.orders[i])
    coef, orders = np.concatenate(coef), np.concatenate(orders)
    ok = np.isfinite(coef)
    samples = int(2 ** np.ceil(np.log2(16 * (orders.max() + 1))))
    hp, hr = _peak_rms(coef[ok], orders[ok], samples)
    lp, lr = _peak_rms(c_in * S_lin[:keep], series.orders, samples)
    return ReferencePrediction(name, ref.name, feedforward is not None, keep,
                               float(cum[keep - 1]), orbit, hr, hp, lr, lp)


@dataclass(frozen=True)
class SampledReferenceRun:
    """The sampled loop on the repeated reference: last cycle's RMS and peak error (m)."""

    sample_rate_hz: float
    rms_error: float
    peak_error: float
    resets_per_cycle: float
    difference: float


def simulate_periodic_reference(controller: ResetSystem, plant, ref: PeriodicReference,
                                sample_rate_hz: float = 1e4,
                                feedforward_poles_hz=None) -> SampledReferenceRun:
    """``cloc simulate``'s loop (Tustin, exact ZOH plant, sampled reset) on ``ref``'s
    trajectory repeated over its cycles, without quantisation or noise; metrics over the last
    cycle (``difference``: relative change of the RMS from the cycle before)."""
    from ..simulation.discrete import discretise_loop
    from ..simulation.feedforward import inverse_feedforward
    from ..simulation.loop import LoopOptions, simulate

    plant = as_plant(plant)
    fs = float(sample_rate_hz)
    traj = ref.trajectory
    n = int(round(traj.duration * fs))
    t = np.arange(n) / fs
    r = traj.evaluate(t)[0]
    u_ff = None
    if feedforward_poles_hz is not None:
        import scipy.signal

        F = inverse_feedforward(plant, feedforward_poles_hz)
        num = np.atleast_1d(np.squeeze(F.num[0][0]))
        den = np.atleast_1d(np.squeeze(F.den[0][0]))
        num_d, den_d, _ = scipy.signal.cont2discrete((num, den), 1.0 / fs, "foh")
        u_ff = scipy.signal.lfilter(np.ravel(num_d), np.ravel(den_d), r)
    loop = discretise_loop(plant, from_linear(controller), 1.0 / fs)
    res = simulate(loop, r, u_ff, None, LoopOptions(quantum=0.0, max_error=1.0,
                                                    max_command=1e300, max_state=1e300))
    if res.diverged:
        raise AnalysisError(f"the sampled loop diverged on reference {ref.name}")
    per = int(round(ref.period * fs))
    last, prev = slice(n - per, n), slice(n - 2 * per, n - per)
    rms = float(np.sqrt(np.mean(res.e[last] ** 2)))
    rms_prev = float(np.sqrt(np.mean(res.e[prev] ** 2)))
    return SampledReferenceRun(fs, rms, float(np.max(np.abs(res.e[last]))),
                               float(np.sum(res.reset[last])),
                               abs(rms / rms_prev - 1) if rms_prev else 0.0)


def reference_task(tasks, refs, sample_rates, j):
    """One (reference, loop) of a reference table: the estimates and the sampled loop at each of
    ``sample_rates`` (Hz; ``cloc predict``: the experiment's rate and 1 MHz), a module-level
    function for :func:`cloc_cli.parallel.map_chunks`.

    ``tasks[j]`` is ``(reference key, row, name, controller, plant, feedforward poles (Hz) or
    None)``; ``refs`` maps keys to :class:`PeriodicReference`. Returns ``(j, prediction,
    {rate: SampledReferenceRun})``."""
    from ..simulation.feedforward import inverse_feedforward

    key, _, name, system, plant, poles = tasks[j]
    ref = refs[key]
    ff = None
    if poles is not None:
        F = inverse_feedforward(plant, poles)
        ff = np.vectorize(lambda s: complex(F(s)))
    pred = predict_reference(name, system, plant, ref, ff)
    sampled = {fs: simulate_periodic_reference(system, plant, ref, fs, poles)
               for fs in sample_rates}
    return j, pred, sampled
