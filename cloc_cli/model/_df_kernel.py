"""The DF/HOSIDF's hot loop in one numba kernel (issue 23: the DF at the flop limit).

:func:`cloc_cli.model.df.describing_function` computes, for every frequency ``w_k`` and odd
harmonic ``n``, two triangular solves in the Schur bases of the reset-relevant block ``A11``
and of the rest ``A22`` and two projections. In numpy each of those is a pass over arrays of
``H K`` complex numbers per state (memory bound); here one loop does them all in registers:

    y1 = (s T1 - ...)^-1 c1,   c1 = j P[:, k] + [n = 1] q1      (s = j n w_k)
    y2 = (s I - T2)^-1 (M y1 + [n = 1] b2)
    G_n(w_k) = g1 . y1 + g2 . y2 + [n = 1] D

with ``A11 = Q1 T1 Q1^H``, ``A22 = Q2 T2 Q2^H``, ``P = Q1^H Theta_D B``, ``q1 = Q1^H B1``,
``M = Q2^H A21 Q1``, ``b2 = Q2^H B2``, ``g1 = C1 Q1``, ``g2 = C2 Q2``. The same solves as the
numpy path (:func:`cloc_cli.model.df._values_numpy`, the plain reference it is tested against),
each division by ``s - T_ii`` taken as a product with its reciprocal. Imported only for large
batches (numba's import and cache load cost about half a second, more than a bode run's own DF
evaluations).
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: Frequencies per block of :func:`harmonic_values`: its working rows (a few dozen of this many
#: doubles) stay in the first-level cache.
BLOCK = 256


@njit(cache=True, nogil=True, error_model="numpy")
def harmonic_values(T1, P, q1, M, b2, T2, g1, g2, D, harmonics, omega, valid):  # pragma: no cover
    """``G_n(w_k)``, shape (K, H) complex (see the module docstring), and the rows' validity
    (K,): ``valid`` and every value finite. Rows that are not valid are NaN.

    Blocks of :data:`BLOCK` frequencies; in each, every step of the two triangular solves is
    one pass over the block in real arithmetic (real and imaginary parts in separate rows, so
    the passes vectorise), the division by ``s - T_ii`` a product with its reciprocal."""
    K = omega.size
    H = harmonics.size
    n1 = T1.shape[0]
    n2 = T2.shape[0]
    out = np.empty((K, H), dtype=np.complex128)
    ok = np.empty(K, dtype=np.bool_)
    y1r = np.empty((n1, BLOCK))
    y1i = np.empty((n1, BLOCK))
    y2r = np.empty((n2, BLOCK))
    y2i = np.empty((n2, BLOCK))
    ar = np.empty(BLOCK)
    ai = np.empty(BLOCK)
    vr = np.empty(BLOCK)
    vi = np.empty(BLOCK)
    for k0 in range(0, K, BLOCK):
        m = min(BLOCK, K - k0)
        for h in range(H):
            nh = harmonics[h]
            if nh % 2 == 0:
                for k in range(m):
                    out[k0 + k, h] = 0j
                continue
            first = nh == 1
            for k in range(m):
                vr[k] = D.real if first else 0.0
                vi[k] = D.imag if first else 0.0
            for i in range(n1 - 1, -1, -1):  # y1 = (s - T1)^-1 (j P + [n = 1] q1)
                qr = q1[i].real if first else 0.0
                qi = q1[i].imag if first else 0.0
                for k in range(m):
                    ar[k] = qr - P[i, k0 + k].imag
                    ai[k] = qi + P[i, k0 + k].real
                for j in range(i + 1, n1):
                    cr = T1[i, j].real
                    ci = T1[i, j].imag
                    for k in range(m):
                        ar[k] += cr * y1r[j, k] - ci * y1i[j, k]
                        ai[k] += cr * y1i[j, k] + ci * y1r[j, k]
                _shifted_solve(ar, ai, T1[i, i], nh, omega, k0, m, y1r[i], y1i[i], g1[i], vr, vi)
            for i in range(n2 - 1, -1, -1):  # y2 = (s - T2)^-1 (M y1 + [n = 1] b2)
                br = b2[i].real if first else 0.0
                bi = b2[i].imag if first else 0.0
                for k in range(m):
                    ar[k] = br
                    ai[k] = bi
                for j in range(n1):
                    cr = M[i, j].real
                    ci = M[i, j].imag
                    for k in range(m):
                        ar[k] += cr * y1r[j, k] - ci * y1i[j, k]
                        ai[k] += cr * y1i[j, k] + ci * y1r[j, k]
                for j in range(i + 1, n2):
                    cr = T2[i, j].real
                    ci = T2[i, j].imag
                    for k in range(m):
                        ar[k] += cr * y2r[j, k] - ci * y2i[j, k]
                        ai[k] += cr * y2i[j, k] + ci * y2r[j, k]
                _shifted_solve(ar, ai, T2[i, i], nh, omega, k0, m, y2r[i], y2i[i], g2[i], vr, vi)
            for k in range(m):
                out[k0 + k, h] = complex(vr[k], vi[k])
        for k in range(m):
            good = valid[k0 + k]
            for h in range(H):
                v = out[k0 + k, h]
                if not (np.isfinite(v.real) and np.isfinite(v.imag)):
                    good = False
            ok[k0 + k] = good
            if not good:
                for h in range(H):
                    out[k0 + k, h] = complex(np.nan, np.nan)
    return out, ok


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _shifted_solve(ar, ai, t, nh, omega, k0, m, yr, yi, g, vr, vi):  # pragma: no cover
    """``y = a / (j n w_k - t)`` over a block (the reciprocal in real arithmetic: the
    denominator's size is that of a frequency or a pole, far from where its square would over-
    or underflow) and ``v += g y``."""
    dr = -t.real
    gr = g.real
    gi = g.imag
    for k in range(m):
        di = nh * omega[k0 + k] - t.imag
        inv = 1.0 / (dr * dr + di * di)
        y_r = (ar[k] * dr + ai[k] * di) * inv
        y_i = (ai[k] * dr - ar[k] * di) * inv
        yr[k] = y_r
        yi[k] = y_i
        vr[k] += gr * y_r - gi * y_i
        vi[k] += gr * y_i + gi * y_r


@njit(cache=True, nogil=True)
def gauss_solve(A, rhs):  # pragma: no cover - compiled
    """``A x = rhs`` for a small dense ``A`` by Gaussian elimination with partial pivoting
    (``A``, ``rhs`` overwritten); returns ``(x, ok)``, ``x`` being ``rhs``, ``ok`` False on a
    zero or non-finite pivot (then ``x`` is not a solution). The DF kernel's and the orbit
    Newton kernels' (:mod:`cloc_cli.steady._newton_kernels`) one dense solve."""
    q = rhs.size
    for k in range(q):
        p = k
        for i in range(k + 1, q):
            if abs(A[i, k]) > abs(A[p, k]):
                p = i
        if not (abs(A[p, k]) > 0.0 and np.isfinite(A[p, k])):
            return rhs, False
        if p != k:
            for j in range(q):
                A[k, j], A[p, j] = A[p, j], A[k, j]
            rhs[k], rhs[p] = rhs[p], rhs[k]
        for i in range(k + 1, q):
            f = A[i, k] / A[k, k]
            for j in range(k, q):
                A[i, j] -= f * A[k, j]
            rhs[i] -= f * rhs[k]
    for k in range(q - 1, -1, -1):
        acc = rhs[k]
        for j in range(k + 1, q):
            acc -= A[k, j] * rhs[j]
        rhs[k] = acc / A[k, k]
    return rhs, True


@njit(cache=True, nogil=True)
def theta_b(A2, B, a_r, omega, E, valid):  # pragma: no cover
    """``Theta_D(w_k) B`` (n, K) from ``A2 = A A`` and ``E_k = expm(pi A / w_k)`` (K, n, n),
    as :func:`cloc_cli.model.df._theta_b` (where ``valid`` is False, ``Delta_R = I``)."""
    K = omega.size
    n = B.size
    out = np.zeros((n, K))
    Lam = np.empty((n, n))
    DR = np.empty((n, n))
    lam_b = np.empty(n)
    q = np.empty(n)
    for k in range(K):
        w2 = omega[k] * omega[k]
        for i in range(n):
            lam_b[i] = B[i]
            for j in range(n):
                Lam[i, j] = A2[i, j] + (w2 if i == j else 0.0)
        _, ok = gauss_solve(Lam, lam_b)
        for i in range(n):
            acc = lam_b[i]
            for j in range(n):
                acc += E[k, i, j] * lam_b[j]
            q[i] = a_r[i] * acc  # A_R Delta Lam^-1 B
            for j in range(n):
                eye = 1.0 if i == j else 0.0
                DR[i, j] = eye + a_r[i] * E[k, i, j] if valid[k] else eye
        _, ok_r = gauss_solve(DR, q)  # g = Delta_R^-1 A_R Delta Lam^-1 B
        if not (ok and ok_r):  # a singular system: a NaN row (the callers' invalid rows)
            for i in range(n):
                out[i, k] = np.nan
            continue
        scale = -2.0 * w2 / np.pi
        for i in range(n):
            acc = q[i] - lam_b[i]
            for j in range(n):
                acc += E[k, i, j] * (q[j] - lam_b[j])
            out[i, k] = scale * acc
    return out


@njit(cache=True, nogil=True)
def expm_eig(V, lam, Vinv, tau):  # pragma: no cover
    """``Re(V diag(exp(tau_k lam)) V^-1)`` (K, n, n): ``expm(tau_k A)`` of a real
    diagonalisable ``A = V diag(lam) V^-1``, as :func:`cloc_cli.model.df.expm_grid`'s
    eigendecomposition path."""
    K = tau.size
    n = lam.size
    out = np.empty((K, n, n))
    ex = np.empty(n, dtype=np.complex128)
    for k in range(K):
        for j in range(n):
            ex[j] = np.exp(tau[k] * lam[j])
        for i in range(n):
            for m in range(n):
                acc = 0j
                for j in range(n):
                    acc += V[i, j] * ex[j] * Vinv[j, m]
                out[k, i, m] = acc.real
    return out
