"""Matrix exponentials ``expm(tau_k A)`` over a grid of ``tau`` (the DF's ``expm(pi A / w)``
for every frequency at once, the reset-interval maps): one eigendecomposition when ``A`` is well
diagonalisable, scipy's ``expm`` otherwise, and two batched forms for a defective ``A`` that
serve searches only (their values pick brackets, never a written number)."""

from __future__ import annotations

import numpy as np
import scipy.linalg


def expm_grid(A: np.ndarray, tau: np.ndarray, kernel: bool = False) -> np.ndarray:
    """``expm(tau_k A)`` for all ``tau_k``: shape (K, n, n).

    One eigendecomposition when ``A`` is well diagonalisable, batched scipy ``expm`` otherwise
    (repeated poles such as a critically damped SORE give a defective ``A``). ``kernel``: the
    eigendecomposition path of a real ``A`` in the numba kernel
    (:func:`cloc_cli.model._df_kernel.expm_eig`, same sums)."""
    return _expm_grid(A, _eig_or_none(A), tau, kernel)


def _eig_or_none(A: np.ndarray):
    """``(lam, V, V^-1)`` of ``A`` when ``V`` is well conditioned (``cond < 1e6``), else None:
    the choice :func:`expm_grid` makes, computed once per matrix."""
    lam, V = np.linalg.eig(A)
    if np.linalg.cond(V) < 1e6:
        return lam, V, np.linalg.inv(V)
    return None


def _expm_grid(A: np.ndarray, eig, tau: np.ndarray, kernel: bool = False,
               batched: bool = False) -> np.ndarray:
    """:func:`expm_grid` with ``A``'s eigendecomposition given (:func:`_eig_or_none`).
    ``batched``: a defective ``A``'s exponentials by :func:`_expm_taylor` (all ``tau`` in one
    batch) instead of scipy's matrix-by-matrix ``expm``."""
    n = A.shape[0]
    if eig is not None:
        lam, V, Vinv = eig
        if kernel and np.isrealobj(A):
            from ._df_kernel import expm_eig

            return expm_eig(V.astype(complex), lam.astype(complex), Vinv.astype(complex),
                            np.asarray(tau, dtype=float))
        E = np.einsum("ij,kj,jl->kil", V, np.exp(np.multiply.outer(tau, lam)), Vinv)
        return E.real if np.isrealobj(A) else E
    tau = np.asarray(tau, dtype=float)
    if batched:
        # where tau ||A|| is small, expm is close to I and the DF's cancellations magnify the
        # batched forms' last bits (a 20 kHz critically damped lowpass with a GSORE: search vs
        # exact DF 3e-5 relative at 1 GHz with scipy's below 1e-3, 1e-8 with it below 1e-2)
        # (both forms go row by row: each row's value does not depend on the others')
        far = tau * float(np.abs(A).sum(axis=0).max()) >= BATCHED_MIN_NORM
        form = _expm_2x2 if n == 2 and np.isrealobj(A) else _expm_taylor
        if np.all(far):
            return form(A, tau)
        E = np.empty((tau.size, n, n), dtype=np.result_type(A, float))
        if np.any(far):
            E[far] = form(A, tau[far])
        E[~far] = scipy.linalg.expm(tau[~far].reshape(-1, 1, 1) * A.reshape(1, n, n))
        return E
    return scipy.linalg.expm(tau.reshape(-1, 1, 1) * A.reshape(1, n, n))


#: ``tau ||A||_1`` below which :func:`_expm_grid`'s batched forms give way to scipy's expm
#: (1e-1: 5e-11 relative in the case above, but the paper CgLp-PI's bode 0.26 -> 0.34 s CPU)
BATCHED_MIN_NORM = 1e-2


def _expm_2x2(A: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """``expm(tau_k A)``, (K, 2, 2), of a real 2x2 ``A`` with (nearly) equal eigenvalues
    ``m +- q`` (``m`` half the trace, ``q^2 = m^2 - det A``) in closed form (Cayley-Hamilton):
    ``e^(tau m) [cosh(tau q) I + sinh(tau q) / q (A - m I)]``, the sinh term by its series
    where ``|tau q| <= 1e-3`` (no cancellation). Agrees with scipy's ``expm`` to about 1e-13
    of ``max(1, ||expm||)`` where the DF uses it (``tests/model/test_df.py``); for searches
    only, like :func:`_expm_taylor`."""
    m = 0.5 * (A[0, 0] + A[1, 1])
    q = np.sqrt(complex(m * m - (A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0])))
    tq = tau * q
    ep, em = np.exp(tau * m + tq), np.exp(tau * m - tq)
    cosh = 0.5 * (ep + em)
    small = np.abs(tq) <= 1e-3
    with np.errstate(divide="ignore", invalid="ignore"):
        sinh_q = np.where(small, np.exp(tau * m) * tau * (1 + tq * tq / 6 + tq ** 4 / 120),
                          (ep - em) / (2 * q if q != 0 else 1.0))
    E = sinh_q.real.reshape(-1, 1, 1) * (A - m * np.eye(2))
    E[:, 0, 0] += cosh.real
    E[:, 1, 1] += cosh.real
    return E


#: Taylor degree of :func:`_expm_taylor` on ``||X||_1 <= 1/2``: the remainder is below
#: ``0.5^17 / 17! e^0.5 ~ 2e-20`` relative.
_TAYLOR_DEGREE = 16


def _expm_taylor(A: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """``expm(tau_k A)``, (K, n, n), for a small ``A`` (any, also defective) and ``tau >= 0``
    (K,): scaling and squaring, ``expm(X)^(2^s_k)`` with ``X = tau_k A / 2^s_k`` of 1-norm at
    most 1/2 and ``expm(X)`` by its Taylor polynomial of degree :data:`_TAYLOR_DEGREE` (Horner),
    every frequency in one batch of matrix products.

    Agrees with scipy's ``expm`` to about 1e-13 relative on the DF's grids
    (``tests/model/test_df.py``); used only where values serve a search (their signs pick
    brackets, :func:`describing_function`'s ``search``), never for a value that is written."""
    n = A.shape[0]
    norm = float(np.abs(A).sum(axis=0).max())
    scaled = np.maximum(tau * norm, np.finfo(float).tiny)
    s = np.maximum(0, np.ceil(np.log2(scaled / 0.5))).astype(int)
    X = (tau / 2.0 ** s).reshape(-1, 1, 1) * A
    eye = np.eye(n)
    E = eye + X / _TAYLOR_DEGREE
    for k in range(_TAYLOR_DEGREE - 1, 0, -1):
        E = eye + (X @ E) / k
    for j in range(int(s.max(initial=0))):
        E = np.where((s > j).reshape(-1, 1, 1), E @ E, E)
    return E
