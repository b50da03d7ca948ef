"""A :class:`~.controller.DiscreteController` alone on a given error sequence: :func:`replay`
(numba, :mod:`.kernel`, float64 or float32), :func:`replay_reference` and :func:`state_at` (plain
Python: the specification of the step, :mod:`.controller`'s docstring, for tests and for the
state reported by a failed ``--verify``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import ParameterError
from ..loop import ANTI_WINDUP
from .controller import PRECISIONS, DiscreteController


@dataclass(frozen=True)
class Replay:
    """Output of a controller driven by a given error sequence, shape (K,) each.

    Attributes
    ----------
    u : ndarray
        Command ``min(max(u_fb + u_ff, u_min), u_max)``, in the replay's precision.
    u_fb : ndarray
        Feedback command ``d e + c x``.
    terms : ndarray
        ``|d e| + sum_i |c_i x_i|`` (the size of the terms the output sum adds up).
    reset : ndarray of bool
    fault : ndarray of bool
        The sample's ``e`` was not finite: everything was held (module docstring, step 0).
    """

    u: np.ndarray
    u_fb: np.ndarray
    terms: np.ndarray
    reset: np.ndarray
    fault: np.ndarray | None = None

    @property
    def faults(self) -> int:
        """Samples held for a non-finite ``e``."""
        return 0 if self.fault is None else int(self.fault.sum())


def _cast(ctrl: DiscreteController, dtype):
    sat = ctrl.saturation
    return (np.ascontiguousarray(ctrl.phi, dtype), np.ascontiguousarray(ctrl.gam, dtype),
            np.ascontiguousarray(ctrl.c, dtype), dtype(ctrl.d),
            np.ascontiguousarray(ctrl.reset_matrix, dtype),
            np.ascontiguousarray(ctrl.reset_e, dtype), sat is not None,
            dtype(sat[0] if sat else 0.0), dtype(sat[1] if sat else 0.0), ctrl.has_reset,
            ANTI_WINDUP.index(ctrl.anti_windup), np.ascontiguousarray(ctrl.aw_index, np.int64),
            np.ascontiguousarray(ctrl.aw_gain, dtype), bool(ctrl.blocks_reset))


def _signals(e, u_ff, dtype):
    e = np.ascontiguousarray(e, dtype=float).reshape(-1)
    u_ff = np.zeros(e.size) if u_ff is None else np.ascontiguousarray(u_ff, float).reshape(-1)
    if u_ff.size != e.size:
        raise ParameterError("u_ff", f"expected the length of e; found {u_ff.size} against "
                             f"{e.size}")
    if not np.all(np.isfinite(u_ff)):
        raise ParameterError("u_ff", "expected a finite feedforward; found NaN or inf")
    with np.errstate(over="ignore"):  # beyond the float32 range: inf, a held sample
        return e.astype(dtype), u_ff.astype(dtype)


def _precision(precision: str):
    if precision not in PRECISIONS:
        raise ParameterError("precision", f"expected one of {tuple(PRECISIONS)}; found "
                             f"{precision!r}")
    return PRECISIONS[precision]


def replay(ctrl: DiscreteController, e, u_ff=None, precision: str = "double") -> Replay:
    """Run ``ctrl`` from rest on the error sequence ``e`` (numba kernel).

    Parameters
    ----------
    ctrl : DiscreteController
    e : array_like, shape (K,)
        Controller error (m), e.g. ``r - y_measured`` of a simulation result; a NaN or
        infinite sample is held (module docstring, step 0).
    u_ff : array_like, shape (K,), optional
        Feedforward added before the saturation (as in the loop); finite.
    precision : {"double", "single"}
        Arithmetic of the whole step; single rounds the coefficients and the inputs to float32
        first and every operation to float32, as the generated single-precision code does.
    """
    from .kernel import run_controller

    dtype = _precision(precision)
    e, u_ff = _signals(e, u_ff, dtype)
    u, u_fb, terms = (np.empty(e.size, dtype) for _ in range(3))
    reset = np.zeros(e.size, np.uint8)
    fault = np.zeros(e.size, np.uint8)
    run_controller(*_cast(ctrl, dtype), e, u_ff, u, u_fb, terms, reset, fault)
    return Replay(u, u_fb, terms, reset.astype(bool), fault.astype(bool))


def _steps(ctrl: DiscreteController, e, u_ff, dtype):
    """Plain-Python steps of ``ctrl`` (the specification): yields, per sample, the state at
    its start and ``(u, u_fb, terms, reset, fault)``."""
    phi, gam, c, d, R, r_e, saturate, u_min, u_max, has_reset, mode, aw_index, aw_gain, \
        block = _cast(ctrl, dtype)
    n = ctrl.n_states
    x = np.zeros(n, dtype)
    e_prev = dtype(0.0)
    zero = dtype(0.0)
    u_last, u_fb_last, terms_last, clipped_prev = zero, zero, zero, False
    for k in range(e.size):
        ek = e[k]
        if not np.isfinite(ek):  # NaN or inf (the kernel: e - e != 0): hold, count a fault
            yield x, (u_last, u_fb_last, terms_last, False, True)
            continue
        reset = has_reset and (ek == 0 or ek * e_prev < 0) and not (block and clipped_prev)
        x_start = x
        if reset:
            x = np.array([_row(R[i], x, r_e[i] * ek) for i in range(n)], dtype)
        u_fb = d * ek
        terms = abs(u_fb)
        for i in range(n):
            u_fb = u_fb + c[i] * x[i]
            terms = terms + abs(c[i] * x[i])
        v = u_fb + u_ff[k]
        uk = min(max(v, u_min), u_max) if saturate else v
        x_new = np.array([_row(phi[i], x, gam[i] * ek) for i in range(n)], dtype)
        if uk != v:
            for i, a in zip(aw_index.tolist(), aw_gain, strict=True):
                if mode == 1 and (x_new[i] - x[i]) * a * (v - uk) > 0:
                    x_new[i] = x[i]
                elif mode == 2:
                    x_new[i] = x_new[i] + a * (uk - v)
        yield x_start, (uk, u_fb, terms, reset, False)
        x, e_prev, clipped_prev = x_new, ek, uk != v
        u_last, u_fb_last, terms_last = uk, u_fb, terms


def replay_reference(ctrl: DiscreteController, e, u_ff=None,
                     precision: str = "double") -> Replay:
    """:func:`replay` in plain Python, scalar by scalar (the specification; slow)."""
    dtype = _precision(precision)
    e, u_ff = _signals(e, u_ff, dtype)
    cols = [out for _, out in _steps(ctrl, e, u_ff, dtype)]
    u, u_fb, terms = (np.array([c[i] for c in cols], dtype).reshape(-1) for i in range(3))
    reset, fault = (np.array([c[i] for c in cols], bool).reshape(-1) for i in (3, 4))
    return Replay(u, u_fb, terms, reset, fault)


def state_at(ctrl: DiscreteController, e, u_ff=None, k: int = 0,
             precision: str = "double") -> np.ndarray:
    """The controller state at the start of sample ``k`` of :func:`replay_reference` (after
    the previous update, before this sample's reset), shape (n,)."""
    dtype = _precision(precision)
    e, u_ff = _signals(e, u_ff, dtype)
    for j, (x, _) in enumerate(_steps(ctrl, e[:k + 1], u_ff[:k + 1], dtype)):
        if j == k:
            return np.array(x, dtype)
    raise ParameterError("k", f"expected a sample index below {e.size}; found {k}")


def _row(row, x, start):
    acc = start
    for j in range(x.size):
        acc = acc + row[j] * x[j]
    return acc
