"""Numerical stability evidence: exact simulation of the closed reset loop from many states.

The closed loop with ``r = 0`` (:func:`cloc_cli.model.closedloop.close_loop`) flows as ``xdot = A x
+
B_d d`` and resets ``x+ = A_R x`` at every zero crossing of ``e = C_e x``. It is positively
homogeneous (``x -> c x``, ``c > 0``, maps solutions to solutions), so each run is renormalised as
it goes and the decay rate is measured without under- or overflow.

Integration: the one exact simulator of the package (:func:`cloc_cli.simulation.exact.decay_runs`,
one numba kernel, all runs in one call):

* Coordinates: diagonal balancing ``x = T z`` (``scipy.linalg.matrix_balance``, no permutation);
  norms are measured in ``z`` (a diagonal scaling of ``x``, so the decay *rate* is coordinate-free).
* Fixed steps ``h`` (``||A h|| <= 0.15``) with the exact transition ``expm(A h)``; the disturbance
  is a constant pulse held as an extra state ``d`` (``d' = 0``, set to 0 when the pulse ends).
* Every zero of ``e`` resets the loop, located by dyadic bisection on the exact flow (to
  ``2^-52 h``), any number per step (sign changes, dips of ``|e|`` through zero between grid
  points, returns right after a reset). The kernel this replaced located one sign change per
  step and missed a second zero in the same step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..errors import SpecError
from ..model.closedloop import ClosedLoop
from ..simulation.exact import MERGE_BITS, decay_runs

#: ``||A h|| <= 0.15``: the grid step (the zero scan of the exact simulator looks between grid
#: points for dips of ``|e|``; this keeps the grid well below the fastest oscillation)
_STEP_NORM = 0.15
_MAX_STEPS = 400_000


@dataclass(frozen=True)
class SimulationEvidence:
    """Decay of the closed reset loop from random initial states and disturbance pulses.

    Attributes
    ----------
    t : ndarray, shape (T,)
        Record times (s).
    lognorm : ndarray, shape (R, T)
        ``log ||z(t)||`` per run (balanced coordinates); runs ``0..n_initial-1`` start from random
        unit states, the rest from rest with a pulse on the plant input.
    decay_rates : ndarray, shape (R,)
        Least-squares slope of ``-log ||z||`` over the fit window (1/s); positive = decaying.
    kind : ndarray of str, shape (R,)
        ``"initial"`` or ``"pulse"``.
    t_fit : tuple of float
        Fit window (s).
    max_amplification : float
        Largest ``||z(t)|| / ||z(t_0)||`` over all runs and ``t >= t_0`` (``t_0`` = 0 for initial
        states, the pulse end for pulses).
    reset_interval_range : tuple of float
        Shortest and longest interval between consecutive resets seen in any run (s); NaN if none.
    n_resets_min : int
        Fewest resets in any run.
    step : float
        Integration step (s).
    seed : int
    log_start : ndarray, shape (R,)
        ``log ||z(t_0)||`` per run (``t_0`` = 0 for initial states, the pulse end for pulses).
    """

    t: np.ndarray
    lognorm: np.ndarray
    decay_rates: np.ndarray
    kind: np.ndarray
    t_fit: tuple[float, float]
    max_amplification: float
    reset_interval_range: tuple[float, float]
    n_resets_min: int
    step: float
    seed: int
    log_start: np.ndarray

    @property
    def worst_decay_rate(self) -> float:
        """Smallest measured decay rate over all runs (1/s); negative means growth."""
        return float(np.min(self.decay_rates))

    @property
    def median_decay_rate(self) -> float:
        return float(np.median(self.decay_rates))

    @property
    def final_log_ratio(self) -> np.ndarray:
        """``log(||z(T)|| / ||z(t_0)||)`` per run, shape (R,)."""
        return self.lognorm[:, -1] - self.log_start

    @property
    def all_decay(self) -> bool:
        """Every run decays: positive rate and at least a 1e3 drop over the run."""
        return bool(np.all(self.decay_rates > 0) and np.all(self.final_log_ratio < -np.log(1e3)))

    @property
    def any_diverge(self) -> bool:
        """Some run grows: negative rate and at least a 1e3 rise over the run."""
        return bool(np.any((self.decay_rates < 0) & (self.final_log_ratio > np.log(1e3))))


def default_horizon(cl: ClosedLoop) -> float:
    """Simulation length (s): 25 time constants of the slowest closed-loop eigenvalue (at most
    ``_MAX_STEPS`` integration steps, see :func:`simulate_evidence`)."""
    ev = cl.eigenvalues()
    re = np.abs(ev.real[np.abs(ev.real) > 0])
    slow = np.min(re) if re.size else 1.0
    return float(25.0 / slow)


def simulate_evidence(cl: ClosedLoop, n_initial: int = 64, n_pulses: int = 64, seed: int = 0,
                      horizon: float | None = None, n_records: int = 400) -> SimulationEvidence:
    """Simulate the closed loop (``r = 0``) from random states and from disturbance pulses.

    Parameters
    ----------
    cl : ClosedLoop
    n_initial : int
        Runs from random unit initial states (Gaussian direction in balanced coordinates).
    n_pulses : int
        Runs from rest with a pulse of random sign and a length drawn log-uniformly between 1/20
        and 2 periods of the fastest oscillatory loop mode (or of ``2 pi / rho(A)``), at most a
        tenth of the horizon, on the plant input.
    seed : int
        Seed of ``numpy.random.default_rng``.
    horizon : float, optional
        Simulation length (s); default :func:`default_horizon`. Capped at ``_MAX_STEPS``
        steps of ``h = min(0.15 / ||A||, T / 2000)``.
    n_records : int
        Number of recorded points.

    Returns
    -------
    SimulationEvidence
    """
    if n_initial < 0 or n_pulses < 0 or n_initial + n_pulses < 1:
        raise SpecError(f"expected at least one simulation; found {n_initial} initial states and "
                        f"{n_pulses} pulses")
    n = cl.n_states
    A = np.asarray(cl.A, dtype=float)
    _, (scale, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    Ab = A * scale[None, :] / scale[:, None]
    Bd = cl.B_d / scale
    ce = cl.C_e * scale
    m = n + 1
    Aaug = np.zeros((m, m))
    Aaug[:n, :n] = Ab
    Aaug[:n, n] = Bd
    ce_aug = np.concatenate([ce, [0.0]])
    a_r = np.concatenate([cl.a_r, [1.0]])
    T = float(horizon if horizon is not None else default_horizon(cl))
    norm_A = np.linalg.norm(Aaug, 2)
    h = min(_STEP_NORM / max(norm_A, 1e-300), T / 2000.0)
    T = min(T, _MAX_STEPS * h)
    n_steps = int(np.ceil(T / h))
    rec_every = max(1, n_steps // n_records)
    n_steps = rec_every * (n_steps // rec_every)
    h = T / n_steps
    rng = np.random.default_rng(seed)
    z0 = np.zeros((n_initial + n_pulses, m))
    dirs = rng.standard_normal((n_initial, n))
    z0[:n_initial, :n] = dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
    ev = np.linalg.eigvals(A)
    fast = np.max(np.abs(ev.imag)) if np.any(np.abs(ev.imag) > 0) else np.max(np.abs(ev))
    period = 2 * np.pi / max(fast, 1e-300)
    lengths = np.minimum(period * np.exp(rng.uniform(np.log(1 / 20), np.log(2.0), n_pulses)),
                         0.1 * T)
    signs = rng.choice([-1.0, 1.0], n_pulses)
    z0[n_initial:, n] = signs
    pulse_end = np.full(n_initial + n_pulses, -1, dtype=np.int64)
    pulse_end[:n_initial] = 0
    pulse_end[n_initial:] = np.maximum(1, np.round(lengths / h)).astype(np.int64)
    t_pulse_max = float(pulse_end.max() * h)
    runs = decay_runs(Aaug, ce_aug, a_r, z0, h, n_steps, rec_every, n,
                      merge_time=period * 2.0**-MERGE_BITS, pulse_end=pulse_end, pulse_index=n)
    lognorm, n_resets, tmin, tmax = runs.lognorm, runs.n_resets, runs.gap_min, runs.gap_max
    t = np.arange(lognorm.shape[1]) * rec_every * h
    t0 = max(2 * t_pulse_max, 0.2 * T)
    fit = t >= t0
    rates = np.empty(lognorm.shape[0])
    amp = 0.0
    log_start = np.zeros(lognorm.shape[0])
    for r in range(lognorm.shape[0]):
        y = lognorm[r, fit]
        tt = t[fit]
        ok = np.isfinite(y)
        if ok.sum() >= 2:
            rates[r] = -np.polyfit(tt[ok], y[ok], 1)[0]
        else:
            rates[r] = np.inf
        start = 0 if r < n_initial else int(np.searchsorted(t, pulse_end[r] * h))
        start = min(start, t.size - 1)
        seg = lognorm[r, start:]
        log_start[r] = seg[0]
        if np.isfinite(seg[0]):
            amp = max(amp, float(np.max(seg - seg[0])))
    rates = np.where(np.isfinite(rates), rates, np.nan)
    if np.any(np.isnan(rates)):
        # a run that reached exactly zero decays faster than any rate: use the largest finite one
        finite = rates[np.isfinite(rates)]
        rates = np.where(np.isnan(rates), finite.max() if finite.size else 0.0, rates)
    kind = np.array(["initial"] * n_initial + ["pulse"] * n_pulses)
    with np.errstate(all="ignore"):
        lo = float(np.nanmin(tmin)) if np.any(np.isfinite(tmin)) else float("nan")
        hi = float(np.nanmax(tmax)) if np.any(np.isfinite(tmax)) else float("nan")
    evidence = SimulationEvidence(
        t=t, lognorm=lognorm, decay_rates=rates, kind=kind, t_fit=(float(t0), float(T)),
        max_amplification=float(np.exp(amp)), reset_interval_range=(lo, hi),
        n_resets_min=int(n_resets.min()), step=float(h), seed=int(seed), log_start=log_start)
    return evidence
