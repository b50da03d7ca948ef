"""The loop run forward from rest, event by event on the exact flow, until its state repeats:
the first guess of a (possibly subharmonic or chattering) orbit for Newton."""

from __future__ import annotations

import numpy as np

from .events import _zeros_along
from .flow import Flow

#: bound on the forward run (resets), so that a chattering loop ends in bounded time
MAX_FORWARD_RESETS = 200_000


class _ForwardRun:
    """The loop run forward event by event from rest (the exact flow of :class:`Flow`).

    The state is sampled every half period. :meth:`candidate` continues the run until it
    repeats after ``k`` periods, or (``symmetric``, for inputs with half-wave symmetry) until
    the state after half a period is the negative of the state before, and returns the resets
    of that stretch.
    """

    def __init__(self, F: Flow, points_per_period: int, max_k: int, symmetric: bool):
        self.F = F
        n = F.n
        self.z = F.z(np.zeros(n), 0.0)
        self.t = 0.0
        self.points_per_period = points_per_period
        self.window = F.period / 8  # look-ahead: twice the last reset interval, at most T/8
        self.max_k = max_k
        self.symmetric = symmetric
        self.strobes: list = []  # (state, resets so far), every half period
        self.resets: list = []
        self.states: list = []
        self.scale = np.zeros(n)
        self.first_size = 0.0
        # at rest at t = 0; for r = sin, e(0) = 0 and e leaves zero as after a reset
        self.after_reset = bool(F.h @ self.z == 0)

    def _half(self):
        """Advance half an input period (to the next strobe ``t = j T / 2``)."""
        F = self.F
        T, n = F.period, F.n
        t_end = (np.floor(2 * self.t / T + 1e-9) + 1) * T / 2
        while True:
            horizon = t_end - self.t
            span = min(self.window, horizon)
            zeros, ok = _zeros_along(F, self.z, span, self.points_per_period,
                                     from_reset=self.after_reset, first_only=True,
                                     include_end=True)
            if not ok:
                return False
            if zeros:
                tau = zeros[0]
                self.z = F.r * F.propagate(self.z, tau)[0]
                self.t += tau
                self.window = min(T / 8, max(2 * tau, 16 * F.max_step))
                self.resets.append(self.t)
                self.states.append(self.z[:n].copy())
                self.after_reset = True
                if len(self.resets) > MAX_FORWARD_RESETS:
                    return False
                continue
            self.z = F.propagate(self.z, span)[0]
            self.t += span
            self.after_reset = False
            self.window = min(T / 8, 2 * self.window)
            if span == horizon:
                self.t = t_end
                return True

    def _close(self, a, b, sign, tol) -> bool:
        return bool(np.all(np.abs(self.strobes[a][0] - sign * self.strobes[b][0])
                           <= tol * np.maximum(self.scale, 1e-300)))

    def candidate(self, max_periods: int, tol: float, early: bool = False):
        """Continue until the sampled state repeats within ``tol`` (relative) at two
        consecutive samples (``early``: once is enough for a first guess Newton will test).

        Returns
        -------
        (k, flip, reset instants, post-reset states) or None
            ``flip``: the stretch is the last half period of a symmetric orbit; otherwise the
            last ``k`` periods.
        """
        F = self.F
        n = F.n
        hits, last = 0, None
        for _ in range(2 * max_periods):
            if not self._half():
                return None
            x = self.z[:n].copy()
            size = float(np.max(np.abs(x)))
            if not np.isfinite(size):
                return None
            if not self.strobes:
                self.first_size = max(size, 1e-300)
            elif size > 1e9 * self.first_size:
                return None  # a billion times its size after the first half period: diverging
            # per state, the largest value seen at samples and after resets (a state can be
            # near zero at a sample and large in between)
            recent = self.states[self.strobes[-1][1]:] if self.strobes else self.states
            self.scale = np.maximum(self.scale, np.max(np.abs(np.array(recent + [x])), axis=0))
            self.strobes.append((x, len(self.resets)))
            j = len(self.strobes) - 1
            now = None
            if self.symmetric and j >= 1 and self._close(j, j - 1, -1.0, tol):
                now = "half"
            else:
                for k in range(1, self.max_k + 1):
                    if j >= 2 * k and all(self._close(j - q, j - q - 2 * k, 1.0, tol)
                                          for q in range(2 * k)):
                        now = k
                        break
            hits = hits + 1 if now is not None and now == last else 0
            last = now
            if early and now is not None:
                hits = 1
            if hits >= 1:
                back = 1 if now == "half" else 2 * now
                first, end = self.strobes[-1 - back][1], self.strobes[-1][1]
                if end - first < 1:
                    return None  # no reset in the repeating stretch
                times = np.array(self.resets[first:end])
                X = np.array(self.states[first:end])
                return (1, True, times, X) if now == "half" else (now, False, times, X)
        return None

