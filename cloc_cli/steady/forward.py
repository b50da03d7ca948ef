"""The loop run forward from rest on the one exact simulator until its state repeats: the first
guess of a (possibly subharmonic or chattering) orbit for Newton.

The run is :class:`cloc_cli.simulation.exact.ExactFlow` on the orbit's own flow (the matrices of
:class:`.flow.Flow`: balanced loop and the input's generator), on a grid of 64 steps per period of
the fastest mode (and at least 400 per input period, an even number: the state is sampled every
half period), every zero of the error a reset, any number per step.
"""

from __future__ import annotations

import numba
import numpy as np

from ..simulation.exact import _LADDER, MERGE_BITS, OK, ExactFlow
from .flow import Flow, _exp
from .modal import ModalMarch, available

#: bound on the forward run (resets), so that a chattering loop ends in bounded time
MAX_FORWARD_RESETS = 200_000
#: grid steps per input period at least (the exact simulation's default)
MIN_STEPS_PER_PERIOD = 400


@numba.njit(cache=True)
def _repeat(S, j, thr, symmetric, max_k):  # pragma: no cover - compiled
    """Whether strobe ``j`` of ``S`` (shape (>j, n)) ends a repeat within ``thr`` (per state):
    -1 when ``symmetric`` and ``S[j] = -S[j - 1]``, else the smallest ``k <= max_k`` whose last
    ``2k`` strobes equal the ``2k`` before them (strobe ``j - q`` against ``j - q - 2k``,
    ``q < 2k``, once there are ``4k`` strobes), else 0 (:func:`_repeat_plain` is its plain
    twin)."""
    n = S.shape[1]
    if symmetric and j >= 1:
        ok = True
        for i in range(n):
            if not abs(S[j, i] + S[j - 1, i]) <= thr[i]:
                ok = False
                break
        if ok:
            return -1
    for k in range(1, max_k + 1):
        if j < 4 * k - 1:
            continue
        ok = True
        for q in range(2 * k):
            a = j - q
            b = a - 2 * k
            for i in range(n):
                if not abs(S[a, i] - S[b, i]) <= thr[i]:
                    ok = False
                    break
            if not ok:
                break
        if ok:
            return k
    return 0


def _repeat_plain(strobes, thr, symmetric: bool, max_k: int) -> int:
    """:func:`_repeat` on a list of strobes (the last is ``j``), numpy per pair (its reference
    in the tests)."""
    j = len(strobes) - 1

    def close(a, b, sign):
        return bool(np.all(np.abs(strobes[a] - sign * strobes[b]) <= thr))

    if symmetric and j >= 1 and close(j, j - 1, -1.0):
        return -1
    for k in range(1, max_k + 1):
        if j >= 4 * k - 1 and all(close(j - q, j - q - 2 * k, 1.0) for q in range(2 * k)):
            return k
    return 0


class _ForwardRun:
    """The loop run forward from rest (the exact flow of :class:`Flow`, on the exact simulator).

    The state is sampled every half period. :meth:`candidate` continues the run until it
    repeats after ``k`` periods, or (``symmetric``, for inputs with half-wave symmetry) until
    the state after half a period is the negative of the state before, and returns the resets
    of that stretch.
    """

    def __init__(self, F: Flow, points_per_period: int, max_k: int, symmetric: bool,
                 bits: int | None = None):
        self.F = F
        self.args = (points_per_period, max_k, symmetric)
        self.bits = bits
        n = F.n
        T = F.period
        steps = max(MIN_STEPS_PER_PERIOD, int(np.ceil(4 * T / F.max_step)))
        self.half_steps = (steps + 1) // 2
        self.h = T / (2 * self.half_steps)
        # the ladder expm(M h 2^-q) from the flow's eigendecomposition (one batched product
        # instead of 53 scaling-and-squaring runs; the forward run only guesses an orbit)
        ladder = None
        if F.eig:
            # a short ladder must reach past the merge offset (the simulator's q_first)
            q_first = int(np.floor(np.log2(self.h / (T * 2.0**-MERGE_BITS))))
            levels = _LADDER if bits is None else min(max(int(bits), q_first + 1) + 1, _LADDER)
            ex = _exp(np.multiply.outer(self.h * 2.0 ** -np.arange(levels), F.lam))
            ladder = ((F.V[None, :, :] * ex[:, None, :]) @ F.Vinv).real
        self.flow = ExactFlow(F.M, F.h, F.r, self.h, T * 2.0**-MERGE_BITS, n_state=n,
                              ladder=ladder)
        # the same march on the modal coordinates (a fifth of the operations per step)
        self.modal = ModalMarch(F, self.h, self.flow.ladder.shape[0], self.flow.q_first) \
            if available(F) else None
        self.z = F.z(np.zeros(n), 0.0)
        self.t = 0.0
        self.half = 0
        self.max_k = max_k
        self.symmetric = symmetric
        # every half period: the state and the resets so far (growing buffers, numpy)
        self.strobe_x = np.empty((16, n))
        self.strobe_count: list[int] = []
        self.reset_parts: list = []  # per half period: (instants, post-reset states)
        self.n_resets = 0
        self.scale = np.zeros(n)
        self.first_size = 0.0
        # at rest at t = 0; for r = sin, e(0) = 0 and e leaves zero as after a reset
        e0 = float(F.h @ self.z)
        self.sign = float(np.sign(e0)) if e0 != 0 else self.flow.leaving_sign(self.z, 1.0)

    def _half(self):
        """Advance half an input period (to the next strobe ``t = j T / 2``); returns the
        post-reset states of that half (shape (r, n)) or None when the run ends."""
        n = self.F.n
        room = MAX_FORWARD_RESETS - self.n_resets + 1
        t0 = self.half * self.half_steps * self.h
        if self.modal is not None:
            self.sign, offsets, states, status, _ = self.modal.march(
                self.z, self.sign, self.half_steps, room)
        else:
            self.sign, offsets, states, status, _ = self.flow.march(
                self.z, self.sign, self.half_steps, room, store_states=True)
        self.half += 1
        self.t = self.half * self.half_steps * self.h
        states = states[:, :n]
        self.reset_parts.append((t0 + offsets * self.h, states))
        self.n_resets += offsets.size
        if status == OK and self.n_resets <= MAX_FORWARD_RESETS:
            return states
        return None

    def _step(self) -> bool:
        """Advance half a period and record the strobe; False when the run ends (more resets
        than allowed, not finite, or a billion times its size after the first half period:
        diverging)."""
        n = self.F.n
        states = self._half()
        if states is None:
            return False
        x = self.z[:n].copy()
        size = float(np.max(np.abs(x)))
        if not np.isfinite(size):
            return False
        j = len(self.strobe_count)
        if not j:
            self.first_size = max(size, 1e-300)
        elif size > 1e9 * self.first_size:
            return False
        # per state, the largest value seen at samples and after resets (a state can be
        # near zero at a sample and large in between): the resets since the last strobe are
        # those of this half period
        self.scale = np.maximum(self.scale, np.abs(x))
        if states.shape[0]:
            self.scale = np.maximum(self.scale, np.max(np.abs(states), axis=0))
        if j == self.strobe_x.shape[0]:
            self.strobe_x = np.concatenate([self.strobe_x, np.empty_like(self.strobe_x)])
        self.strobe_x[j] = x
        self.strobe_count.append(self.n_resets)
        return True

    def _resets(self, first: int, end: int):
        """Reset instants and post-reset states ``first .. end - 1`` of the run."""
        times = np.concatenate([p[0] for p in self.reset_parts])
        X = np.concatenate([p[1] for p in self.reset_parts])
        return times[first:end].copy(), X[first:end].copy()

    def precise(self) -> _ForwardRun | None:
        """The same run on the full ladder (resets to ``2^-52 h``), advanced as far as this one
        (the same strobes); self if this one is already. None if it ends before."""
        if self.bits is None:
            return self
        run = _ForwardRun(self.F, *self.args)
        for _ in range(self.half):
            if not run._step():
                return None
        return run

    def candidate(self, max_periods: int, tol: float, early: bool = False):
        """Continue until the sampled state repeats within ``tol`` (relative) at two
        consecutive samples (``early``: once is enough for a first guess Newton will test).

        Returns
        -------
        (k, flip, reset instants, post-reset states) or None
            ``flip``: the stretch is the last half period of a symmetric orbit; otherwise the
            last ``k`` periods.
        """
        hits, last = 0, None
        for _ in range(2 * max_periods):
            if not self._step():
                return None
            j = len(self.strobe_count) - 1
            found = _repeat(self.strobe_x, j, tol * np.maximum(self.scale, 1e-300),
                            self.symmetric, self.max_k)
            now = None if found == 0 else ("half" if found < 0 else int(found))
            hits = hits + 1 if now is not None and now == last else 0
            last = now
            if early and now is not None:
                hits = 1
            if hits >= 1:
                back = 1 if now == "half" else 2 * now
                first, end = self.strobe_count[-1 - back], self.strobe_count[-1]
                if end - first < 1:
                    return None  # no reset in the repeating stretch
                times, X = self._resets(first, end)
                return (1, True, times, X) if now == "half" else (now, False, times, X)
        return None
