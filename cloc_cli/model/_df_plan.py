"""What the describing function needs of one system that does not depend on the frequencies
(:class:`_Plan`: the reset-relevant state split, its eigendecomposition and Schur forms, cached
per state matrix and reset mask) and the batched resolvent solve on a Schur form. Private to
:mod:`cloc_cli.model.df`, which re-exports the names."""

from __future__ import annotations

import dataclasses
import threading
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from .expm import _eig_or_none
from .system import ResetSystem


def reset_relevant_states(system: ResetSystem) -> np.ndarray:
    """Mask of states that are reset or feed a reset state through ``A``, shape (n,)."""
    n = system.n_states
    relevant = system.reset_mask.copy()
    influence = system.A != 0  # influence[i, j]: state j drives state i
    while True:
        grown = relevant | np.any(influence[relevant], axis=0)
        if np.array_equal(grown, relevant):
            return relevant
        relevant = grown
        if relevant.all() or n == 0:
            return relevant


def _resolvent_apply(A, rhs, s, schur=None):
    """Solve ``(s_k I - A) x_k = rhs_k`` for a whole batch, state-major layout.

    Parameters
    ----------
    A : ndarray, shape (n, n)
    rhs : ndarray of complex, shape (n, M)
    s : ndarray of complex, shape (M,)
    schur : (T, Q), optional
        ``A``'s complex Schur form when it is known (:func:`_schur`).

    Returns
    -------
    ndarray of complex, shape (n, M)

    One complex Schur decomposition ``A = Q T Q^H`` serves every ``s_k``; the triangular systems
    ``(s_k I - T) y_k = Q^H rhs_k`` are solved by back substitution vectorised over the batch.
    Backward stable also for defective ``A`` (repeated poles), unlike an eigendecomposition.
    """
    n = A.shape[0]
    T, Q = _schur(A) if schur is None else schur
    c = Q.conj().T @ rhs
    y = np.empty_like(c)
    for i in range(n - 1, -1, -1):
        acc = c[i] + T[i, i + 1:] @ y[i + 1:] if i < n - 1 else c[i]
        y[i] = acc / (s - T[i, i])
    return Q @ y


@dataclass(frozen=True, eq=False)
class _Plan:
    """What :func:`describing_function` needs of one system that does not depend on the
    frequencies: the state split, the reset-relevant block's eigendecomposition and Schur
    forms. Computed once per state matrix, reset mask and method (:func:`_plan`); the same
    arrays the per-call computation made, so the values are the same to the bit."""

    i1: np.ndarray        # states that take part in the reset cycle (all for "full")
    i2: np.ndarray        # the rest
    i_val: np.ndarray     # the reset-relevant states (the validity check's)
    A11: np.ndarray
    A11_sq: np.ndarray    # A11 @ A11, C-contiguous
    eig: tuple | None     # _eig_or_none(A11)
    schur1: tuple
    schur2: tuple
    A21: np.ndarray       # A[i2, i1]: how the reset cycle drives the rest

    @property
    def schur_all(self):
        """Schur form of the whole ``A`` (the base linear response's), computed on first use."""
        cached = self.__dict__.get("_schur_all")
        if cached is None:
            cached = _schur(self.__dict__["_A"])
            object.__setattr__(self, "_schur_all", cached)
        return cached


#: Plans by (A's bytes, reset mask, method): a plan depends on nothing else, so systems that
#: differ only in B, C, D or the reset factors share one (the GSORE corner correction evaluates
#: one element at many gammas). Least recently used dropped beyond :data:`_PLANS_MAX`.
_PLANS: OrderedDict = OrderedDict()
_PLANS_MAX = 512
_PLANS_LOCK = threading.Lock()


def _plan(system: ResetSystem, method: str) -> _Plan:
    """The cached :class:`_Plan` of ``system`` for ``method`` ("reduced" or "full")."""
    A = system.A
    key = (A.shape[0], A.tobytes(), system.reset_mask.tobytes(), method)
    with _PLANS_LOCK:
        plan = _PLANS.get(key)
        if plan is not None:
            _PLANS.move_to_end(key)
            return plan
    n = system.n_states
    relevant = reset_relevant_states(system)
    i_val = np.flatnonzero(relevant)
    if method == "full":
        relevant = np.ones(n, dtype=bool)
    i1, i2 = np.flatnonzero(relevant), np.flatnonzero(~relevant)
    A11 = A[np.ix_(i1, i1)]
    plan = _Plan(i1, i2, i_val, A11, np.ascontiguousarray(A11 @ A11),
                 _eig_or_none(A11) if i1.size else None, _schur(A11),
                 _schur(A[np.ix_(i2, i2)]), A[np.ix_(i2, i1)])
    object.__setattr__(plan, "_A", A.copy())
    for value in (*(getattr(plan, f.name) for f in dataclasses.fields(plan)),
                  plan.__dict__["_A"]):
        for a in value if isinstance(value, tuple) else (value,):
            if isinstance(a, np.ndarray):
                a.setflags(write=False)  # shared by every call on this system
    with _PLANS_LOCK:
        _PLANS[key] = plan
        if len(_PLANS) > _PLANS_MAX:
            _PLANS.popitem(last=False)
    return plan


def search_path_differs(system: ResetSystem) -> bool:
    """True when ``describing_function(..., search=True)`` can differ from the exact values:
    the reset-relevant block is defective (its exponentials take scipy's ``expm``)."""
    plan = _plan(system, "reduced")
    return bool(plan.i1.size) and plan.eig is None


def _schur(A: np.ndarray):
    if A.shape[0] == 0:
        return np.zeros((0, 0), complex), np.zeros((0, 0), complex)
    return scipy.linalg.schur(A, output="complex")
