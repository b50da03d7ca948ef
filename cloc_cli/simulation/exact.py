"""The one exact continuous-time simulator of a closed reset loop (any number of resets per step).

The loop is linear between resets in an augmented state ``z`` (the loop's states, in balanced
coordinates, and the input's generator: ``[sin w t; cos w t]`` for a sinusoid, a constant pulse
``d``, ...): ``z' = M z``, error ``e = c_e z``, reset ``z+ = a_r * z`` at every zero of ``e``
(after a reset ``e`` may leave zero on either side). It is marched on a fixed grid of step ``h``
with the exact step ``expm(M h)``:

* where ``e`` changes sign (or reaches zero) within a step, or ``|e|`` falls and rises again
  within a step (``e e'`` changes sign) and its minimum, found by golden-section search, lies
  through zero, or right after a reset ``e`` is back through zero at one of the offsets
  ``2^-10 h .. h/2`` (the command's jump turns it fast), the reset instant is found by bisection
  on the dyadic points of the step, each half-step flown exactly with the precomputed ladder
  ``expm(M h 2^-q)``, ``q = 1..52`` (so the instant is located to ``2^-52 h`` and the state
  there is exact up to rounding);
* the state is reset, ``e`` is probed at offsets growing from the merge offset (zeros before it
  are the same event: a grazing touch after a reset that left the state unchanged would
  otherwise repeat without end) to find the side it leaves to, and the rest of the step is
  flown with the same ladder, locating every further zero in the step the same way: a step may
  hold any number of resets (chattering orbits have over a thousand per input period).

The step is one numba kernel (:func:`_advance`); :class:`ExactFlow` holds the ladder and marches
(used by :mod:`cloc_cli.steady.simulated`, the steady state under a sinusoid that validates
``cloc predict``, and by :mod:`cloc_cli.steady.forward`, the forward run to a first guess of an
orbit), and :func:`decay_runs` runs many unforced or pulse-driven runs with renormalisation (the
evidence of :mod:`cloc_cli.stability`). Tests compare the kernel with the plain-Python marcher it
replaced (``tests/steady``) and with closed-form reset instants.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
import scipy.linalg

_LADDER = 53  # expm(M h 2^-q), q = 0..52
#: a zero of e within T 2^-33 (~1e-10 T) after a reset is the same event: a grazing touch
#: after a reset that left the state unchanged would otherwise repeat without end
MERGE_BITS = 33
#: kernel status codes
OK, TOO_MANY_RESETS, NOT_FINITE = 0, 1, 2


# -- the kernel --------------------------------------------------------------------------------


@numba.njit(cache=True)
def _mv(A, z, out):  # pragma: no cover - compiled
    """``out = A @ z`` (``out`` distinct from ``z``)."""
    n = z.size
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += A[i, j] * z[j]
        out[i] = acc


@numba.njit(cache=True)
def _dot(c, z):  # pragma: no cover - compiled
    acc = 0.0
    for i in range(z.size):
        acc += c[i] * z[i]
    return acc


@numba.njit(cache=True)
def _sgn(v):  # pragma: no cover - compiled
    return 1.0 if v > 0 else (-1.0 if v < 0 else 0.0)


@numba.njit(cache=True)
def _flow(ladder, z, frac, out, tmp):  # pragma: no cover - compiled
    """``out`` = ``z`` flown over ``frac h`` (``0 <= frac <= 1``) by the binary digits of
    ``frac`` (``out`` may not alias ``z``)."""
    if frac >= 1.0:
        _mv(ladder[0], z, out)
        return
    out[:] = z
    for q in range(1, ladder.shape[0]):
        frac *= 2.0
        if frac >= 1.0:
            _mv(ladder[q], out, tmp)
            out[:] = tmp
            frac -= 1.0
        if frac == 0.0:
            break


@numba.njit(cache=True)
def _first_zero(ladder, c_e, z, sign, limit, out, lo_z, tmp):  # pragma: no cover - compiled
    """Fraction ``s <= limit`` of a step at which ``e`` first leaves ``sign`` from ``z`` (at 0),
    by dyadic bisection; ``out`` receives ``z(s)``."""
    lo = 0.0
    lo_z[:] = z
    width = 1.0
    last = ladder.shape[0] - 1
    for q in range(1, ladder.shape[0]):
        width *= 0.5
        mid = lo + width
        if mid > limit:
            continue  # the zero lies before limit < mid
        _mv(ladder[q], lo_z, tmp)
        e_mid = _dot(c_e, tmp)
        if e_mid != 0 and _sgn(e_mid) == sign:
            lo = mid
            lo_z[:] = tmp
    # the zero is in [lo, lo + 2^-52]: take the right end, where e has left ``sign``
    _mv(ladder[last], lo_z, out)
    return min(lo + width, limit)


@numba.njit(cache=True)
def _leaving_sign(ladder, c_e, z, default, limit, q_first, out, tmp):  # pragma: no cover
    """The sign ``e`` takes just after a zero at ``z``: probed at offsets ``2^-q`` of a step
    growing from ``2^-q_first`` (the merge offset) until it stands clear of the rounding level
    of ``c_e z`` and of the value at the zero. Returns ``(sign, offset)`` with ``out`` the state
    there, or ``(default, -1)`` when no probe fits before ``limit``."""
    scale = 0.0
    for i in range(z.size):
        scale += abs(c_e[i]) * abs(z[i])
    noise = max(64 * 2.220446049250313e-16 * scale, 10 * abs(_dot(c_e, z)))
    q = max(q_first, 1)
    while q > 0:
        frac = 2.0 ** -q
        if frac > limit:
            break
        _flow(ladder, z, frac, out, tmp)
        probe = _dot(c_e, out)
        if abs(probe) > noise:
            return _sgn(probe), frac
        q -= 3
    return default, -1.0


@numba.njit(cache=True)
def _quick_return(ladder, c_e, z, sign, limit, tmp):  # pragma: no cover - compiled
    """First dyadic offset ``2^-q`` (``q = 10..1``, at most ``limit``) at which ``e`` from
    ``z`` no longer has ``sign``, or -1."""
    for q in range(10, 0, -1):
        frac = 2.0 ** -q
        if frac > limit:
            return -1.0
        _mv(ladder[q], z, tmp)
        v = _dot(c_e, tmp)
        if v == 0 or _sgn(v) != sign:
            return frac
    return -1.0


@numba.njit(cache=True)
def _dip_minimum(ladder, c_e, z, sign, out, tmp):  # pragma: no cover - compiled
    """Minimum of ``sign * e`` over one step from ``z`` by golden-section search (``e`` is
    smooth there and ``|e|`` falls, then rises). Returns ``(fraction, e there)``."""
    g = (np.sqrt(5.0) - 1) / 2
    a, b = 0.0, 1.0
    c, d = b - g * (b - a), a + g * (b - a)
    _flow(ladder, z, c, out, tmp)
    fc = sign * _dot(c_e, out)
    _flow(ladder, z, d, out, tmp)
    fd = sign * _dot(c_e, out)
    for _ in range(60):
        if fc <= 0 or fd <= 0:
            break  # already through zero
        if fc < fd:
            b, d, fd = d, c, fc
            c = b - g * (b - a)
            _flow(ladder, z, c, out, tmp)
            fc = sign * _dot(c_e, out)
        else:
            a, c, fc = c, d, fd
            d = a + g * (b - a)
            _flow(ladder, z, d, out, tmp)
            fd = sign * _dot(c_e, out)
    if fc < fd:
        return c, sign * fc
    return d, sign * fd


@numba.njit(cache=True)
def _advance(ladder, c_e, de_row, a_r, z, sign, n_steps, reset_any, q_first, max_resets,
             store_states, n_state, step_index, step_frac, states, scale):  # pragma: no cover
    """March ``z`` (in place) over ``n_steps`` grid steps with every reset in them.

    Parameters
    ----------
    ladder : (53, N, N) ``expm(M h 2^-q)``.
    c_e, de_row, a_r : (N,) error row, its derivative row ``c_e M``, reset diagonal.
    z : (N,) state at the start (overwritten with the state at the end).
    sign : float, the side ``e`` is on (``+-1``).
    reset_any : bool, some ``a_r != 1`` (else no event is looked for).
    q_first : int, the merge offset is ``2^-q_first h``.
    max_resets : int, capacity of the outputs; more resets end the march (status 1).
    store_states : bool, write the post-reset states.
    n_state : int, ``scale[i] = max |z_i|`` over the grid for ``i < n_state``.
    step_index, step_frac, states : outputs, reset ``r`` at ``(step_index[r] + step_frac[r])
        h`` from the start, post-reset state ``states[r]``.

    Returns
    -------
    (sign, resets, steps done, status)
    """
    N = z.size
    z_end = np.empty(N)
    zs = np.empty(N)
    zz = np.empty(N)
    tmp = np.empty(N)
    tmp2 = np.empty(N)
    count = 0
    for j in range(n_steps):
        _mv(ladder[0], z, z_end)
        e_end = _dot(c_e, z_end)
        cross = e_end == 0 or _sgn(e_end) != sign
        limit = 1.0
        if reset_any and not cross and sign * _dot(de_row, z) < 0 < sign * _dot(de_row, z_end):
            # |e| falls, then rises within the step: its minimum may dip through zero
            s_min, e_min = _dip_minimum(ladder, c_e, z, sign, zz, tmp)
            if e_min == 0 or _sgn(e_min) != sign:
                cross = True
                limit = s_min
        if reset_any and cross:
            s = 0.0
            zs[:] = z  # zeros of e in this step: flow to each, reset, go on
            while True:
                frac = _first_zero(ladder, c_e, zs, sign, limit - s, zz, tmp, tmp2)
                for i in range(N):
                    zs[i] = a_r[i] * zz[i]
                s += frac
                if count >= max_resets:
                    z[:] = zs
                    return sign, count, j, 1
                step_index[count] = j
                step_frac[count] = s
                if store_states:
                    for i in range(N):
                        states[count, i] = zs[i]
                count += 1
                new_sign, p = _leaving_sign(ladder, c_e, zs, -sign, 1.0 - s, q_first, zz, tmp)
                sign = new_sign
                if p < 0:  # no probe fits in the rest of the step: its end decides
                    _flow(ladder, zs, 1.0 - s, z_end, tmp)
                    e_end = _dot(c_e, z_end)
                    break
                zs[:] = zz  # zeros before the probe are this reset (merged)
                s += p
                # the jump of the command at a reset can turn e back through zero at once
                back = _quick_return(ladder, c_e, zs, sign, 1.0 - s, tmp)
                if back >= 0:
                    limit = s + back
                    continue
                limit = 1.0
                _flow(ladder, zs, 1.0 - s, z_end, tmp)
                e_end = _dot(c_e, z_end)
                if not (e_end == 0 or _sgn(e_end) != sign):
                    break
        finite = True
        for i in range(N):
            z[i] = z_end[i]
            if not np.isfinite(z_end[i]):
                finite = False
        if not finite:
            return sign, count, j + 1, 2
        for i in range(n_state):
            if abs(z[i]) > scale[i]:
                scale[i] = abs(z[i])
        if e_end != 0:
            sign = _sgn(e_end)
    return sign, count, n_steps, 0


# -- the marcher -------------------------------------------------------------------------------


class ExactFlow:
    """``z' = M z``, ``e = c_e z``, ``z+ = a_r * z`` at every zero of ``e``, on a grid of step
    ``h`` (exact steps ``expm(M h 2^-q)``).

    Parameters
    ----------
    M : ndarray, shape (N, N)
    c_e, a_r : ndarray, shape (N,)
    h : float
        Grid step (s).
    merge_time : float
        Zeros of ``e`` this soon after a reset are that reset (s; ``T 2^-33`` for an input of
        period ``T``).
    n_state : int, optional
        Leading components whose largest grid values are tracked (default all).
    ladder : ndarray, shape (L, N, N), optional
        ``expm(M h 2^-q)``, ``q = 0..L-1``, computed by the caller (default: scipy's ``expm``
        of each, ``L = 53``). A shorter ladder locates resets to ``2^-(L-1) h`` only (a
        cheaper march for a first guess); it must reach the merge offset.
    """

    def __init__(self, M, c_e, a_r, h: float, merge_time: float, n_state: int | None = None,
                 ladder=None):
        self.M = np.ascontiguousarray(M, dtype=float)
        self.c_e = np.ascontiguousarray(c_e, dtype=float)
        self.a_r = np.ascontiguousarray(a_r, dtype=float)
        self.h = float(h)
        self.de_row = self.c_e @ self.M
        self.reset_any = bool(np.any(self.a_r != 1.0))
        self.q_first = int(np.floor(np.log2(self.h / merge_time)))
        self.n_state = self.M.shape[0] if n_state is None else int(n_state)
        self.ladder = np.ascontiguousarray(
            [scipy.linalg.expm(self.M * (self.h * 2.0**-q)) for q in range(_LADDER)]
            if ladder is None else ladder, dtype=float)
        L = self.ladder.shape[0]
        if ladder is not None and (self.ladder.shape[1:] != self.M.shape or
                                   not self.q_first < L <= _LADDER):
            raise ValueError(f"expected a ladder of shape (L, {self.M.shape[0]}, "
                             f"{self.M.shape[1]}) with {self.q_first} < L <= {_LADDER}; found "
                             f"{self.ladder.shape}")

    def flow(self, z, frac):
        """``z`` flown over ``frac h`` (``0 <= frac <= 1``) by the binary digits of ``frac``."""
        out, tmp = np.empty_like(z), np.empty_like(z)
        _flow(self.ladder, np.ascontiguousarray(z, dtype=float), float(frac), out, tmp)
        return out

    def leaving_sign(self, z, default: float = 1.0) -> float:
        """The side ``e`` leaves zero to from ``z`` (``default`` when it does not within a
        step)."""
        out, tmp = np.empty_like(z), np.empty_like(z)
        return float(_leaving_sign(self.ladder, self.c_e, np.ascontiguousarray(z, dtype=float),
                                   float(default), 1.0, self.q_first, out, tmp)[0])

    def march(self, z, sign: float, n_steps: int, max_resets: int, store_states: bool = False,
              scale=None):
        """Advance ``z`` (in place) over ``n_steps`` steps.

        Returns
        -------
        sign : float
        offsets : ndarray, shape (m,)
            Reset instants in steps from the start (``step + fraction``).
        states : ndarray, shape (m, N) or None
            Post-reset states (with ``store_states``).
        status : int
            :data:`OK`, :data:`TOO_MANY_RESETS` or :data:`NOT_FINITE`.
        steps : int
            Steps done.
        """
        N = z.size
        cap = int(max_resets)
        idx = np.empty(cap, dtype=np.int64)
        frac = np.empty(cap)
        states = np.empty((cap if store_states else 1, N))
        if scale is None:
            scale = np.zeros(self.n_state)
        sign, count, steps, status = _advance(
            self.ladder, self.c_e, self.de_row, self.a_r, z, float(sign), int(n_steps),
            self.reset_any, self.q_first, cap, bool(store_states), self.n_state, idx, frac,
            states, scale)
        offsets = idx[:count] + frac[:count]
        return float(sign), offsets, (states[:count].copy() if store_states else None), \
            int(status), int(steps)


# -- many runs with renormalisation (stability evidence) -------------------------------------


@numba.njit(cache=True)
def _decay_kernel(ladder, c_e, de_row, a_r, z0, signs, pulse_end, pulse_index, n_steps,
                  rec_every, n_state, reset_any, q_first, cap):  # pragma: no cover - compiled
    """Every run of :func:`decay_runs` (see there); returns its arrays and a status per run."""
    n_runs, N = z0.shape
    n_rec = n_steps // rec_every + 1
    lognorm = np.full((n_runs, n_rec), -np.inf)
    n_resets = np.zeros(n_runs, dtype=np.int64)
    gap_min = np.full(n_runs, np.nan)
    gap_max = np.full(n_runs, np.nan)
    status = np.zeros(n_runs, dtype=np.int64)
    idx = np.empty(cap, dtype=np.int64)
    frac = np.empty(cap)
    states = np.empty((1, N))
    scale_buf = np.zeros(N)
    z = np.empty(N)
    for r in range(n_runs):
        for i in range(N):
            z[i] = z0[r, i]
        sign = signs[r]
        log_scale = 0.0
        last = -1.0
        nrm = 0.0
        for i in range(n_state):
            nrm += z[i] * z[i]
        lognorm[r, 0] = 0.5 * np.log(nrm) if nrm > 0 else -np.inf
        k = 0
        while k < n_steps:
            nxt = (k // rec_every + 1) * rec_every
            if k < pulse_end[r] < nxt:
                nxt = pulse_end[r]
            sign, count, done, st = _advance(ladder, c_e, de_row, a_r, z, sign, nxt - k,
                                             reset_any, q_first, cap, False, 0, idx, frac,
                                             states, scale_buf)
            for c in range(count):
                t_reset = k + idx[c] + frac[c]
                if last >= 0.0:
                    gap = t_reset - last
                    if np.isnan(gap_min[r]) or gap < gap_min[r]:
                        gap_min[r] = gap
                    if np.isnan(gap_max[r]) or gap > gap_max[r]:
                        gap_max[r] = gap
                last = t_reset
            n_resets[r] += count
            if st != 0:
                status[r] = st
                break
            k = nxt
            if k == pulse_end[r] and pulse_index >= 0:
                z[pulse_index] = 0.0
            if k % rec_every == 0:
                nrm = 0.0
                for i in range(n_state):
                    nrm += z[i] * z[i]
                full = 0.0
                for i in range(N):
                    full += z[i] * z[i]
                if nrm > 0:
                    lognorm[r, k // rec_every] = log_scale + 0.5 * np.log(nrm)
                if full > 0:
                    f = 1.0 / np.sqrt(full)
                    log_scale += np.log(np.sqrt(full))
                    for i in range(N):
                        z[i] *= f
    return lognorm, n_resets, gap_min, gap_max, status


@dataclass(frozen=True)
class DecayRuns:
    """Runs of :func:`decay_runs`.

    Attributes
    ----------
    lognorm : ndarray, shape (R, n_steps // rec_every + 1)
        ``log ||z_state||`` every ``rec_every`` steps (``-inf`` where zero or after a failure).
    n_resets : ndarray of int, shape (R,)
    gap_min, gap_max : ndarray, shape (R,)
        Shortest / longest interval between consecutive resets (s), NaN with fewer than two.
    status : ndarray of int, shape (R,)
        :data:`OK`, :data:`TOO_MANY_RESETS` (more than ``max_resets_per_step`` per step on
        average over a record interval: the run stops) or :data:`NOT_FINITE`.
    """

    lognorm: np.ndarray
    n_resets: np.ndarray
    gap_min: np.ndarray
    gap_max: np.ndarray
    status: np.ndarray


def decay_runs(M, c_e, a_r, z0, h: float, n_steps: int, rec_every: int, n_state: int,
               merge_time: float, pulse_end=None, pulse_index: int = -1,
               max_resets_per_step: int = 64) -> DecayRuns:
    """Many runs of ``z' = M z`` with resets, renormalised as they go (the loop is positively
    homogeneous: ``z -> c z``, ``c > 0``, maps solutions to solutions).

    Parameters
    ----------
    M : ndarray, shape (N, N)
        Balanced loop matrix, augmented (e.g. with a held pulse as the last state).
    c_e, a_r : ndarray, shape (N,)
    z0 : ndarray, shape (R, N)
        Initial states.
    h : float
        Grid step (s).
    n_steps, rec_every : int
        Steps per run (a multiple of ``rec_every``) and record interval.
    n_state : int
        Leading components in the recorded norm (the loop's states).
    merge_time : float
        Zeros of ``e`` this soon after a reset are that reset (s).
    pulse_end : ndarray of int, shape (R,), optional
        Step after which component ``pulse_index`` is set to zero (the pulse ends).
    max_resets_per_step : int
        Resets per step (average over a record interval) beyond which a run stops.

    Returns
    -------
    DecayRuns
    """
    flow = ExactFlow(M, c_e, a_r, h, merge_time)
    z0 = np.ascontiguousarray(np.atleast_2d(z0), dtype=float)
    R = z0.shape[0]
    signs = np.array([np.sign(flow.c_e @ z) if flow.c_e @ z != 0 else
                      flow.leaving_sign(z.copy(), 1.0) for z in z0])
    ends = np.full(R, -1, dtype=np.int64) if pulse_end is None else \
        np.asarray(pulse_end, dtype=np.int64)
    cap = int(max_resets_per_step) * int(rec_every) + 16
    lognorm, n_resets, gmin, gmax, status = _decay_kernel(
        flow.ladder, flow.c_e, flow.de_row, flow.a_r, z0, signs, ends, int(pulse_index),
        int(n_steps), int(rec_every), int(n_state), flow.reset_any, flow.q_first, cap)
    return DecayRuns(lognorm, n_resets, gmin * h, gmax * h, status)
