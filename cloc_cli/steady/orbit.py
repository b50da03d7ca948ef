"""Exact periodic steady state of a closed reset loop driven by a sinusoid (or a periodic
Fourier series): :func:`periodic_orbit`.

The orbit is solved by multiple shooting with the reset instants as unknowns
(:mod:`.newton`) on the exact flow (:mod:`.flow`). A solution is accepted only if ``e`` has no
zero strictly between the reset instants (:mod:`.events`: every zero of ``e`` resets the loop).
Zeros found inside segments are added as reset instants and Newton runs again. The first guess
is the HOSISF's (reset instants at the zero crossings of the first harmonic, see :mod:`.hosisf`);
if no consistent attracting orbit results, the loop is run forward (:mod:`.forward`) until its
state repeats after ``k`` periods, and Newton restarts on the ``k``-period orbit from the resets
of that stretch. Harmonics and the integral of ``e^2`` are closed-form sums on the flow, peaks a
grid search refined by bounded minimisation.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize_scalar

from ..errors import ParameterError
from ..model.closedloop import ClosedLoop
from .events import _zeros_inside
from .flow import GEOMETRIC_EDGES, INPUTS, NEAR_RESET, SMOOTH_STEP, Flow, FourierInput
from .forward import _ForwardRun
from .newton import _ends, _fixed_time_states, _newton, multipliers_with_accuracy
from .segments import orbit_quantities


@dataclass(frozen=True)
class PeriodicOrbit:
    """Periodic steady state of a reset loop for a sinusoidal input (per unit amplitude).

    Attributes
    ----------
    omega : float
        Input angular frequency (rad/s).
    input : {"reference", "disturbance"}
    status : str
        ``"converged"`` (a consistent attracting orbit), ``"unstable"`` (consistent but not
        attracting, and no attracting one found) or ``"no-convergence"``.
    period_multiple : int
        ``k``: the orbit's period is ``k 2 pi / omega`` (1: harmonic response).
    reset_times : ndarray, shape (m,)
        Reset instants over one orbit (s), ascending, the first in ``[0, k T)``.
    states : ndarray, shape (m, n)
        Closed-loop state just after each reset (SI, ``close_loop`` order), per unit amplitude.
    multipliers : ndarray of complex, shape (n,)
        Eigenvalues of the monodromy matrix of the orbit, by decreasing modulus.
    harmonics : ndarray of int, shape (H,)
    error_harmonics, command_harmonics : ndarray of complex, shape (H,)
        Fourier coefficients at ``n omega`` over the whole orbit, sine convention: ``e``
        contains ``|E_n| sin(n omega t + arg E_n)``.
    peak_error, rms_error, peak_command : float
        Over the orbit, per unit amplitude.
    iterations : int
        Newton iterations (all solves).
    step : float
        Last Newton step (relative).
    numbers_valid : bool
        The harmonics, RMS and peaks passed :func:`_consistent` (all finite, RMS below the
        peak, Parseval); where not, they are NaN (never written).
    multiplier_accuracy : float
        How far ``max_multiplier`` moves over one Newton step at the orbit
        (:func:`cloc_cli.steady.newton.multiplier_accuracy`; for an orbit without resets the
        difference to ``max |e^(lam P)|`` of the loop's eigenvalues).
    """

    omega: float
    input: str
    status: str
    period_multiple: int = 1
    reset_times: np.ndarray = field(default_factory=lambda: np.zeros(0))
    states: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    multipliers: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=complex))
    harmonics: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    error_harmonics: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=complex))
    command_harmonics: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=complex))
    peak_error: float = np.nan
    rms_error: float = np.nan
    peak_command: float = np.nan
    iterations: int = 0
    step: float = np.nan
    numbers_valid: bool = True
    multiplier_accuracy: float = np.nan

    @property
    def converged(self) -> bool:
        return self.status == "converged"

    @property
    def resets_per_period(self) -> float:
        """Resets per period of the input (``m / k``)."""
        return self.reset_times.size / self.period_multiple if self.status != \
            "no-convergence" else np.nan

    @property
    def max_multiplier(self) -> float:
        return float(np.max(np.abs(self.multipliers))) if self.multipliers.size else np.nan

    @property
    def attracting(self) -> bool:
        return self.status == "converged"

    @property
    def reset_phase_deg(self) -> np.ndarray:
        """``omega t_i`` modulo 360 deg."""
        return np.degrees(np.mod(self.omega * self.reset_times, 2 * np.pi))

    def harmonic(self, n: int) -> complex:
        idx = np.flatnonzero(self.harmonics == n)
        if idx.size == 0:
            return complex(np.nan, np.nan)
        return complex(self.error_harmonics[idx[0]])



#: Gauss-Legendre nodes per grid interval of the RMS quadrature (the grid has at least 16 points
#: per period of the fastest mode: relative truncation far below 1e-12)
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(6)
#: segments whose grid maximum is within this factor of the largest are refined (peaks)
PEAK_REFINE = 0.95


def _energy(F: Flow, z0, span: float, count: int) -> float:
    """``int_0^span e^2`` by composite Gauss-Legendre quadrature on ``count`` intervals.

    Pointwise values of ``e`` lose ``eps sum|terms|`` to cancellation; the closed form
    ``sum_ij a_i a_j phi1((lam_i + lam_j) span)`` loses its square (the PID's RMS came out 0 or
    empty, a CgLp-PID's 4.2e9 per unit): the quadrature keeps the relative error near
    ``eps sum|terms| / |e|``."""
    step = span / count
    # intervals: [0, step 2^-12], then doubling to step (a reset's jump excites fast real modes
    # that decay within the first grid interval), then the uniform grid; the uniform grid
    # alone where no mode turns by more than SMOOTH_STEP in a step
    if np.max(np.abs(F.lam)) * step <= SMOOTH_STEP:
        edges = step * np.arange(count + 1)
    else:
        edges = np.concatenate([[0.0], step * GEOMETRIC_EDGES,
                                step * np.arange(2, count + 1)])
    a, b = edges[:-1], edges[1:]
    s = a[:, None] + (b - a)[:, None] * (_GL_NODES[None, :] + 1) / 2
    e = F.signal(z0, s.ravel()).reshape(s.shape)
    return float(np.sum((e**2 @ _GL_WEIGHTS) * (b - a)) / 2)


def _orbit_quantities(F: Flow, starts, X, ends, harmonics, points_per_period,
                      batch: bool = True, mirrored: bool = False):
    """Harmonics (closed form), RMS (quadrature, :func:`_energy`), peaks (grid, then bounded
    refinement of the segments whose grid maximum is within 5 % of the largest).

    With the closed-form flow and ``batch``, all segments at once
    (:func:`.segments.orbit_quantities`); otherwise one segment at a time (the reference the
    batch is tested against, and the path of ill-conditioned eigenvectors).

    ``mirrored``: the segments are the first half of a half-wave symmetric orbit (``x(t + P/2)
    = -x(t)``, ``P = 2 (ends[-1] - starts[0])``), whose second half is their mirror image: ``e``
    and ``u`` change sign, so the second half's ``int e^2`` and peaks equal the first's and its
    Fourier integral at order ``n`` is the first's times ``-(-1)^n`` (twice the first at odd
    orders, zero at even ones). Half the segments are evaluated (a chattering orbit's numbers
    were the largest share of the exact path)."""
    T = F.period
    P = ends[-1] - starts[0]
    if mirrored:
        P = 2 * P
        odd = np.where(np.asarray(harmonics) % 2 == 1, 2.0, 0.0)
    if F.eig and batch and mirrored:
        fe, fu, energy, pe, pu = orbit_quantities(F, starts, X, ends, harmonics,
                                                  points_per_period, PEAK_REFINE)
        factor = 2j / P
        return fe * odd * factor, fu * odd * factor, np.sqrt(max(2 * energy, 0.0) / P), pe, pu
    if mirrored:  # the loop below on the whole orbit
        starts = np.concatenate([starts, starts + P / 2])
        ends = np.concatenate([ends, ends + P / 2])
        X = np.concatenate([X, -X])
    factor = 2j / P  # sine convention: coefficient of sin(n w t + phi) is j c_n
    if F.eig and batch:  # all segments at once (a chattering orbit has a thousand per period)
        fe, fu, energy, pe, pu = orbit_quantities(F, starts, X, ends, harmonics,
                                                  points_per_period, PEAK_REFINE)
        return fe * factor, fu * factor, np.sqrt(max(energy, 0.0) / P), pe, pu
    fe = np.zeros(harmonics.size, dtype=complex)
    fu = np.zeros(harmonics.size, dtype=complex)
    energy = 0.0
    grids = {"e": [], "u": []}
    for i in range(starts.size):
        span = ends[i] - starts[i]
        z0 = F.z(X[i], starts[i])
        a, b, c = F.integrals(z0, starts[i], span, harmonics)
        count = F.points(span, points_per_period)
        fe, fu = fe + a, fu + b
        energy += _energy(F, z0, span, count) if F.eig else c
        step = span / count
        near = step * NEAR_RESET  # a reset's jump excites the fast real
        for which in ("e", "u"):                    # modes: a spike right after it
            vals = np.abs(F.grid(z0, span, count, which))
            j = int(np.argmax(vals))
            bounds = (max(j - 1, 0) * step, min(j + 1, count) * step)
            first = np.abs(F.signal(z0, near, which))
            if first.max() > vals[j]:
                k = int(np.argmax(first))
                bounds = (near[k - 1] if k else 0.0, near[k + 1] if k + 1 < near.size else step)
            grids[which].append((float(max(vals[j], first.max())), bounds, z0))
    peak = {}
    for which, rows in grids.items():
        best = max(r[0] for r in rows)
        top = best
        for value, bounds, z0 in rows:
            # 16 grid points per period of the fastest mode: a grid maximum may lie up to
            # 1 - cos(pi / 16) = 1.9 % below the true one (the CLOC-PI 1 command at 200 Hz was
            # 2.1 % low with a 1 % threshold); the refinement never lowers ``best``
            if value < PEAK_REFINE * top:
                continue
            g = F.along(z0, which)
            opt = minimize_scalar(lambda u, g=g: -abs(g(u)), bounds=bounds, method="bounded",
                                  options={"xatol": 1e-13 * T})
            best = max(best, -opt.fun)
        peak[which] = best
    return fe * factor, fu * factor, np.sqrt(max(energy, 0.0) / P), peak["e"], peak["u"]


def _consistent(E_n, harmonics, rms: float, peak: float, mean: float = 0.0) -> bool:
    """The orbit's numbers bound each other: all finite, ``rms <= peak`` and Parseval's
    ``mean^2 + sum_n |E_n|^2 / 2 <= rms^2`` over the distinct harmonics (1e-9 slack). A value
    computed through an overflow or a cancellation fails one of them."""
    vals = np.concatenate([np.abs(E_n), [rms, peak]])
    if not np.all(np.isfinite(vals)):
        return False
    _, first = np.unique(harmonics, return_index=True)
    bessel = np.sum(np.abs(E_n[first]) ** 2) / 2 + mean**2
    return bool(rms <= peak * (1 + 1e-9) and bessel <= rms**2 * (1 + 1e-9))


def _default_guess(F: Flow) -> np.ndarray:
    return np.array([0.25, 0.75]) * F.period


def _quiet(func):
    """Run ``func`` with numpy's floating-point warnings off: an overflow inside a trial (a
    long look-ahead on an unstable mode) shows as a non-finite value, which every step checks
    and which is never reported (:func:`_consistent`)."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        with np.errstate(all="ignore"):
            return func(*args, **kwargs)

    return wrapper


#: the forward run's repeats (relative tolerance, once is enough) Newton is tried from, in turn
FORWARD_CANDIDATES = ((1e-4, True), (1e-8, False), (1e-10, False), (1e-12, False))
#: the first (loose) forward run locates resets to ``2^-GUESS_BITS`` grid steps (1e-6 of a
#: step: far below what a 1e-4 repeat resolves; Newton makes the instants exact). The forward
#: run raises its ladder to at least the merge offset's levels, so on grids of up to about
#: 2^13 steps per period the ladder is that, not this
GUESS_BITS = 20


@_quiet
def periodic_orbit(loop: ClosedLoop, omega: float, harmonics=(1, 3, 5), input="reference",
                   amplitude: float = 1.0, guess_times=None, max_period_multiple: int = 8,
                   points_per_period: int = 1024, tol: float = 1e-13,
                   max_simulated_periods: int = 4000, insert_rounds: int = 4,
                   series: FourierInput | None = None) -> PeriodicOrbit:
    """Exact periodic steady state of ``loop`` for the input ``amplitude sin(omega t)``.

    Parameters
    ----------
    loop : ClosedLoop
        From :func:`cloc_cli.closedloop.close_loop` (a model plant).
    omega : float
        Input angular frequency (rad/s).
    harmonics : sequence of int
        Harmonic orders of the error and command to return.
    input : {"reference", "disturbance"}
    amplitude : float
        Input amplitude (results are per unit amplitude: the loop is homogeneous).
    guess_times : array_like, optional
        Initial reset instants over one period (s), e.g. the HOSISF's zero crossings of ``e_1``.
    max_period_multiple : int
        Largest ``k`` of a subharmonic response looked for.
    points_per_period : int
        Grid of the zero scan and peak search, per input period.
    tol : float
        Newton stops when its step is below ``tol`` (times in radians of ``omega t``, states
        relative to their size).
    max_simulated_periods : int
        Bound on the forward run that looks for the attracting (possibly subharmonic) orbit.
    insert_rounds : int
        Newton solves from one guess, adding the zeros found inside segments after each.
    series : FourierInput, optional
        A periodic input of base frequency ``omega`` instead of the sinusoid (``amplitude`` is
        then ignored and results are in the input's units, not per unit).

    Returns
    -------
    PeriodicOrbit
    """
    if input not in INPUTS:
        raise ParameterError("input", f"expected one of {INPUTS}; found {input!r}")
    omega = float(omega)
    if not (np.isfinite(omega) and omega > 0):
        raise ParameterError("omega", f"expected a positive finite frequency; found {omega!r}")
    if not (np.isfinite(amplitude) and amplitude > 0):
        raise ParameterError("amplitude", f"expected a positive finite value; found "
                             f"{amplitude!r}")
    harmonics = np.asarray(harmonics, dtype=int).reshape(-1)
    if series is not None:
        amplitude = 1.0
    F = Flow(loop, omega, input, amplitude, series)
    T, n = F.period, F.n
    iterations = 0

    def result(status, times, X, k, step, flip=False, mu=None, mu_acc=None):
        """The orbit's result; ``mu``/``mu_acc`` given for an orbit with resets."""
        P = k * T
        if times.size:
            # the numbers on the half of a symmetric orbit (its mirror image is the rest)
            starts, ends, Xs = times, _ends(times, T / 2 if flip else P), X
            if flip:  # the whole orbit: the half and its mirror image
                times, X = np.concatenate([times, times + T / 2]), np.concatenate([X, -X])
        else:  # no reset: one segment over the period
            starts, ends, Xs = np.zeros(1), np.array([P]), X
            mu = np.linalg.eigvals(F.expm(P)[:n, :n])
            mu = mu[np.argsort(-np.abs(mu))]
            # against the second path |e^(lam P)| from the loop's eigenvalues (it was written
            # as exact, 0, while the two differ by ~1e-12 relative; a user's check, 2026-12-18)
            lam = np.linalg.eigvals(F.M[:n, :n])
            mu_acc = abs(float(np.abs(mu[0])) - float(np.max(np.exp(lam.real * P))))
        with np.errstate(all="ignore"):
            E_n, U_n, rms, pe, pu = _orbit_quantities(F, starts, Xs, ends, harmonics,
                                                      points_per_period,
                                                      mirrored=bool(flip and times.size))
        if not F.reset_any:  # a linear loop answers at the input's orders only, exactly
            E_n = np.where(np.isin(harmonics, F.series.orders), E_n, 0.0)
            U_n = np.where(np.isin(harmonics, F.series.orders), U_n, 0.0)
        valid = _consistent(E_n, harmonics, rms, pe, F.series.mean) and \
            bool(np.all(np.isfinite(U_n)) and np.isfinite(pu))
        if not valid:  # never report a number computed through an overflow or cancellation
            E_n, U_n = np.full_like(E_n, np.nan), np.full_like(U_n, np.nan)
            rms = pe = pu = np.nan
        shift = np.floor(times[0] / P + 1e-12) * P if times.size else 0.0
        states = X[: times.size] * F.d[None, :] / amplitude
        return PeriodicOrbit(omega, input, status, k, times - shift, states, mu, harmonics,
                             E_n / amplitude, U_n / amplitude, pe / amplitude, rms / amplitude,
                             pu / amplitude, iterations, step, valid, mu_acc)

    if not F.reset_any:
        E = F.expm(T)
        x0 = np.linalg.solve(np.eye(n) - E[:n, :n], (E @ F.z(np.zeros(n), 0.0))[:n])
        return result("converged", np.zeros(0), x0[None, :], 1, 0.0)

    def solve(times, k, X=None, flip=False):
        """Newton, then zero scan, for a k-period orbit (``flip``: half of a symmetric one);
        ``(times, X, step, before)`` (:class:`~.newton.NewtonRun`) or None."""
        nonlocal iterations
        P = T / 2 if flip else k * T
        for _ in range(insert_rounds):
            if times.size < 1 or np.any(np.diff(times) <= 0) or times[-1] - times[0] >= P:
                return None
            if X is None:
                try:
                    X = _fixed_time_states(F, times, P, flip)
                except np.linalg.LinAlgError:
                    return None
            times, X, it, step, ok, before = _newton(F, times, X, P, tol, flip=flip)
            iterations += it
            if not ok:
                return None
            extra, fine = _zeros_inside(F, times, X, P, points_per_period)
            if not fine:
                return None
            if not extra:
                return times, X, step, before
            if len(extra) > 4 * times.size + 8:
                return None  # far from this guess (a chattering loop): the forward run is faster
            times, X = np.sort(np.concatenate([times, extra])), None
        return None

    def classify(found, k, flip):
        """``(attracting, args of result)`` of a solved orbit: attracting when ``max |mu| +
        accuracy < 1`` (an accuracy of NaN counts as 0)."""
        mu, mu_acc = multipliers_with_accuracy(F, found[0], found[1], T / 2 if flip else k * T,
                                               flip, found[3])
        attracting = np.max(np.abs(mu)) + np.nan_to_num(mu_acc, nan=0.0) < 1
        return attracting, (found[0], found[1], k, found[2], flip, mu, mu_acc)

    # a sine (or any odd-harmonic series without mean) makes the loop odd-symmetric: its
    # period-1 orbits are usually half-wave symmetric, and half an orbit is half the work
    symmetric = bool(np.all(F.series.orders % 2 == 1) and not F.const)
    guess = np.sort(np.asarray(_default_guess(F) if guess_times is None else guess_times,
                               dtype=float))
    unstable = None
    attempts = []
    half = guess[guess < guess[0] + T / 2]
    if symmetric:
        attempts.append((half, True))
    # a half-wave symmetric guess: Newton on the whole orbit repeats the half's iterations
    # (the equations are equivariant), so it is tried only when the half was not
    mirrored = half.size * 2 == guess.size and \
        np.allclose(guess[half.size:], half + T / 2, rtol=0.0, atol=1e-12 * T)
    if not (symmetric and mirrored):
        attempts.append((guess, False))
    for times0, flip in attempts:
        found = solve(times0, 1, flip=flip)
        if found is not None:
            attracting, args = classify(found, 1, flip)
            if attracting:
                return result("converged", *args)
            unstable = unstable or args
            break
    # run the loop forward from rest until it repeats; Newton on that orbit: first a loose
    # repeat (transients often die within a period at low frequency), then strict ones; the
    # loose one on a ladder of GUESS_BITS (35 % less time per reset), the strict ones on the
    # full ladder from the same point
    run = _ForwardRun(F, points_per_period, max_period_multiple, symmetric, GUESS_BITS)
    for i, (tol_run, early) in enumerate(FORWARD_CANDIDATES):
        if i == 1:
            run = run.precise()
            if run is None:
                break
        sim = run.candidate(max_simulated_periods, tol_run, early)
        if sim is None:
            break
        k, flip, times, X = sim
        found = solve(times, k, X, flip)
        if found is not None:
            attracting, args = classify(found, k, flip)
            if attracting:
                return result("converged", *args)
            unstable = unstable or args
    if unstable is not None:
        return result("unstable", *unstable)
    return PeriodicOrbit(omega, input, "no-convergence", iterations=iterations)
