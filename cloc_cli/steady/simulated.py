"""Periodic steady state of a reset loop under a sinusoid, reached by exact simulation from rest:
the independent check of the exact orbit (``cloc predict --validate``).

No Newton, no periodicity equations, no eigendecomposition: the loop with the sine generator in
the state is marched by the one exact simulator (:class:`cloc_cli.simulation.exact.ExactFlow`,
every zero of the error resets the loop, any number per step) on a fixed grid until the state
sampled once per period repeats after ``k`` periods (``k = 1, 2, ...``) within a relative
tolerance at two consecutive periods. Over the last ``k`` periods the Fourier coefficients and
the mean square of ``e`` are integrated by 12-point Gauss-Legendre quadrature on every smooth
piece (grid steps, split at the resets), and the peaks of ``|e|`` and of the command ``|u|`` are
refined by bounded scalar minimisation around the largest samples (ends, quadrature nodes, and
geometric probes right after each reset, where the jump excites fast modes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from scipy.optimize import minimize_scalar

from ..errors import AnalysisError, ParameterError
from ..model.closedloop import ClosedLoop
from ..simulation.exact import MERGE_BITS, NOT_FINITE, TOO_MANY_RESETS, ExactFlow
from .flow import NEAR_RESET

INPUTS = ("reference", "disturbance")
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(12)
#: pieces whose largest sample is within this factor of the largest are refined (peaks)
PEAK_REFINE = 0.95


@dataclass(frozen=True)
class SteadyStateSimulation:
    """Periodic steady state reached by exact simulation (per unit input amplitude).

    Attributes
    ----------
    omega : float
        Input angular frequency (rad/s).
    period_multiple : int
        ``k``: the response repeats after ``k`` input periods.
    resets_per_period : float
        Resets over the last ``k`` periods divided by ``k``.
    reset_times : ndarray, shape (m,)
        Reset instants in the last ``k`` periods (s, time of the run).
    harmonics : ndarray of int, shape (H,)
    error_harmonics : ndarray of complex, shape (H,)
        Sine convention: ``e`` contains ``|E_n| sin(n w t + arg E_n)``.
    peak_error, rms_error, peak_command : float
    periods : int
        Input periods simulated.
    difference : float
        Largest relative change of the sampled state over the last ``k`` periods.
    """

    omega: float
    period_multiple: int
    resets_per_period: float
    reset_times: np.ndarray
    harmonics: np.ndarray
    error_harmonics: np.ndarray
    peak_error: float
    rms_error: float
    peak_command: float
    periods: int
    difference: float

    def harmonic(self, n: int) -> complex:
        idx = np.flatnonzero(self.harmonics == n)
        return complex(self.error_harmonics[idx[0]]) if idx.size else complex(np.nan, np.nan)


def sine_loop(loop: ClosedLoop, omega: float, input: str, amplitude: float = 1.0):
    """The loop with the sine generator in the state, balanced: ``(M, c_e, c_u, a_r, d)``,
    ``z = [x / d; sin w t; cos w t]``."""
    n = loop.n_states
    # diagonal scaling x = d x_s (scipy's balancing): plant states in metres and gains of
    # 1e6 per metre otherwise give norms of 1e10 and long scaling-and-squaring in expm
    _, (d, _) = scipy.linalg.matrix_balance(loop.A, permute=False, separate=True)
    M = np.zeros((n + 2, n + 2))
    M[:n, :n] = loop.A * d[None, :] / d[:, None]
    M[:n, n] = (loop.B_r if input == "reference" else loop.B_d) * amplitude / d
    M[n, n + 1] = omega
    M[n + 1, n] = -omega
    g = amplitude if input == "reference" else 0.0
    c_e = np.concatenate([loop.C_e * d, [g, 0.0]])
    c_u = np.concatenate([loop.C_u * d, [loop.D_c * g, 0.0]])
    a_r = np.concatenate([loop.a_r, [1.0, 1.0]])
    return M, c_e, c_u, a_r, d


def grid_steps(loop: ClosedLoop, omega: float, minimum: int = 400) -> int:
    """Grid steps per input period: at least ``minimum`` and 64 per period of the fastest
    oscillatory mode of the base linear closed loop (``e`` can change sign that fast)."""
    fastest = float(np.max(np.abs(np.linalg.eigvals(loop.A).imag), initial=0.0))
    return max(int(minimum), int(np.ceil(64 * fastest / omega)))


def simulate_steady_state(loop: ClosedLoop, omega: float, harmonics=(1, 3, 5),
                          input: str = "reference", amplitude: float = 1.0,
                          steps_per_period: int = 400, tol: float = 1e-10,
                          max_periods: int = 20_000, max_period_multiple: int = 8,
                          max_steps: float = 5e7) -> SteadyStateSimulation:
    """Simulate ``loop`` from rest under ``amplitude sin(omega t)`` until it is periodic.

    Parameters
    ----------
    loop : ClosedLoop
    omega : float
        Input angular frequency (rad/s).
    harmonics : sequence of int
    input : {"reference", "disturbance"}
    amplitude : float
    steps_per_period : int
        Fixed grid on which sign changes of ``e`` are detected; raised to 64 steps per period
        of the fastest oscillatory mode of the base linear closed loop.
    tol : float
        Steady state: the state sampled once per period (at ``t = j T``) repeats after ``k``
        periods within ``tol`` relative to the largest value each state component has taken on
        the grid, at two consecutive periods.
    max_periods : int
        Give up (AnalysisError) after this many periods.
    max_period_multiple : int
        Largest ``k`` checked.
    max_steps : float
        Bound on the grid steps of the run (AnalysisError when exceeded, also up front when
        five periods would exceed it).

    Returns
    -------
    SteadyStateSimulation
    """
    if input not in INPUTS:
        raise ParameterError("input", f"expected one of {INPUTS}; found {input!r}")
    omega = float(omega)
    T = 2 * np.pi / omega
    spp = grid_steps(loop, omega, steps_per_period)
    if spp > max_steps / 5:
        raise AnalysisError(f"a steady state at omega = {omega} rad/s needs more than "
                            f"{max_steps:.3g} steps ({spp} per period)")
    h = T / spp
    M, c_e, c_u, a_r, _ = sine_loop(loop, omega, input, float(amplitude))
    n = loop.n_states
    L = ExactFlow(M, c_e, a_r, h, T * 2.0**-MERGE_BITS, n_state=n)
    z = np.zeros(n + 2)
    z[n + 1] = 1.0  # sin 0, cos 0
    strobes: list = []
    resets: list = []
    scale = np.zeros(n)
    # e starts at 0 (r = sin): the side it leaves to
    sign = L.leaving_sign(z, 1.0)
    found, hits = None, 0
    first_size = 0.0
    for period in range(max_periods):
        if (period + 1) * spp > max_steps:
            raise AnalysisError(f"no periodic steady state within {max_steps:.3g} steps at "
                                f"omega = {omega} rad/s")
        t0 = period * T
        cap = 100_000 * (period + 1) - len(resets) + 1
        sign, offsets, _, status, _ = L.march(z, sign, spp, cap, scale=scale)
        if status == TOO_MANY_RESETS:
            raise AnalysisError(f"more than 100000 resets per period at omega = {omega} rad/s "
                                "(chattering)")
        resets.extend((t0 + offsets * h).tolist())
        x = z[:n].copy()
        size = float(np.max(np.abs(x)))
        if not strobes:
            first_size = size
        if status == NOT_FINITE or not np.isfinite(size) or \
                size > 1e12 * max(first_size, 1e-300):
            raise AnalysisError(f"the loop diverged at omega = {omega} rad/s (state 1e12 times "
                                "its size after the first period)")
        strobes.append((x, len(resets), z.copy(), sign))
        now = None
        for k in range(1, max_period_multiple + 1):
            if len(strobes) > 2 * k + 1:
                diff = max(float(np.max(np.abs(strobes[-1 - q][0] - strobes[-1 - q - k][0])
                                        / np.maximum(scale, 1e-300))) for q in range(k))
                if diff <= tol:
                    now = (k, diff)
                    break
        hits = hits + 1 if now is not None and found is not None and now[0] == found[0] else 0
        found = now
        if hits >= 1:
            break
    else:
        raise AnalysisError(f"no periodic steady state within {max_periods} periods at omega = "
                            f"{omega} rad/s")
    k, diff = found
    return _window(L, c_u, strobes, resets, k, diff, T, spp, omega, harmonics,
                   float(amplitude))


def _window(L, c_u, strobes, resets, k, diff, T, spp, omega, harmonics, amplitude):
    """Harmonics, RMS and peaks over the last ``k`` periods of the run."""
    h = L.h
    first = strobes[-1 - k][1]
    z = strobes[-1 - k][2]
    start = (len(strobes) - k) * T
    window_resets = np.array(resets[first:])
    harmonics = np.asarray(harmonics, dtype=int).reshape(-1)
    coef = np.zeros(harmonics.size, dtype=complex)
    energy = 0.0
    pieces = []  # per piece: length (fraction of h), state at its start, largest |e|, |u|
    grid = start + h * np.arange(k * spp + 1)
    cuts = np.unique(np.concatenate([grid, window_resets]))
    reset_set = set(window_resets.tolist())
    nodes_full = np.array([scipy.linalg.expm(L.M * (h * (c + 1) / 2)) for c in _GL_NODES])
    near = NEAR_RESET  # a reset excites fast real modes: a spike after it
    after_reset = True  # the window starts at a strobe; probing there too costs little
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        frac = (b - a) / h
        if frac <= 0:
            continue
        if abs(frac - 1.0) < 1e-9:
            zs = nodes_full @ z
        else:
            zs = np.array([L.flow(z, frac * (c + 1) / 2) for c in _GL_NODES])
        nodes = a + (b - a) * (_GL_NODES + 1) / 2
        e = zs @ L.c_e
        wts = _GL_WEIGHTS * (b - a) / 2
        coef += np.exp(-1j * omega * np.multiply.outer(harmonics, nodes)) @ (wts * e)
        energy += wts @ e**2
        z_b = L.flow(z, frac)
        at = [0.0] + list(frac * (_GL_NODES + 1) / 2) + [frac]
        ze = [z] + list(zs) + [z_b]
        if after_reset:
            at += list(frac * near * 0.5)  # below the first Gauss node
            ze += [L.flow(z, f) for f in frac * near * 0.5]
        order = np.argsort(at)
        at, ze = np.asarray(at)[order], np.asarray(ze)[order]
        pieces.append({"frac": frac, "z": z, "at": at, "e": np.abs(ze @ L.c_e),
                       "u": np.abs(ze @ c_u)})
        after_reset = b in reset_set
        z = L.a_r * z_b if after_reset else z_b
    P = k * T
    E_n = 2j * coef / P

    def peak(vec, key):
        # every piece whose largest sample (ends, quadrature nodes, probes after a reset) is
        # within 5 % of the largest of all is searched between that sample's neighbours
        best = max(float(p[key].max()) for p in pieces)
        top = best
        for p in pieces:
            j = int(np.argmax(p[key]))
            if p[key][j] >= PEAK_REFINE * top:
                lo, hi = p["at"][max(j - 1, 0)], p["at"][min(j + 1, p["at"].size - 1)]
                if hi > lo:
                    opt = minimize_scalar(lambda s, zz=p["z"]: -abs(vec @ L.flow(zz, s)),
                                          bounds=(lo, hi), method="bounded",
                                          options={"xatol": 1e-13})
                    best = max(best, -opt.fun)
        return best

    return SteadyStateSimulation(float(omega), k, window_resets.size / k, window_resets,
                                 harmonics, E_n / amplitude, peak(L.c_e, "e") / amplitude,
                                 np.sqrt(energy / P) / amplitude, peak(c_u, "u") / amplitude,
                                 len(strobes), float(diff))
