"""Exact continuous-time simulation of a closed reset loop to its periodic steady state.

The independent check of :mod:`shooting`: no Newton, no periodicity equations, no
eigendecomposition. The loop of :func:`cloc_cli.closedloop.close_loop` with the sine generator
in the state, ``z = [x; sin w t; cos w t]``, ``z' = M z`` between resets, is marched from rest on
a fixed grid of step ``h = T / steps_per_period`` with the exact step ``expm(M h)``. Where the
error ``e`` changes sign (or reaches zero) within a step, or ``|e|`` falls and rises again
within a step (``e e'`` changes sign) and its minimum, found by golden-section search, lies
through zero, or right after a reset ``e`` is back through zero at one of the offsets
``2^-10 h .. h/2`` (the command's jump turns it fast), the reset instant is found by bisection
on the dyadic points of the step, each half-step flown exactly with the precomputed ladder
``expm(M h 2^-q)``, ``q = 1..52`` (so the instant is located to ``2^-52 h`` and the state there
is exact up to rounding); the state is reset and the rest of the step flown with the same
ladder. Every zero of ``e`` resets the loop; after a reset ``e`` may leave zero on either side.

The run stops when the state sampled once per period repeats after ``k`` periods (``k = 1, 2,
...``) within a relative tolerance at two consecutive periods. Over the last ``k`` periods the
Fourier coefficients and the mean square of ``e`` are integrated by 12-point Gauss-Legendre
quadrature on every smooth piece (grid steps, split at the resets), and the peaks of ``|e|`` and
of the command ``|u|`` are refined by bounded scalar minimisation around the largest grid values.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from scipy.optimize import minimize_scalar

from cloc_cli.errors import AnalysisError, ParameterError
from cloc_cli.model.closedloop import ClosedLoop

INPUTS = ("reference", "disturbance")
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(12)
_LADDER = 53  # expm(M h 2^-q), q = 0..52
#: a zero of e within T 2^-33 (~1e-10 T) after a reset is the same event: a grazing touch
#: after a reset that left the state unchanged would otherwise repeat without end
MERGE_BITS = 33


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


class _Loop:
    """Augmented loop matrices and the exact-step ladder at one frequency."""

    def __init__(self, loop: ClosedLoop, omega: float, input: str, amplitude: float,
                 step: float):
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
        self.M = M
        self.c_e = np.concatenate([loop.C_e * d, [g, 0.0]])
        self.c_u = np.concatenate([loop.C_u * d, [loop.D_c * g, 0.0]])
        self.a_r = np.concatenate([loop.a_r, [1.0, 1.0]])
        self.n = n
        self.h = step
        self.period = 2 * np.pi / omega
        self.ladder = [scipy.linalg.expm(M * (step * 2.0**-q)) for q in range(_LADDER)]

    def flow(self, z, frac):
        """Flow ``z`` over ``frac * h`` (``0 <= frac <= 1``) by the binary digits of ``frac``."""
        if frac >= 1.0:
            return self.ladder[0] @ z
        for q in range(1, _LADDER):
            frac *= 2.0
            if frac >= 1.0:
                z = self.ladder[q] @ z
                frac -= 1.0
            if frac == 0.0:
                break
        return z

    def leaving_sign(self, z, default, limit=1.0):
        """The sign ``e`` takes just after a zero at state ``z``: ``e`` is probed at offsets
        growing from ``T 2^-33`` until it stands clear of the rounding level of ``c_e z`` and of
        the value at the located zero (a zero before the probe is not a new event).

        Returns ``(sign, offset, state)`` with the offset a fraction of a step (at most
        ``limit``), or ``(default, None, None)`` when no probe fits."""
        noise = max(64 * np.finfo(float).eps * float(np.abs(self.c_e) @ np.abs(z)),
                    10 * abs(float(self.c_e @ z)))
        first = int(np.floor(np.log2(self.h / (self.period * 2.0**-MERGE_BITS))))
        for q in range(max(first, 1), 0, -3):
            if 2.0**-q > limit:
                break
            zq = self.flow(z, 2.0**-q)
            probe = self.c_e @ zq
            if abs(probe) > noise:
                return np.sign(probe), 2.0**-q, zq
        return default, None, None

    def quick_return(self, z, sign, limit):
        """First dyadic offset ``2^-q`` of a step (``q = 10..1``, at most ``limit``) at which
        ``e`` from ``z`` no longer has ``sign``, or None."""
        for q in range(10, 0, -1):
            if 2.0**-q > limit:
                return None
            v = self.c_e @ (self.ladder[q] @ z)
            if v == 0 or np.sign(v) != sign:
                return 2.0**-q
        return None

    def dip_minimum(self, z, sign):
        """Minimum of ``sign * e`` over one step from ``z`` by golden-section search (``e`` is
        smooth there and ``|e|`` falls, then rises). Returns ``(fraction, e there)``."""
        g = (np.sqrt(5.0) - 1) / 2
        a, b = 0.0, 1.0
        c, d = b - g * (b - a), a + g * (b - a)
        fc = sign * (self.c_e @ self.flow(z, c))
        fd = sign * (self.c_e @ self.flow(z, d))
        for _ in range(60):
            if fc <= 0 or fd <= 0:
                break  # already through zero
            if fc < fd:
                b, d, fd = d, c, fc
                c = b - g * (b - a)
                fc = sign * (self.c_e @ self.flow(z, c))
            else:
                a, c, fc = c, d, fd
                d = a + g * (b - a)
                fd = sign * (self.c_e @ self.flow(z, d))
        s = c if fc < fd else d
        return s, sign * min(fc, fd)

    def first_zero(self, z, sign, limit):
        """Fraction ``s`` of a step (``s <= limit``) at which ``e`` first leaves ``sign``, by
        dyadic bisection from the state ``z`` at 0. Returns ``(s, z(s))``."""
        lo, z_lo = 0.0, z
        width = 1.0
        for q in range(1, _LADDER):
            width *= 0.5
            mid = lo + width
            if mid > limit:
                continue  # the zero lies before limit < mid
            z_mid = self.ladder[q] @ z_lo
            e_mid = self.c_e @ z_mid
            if e_mid != 0 and np.sign(e_mid) == sign:
                lo, z_lo = mid, z_mid
        # the zero is in [lo, lo + 2^-52]: take the right end, where e has left ``sign``
        return min(lo + width, limit), self.ladder[_LADDER - 1] @ z_lo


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
        Fixed grid on which sign changes of ``e`` are detected (two zeros within one step that
        leave the grid values of one sign would be missed); raised to 64 steps per period of the
        fastest oscillatory mode of the base linear closed loop.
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
    # at least steps_per_period per input period and 64 per period of the fastest oscillatory
    # closed-loop mode (e can change sign that fast: resets chatter at low frequency)
    fastest = float(np.max(np.abs(np.linalg.eigvals(loop.A).imag), initial=0.0))
    steps_per_period = max(int(steps_per_period), int(np.ceil(64 * fastest / omega)))
    if steps_per_period > max_steps / 5:
        raise AnalysisError(f"a steady state at omega = {omega} rad/s needs more than "
                            f"{max_steps:.3g} steps ({steps_per_period} per period)")
    h = T / steps_per_period
    L = _Loop(loop, omega, input, float(amplitude), h)
    n = L.n
    step = L.ladder[0]
    c_e, a_r = L.c_e, L.a_r
    de_row = c_e @ L.M  # e' = de_row z
    z = np.zeros(n + 2)
    z[n + 1] = 1.0  # sin 0, cos 0
    reset_any = bool(np.any(loop.a_r != 1.0))
    strobes: list = []
    resets: list = []
    scale = np.zeros(n)
    # e starts at 0 (r = sin): the side it leaves to
    sign = L.leaving_sign(z, 1.0)[0]
    found, hits = None, 0
    first_size = 0.0
    for period in range(max_periods):
        if (period + 1) * steps_per_period > max_steps:
            raise AnalysisError(f"no periodic steady state within {max_steps:.3g} steps at "
                                f"omega = {omega} rad/s")
        t0 = period * T
        for j in range(steps_per_period):
            z_end = step @ z
            e_end = c_e @ z_end
            cross = e_end == 0 or np.sign(e_end) != sign
            limit = 1.0
            if reset_any and not cross and sign * (de_row @ z) < 0 < sign * (de_row @ z_end):
                # |e| falls, then rises within the step: its minimum may dip through zero
                s_min, e_min = L.dip_minimum(z, sign)
                if e_min == 0 or np.sign(e_min) != sign:
                    cross, limit = True, s_min
            if reset_any and cross:
                s, zs = 0.0, z  # zeros of e in this step: flow to each, reset, go on
                while True:
                    frac, z_zero = L.first_zero(zs, sign, limit - s)
                    zs = a_r * z_zero
                    s += frac
                    resets.append(t0 + (j + s) * h)
                    if len(resets) > 100_000 * (period + 1):
                        raise AnalysisError(f"more than 100000 resets per period at omega = "
                                            f"{omega} rad/s (chattering)")
                    sign, p, zp = L.leaving_sign(zs, -sign, 1.0 - s)
                    if p is None:  # no probe fits in the rest of the step: its end decides
                        z_end = L.flow(zs, 1.0 - s)
                        e_end = c_e @ z_end
                        break
                    zs, s = zp, s + p  # zeros before the probe are this reset (merged)
                    # the jump of the command at a reset can turn e back through zero at once:
                    # probe dyadic offsets 2^-10 .. 2^-1 of a step (one ladder product each)
                    back = L.quick_return(zs, sign, 1.0 - s)
                    if back is not None:
                        limit = s + back
                        continue
                    limit = 1.0
                    z_end = L.flow(zs, 1.0 - s)
                    e_end = c_e @ z_end
                    if not (e_end == 0 or np.sign(e_end) != sign):
                        break
            z = z_end
            np.maximum(scale, np.abs(z[:n]), out=scale)
            if e_end != 0:
                sign = np.sign(e_end)
        x = z[:n].copy()
        size = float(np.max(np.abs(x)))
        if not strobes:
            first_size = size
        if not np.isfinite(size) or size > 1e12 * max(first_size, 1e-300):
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
    return _window(L, strobes, resets, k, diff, T, steps_per_period, omega, harmonics,
                   float(amplitude))


def _window(L, strobes, resets, k, diff, T, steps_per_period, omega, harmonics, amplitude):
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
    grid = start + h * np.arange(k * steps_per_period + 1)
    cuts = np.unique(np.concatenate([grid, window_resets]))
    reset_set = set(window_resets.tolist())
    node_cache: dict[float, list] = {}
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        frac = (b - a) / h
        if frac <= 0:
            continue
        key = round(frac, 12)
        if key not in node_cache and abs(frac - 1.0) < 1e-9:
            node_cache[key] = [scipy.linalg.expm(L.M * (h * (c + 1) / 2)) for c in _GL_NODES]
        if key in node_cache:
            zs = np.array([E @ z for E in node_cache[key]])
        else:
            zs = np.array([L.flow(z, frac * (c + 1) / 2) for c in _GL_NODES])
        nodes = a + (b - a) * (_GL_NODES + 1) / 2
        e = zs @ L.c_e
        u = zs @ L.c_u
        wts = _GL_WEIGHTS * (b - a) / 2
        coef += np.exp(-1j * omega * np.multiply.outer(harmonics, nodes)) @ (wts * e)
        energy += wts @ e**2
        z_b = L.flow(z, frac)
        pieces.append({"frac": frac, "z": z,
                       "e": max(np.max(np.abs(e)), abs(L.c_e @ z), abs(L.c_e @ z_b)),
                       "u": max(np.max(np.abs(u)), abs(L.c_u @ z), abs(L.c_u @ z_b))})
        z = L.a_r * z_b if b in reset_set else z_b
    P = k * T
    E_n = 2j * coef / P

    def peak(vec, key):
        # every piece whose largest value at its ends and quadrature nodes is within 1 % of the
        # largest of all is searched (a smooth maximum lies inside such a piece or at its end)
        best = max(p[key] for p in pieces)
        for p in pieces:
            if p[key] >= 0.99 * best:
                opt = minimize_scalar(lambda s, zz=p["z"]: -abs(vec @ L.flow(zz, s)),
                                      bounds=(0.0, p["frac"]), method="bounded",
                                      options={"xatol": 1e-13})
                best = max(best, -opt.fun)
        return best

    return SteadyStateSimulation(float(omega), k, window_resets.size / k, window_resets,
                                 harmonics, E_n / amplitude, peak(L.c_e, "e") / amplitude,
                                 np.sqrt(energy / P) / amplitude, peak(L.c_u, "u") / amplitude,
                                 len(strobes), float(diff))
